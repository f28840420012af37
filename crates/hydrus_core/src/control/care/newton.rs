//! Newton–Kleinman iteration for the CARE.
//!
//! Step `i` solves the Lyapunov equation `(A−BKᵢ)ᵀX + X(A−BKᵢ) + C = 0`;
//! from a stabilising gain the first step solves for `P` directly
//! (`C = Q + KᵢᵀRKᵢ`), after which the iteration runs in correction form
//! (`C` = current Riccati residual, `P ← P + X`).  Full steps use the
//! sign-function Lyapunov solver (falling back to Bartels–Stewart on a real
//! Schur form); simplified (chord) steps re-apply the stored inverse Lyapunov
//! operator of the last full step when `Kᵢ` is close to its gain.  The result
//! is verified (Lyapunov certificate or closed-loop eigenvalues) before it is
//! returned.

use super::problem::{Problem, hurwitz_margin};
use super::{CareError, CareOptions, CareSolution, Method, StabilityCertificate};
use crate::linalg::{
    LyapWork, RealSchur, SignLyap, SignLyapWork, cholesky_in_place, is_psd,
    spectral_abscissa_slice, symmetrize,
};
use nalgebra::DMatrix;

pub(super) enum Start<'a> {
    /// Stabilising gain (m×n): first step solves for P directly.
    Gain(&'a DMatrix<f64>),
    /// Approximate solution P (n×n): run in correction form from the start.
    Solution(DMatrix<f64>),
}

/// Internal failure of one strategy.
pub(super) enum NkFail {
    NotStabilizing,
    Numerical,
    NoConvergence { iterations: usize, residual: f64 },
    Unverified,
}

impl NkFail {
    pub(super) fn into_error(self, method: Method) -> CareError {
        match self {
            NkFail::NotStabilizing | NkFail::Unverified => CareError::NoStabilizingSolution,
            NkFail::Numerical => {
                CareError::NoConvergence { method, iterations: 0, residual: f64::NAN }
            }
            NkFail::NoConvergence { iterations, residual } => {
                CareError::NoConvergence { method, iterations, residual }
            }
        }
    }
}

pub(super) struct NkResult {
    p: DMatrix<f64>,
    k: DMatrix<f64>,
    residual: f64,
    iterations: usize,
    stability: StabilityCertificate,
}

impl NkResult {
    pub(super) fn finish(self, method: Method, sign_iterations: usize) -> CareSolution {
        CareSolution {
            p: self.p,
            k: self.k,
            residual: self.residual,
            iterations: self.iterations,
            sign_iterations,
            method,
            stability: self.stability,
        }
    }
}

/// Pre-allocated buffers for the Newton–Kleinman loop.
pub(super) struct NkWork {
    f: DMatrix<f64>,
    pub(super) p: DMatrix<f64>,
    x: DMatrix<f64>,
    c: DMatrix<f64>,
    pa: DMatrix<f64>,
    pgp: DMatrix<f64>,
    pb: DMatrix<f64>,
    pub(super) k: DMatrix<f64>,
    kt: DMatrix<f64>,
    rk: DMatrix<f64>,
    k_ref: DMatrix<f64>,
    p_best: DMatrix<f64>,
    /// Use Bartels–Stewart for full steps (set after sign-based stagnation).
    accurate: bool,
    /// Operator stored by the last full step (for simplified steps).
    op: Operator,
    slyap: SignLyapWork,
    schur: RealSchur,
    lyap: LyapWork,
}

impl NkWork {
    pub(super) fn new(n: usize, m: usize) -> Self {
        NkWork {
            f: DMatrix::zeros(n, n),
            p: DMatrix::zeros(n, n),
            x: DMatrix::zeros(n, n),
            c: DMatrix::zeros(n, n),
            pa: DMatrix::zeros(n, n),
            pgp: DMatrix::zeros(n, n),
            pb: DMatrix::zeros(n, m),
            k: DMatrix::zeros(m, n),
            kt: DMatrix::zeros(n, m),
            rk: DMatrix::zeros(m, n),
            k_ref: DMatrix::zeros(m, n),
            p_best: DMatrix::zeros(n, n),
            accurate: false,
            op: Operator::None,
            slyap: SignLyapWork::new(n),
            schur: RealSchur::new(n),
            lyap: LyapWork::new(n),
        }
    }

    /// From `self.p`: computes `k = R⁻¹BᵀP` and the residual
    /// `c = AᵀP + PA − PBR⁻¹BᵀP + Q`.  Returns the relative residual.
    fn residual(&mut self, prob: &Problem) -> f64 {
        self.pb.gemm(1.0, &self.p, &prob.b, 0.0);
        self.pb.transpose_to(&mut self.k);
        prob.r_chol.solve_mut(&mut self.k);
        self.pa.gemm(1.0, &self.p, &prob.a, 0.0);
        self.pgp.gemm(1.0, &self.pb, &self.k, 0.0);
        let n = prob.n;
        let (pa, pgp, q) = (self.pa.as_slice(), self.pgp.as_slice(), prob.q.as_slice());
        let c = self.c.as_mut_slice();
        for j in 0..n {
            for i in j..n {
                // Symmetric by construction; average the two triangles of PGP.
                let v = pa[i + j * n] + pa[j + i * n] - 0.5 * (pgp[i + j * n] + pgp[j + i * n])
                    + q[i + j * n];
                c[i + j * n] = v;
                c[j + i * n] = v;
            }
        }
        let den = 2.0 * self.pa.norm() + self.pgp.norm() + prob.q_norm;
        self.c.norm() / den.max(f64::MIN_POSITIVE)
    }

    /// `f = A − B k`.
    fn closed_loop(&mut self, prob: &Problem) {
        self.f.copy_from(&prob.a);
        self.f.gemm(-1.0, &prob.b, &self.k, 1.0);
    }

    /// Full Newton step: solves `FᵀX + XF + C = 0` for `F = self.f`,
    /// `C = self.c` into `self.x`, certifying on the way that `F` is Hurwitz,
    /// and records the inverse Lyapunov operator of `F` for later simplified
    /// steps.  Uses the matrix-sign iteration (fast) unless `self.accurate`
    /// is set or the sign iteration is inconclusive, in which case
    /// Bartels–Stewart on a real Schur form (backward stable) is used.
    fn full_step(&mut self) -> Result<(), NkFail> {
        self.op = Operator::None;
        if !self.accurate {
            match self.slyap.solve(&self.f, &self.c, &mut self.x) {
                SignLyap::Solved => {
                    self.op = Operator::Sign;
                    return Ok(());
                }
                SignLyap::NotHurwitz => return Err(NkFail::NotStabilizing),
                SignLyap::Inconclusive => {}
            }
        }
        if !self.schur.compute(self.f.as_slice(), true) {
            return Err(NkFail::Numerical);
        }
        if self.schur.abscissa() >= -hurwitz_margin(self.f.norm()) {
            return Err(NkFail::NotStabilizing);
        }
        if !self.lyap.solve(&self.schur, &self.c, &mut self.x) {
            return Err(NkFail::Numerical);
        }
        self.op = Operator::Schur;
        Ok(())
    }

    /// Simplified step: applies the stored operator of the last full step to
    /// `self.c`.  Returns `false` if no operator is stored.
    fn chord_step(&mut self) -> bool {
        match self.op {
            Operator::None => false,
            Operator::Sign => {
                self.slyap.apply_operator(&self.c, &mut self.x);
                true
            }
            Operator::Schur => self.lyap.solve(&self.schur, &self.c, &mut self.x),
        }
    }
}

/// Which inverse Lyapunov operator the workspace currently stores.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Operator {
    None,
    Sign,
    Schur,
}

pub(super) fn newton_kleinman(
    prob: &Problem,
    start: Start<'_>,
    opts: &CareOptions,
    ws: &mut NkWork,
) -> Result<NkResult, NkFail> {
    let n = prob.n;
    // Stop at the target residual, or when full Newton steps no longer halve
    // the residual (rounding floor reached).
    let stop_tol = opts.target_residual.max((4 * n) as f64 * f64::EPSILON);
    let mut iterations = 0usize;
    let mut relres;
    ws.accurate = false;
    ws.op = Operator::None;
    match start {
        Start::Gain(k0) => {
            ws.k.copy_from(k0);
            ws.closed_loop(prob);
            // C = Q + K₀ᵀ R K₀
            ws.rk.gemm(1.0, &prob.r, &ws.k, 0.0);
            ws.k.transpose_to(&mut ws.kt);
            ws.c.copy_from(&prob.q);
            ws.c.gemm(1.0, &ws.kt, &ws.rk, 1.0);
            symmetrize(&mut ws.c);
            ws.full_step()?;
            ws.k_ref.copy_from(&ws.k);
            ws.p.copy_from(&ws.x);
            iterations += 1;
            relres = ws.residual(prob);
        }
        Start::Solution(p0) => {
            ws.p.copy_from(&p0);
            symmetrize(&mut ws.p);
            relres = ws.residual(prob);
        }
    }
    if !relres.is_finite() {
        return Err(NkFail::Numerical);
    }
    let mut best = relres;
    ws.p_best.copy_from(&ws.p);
    let mut prev_relres: f64;
    // Observed contraction of the last simplified step (0 = none yet) and
    // observed quadratic constant r_{k+1}/r_k² of full steps.
    let mut rho_obs = 0.0f64;
    let mut gamma = 10.0f64;
    // Full steps in a row that failed to halve the residual.
    let mut poor_full = 0usize;
    loop {
        // Invariant: ws.k = R⁻¹BᵀP and ws.c = Res(P) for the current P.
        let floor_reached = poor_full >= 1;
        if relres <= stop_tol || floor_reached || iterations >= opts.max_newton_iter {
            if relres > best {
                // Return the best iterate seen (the last ones are rounding noise).
                ws.p.copy_from(&ws.p_best);
                relres = ws.residual(prob);
            }
            if relres.is_nan() || relres > opts.residual_tol {
                return Err(NkFail::NoConvergence { iterations, residual: best.min(relres) });
            }
            ws.closed_loop(prob);
            let stability = verify_closed_loop(prob, ws, opts)?;
            return Ok(NkResult {
                p: ws.p.clone(),
                k: ws.k.clone(),
                residual: relres,
                iterations,
                stability,
            });
        }
        prev_relres = relres;
        // Simplified (chord) step with the stored operator of A − B K_ref when
        // K is close to K_ref: linear convergence with rate ρ ≈ 2‖K − K_ref‖/‖K‖
        // at about a third of the cost of a full step.  A full Newton step is
        // taken when the chord would contract poorly, or when one full step is
        // predicted to reach the target while the chord would need ≥ 3 steps.
        let chord = ws.op != Operator::None && poor_full == 0 && {
            let dk = rel_diff(&ws.k, &ws.k_ref);
            let rho = (2.0 * dk).max(rho_obs);
            let chord_steps = if rho > 0.0 && rho < 1.0 {
                ((relres / stop_tol).ln() / (1.0 / rho).ln()).ceil()
            } else {
                f64::INFINITY
            };
            let full_finishes = gamma * relres * relres <= stop_tol;
            rho <= CHORD_MAX_RHO && !(full_finishes && chord_steps >= 3.0)
        };
        let chord = chord && ws.chord_step();
        if !chord {
            ws.closed_loop(prob);
            ws.full_step()?;
            ws.k_ref.copy_from(&ws.k);
            rho_obs = 0.0;
        }
        // Correction form: (A−BK)ᵀX + X(A−BK) + Res(P) = 0,  P ← P + X.
        ws.p += &ws.x;
        symmetrize(&mut ws.p);
        iterations += 1;
        relres = ws.residual(prob);
        if !relres.is_finite() {
            return Err(NkFail::Numerical);
        }
        if chord {
            rho_obs = relres / prev_relres;
        } else {
            if relres > 0.0 {
                gamma = (relres / (prev_relres * prev_relres)).clamp(1e-3, 1e6);
            }
            if relres > 0.5 * prev_relres {
                if !ws.accurate {
                    // The fast sign-function solves may limit the accuracy:
                    // continue with backward-stable Bartels–Stewart steps.
                    ws.accurate = true;
                    poor_full = 0;
                } else if prev_relres <= 1e-6 {
                    // Rounding floor (only counted in the asymptotic regime:
                    // far from the solution, e.g. from a fallback gain, the
                    // Newton–Kleinman residual need not decrease).
                    poor_full += 1;
                }
            } else {
                poor_full = 0;
            }
        }
        if relres < best {
            best = relres;
            ws.p_best.copy_from(&ws.p);
        }
    }
}

/// Final verification that `A − BK` is Hurwitz and `P` is PSD, for the
/// current `ws.p`, `ws.k`, `ws.f` (with `ws.pa = PA`, `ws.pgp = PBK`).
fn verify_closed_loop(
    prob: &Problem,
    ws: &mut NkWork,
    opts: &CareOptions,
) -> Result<StabilityCertificate, NkFail> {
    let n = prob.n;
    if !opts.closed_loop_eigenvalues && lyapunov_certificate(prob, ws) {
        return Ok(StabilityCertificate::Lyapunov);
    }
    let alpha = spectral_abscissa_slice(ws.f.as_slice(), n).ok_or(NkFail::Numerical)?;
    if alpha >= -hurwitz_margin(ws.f.norm()) || !is_psd(&ws.p) {
        return Err(NkFail::Unverified);
    }
    Ok(StabilityCertificate::Eigenvalues { abscissa: alpha })
}

/// Lyapunov certificate for `F = A − BK` (with the computed `K`): returns
/// `true` if `P − δ_P I ≻ 0` and `M − δ_M I ≻ 0`, `M = −(FᵀP + PF)`, where
/// the margins δ bound the rounding errors of forming `M` (`PF = PA − PBK`
/// is taken from the residual evaluation) and of the Cholesky tests.  Then
/// `xᵀPx` is a strict Lyapunov function of `ẋ = Fx`, so `F` is Hurwitz.
fn lyapunov_certificate(prob: &Problem, ws: &mut NkWork) -> bool {
    let n = prob.n;
    let eps = f64::EPSILON;
    let pn = ws.p.norm();
    let (pa, pgp) = (ws.pa.as_slice(), ws.pgp.as_slice());
    // M = −(PF + (PF)ᵀ), stored in ws.x (free at this point).
    let mx = ws.x.as_mut_slice();
    for j in 0..n {
        for i in j..n {
            let v = -(pa[i + j * n] + pa[j + i * n]) + (pgp[i + j * n] + pgp[j + i * n]);
            mx[i + j * n] = v;
            mx[j + i * n] = v;
        }
    }
    let mn = ws.x.norm();
    if !(pn > 0.0 && mn > 0.0) {
        return false;
    }
    let round = 4.0 * (n + prob.m + 2) as f64 * eps;
    let delta_m = round * (pn * prob.a_norm + 2.0 * pn * prob.b_norm * ws.k.norm() + mn);
    let delta_p = round * pn;
    for i in 0..n {
        ws.x[(i, i)] -= delta_m;
    }
    if !cholesky_in_place(ws.x.as_mut_slice(), n) {
        return false;
    }
    ws.x.copy_from(&ws.p);
    for i in 0..n {
        ws.x[(i, i)] -= delta_p;
    }
    cholesky_in_place(ws.x.as_mut_slice(), n)
}

/// Largest predicted/observed contraction factor for which a simplified
/// Newton step reusing the operator of `A − B K_ref` is taken.
const CHORD_MAX_RHO: f64 = 2e-2;

/// `‖a − b‖_F / ‖a‖_F` without allocating.
fn rel_diff(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    let d: f64 = a.iter().zip(b.iter()).map(|(x, y)| (x - y) * (x - y)).sum();
    d.sqrt() / a.norm().max(f64::MIN_POSITIVE)
}
