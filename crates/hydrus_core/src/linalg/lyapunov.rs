//! Solvers of the Lyapunov equation `FᵀX + XF + C = 0` (n×n, `C` symmetric).
//!
//! * Bartels–Stewart (`LyapWork`): with `F = Z T Zᵀ` in real Schur form,
//!   `W = −ZᵀCZ`, the quasi-triangular Sylvester equation `TᵀY + YT = W` is
//!   solved block by block (1×1 / 2×2 diagonal blocks, ≤ 4 unknowns each,
//!   Gaussian elimination with complete pivoting) and `X = Z Y Zᵀ`.
//!   Backward stable; requires `λᵢ(F) + λⱼ(F) ≠ 0`.
//! * Matrix sign function (`SignLyapWork`, Roberts' method): for
//!   `M = [[Fᵀ, C], [0, −F]]`, `sign(M) = [[−I, 2X], [0, I]]` exactly when `F`
//!   is Hurwitz.  A dense n×n inverse per iteration (≈ 6 iterations), faster
//!   than Bartels–Stewart for n ≈ 12, and it certifies on the way that `F` is
//!   Hurwitz; the scaled steps are stored so the (linear) map `C ↦ X` can be
//!   re-applied to a new right-hand side without any inversion.

use super::dense::{gauss_jordan_inverse, symmetrize};
use super::schur::RealSchur;
use nalgebra::DMatrix;

/// Workspace of the Bartels–Stewart Lyapunov solver.
pub(crate) struct LyapWork {
    w: DMatrix<f64>,
    tmp: DMatrix<f64>,
    zt: DMatrix<f64>,
    blocks: Vec<(usize, usize)>,
}

impl LyapWork {
    /// Buffers for n×n problems.
    pub(crate) fn new(n: usize) -> Self {
        LyapWork {
            w: DMatrix::zeros(n, n),
            tmp: DMatrix::zeros(n, n),
            zt: DMatrix::zeros(n, n),
            blocks: Vec::with_capacity(n),
        }
    }

    /// Solves `FᵀX + XF + C = 0` with `F = Z T Zᵀ` given by `schur`; `C`
    /// symmetric.  Writes the symmetrised `X` to `x`.
    pub(crate) fn solve(
        &mut self,
        schur: &RealSchur,
        c: &DMatrix<f64>,
        x: &mut DMatrix<f64>,
    ) -> bool {
        let n = schur.n;
        let t = schur.t.as_slice();
        // Block structure of T.
        self.blocks.clear();
        let mut i = 0;
        while i < n {
            if i + 1 < n && t[(i + 1) + i * n] != 0.0 {
                self.blocks.push((i, 2));
                i += 2;
            } else {
                self.blocks.push((i, 1));
                i += 1;
            }
        }
        // W = −Zᵀ C Z
        schur.z.transpose_to(&mut self.zt);
        self.tmp.gemm(1.0, c, &schur.z, 0.0);
        self.w.gemm(-1.0, &self.zt, &self.tmp, 0.0);
        if !solve_quasi_triangular_lyap(t, n, self.w.as_mut_slice(), &self.blocks) {
            return false;
        }
        // X = Z Y Zᵀ
        self.tmp.gemm(1.0, &schur.z, &self.w, 0.0);
        x.gemm(1.0, &self.tmp, &self.zt, 0.0);
        symmetrize(x);
        x.iter().all(|v| v.is_finite())
    }
}

/// Solves `TᵀY + YT = W` in place (`w` ← `Y`), `T` upper quasi-triangular
/// with the given diagonal blocks `(start, size)`, all column-major n×n.
fn solve_quasi_triangular_lyap(
    t: &[f64],
    n: usize,
    w: &mut [f64],
    blocks: &[(usize, usize)],
) -> bool {
    let tmax = t.iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
    let smin = (f64::EPSILON * tmax).max(f64::MIN_POSITIVE * 1e10);
    for &(sj, pj) in blocks {
        // W[:, J] −= Y[:, 0..sj] · T[0..sj, J]
        for cc in 0..pj {
            let col = sj + cc;
            for l in 0..sj {
                let tl = t[l + col * n];
                if tl != 0.0 {
                    let (done, rest) = w.split_at_mut(sj * n);
                    let yl = &done[l * n..(l + 1) * n];
                    let wc = &mut rest[(col - sj) * n..(col - sj + 1) * n];
                    for (a, b) in wc.iter_mut().zip(yl) {
                        *a -= tl * b;
                    }
                }
            }
        }
        for &(si, pi) in blocks {
            // rhs_IJ −= T[0..si, I]ᵀ · Y[0..si, J]
            let mut rhs = [0.0f64; 4];
            for cc in 0..pj {
                let ycol = &w[(sj + cc) * n..(sj + cc + 1) * n];
                for rr in 0..pi {
                    let tcol = &t[(si + rr) * n..(si + rr) * n + si];
                    let dot: f64 = tcol.iter().zip(&ycol[..si]).map(|(a, b)| a * b).sum();
                    rhs[rr + cc * pi] = ycol[si + rr] - dot;
                }
            }
            // Small system: T_IIᵀ Y + Y T_JJ = rhs.
            let q = pi * pj;
            let mut mat = [[0.0f64; 4]; 4];
            for cc in 0..pj {
                for rr in 0..pi {
                    let e = rr + cc * pi;
                    for ll in 0..pj {
                        for kk in 0..pi {
                            let u = kk + ll * pi;
                            let mut val = 0.0;
                            if ll == cc {
                                val += t[(si + kk) + (si + rr) * n];
                            }
                            if kk == rr {
                                val += t[(sj + ll) + (sj + cc) * n];
                            }
                            mat[e][u] = val;
                        }
                    }
                }
            }
            if !small_solve(&mut mat, &mut rhs, q, smin) {
                return false;
            }
            for cc in 0..pj {
                for rr in 0..pi {
                    w[(si + rr) + (sj + cc) * n] = rhs[rr + cc * pi];
                }
            }
        }
    }
    true
}

/// Gaussian elimination with complete pivoting for q ≤ 4 unknowns.
fn small_solve(mat: &mut [[f64; 4]; 4], rhs: &mut [f64; 4], q: usize, smin: f64) -> bool {
    let mut colperm = [0usize, 1, 2, 3];
    for k in 0..q {
        // Complete pivot search.
        let (mut pr, mut pc, mut best) = (k, k, 0.0f64);
        for (r, row) in mat.iter().enumerate().take(q).skip(k) {
            for (c, v) in row.iter().enumerate().take(q).skip(k) {
                if v.abs() > best {
                    best = v.abs();
                    pr = r;
                    pc = c;
                }
            }
        }
        if best.is_nan() || best <= smin {
            return false;
        }
        mat.swap(k, pr);
        rhs.swap(k, pr);
        if pc != k {
            for row in mat.iter_mut() {
                row.swap(k, pc);
            }
            colperm.swap(k, pc);
        }
        let pivot_row = mat[k];
        let piv = pivot_row[k];
        for r in k + 1..q {
            let f = mat[r][k] / piv;
            if f != 0.0 {
                for (x, p) in mat[r][k..q].iter_mut().zip(&pivot_row[k..q]) {
                    *x -= f * p;
                }
                rhs[r] -= f * rhs[k];
            }
        }
    }
    let mut sol = [0.0f64; 4];
    for k in (0..q).rev() {
        let mut s = rhs[k];
        for c in k + 1..q {
            s -= mat[k][c] * sol[c];
        }
        sol[k] = s / mat[k][k];
    }
    for k in 0..q {
        rhs[colperm[k]] = sol[k];
    }
    true
}

/// Outcome of the sign-function Lyapunov solver.
pub(crate) enum SignLyap {
    /// Converged; `F` is Hurwitz (sign(F) = −I).
    Solved,
    /// The iteration converged to sign(F) ≠ −I, or `F` is singular.
    NotHurwitz,
    /// No clear convergence (eigenvalues close to the imaginary axis).
    Inconclusive,
}

/// `‖E + I‖₁` below which the sign iteration replaces the explicit inverse by
/// the truncated Neumann series `−(I + Δ + Δ²)`.
const POLY_DIST: f64 = 1e-4;

/// One stored step of the sign iteration: scaling μ, `E⁻¹` and `E⁻ᵀ`.
struct SignStep {
    mu: f64,
    einv: DMatrix<f64>,
    einv_t: DMatrix<f64>,
}

/// Workspace of the matrix-sign-function Lyapunov solver (Roberts' method).
///
/// For `M = [[Fᵀ, C], [0, −F]]`, `sign(M) = [[−I, 2X], [0, I]]` exactly when
/// `F` is Hurwitz and `FᵀX + XF + C = 0`.  The scaled Newton iteration on `M`
/// keeps the block structure:
/// `E ← (μE + E⁻¹/μ)/2`,  `C ← (μC + E⁻ᵀ C E⁻¹ / μ)/2`,  `μ = |det E|^(−1/n)`.
/// The map `C ↦ X` is linear; the sequence `(μ, E⁻¹)` is kept so that it can
/// be re-applied to a new right-hand side without any inversion.
pub(crate) struct SignLyapWork {
    n: usize,
    e: DMatrix<f64>,
    delta: DMatrix<f64>,
    tmp: DMatrix<f64>,
    piv: Vec<usize>,
    steps: Vec<SignStep>,
    /// Number of valid entries of `steps` (0 = no operator stored).
    len: usize,
}

impl SignLyapWork {
    const MAX_ITER: usize = 40;

    /// Buffers for n×n problems (no operator stored).
    pub(crate) fn new(n: usize) -> Self {
        SignLyapWork {
            n,
            e: DMatrix::zeros(n, n),
            delta: DMatrix::zeros(n, n),
            tmp: DMatrix::zeros(n, n),
            piv: vec![0; n],
            steps: Vec::new(),
            len: 0,
        }
    }

    /// Applies the stored operator: `x` ≈ solution of `F_refᵀX + XF_ref + C = 0`.
    pub(crate) fn apply_operator(&mut self, c: &DMatrix<f64>, x: &mut DMatrix<f64>) {
        x.copy_from(c);
        for st in &self.steps[..self.len] {
            self.tmp.gemm(1.0, x, &st.einv, 0.0);
            x.gemm(0.5 / st.mu, &st.einv_t, &self.tmp, 0.5 * st.mu);
        }
        symmetrize(x);
        x.scale_mut(0.5);
    }

    /// Solves `FᵀX + XF + C = 0` into `x` by the scaled sign iteration and
    /// stores the operator; the outcome says whether `F` was found Hurwitz.
    pub(crate) fn solve(
        &mut self,
        f: &DMatrix<f64>,
        c: &DMatrix<f64>,
        x: &mut DMatrix<f64>,
    ) -> SignLyap {
        let n = self.n;
        self.len = 0;
        self.e.copy_from(f);
        x.copy_from(c);
        let mut scaling = true;
        let mut prev_dist = f64::INFINITY;
        // ‖E + I‖₁ at which the iteration is considered converged.
        let tol = 1e-13 * (n as f64).sqrt();
        for it in 0..Self::MAX_ITER {
            if self.steps.len() <= it {
                self.steps.push(SignStep {
                    mu: 1.0,
                    einv: DMatrix::zeros(n, n),
                    einv_t: DMatrix::zeros(n, n),
                });
            }
            let st = &mut self.steps[it];
            let mu = if prev_dist <= POLY_DIST {
                scaling = false;
                // Near convergence, E = −I + Δ with small ‖Δ‖₁: use the
                // inversion-free E⁻¹ ≈ −(I + Δ + Δ²) (relative error ‖Δ‖³),
                // or −(I + Δ) when ‖Δ‖² is below rounding.
                self.delta.copy_from(&self.e);
                for i in 0..n {
                    self.delta[(i, i)] += 1.0;
                }
                if prev_dist > 1e-8 {
                    st.einv.gemm(-1.0, &self.delta, &self.delta, 0.0);
                    st.einv -= &self.delta;
                } else {
                    st.einv.copy_from(&self.delta);
                    st.einv.neg_mut();
                }
                for i in 0..n {
                    st.einv[(i, i)] -= 1.0;
                }
                1.0
            } else {
                st.einv.copy_from(&self.e);
                let logdet = match gauss_jordan_inverse(st.einv.as_mut_slice(), n, &mut self.piv) {
                    Some(ld) => ld,
                    None => return SignLyap::NotHurwitz,
                };
                if scaling { (-logdet / n as f64).exp() } else { 1.0 }
            };
            if !(mu.is_finite() && mu > 0.0) {
                return SignLyap::Inconclusive;
            }
            st.mu = mu;
            // C ← (μ C + E⁻ᵀ C E⁻¹ / μ) / 2
            self.tmp.gemm(1.0, x, &st.einv, 0.0);
            st.einv.transpose_to(&mut st.einv_t);
            x.gemm(0.5 / mu, &st.einv_t, &self.tmp, 0.5 * mu);
            // E ← (μ E + E⁻¹ / μ) / 2, tracking ‖ΔE‖₁, ‖E + I‖₁ and ‖E‖₁.
            let (e, ei) = (self.e.as_mut_slice(), st.einv.as_slice());
            let (mut change, mut dist, mut enorm) = (0.0f64, 0.0f64, 0.0f64);
            for j in 0..n {
                let (mut cc, mut cd, mut cn) = (0.0, 0.0, 0.0);
                let col = &mut e[j * n..(j + 1) * n];
                let icol = &ei[j * n..(j + 1) * n];
                let (hm, hinv) = (0.5 * mu, 0.5 / mu);
                for (v, iv) in col.iter_mut().zip(icol) {
                    let new = hm * *v + hinv * iv;
                    cc += (new - *v).abs();
                    cn += new.abs();
                    *v = new;
                }
                // ‖col + e_j‖₁ = ‖col‖₁ − |e_jj| + |e_jj + 1|
                let djj = col[j];
                cd += cn - djj.abs() + (djj + 1.0).abs();
                change = change.max(cc);
                dist = dist.max(cd);
                enorm = enorm.max(cn);
            }
            if !enorm.is_finite() {
                return SignLyap::Inconclusive;
            }
            if change <= 1e-2 * enorm {
                scaling = false;
            }
            if dist <= tol || (dist <= 1e-8 && dist > 0.25 * prev_dist) {
                symmetrize(x);
                x.scale_mut(0.5);
                if x.iter().all(|v| v.is_finite()) {
                    self.len = it + 1;
                    return SignLyap::Solved;
                }
                return SignLyap::Inconclusive;
            }
            if change <= 1e-10 * enorm {
                // Converged, but not to −I: F has eigenvalues in the right half plane.
                return if dist > 0.5 { SignLyap::NotHurwitz } else { SignLyap::Inconclusive };
            }
            prev_dist = dist;
        }
        SignLyap::Inconclusive
    }
}
