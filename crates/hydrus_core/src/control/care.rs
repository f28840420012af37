//! Continuous-time algebraic Riccati equation (CARE) solver.
//!
//! Solves
//!
//! ```text
//! AᵀP + PA − P B R⁻¹ Bᵀ P + Q = 0,        K = R⁻¹ Bᵀ P,        u = −K x
//! ```
//!
//! for the unique symmetric positive semi-definite *stabilising* solution `P`
//! (all eigenvalues of `A − BK` in the open left half plane).
//!
//! Shapes: `A` is n×n, `B` is n×m, `Q` is n×n symmetric PSD, `R` is m×m
//! symmetric PD, `P` is n×n, `K` is m×n.  The solver is unit-agnostic: if the
//! state is in SI units and time in seconds, `A` is in 1/s, `K` maps state
//! units to input units, and `P` has units of cost·s per state unit².
//!
//! # Algorithms
//!
//! * **Newton–Kleinman** ([`Method::NewtonKleinman`]), used when a warm-start
//!   gain `K₀` is given and `A − BK₀` is Hurwitz (typically the gain of a
//!   nearby system, e.g. the previous control cycle).  Step `i` solves the
//!   Lyapunov equation `(A−BKᵢ)ᵀX + X(A−BKᵢ) + C = 0`; after the first step
//!   the iteration runs in *correction form* (`C` = current Riccati
//!   residual, `P ← P + X`), which reaches residuals at rounding level.
//!   - Lyapunov solver: scaled matrix-sign iteration of Roberts on
//!     `[[Fᵀ, C], [0, −F]]` (a dense n×n inverse per iteration, ≈ 6
//!     iterations).  It is ~2× faster than Bartels–Stewart for n ≈ 12 and
//!     certifies on the way that `F = A − BKᵢ` is Hurwitz (the iterate must
//!     converge to `−I`).  If it is inconclusive, or once the sign-based steps
//!     stop reducing the residual (very ill-conditioned problems), the
//!     backward-stable Bartels–Stewart method on a real Schur form is used
//!     instead (own Hessenberg + Francis double-shift QR after LAPACK
//!     DLAHQR, with exceptional shifts and an iteration cap, so it always
//!     terminates).
//!   - Simplified (chord) steps: when `Kᵢ` is close to the gain of the last
//!     full step, the stored inverse Lyapunov operator of that step is
//!     re-applied (no inversions; linear convergence with rate
//!     ≈ 2‖Kᵢ − K_ref‖/‖K‖).  A simple cost model chooses between full and
//!     simplified steps.
//! * **Matrix sign function** ([`Method::SignFunction`]), the cold start.
//!   The Newton iteration `Z ← (cZ + (cZ)⁻¹)/2` with determinant scaling is
//!   run on the Hamiltonian `H = [[A, −BR⁻¹Bᵀ], [−Q, −Aᵀ]]` (after the
//!   balancing `Q → Q/σ`, `G → σG`) in its symmetric form `W = JH`; the last
//!   iterations use the inversion-free Newton–Schulz step.  `P` is recovered
//!   from the stable invariant subspace (`(sign H + I)[I; P] = 0`) by a
//!   2n×n least-squares (QR) solve and polished by Newton–Kleinman.  This
//!   also provides the initial stabilising gain when no warm start is known.
//! * Fallbacks, tried in order when the previous strategy fails to produce a
//!   verified answer: Newton–Kleinman from `K = 0` when `A` is already
//!   Hurwitz ([`Method::NewtonKleinmanZeroGain`]) and Newton–Kleinman from a
//!   Bass-type stabilising gain ([`Method::NewtonKleinmanBass`]).
//!
//! # Verification
//!
//! Every returned solution has been verified: relative residual at most
//! [`CareOptions::residual_tol`] (default 1e-9; typically ~1e-15 is
//! reached), `P` symmetric (exactly) and PSD, and `A − BK` Hurwitz — by a
//! Lyapunov certificate (`P ≻ 0`, `−((A−BK)ᵀP + P(A−BK)) ≻ 0`, checked by
//! Cholesky with rounding margins) or, when that is inconclusive (e.g.
//! singular `Q`) or requested via [`CareOptions::closed_loop_eigenvalues`],
//! by the eigenvalues of `A − BK` from its real Schur form.  When no strategy
//! succeeds, the failure is diagnosed (PBH stabilisability test on the
//! eigenvalues of `A` with `Re λ ≥ 0`, existence of a Hamiltonian eigenvalue
//! dichotomy) and an error is returned — never an unverified matrix.
//!
//! # Performance
//!
//! Working buffers are cached per thread, so repeated solves of same-sized
//! problems do not re-allocate them.  For the 12-state / 4-input HYDRUS LQI
//! model (release build, x86-64): cold start ≈ 36 µs, warm start from the
//! exact gain ≈ 14 µs, from the gain of a configuration with rotors moved by
//! 1–5 cm and mass changed by 2–10 % ≈ 35–46 µs.
//!
//! # Layout
//!
//! This file holds the public types and entry points; the strategies live in
//! `problem` (validated problem data), `newton` (Newton–Kleinman),
//! `sign` (matrix sign function on the Hamiltonian) and `diagnosis`
//! (fallback gain and the stabilisability test).  The dense kernels they
//! share (real Schur form, Lyapunov solvers) are in [`crate::linalg`].

mod diagnosis;
mod newton;
mod problem;
mod sign;

use crate::linalg::{LyapWork, RealSchur, spectral_abscissa_slice};
use diagnosis::{bass_gain, is_stabilizable};
use nalgebra::DMatrix;
use newton::{NkWork, Start, newton_kleinman};
use problem::{Problem, check_finite, check_shape, hurwitz_margin};
use sign::{SignFail, sign_function_care};
use std::fmt;

// ---------------------------------------------------------------------------
// Public types
// ---------------------------------------------------------------------------

/// Strategy that produced a [`CareSolution`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Newton–Kleinman iteration started from the caller's warm-start gain.
    NewtonKleinman,
    /// Scaled matrix-sign-function iteration on the Hamiltonian, followed by
    /// Newton–Kleinman polishing steps.
    SignFunction,
    /// Fallback: Newton–Kleinman started from `K = 0` (only used when `A` is
    /// itself Hurwitz).
    NewtonKleinmanZeroGain,
    /// Fallback: Newton–Kleinman started from a Bass-type stabilising gain
    /// `K₀ = BᵀZ⁻¹`, `(A+βI)Z + Z(A+βI)ᵀ = 2BBᵀ` (requires `(A, B)`
    /// controllable).
    NewtonKleinmanBass,
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            Method::NewtonKleinman => "Newton-Kleinman (warm start)",
            Method::SignFunction => "matrix sign function + Newton-Kleinman",
            Method::NewtonKleinmanZeroGain => "Newton-Kleinman from K = 0",
            Method::NewtonKleinmanBass => "Newton-Kleinman from Bass gain",
        };
        f.write_str(s)
    }
}

/// Verified stabilising solution of the CARE.
#[derive(Debug, Clone)]
pub struct CareSolution {
    /// Stabilising solution `P` (n×n, symmetric positive semi-definite).
    pub p: DMatrix<f64>,
    /// Optimal state-feedback gain `K = R⁻¹BᵀP` (m×n); the control law is
    /// `u = −K x`.
    pub k: DMatrix<f64>,
    /// Relative Frobenius residual
    /// `‖AᵀP + PA − PBR⁻¹BᵀP + Q‖ / max(‖AᵀP‖ + ‖PA‖ + ‖PBR⁻¹BᵀP‖ + ‖Q‖, tiny)`
    /// (dimensionless).
    pub residual: f64,
    /// Number of Newton–Kleinman steps (full Lyapunov solves plus simplified
    /// steps that re-use the previous Lyapunov operator) performed by the
    /// successful strategy.
    pub iterations: usize,
    /// Number of matrix-sign-function iterations (0 unless
    /// `method == Method::SignFunction`).
    pub sign_iterations: usize,
    /// Strategy that produced this solution.  If a warm start was supplied but
    /// the method is not [`Method::NewtonKleinman`], the warm start was
    /// rejected (not stabilising, or the iteration from it failed).
    pub method: Method,
    /// How `A − BK` was certified Hurwitz.
    pub stability: StabilityCertificate,
}

/// Evidence that the closed loop `A − BK` of a [`CareSolution`] is Hurwitz.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StabilityCertificate {
    /// Lyapunov certificate: `P ≻ 0` and `M = −((A−BK)ᵀP + P(A−BK)) ≻ 0`,
    /// both checked by Cholesky factorisations with margins that cover the
    /// rounding errors, so `V(x) = xᵀPx` is a strict Lyapunov function and
    /// every eigenvalue of `A − BK` has negative real part.  Cheap (≈ 1 µs
    /// for n = 12); available whenever `Q + KᵀRK ≻ 0` robustly, e.g. for
    /// any positive definite `Q`.  Use [`crate::linalg::spectral_abscissa`]
    /// on `A − BK` (or [`CareOptions::closed_loop_eigenvalues`]) if the
    /// stability margin is needed.
    Lyapunov,
    /// Eigenvalues of `A − BK` computed from its real Schur form (used when
    /// the Lyapunov certificate is inconclusive, e.g. singular `Q`, or when
    /// [`CareOptions::closed_loop_eigenvalues`] is set).
    Eigenvalues {
        /// Spectral abscissa `max Re λ(A − BK)` (1/time, strictly negative).
        abscissa: f64,
    },
}

/// Errors returned by [`solve_care`] and the helpers of this module.
#[derive(Debug, Clone, PartialEq)]
pub enum CareError {
    /// A matrix has the wrong shape.  `expected`/`found` are (rows, cols).
    DimensionMismatch {
        /// Name of the offending argument.
        what: &'static str,
        /// Expected (rows, cols).
        expected: (usize, usize),
        /// Actual (rows, cols).
        found: (usize, usize),
    },
    /// The system is empty (n = 0 states or m = 0 inputs).
    EmptySystem,
    /// An input contains NaN or ±∞ (the argument is named).
    NonFinite(&'static str),
    /// A matrix that must be symmetric is not (relative asymmetry > 1e-10).
    NotSymmetric(&'static str),
    /// A matrix that must be positive definite is not (e.g. `R`).
    NotPositiveDefinite(&'static str),
    /// A matrix that must be positive semi-definite is not (e.g. `Q`).
    NotPositiveSemidefinite(&'static str),
    /// `(A, B)` is not stabilisable: some eigenvalue λ of `A` with
    /// `Re λ ≥ 0` fails the PBH rank test `rank [A − λI, B] = n`.
    NotStabilizable,
    /// `(A, B)` passes the stabilisability test but the Hamiltonian has
    /// eigenvalues on (or numerically indistinguishable from) the imaginary
    /// axis, so no stabilising solution exists — typically `(Q, A)` has
    /// unobservable modes on the imaginary axis.
    NoStabilizingSolution,
    /// A stabilising solution exists in exact arithmetic (`(A, B)` passes
    /// the stabilisability test and the Hamiltonian has an eigenvalue
    /// dichotomy) but it could not be computed and verified in double
    /// precision — e.g. nearly uncontrollable unstable modes make `‖P‖`
    /// astronomically large.
    IllConditioned,
    /// The iterations did not reach the residual tolerance.
    NoConvergence {
        /// Last strategy attempted.
        method: Method,
        /// Iterations performed by that strategy.
        iterations: usize,
        /// Best relative residual reached (may be NaN/∞ if none was computed).
        residual: f64,
    },
}

impl fmt::Display for CareError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CareError::DimensionMismatch { what, expected, found } => write!(
                f,
                "dimension mismatch for {what}: expected {}x{}, found {}x{}",
                expected.0, expected.1, found.0, found.1
            ),
            CareError::EmptySystem => write!(f, "empty system (no states or no inputs)"),
            CareError::NonFinite(w) => write!(f, "{w} contains NaN or infinite entries"),
            CareError::NotSymmetric(w) => write!(f, "{w} is not symmetric"),
            CareError::NotPositiveDefinite(w) => write!(f, "{w} is not positive definite"),
            CareError::NotPositiveSemidefinite(w) => {
                write!(f, "{w} is not positive semi-definite")
            }
            CareError::NotStabilizable => write!(f, "(A, B) is not stabilisable"),
            CareError::NoStabilizingSolution => write!(
                f,
                "no stabilising solution (Hamiltonian has eigenvalues on or near the imaginary axis)"
            ),
            CareError::IllConditioned => write!(
                f,
                "the stabilising solution is too ill-conditioned to be computed and verified"
            ),
            CareError::NoConvergence { method, iterations, residual } => write!(
                f,
                "{method} did not converge after {iterations} iterations (relative residual {residual:e})"
            ),
        }
    }
}

impl std::error::Error for CareError {}

/// Tuning knobs for [`solve_care_with_options`].  [`CareOptions::default`] is
/// what [`solve_care`] uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CareOptions {
    /// Largest accepted relative residual (see [`CareSolution::residual`]).
    /// Default `1e-9`.
    pub residual_tol: f64,
    /// Maximum Newton–Kleinman steps per strategy.  Default 60.
    pub max_newton_iter: usize,
    /// Maximum matrix-sign-function iterations.  Default 100.  Setting it to
    /// 0 disables the sign-function strategy (cold starts then use the
    /// Newton–Kleinman fallbacks only; mainly useful for testing).
    pub max_sign_iter: usize,
    /// Residual at which the Newton–Kleinman iteration stops early (it also
    /// stops when a full Newton step no longer halves the residual).
    /// Default `1e-13`.
    pub target_residual: f64,
    /// Always verify stability by computing the eigenvalues of `A − BK`
    /// (≈ 6 µs extra for n = 12) instead of accepting the cheaper Lyapunov
    /// certificate.  Default `false`.
    pub closed_loop_eigenvalues: bool,
}

impl Default for CareOptions {
    fn default() -> Self {
        CareOptions {
            residual_tol: 1e-9,
            max_newton_iter: 60,
            max_sign_iter: 100,
            target_residual: 1e-13,
            closed_loop_eigenvalues: false,
        }
    }
}

// ---------------------------------------------------------------------------
// Public entry points
// ---------------------------------------------------------------------------

/// Solves `AᵀP + PA − PBR⁻¹BᵀP + Q = 0` for the stabilising solution and
/// returns `P`, the gain `K = R⁻¹BᵀP` (control law `u = −Kx`) and diagnostics.
///
/// * `a`: n×n state matrix, `b`: n×m input matrix.
/// * `q`: n×n symmetric positive semi-definite state weight.
/// * `r`: m×m symmetric positive definite input weight.
/// * `warm_start`: optional m×n gain (e.g. the gain of a nearby system).  If
///   `A − B·warm_start` is Hurwitz, Newton–Kleinman is started from it (fast
///   path); otherwise it is silently ignored and the cold-start strategies are
///   used.
///
/// Uses [`CareOptions::default`].  See the module documentation for the
/// algorithms and the verification performed before returning `Ok`.
pub fn solve_care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    warm_start: Option<&DMatrix<f64>>,
) -> Result<CareSolution, CareError> {
    solve_care_with_options(a, b, q, r, warm_start, &CareOptions::default())
}

/// Same as [`solve_care`] with explicit [`CareOptions`].
pub fn solve_care_with_options(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    warm_start: Option<&DMatrix<f64>>,
    opts: &CareOptions,
) -> Result<CareSolution, CareError> {
    let prob = Problem::new(a, b, q, r, warm_start)?;
    let mut ws = take_workspace(prob.n, prob.m);
    let result = solve_with_workspace(&prob, warm_start, opts, &mut ws);
    return_workspace(ws);
    result
}

thread_local! {
    /// Per-thread cache of the Newton–Kleinman buffers, so that repeated
    /// solves of same-sized problems (e.g. every control cycle) do not
    /// allocate them again.
    static WORKSPACE: std::cell::RefCell<Option<NkWork>> = const { std::cell::RefCell::new(None) };
}

fn take_workspace(n: usize, m: usize) -> NkWork {
    WORKSPACE
        .try_with(|c| c.try_borrow_mut().ok().and_then(|mut w| w.take()))
        .ok()
        .flatten()
        .filter(|w| w.p.nrows() == n && w.k.nrows() == m)
        .unwrap_or_else(|| NkWork::new(n, m))
}

fn return_workspace(ws: NkWork) {
    let _ = WORKSPACE.try_with(|c| {
        if let Ok(mut slot) = c.try_borrow_mut() {
            *slot = Some(ws);
        }
    });
}

fn solve_with_workspace(
    prob: &Problem,
    warm_start: Option<&DMatrix<f64>>,
    opts: &CareOptions,
    ws: &mut NkWork,
) -> Result<CareSolution, CareError> {
    let mut last_nk: Option<CareError> = None;

    // 1. Warm start.
    if let Some(k0) = warm_start {
        match newton_kleinman(prob, Start::Gain(k0), opts, ws) {
            Ok(sol) => return Ok(sol.finish(Method::NewtonKleinman, 0)),
            Err(e) => last_nk = Some(e.into_error(Method::NewtonKleinman)),
        }
    }

    // 2. Matrix sign function + Newton-Kleinman polish.
    let sign = sign_function_care(prob, opts);
    let dichotomy = !matches!(sign, Err(SignFail::NoDichotomy));
    if let Ok((p0, sign_iters)) = sign {
        match newton_kleinman(prob, Start::Solution(p0), opts, ws) {
            Ok(sol) => return Ok(sol.finish(Method::SignFunction, sign_iters)),
            Err(e) => last_nk = Some(e.into_error(Method::SignFunction)),
        }
    }

    // 3. K = 0 if A is Hurwitz.
    let a_hurwitz = spectral_abscissa_slice(prob.a.as_slice(), prob.n)
        .is_some_and(|alpha| alpha < -hurwitz_margin(prob.a_norm));
    if a_hurwitz {
        let k0 = DMatrix::zeros(prob.m, prob.n);
        match newton_kleinman(prob, Start::Gain(&k0), opts, ws) {
            Ok(sol) => return Ok(sol.finish(Method::NewtonKleinmanZeroGain, 0)),
            Err(e) => last_nk = Some(e.into_error(Method::NewtonKleinmanZeroGain)),
        }
    }

    // 4. Bass stabilising gain.
    if let Some(k0) = bass_gain(prob) {
        match newton_kleinman(prob, Start::Gain(&k0), opts, ws) {
            Ok(sol) => return Ok(sol.finish(Method::NewtonKleinmanBass, 0)),
            Err(e) => last_nk = Some(e.into_error(Method::NewtonKleinmanBass)),
        }
    }

    // Diagnose.  A stabilising solution exists iff (A, B) is stabilisable and
    // the Hamiltonian has no imaginary-axis eigenvalues.
    if !is_stabilizable(prob) {
        return Err(CareError::NotStabilizable);
    }
    if !dichotomy {
        return Err(CareError::NoStabilizingSolution);
    }
    match last_nk {
        Some(e @ CareError::NoConvergence { .. }) => Err(e),
        _ => Err(CareError::IllConditioned),
    }
}

/// Relative Frobenius residual of a candidate solution `p` (n×n):
/// `‖AᵀP + PA − PBR⁻¹BᵀP + Q‖ / max(‖AᵀP‖ + ‖PA‖ + ‖PBR⁻¹BᵀP‖ + ‖Q‖, tiny)`.
///
/// Returns an error for shape mismatches, non-finite input or `R` not PD.
pub fn care_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Result<f64, CareError> {
    let n = a.nrows();
    check_shape("P", p, n, n)?;
    check_finite("P", p)?;
    let prob = Problem::new(a, b, q, r, None)?;
    let pa = p * &prob.a;
    let s = prob.b.tr_mul(p);
    let mut k = s.clone();
    prob.r_chol.solve_mut(&mut k);
    let pgp = s.tr_mul(&k);
    let res = &pa + pa.transpose() - &pgp + &prob.q;
    let den = 2.0 * pa.norm() + pgp.norm() + prob.q.norm();
    Ok(res.norm() / den.max(f64::MIN_POSITIVE))
}

/// Solves the Lyapunov equation `FᵀX + XF + C = 0` (all n×n, `C` symmetric)
/// by Bartels–Stewart on the real Schur form of `F`.
///
/// Requires `λᵢ(F) + λⱼ(F) ≠ 0` for all eigenvalue pairs (true when `F` is
/// Hurwitz).  The result is symmetrised.  Errors: shape mismatch, non-finite
/// input, Schur failure or a (numerically) singular Lyapunov operator
/// ([`CareError::NoConvergence`] with `iterations = 0`).
pub fn solve_lyapunov(f: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<DMatrix<f64>, CareError> {
    let n = f.nrows();
    check_shape("F", f, n, n)?;
    check_shape("C", c, n, n)?;
    check_finite("F", f)?;
    check_finite("C", c)?;
    if n == 0 {
        return Ok(DMatrix::zeros(0, 0));
    }
    let fail = CareError::NoConvergence {
        method: Method::NewtonKleinman,
        iterations: 0,
        residual: f64::NAN,
    };
    let mut schur = RealSchur::new(n);
    if !schur.compute(f.as_slice(), true) {
        return Err(fail);
    }
    let mut lw = LyapWork::new(n);
    let mut x = DMatrix::zeros(n, n);
    let csym = (c + c.transpose()) * 0.5;
    if !lw.solve(&schur, &csym, &mut x) {
        return Err(fail);
    }
    Ok(x)
}

// ---------------------------------------------------------------------------
// Unit tests
// ---------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::{is_psd, lcg, spectral_abscissa};

    #[test]
    fn lyapunov_solver_matches_definition() {
        let mut s = 11u64;
        for n in [1usize, 2, 3, 5, 12, 20] {
            for _ in 0..10 {
                let mut f = DMatrix::from_fn(n, n, |_, _| lcg(&mut s));
                let alpha = spectral_abscissa(&f).unwrap();
                for i in 0..n {
                    f[(i, i)] -= alpha + 0.5;
                }
                let g = DMatrix::from_fn(n, n, |_, _| lcg(&mut s));
                let c = &g * g.transpose();
                let x = solve_lyapunov(&f, &c).unwrap();
                let res = f.transpose() * &x + &x * &f + &c;
                assert!(res.norm() <= 1e-12 * (c.norm() + 2.0 * f.norm() * x.norm()), "n={n}");
                assert!(is_psd(&x));
            }
        }
    }
}
