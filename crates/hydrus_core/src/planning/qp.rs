//! The one QP engine of the force planners: an incremental Clarabel problem built once per
//! plan and updated in place at every step, with an exact active-set polish.
//!
//! The problem is `min ½ xᵀ P x + qᵀ x` subject to `A x + s = b`, `s ∈ {0}^{n_eq} × ℝ₊^{nc − n_eq}`
//! (the first `n_eq` rows are equalities). The single plan ([`super::force_plan`]) and the
//! k-contact plan ([`super::multi_plan`]) only build the matrices; this engine owns the solver:
//!
//! 1. **Loose solve.** Clarabel to [`IPM_TOL`]: enough to identify the active inequalities.
//! 2. **Polish.** The active set is guessed from the slacks and multipliers (`z_i > s_i`); the
//!    KKT system of that equality-constrained QP is solved exactly and accepted only when every
//!    KKT condition holds (primal feasibility, non-negative multipliers, stationarity), so the
//!    result is the convex QP's optimum to rounding. The guess comes first, then every other
//!    subset of up to 8 inequalities, or for more the subsets one or two rows away from it.
//! 3. **Tight fallback.** A step no active set settles is solved again by a second Clarabel
//!    instance at [`TIGHT_TOL`] (built on first need), whose solution is kept.
//!
//! A loose solve that stopped short of its tolerance (near a friction kink, where the optimum
//! is a degenerate vertex, or with no change penalty W_δ = 0) still names the active set, and
//! the polish settles it all the same ([`IncrementalQp::recovered`]): the KKT checks decide,
//! not the solver's status. Measured over 85,416 steps of single plans (μ 0.05–2, 0.2–8 kg,
//! four box shapes, four weightings, 0.5° steps), 17 loose solves stalled (16 at the iteration
//! limit, one on insufficient progress); the polish settled every one, and the 10 the closed
//! form covers agree with it to 4e-15 N. Primal infeasibility is never polished.
//!
//! The engine is generic over the KKT system's dimension `K`: the single plan's is a
//! fixed-size `Const<8>` on the stack, the k-contact plan's `Dyn`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolution, DefaultSolver, IPSolver,
    NonnegativeConeT, SolverStatus, SupportedConeT, ZeroConeT,
};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, DimMin, OMatrix, OVector, U1};

/// Loose interior-point tolerance: the polish makes the solution exact, so the IPM only has to
/// identify the active set.
pub(crate) const IPM_TOL: f64 = 1e-4;

/// Tolerance of the fallback solve when no active set passes the KKT check (as tight as the
/// optimum next to the friction kink needs: 1e-10 leaves 3e-6 N, 1e-12 leaves 1e-8 N).
pub(crate) const TIGHT_TOL: f64 = 1e-12;

/// Largest number of inequalities whose every subset the polish tries.
const POLISH_ALL_SUBSETS: usize = 8;

/// KKT residuals and slacks within this fraction of the problem's force scale pass, 1.
const KKT_TOLERANCE: f64 = 1e-9;

/// Clarabel's settings at tolerance `tol`.
fn settings(tol: f64) -> DefaultSettings<f64> {
    // Tiny problem: no presolve or zero dropping (keeps the structure for in-place updates), no
    // iterative refinement (the polish supplies the accuracy), long steps.
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .iterative_refinement_enable(tol < IPM_TOL)
        .max_step_fraction(0.999)
        .max_iter(80)
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol)
        .build()
        .expect("valid settings")
}

/// A QP as a planner builds it, dense.
#[derive(Debug, Clone)]
pub(crate) struct QpSpec {
    /// Number of variables.
    pub(crate) nv: usize,
    /// `P`, `nv × nv`, row-major, symmetric.
    pub(crate) p: Vec<f64>,
    /// `A`, `nc × nv`, row-major.
    pub(crate) a: Vec<f64>,
    /// `b`, `nc`.
    pub(crate) b: Vec<f64>,
    /// Number of equality rows (the first ones).
    pub(crate) n_eq: usize,
    /// The first `moment_cols` entries of row 0 (the moment row, rewritten every step) and the
    /// `moment_cols × moment_cols` block of P stay in the sparsity pattern even when zero.
    pub(crate) moment_cols: usize,
    /// Force scale of the KKT tolerances, N.
    pub(crate) scale: f64,
}

/// The incremental QP (see the module docs).
pub(crate) struct IncrementalQp<K: Dim> {
    solver: DefaultSolver<f64>,
    /// Built on first need: the same QP at [`TIGHT_TOL`].
    tight: Option<DefaultSolver<f64>>,
    p_csc: CscMatrix<f64>,
    a_nz: Vec<f64>,
    a_structure: (Vec<usize>, Vec<usize>),
    /// Indices in `a_nz` of the moment row's kept coefficients.
    moment_idx: Vec<usize>,
    spec: QpSpec,
    /// The linear cost, rewritten by the planner every step.
    pub(crate) q: Vec<f64>,
    x: Vec<f64>,
    tight_used: bool,
    recovered: bool,
    kkt: K,
}

impl<K> IncrementalQp<K>
where
    K: Dim + DimMin<K, Output = K>,
    DefaultAllocator: Allocator<K, K> + Allocator<K>,
{
    /// The solver for `spec` with its data as given (Clarabel equilibrates the data once, at
    /// construction, so the structural entries must carry representative values); `kkt` is
    /// the KKT dimension `nv + nc`.
    pub(crate) fn new(spec: QpSpec, kkt: K) -> std::result::Result<Self, String> {
        let (nv, nc) = (spec.nv, spec.b.len());
        assert_eq!(kkt.value(), nv + nc, "KKT dimension");
        let m = spec.moment_cols;
        let (mut pc, mut pr, mut pv) = (vec![0], Vec::new(), Vec::new());
        for j in 0..nv {
            for i in 0..=j {
                let v = spec.p[i * nv + j];
                if (i < m && j < m) || v != 0.0 {
                    pr.push(i);
                    pv.push(v);
                }
            }
            pc.push(pr.len());
        }
        let p_csc = CscMatrix::new(nv, nv, pc, pr, pv);
        let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
        let mut moment_idx = vec![0; m];
        for j in 0..nv {
            for r in 0..nc {
                let v = spec.a[r * nv + j];
                if v != 0.0 || (r == 0 && j < m) {
                    if r == 0 && j < m {
                        moment_idx[j] = rowval.len();
                    }
                    rowval.push(r);
                    nzval.push(v);
                }
            }
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(nc, nv, colptr.clone(), rowval.clone(), nzval.clone());
        let q = vec![0.0; nv];
        let solver =
            DefaultSolver::new(&p_csc, &q, &a, &spec.b, &cones(spec.n_eq, nc), settings(IPM_TOL))
                .map_err(|e| e.to_string())?;
        Ok(Self {
            solver,
            tight: None,
            p_csc,
            a_nz: nzval,
            a_structure: (colptr, rowval),
            moment_idx,
            x: vec![0.0; nv],
            spec,
            q,
            tight_used: false,
            recovered: false,
            kkt,
        })
    }

    /// Rewrites the moment row (row 0): its first `moment_cols` coefficients and its
    /// right-hand side.
    pub(crate) fn set_moment_row(&mut self, coefficients: &[f64], rhs: f64) {
        let nv = self.spec.nv;
        for (j, c) in coefficients.iter().enumerate() {
            self.a_nz[self.moment_idx[j]] = *c;
            self.spec.a[j] = *c;
        }
        debug_assert!(coefficients.len() == self.spec.moment_cols && nv >= coefficients.len());
        self.spec.b[0] = rhs;
    }

    /// Solves the current data; the solution is [`Self::x`], the interior-point record
    /// [`Self::solution`].
    pub(crate) fn solve(&mut self) -> std::result::Result<(), String> {
        self.tight_used = false;
        self.recovered = false;
        let s = &mut self.solver;
        load_and_solve(s, &self.a_nz, &self.spec.b, &self.q)?;
        let status = s.solution.status;
        let solved = matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved);
        let infeasible =
            matches!(status, SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible);
        if infeasible {
            return Ok(());
        }
        if let Some(x) = self.polish() {
            self.x = x;
            self.recovered = !solved;
            return Ok(());
        }
        self.solve_tight()
    }

    /// Solves the current data with the tight solver (built on first use) and keeps its
    /// solution.
    pub(super) fn solve_tight(&mut self) -> std::result::Result<(), String> {
        let nc = self.spec.b.len();
        if self.tight.is_none() {
            let (colptr, rowval) = self.a_structure.clone();
            let a = CscMatrix::new(nc, self.spec.nv, colptr, rowval, self.a_nz.clone());
            let cones = cones(self.spec.n_eq, nc);
            let t = DefaultSolver::new(
                &self.p_csc,
                &self.q,
                &a,
                &self.spec.b,
                &cones,
                settings(TIGHT_TOL),
            )
            .map_err(|e| e.to_string())?;
            self.tight = Some(t);
        }
        let t = self.tight.as_mut().expect("built above");
        load_and_solve(t, &self.a_nz, &self.spec.b, &self.q)?;
        self.x.copy_from_slice(&t.solution.x);
        self.tight_used = true;
        Ok(())
    }

    /// The solution of the last solve.
    pub(crate) fn x(&self) -> &[f64] {
        &self.x
    }

    /// Whether the last solve needed the tight fallback.
    #[cfg(test)]
    pub(crate) fn tight_used(&self) -> bool {
        self.tight_used
    }

    /// Whether the last loose solve stalled and the polish settled it all the same.
    pub(crate) fn recovered(&self) -> bool {
        self.recovered
    }

    /// The interior-point record of the last solve (the tight solver's if it ran).
    pub(crate) fn solution(&self) -> &DefaultSolution<f64> {
        match (&self.tight, self.tight_used) {
            (Some(t), true) => &t.solution,
            _ => &self.solver.solution,
        }
    }

    /// The active-set polish of the loose solution (see the module docs): the optimum when an
    /// active set passes every KKT check, else `None`.
    fn polish(&self) -> Option<Vec<f64>> {
        let sol = &self.solver.solution;
        let QpSpec { nv, n_eq, .. } = self.spec;
        let nc = self.spec.b.len();
        let n_in = nc - n_eq;
        let guess: Vec<bool> = (n_eq..nc).map(|i| sol.z[i] > sol.s[i]).collect();
        let mut order: Vec<Vec<bool>> = vec![guess.clone()];
        if n_in <= POLISH_ALL_SUBSETS {
            for m in 0..1u32 << n_in {
                let mask: Vec<bool> = (0..n_in).map(|i| m & (1 << i) != 0).collect();
                if mask != guess {
                    order.push(mask);
                }
            }
        } else {
            for i in 0..n_in {
                let mut m = guess.clone();
                m[i] = !m[i];
                order.push(m);
            }
            for i in 0..n_in {
                for j in i + 1..n_in {
                    let mut m = guess.clone();
                    m[i] = !m[i];
                    m[j] = !m[j];
                    order.push(m);
                }
            }
        }
        let (p, a, b, q) = (&self.spec.p, &self.spec.a, &self.spec.b, &self.q);
        let tol = KKT_TOLERANCE * self.spec.scale;
        for mask in order {
            let active = |i: usize| i < n_eq || mask[i - n_eq];
            let mut k = OMatrix::<f64, K, K>::zeros_generic(self.kkt, self.kkt);
            let mut rhs = OVector::<f64, K>::zeros_generic(self.kkt, U1);
            for r in 0..nv {
                for c in 0..nv {
                    k[(r, c)] = p[r * nv + c];
                }
                for i in 0..nc {
                    k[(r, nv + i)] = a[i * nv + r];
                }
                rhs[r] = -q[r];
            }
            for i in 0..nc {
                if active(i) {
                    for c in 0..nv {
                        k[(nv + i, c)] = a[i * nv + c];
                    }
                    rhs[nv + i] = b[i];
                } else {
                    k[(nv + i, nv + i)] = 1.0;
                }
            }
            let Some(v) = k.lu().solve(&rhs) else { continue };
            if !v.iter().all(|x| x.is_finite()) {
                continue;
            }
            let x: Vec<f64> = v.iter().take(nv).copied().collect();
            let feasible = (0..nc).all(|i| {
                let slack = b[i] - (0..nv).map(|c| a[i * nv + c] * x[c]).sum::<f64>();
                if i < n_eq {
                    slack.abs() <= tol
                } else if active(i) {
                    v[nv + i] >= -tol && slack.abs() <= tol
                } else {
                    slack >= -tol
                }
            });
            // Stationarity is solved for; a near-singular system shows in its residual.
            let stationary = (0..nv).all(|r| {
                let g = (0..nv).map(|c| p[r * nv + c] * x[c]).sum::<f64>()
                    + q[r]
                    + (0..nc).map(|i| a[i * nv + r] * v[nv + i]).sum::<f64>();
                g.abs() <= tol
            });
            if feasible && stationary {
                return Some(x);
            }
        }
        None
    }
}

/// Writes this step's A values, b and q into `s` in place and solves.
// `&Vec`: Clarabel's update traits are implemented for vectors, not slices.
#[allow(clippy::ptr_arg)]
fn load_and_solve(
    s: &mut DefaultSolver<f64>,
    a_nz: &Vec<f64>,
    b: &Vec<f64>,
    q: &Vec<f64>,
) -> std::result::Result<(), String> {
    s.update_A(a_nz).map_err(|e| e.to_string())?;
    s.update_b(b).map_err(|e| e.to_string())?;
    s.update_q(q).map_err(|e| e.to_string())?;
    s.solve();
    Ok(())
}

fn cones(n_eq: usize, nc: usize) -> [SupportedConeT<f64>; 2] {
    [ZeroConeT(n_eq), NonnegativeConeT(nc - n_eq)]
}
