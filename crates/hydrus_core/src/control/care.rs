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

use nalgebra::{Cholesky, DMatrix, Dyn};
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
    /// any positive definite `Q`.  Use [`spectral_abscissa`] on `A − BK` (or
    /// [`CareOptions::closed_loop_eigenvalues`]) if the stability margin is
    /// needed.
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

/// Spectral abscissa `max Re λ(M)` of a square matrix (same units as `M`),
/// computed from a real Schur form.  Returns `None` if `M` is not square, not
/// finite, empty, or the QR iteration fails to converge.
pub fn spectral_abscissa(m: &DMatrix<f64>) -> Option<f64> {
    if !m.is_square() || m.nrows() == 0 || !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    spectral_abscissa_slice(m.as_slice(), m.nrows())
}

// ---------------------------------------------------------------------------
// Problem set-up and validation
// ---------------------------------------------------------------------------

struct Problem {
    n: usize,
    m: usize,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    r_chol: Cholesky<f64, Dyn>,
    a_norm: f64,
    b_norm: f64,
    q_norm: f64,
}

fn check_shape(
    what: &'static str,
    x: &DMatrix<f64>,
    rows: usize,
    cols: usize,
) -> Result<(), CareError> {
    if x.nrows() != rows || x.ncols() != cols {
        return Err(CareError::DimensionMismatch {
            what,
            expected: (rows, cols),
            found: (x.nrows(), x.ncols()),
        });
    }
    Ok(())
}

fn check_finite(what: &'static str, x: &DMatrix<f64>) -> Result<(), CareError> {
    if x.iter().all(|v| v.is_finite()) { Ok(()) } else { Err(CareError::NonFinite(what)) }
}

/// Checks symmetry (relative Frobenius asymmetry ≤ 1e-10) and returns the
/// symmetric part.
fn symmetric_part(what: &'static str, x: &DMatrix<f64>) -> Result<DMatrix<f64>, CareError> {
    let n = x.nrows();
    let mut asym = 0.0f64;
    for j in 0..n {
        for i in 0..j {
            let d = x[(i, j)] - x[(j, i)];
            asym += 2.0 * d * d;
        }
    }
    if asym.sqrt() > 1e-10 * x.norm() {
        return Err(CareError::NotSymmetric(what));
    }
    let mut s = x.clone();
    symmetrize(&mut s);
    Ok(s)
}

impl Problem {
    fn new(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
        warm_start: Option<&DMatrix<f64>>,
    ) -> Result<Problem, CareError> {
        let n = a.nrows();
        check_shape("A", a, n, n)?;
        if b.nrows() != n {
            return Err(CareError::DimensionMismatch {
                what: "B",
                expected: (n, b.ncols()),
                found: (b.nrows(), b.ncols()),
            });
        }
        let m = b.ncols();
        check_shape("Q", q, n, n)?;
        check_shape("R", r, m, m)?;
        if let Some(k) = warm_start {
            check_shape("warm_start", k, m, n)?;
        }
        if n == 0 || m == 0 {
            return Err(CareError::EmptySystem);
        }
        check_finite("A", a)?;
        check_finite("B", b)?;
        check_finite("Q", q)?;
        check_finite("R", r)?;
        if let Some(k) = warm_start {
            check_finite("warm_start", k)?;
        }
        let qs = symmetric_part("Q", q)?;
        let rs = symmetric_part("R", r)?;
        let r_chol = Cholesky::new(rs.clone()).ok_or(CareError::NotPositiveDefinite("R"))?;
        if (0..m).any(|i| r_chol.l_dirty()[(i, i)].is_nan() || r_chol.l_dirty()[(i, i)] <= 0.0) {
            return Err(CareError::NotPositiveDefinite("R"));
        }
        // Q PSD test: Cholesky of Q + δI with δ = √ε‖Q‖ (tolerates rounding
        // errors such as those of a computed CᵀC).
        let qn = qs.norm();
        if qn > 0.0 {
            let mut qd = qs.clone();
            for i in 0..n {
                qd[(i, i)] += f64::EPSILON.sqrt() * qn;
            }
            if Cholesky::new(qd).is_none() {
                return Err(CareError::NotPositiveSemidefinite("Q"));
            }
        }
        let a_norm = a.norm();
        Ok(Problem {
            n,
            m,
            a: a.clone(),
            b: b.clone(),
            q: qs,
            r: rs,
            r_chol,
            a_norm,
            b_norm: b.norm(),
            q_norm: qn,
        })
    }
}

#[inline]
fn hurwitz_margin(norm: f64) -> f64 {
    100.0 * f64::EPSILON * norm.max(f64::MIN_POSITIVE)
}

fn symmetrize(x: &mut DMatrix<f64>) {
    let n = x.nrows();
    for j in 0..n {
        for i in 0..j {
            let v = 0.5 * (x[(i, j)] + x[(j, i)]);
            x[(i, j)] = v;
            x[(j, i)] = v;
        }
    }
}

// ---------------------------------------------------------------------------
// Newton–Kleinman
// ---------------------------------------------------------------------------

enum Start<'a> {
    /// Stabilising gain (m×n): first step solves for P directly.
    Gain(&'a DMatrix<f64>),
    /// Approximate solution P (n×n): run in correction form from the start.
    Solution(DMatrix<f64>),
}

/// Internal failure of one strategy.
enum NkFail {
    NotStabilizing,
    Numerical,
    NoConvergence { iterations: usize, residual: f64 },
    Unverified,
}

impl NkFail {
    fn into_error(self, method: Method) -> CareError {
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

struct NkResult {
    p: DMatrix<f64>,
    k: DMatrix<f64>,
    residual: f64,
    iterations: usize,
    stability: StabilityCertificate,
}

impl NkResult {
    fn finish(self, method: Method, sign_iterations: usize) -> CareSolution {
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
struct NkWork {
    f: DMatrix<f64>,
    p: DMatrix<f64>,
    x: DMatrix<f64>,
    c: DMatrix<f64>,
    pa: DMatrix<f64>,
    pgp: DMatrix<f64>,
    pb: DMatrix<f64>,
    k: DMatrix<f64>,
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
    fn new(n: usize, m: usize) -> Self {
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

fn newton_kleinman(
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

/// In-place Cholesky test of a column-major symmetric matrix (lower
/// triangle used).  Returns `true` if it is (numerically) positive definite.
fn cholesky_in_place(a: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = a[j + j * n];
        for k in 0..j {
            d -= a[j + k * n] * a[j + k * n];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        a[j + j * n] = d;
        for i in j + 1..n {
            let mut s = a[i + j * n];
            for k in 0..j {
                s -= a[i + k * n] * a[j + k * n];
            }
            a[i + j * n] = s / d;
        }
    }
    true
}

/// Largest predicted/observed contraction factor for which a simplified
/// Newton step reusing the operator of `A − B K_ref` is taken.
const CHORD_MAX_RHO: f64 = 2e-2;

/// `‖a − b‖_F / ‖a‖_F` without allocating.
fn rel_diff(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    let d: f64 = a.iter().zip(b.iter()).map(|(x, y)| (x - y) * (x - y)).sum();
    d.sqrt() / a.norm().max(f64::MIN_POSITIVE)
}

/// Outcome of the sign-function Lyapunov solver.
enum SignLyap {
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
struct SignLyapWork {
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

    fn new(n: usize) -> Self {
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
    fn apply_operator(&mut self, c: &DMatrix<f64>, x: &mut DMatrix<f64>) {
        x.copy_from(c);
        for st in &self.steps[..self.len] {
            self.tmp.gemm(1.0, x, &st.einv, 0.0);
            x.gemm(0.5 / st.mu, &st.einv_t, &self.tmp, 0.5 * st.mu);
        }
        symmetrize(x);
        x.scale_mut(0.5);
    }

    fn solve(&mut self, f: &DMatrix<f64>, c: &DMatrix<f64>, x: &mut DMatrix<f64>) -> SignLyap {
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

/// PSD test tolerant to rounding: Cholesky of `P + √ε‖P‖ I`.
fn is_psd(p: &DMatrix<f64>) -> bool {
    let n = p.nrows();
    let pn = p.norm();
    if pn == 0.0 {
        return true;
    }
    let mut pd = p.clone();
    for i in 0..n {
        pd[(i, i)] += f64::EPSILON.sqrt() * pn;
    }
    Cholesky::new(pd).is_some()
}

// ---------------------------------------------------------------------------
// Matrix sign function on the Hamiltonian
// ---------------------------------------------------------------------------

/// Failure of the sign-function strategy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SignFail {
    /// The iteration did not converge / hit a singular iterate: the
    /// Hamiltonian has eigenvalues on (or extremely close to) the imaginary
    /// axis.
    NoDichotomy,
    /// The iteration converged but the stable invariant subspace is not
    /// numerically of the form `[I; P]`.
    NotGraph,
    /// Overflow or other non-finite intermediate results.
    Numerical,
    /// Disabled by `CareOptions::max_sign_iter == 0`.
    Disabled,
}

/// Returns an approximate stabilising solution and the number of iterations.
fn sign_function_care(
    prob: &Problem,
    opts: &CareOptions,
) -> Result<(DMatrix<f64>, usize), SignFail> {
    if opts.max_sign_iter == 0 {
        return Err(SignFail::Disabled);
    }
    let n = prob.n;
    let n2 = 2 * n;
    // G = B R⁻¹ Bᵀ
    let mut rinv_bt = prob.b.transpose();
    prob.r_chol.solve_mut(&mut rinv_bt);
    let g = &prob.b * &rinv_bt;
    // Balance: P = σ P̃ with  AᵀP̃ + P̃A − P̃(σG)P̃ + Q/σ = 0.
    let (gn, qn) = (g.norm(), prob.q.norm());
    let sigma = if gn > 0.0 && qn > 0.0 { (qn / gn).sqrt() } else { 1.0 };
    // W = J H = [[−Q̃, −Aᵀ], [−A, G̃]]  (symmetric),  J = [[0, I], [−I, 0]].
    let mut w = DMatrix::<f64>::zeros(n2, n2);
    for j in 0..n {
        for i in 0..n {
            w[(i, j)] = -prob.q[(i, j)] / sigma;
            w[(i, n + j)] = -prob.a[(j, i)];
            w[(n + i, j)] = -prob.a[(i, j)];
            w[(n + i, n + j)] = g[(i, j)] * sigma;
        }
    }
    let mut v = DMatrix::<f64>::zeros(n2, n2);
    let mut v2 = DMatrix::<f64>::zeros(n2, n2);
    let mut mj = DMatrix::<f64>::zeros(n2, n2);
    let mut piv = vec![0usize; n2];
    let mut scaling = true;
    let mut prev_change = f64::INFINITY;
    let mut iterations = 0usize;
    let tol = 1e-12;
    loop {
        if iterations >= opts.max_sign_iter {
            return Err(SignFail::NoDichotomy);
        }
        iterations += 1;
        let mut change = 0.0f64;
        let mut wnorm = 0.0f64;
        if !scaling && prev_change <= 1e-3 {
            // Near convergence (Z = J⁻¹W with Z² ≈ I): inversion-free
            // Newton–Schulz step Z ← Z(3I − Z²)/2, i.e. W ← (3W − (WJ)²W)/2.
            // It is a polynomial in Z, so the limit is still exactly sign(H).
            for j in 0..n {
                for i in 0..n2 {
                    // WJ = [[−W12, W11], [−W22, W21]] (column blocks).
                    mj[(i, j)] = -w[(i, n + j)];
                    mj[(i, n + j)] = w[(i, j)];
                }
            }
            v.gemm(1.0, &mj, &mj, 0.0);
            v2.gemm(1.0, &v, &w, 0.0);
            for j in 0..n2 {
                let mut col_change = 0.0;
                let mut col_norm = 0.0;
                for i in 0..n2 {
                    let new = 1.5 * w[(i, j)] - 0.5 * v2[(i, j)];
                    col_change += (new - w[(i, j)]).abs();
                    col_norm += new.abs();
                    w[(i, j)] = new;
                }
                change = change.max(col_change);
                wnorm = wnorm.max(col_norm);
            }
        } else {
            v.copy_from(&w);
            let logdet = match gauss_jordan_inverse(v.as_mut_slice(), n2, &mut piv) {
                Some(ld) => ld,
                None => return Err(SignFail::NoDichotomy),
            };
            let c = if scaling { (-logdet / n2 as f64).exp() } else { 1.0 };
            if !c.is_finite() || c == 0.0 {
                return Err(SignFail::Numerical);
            }
            // W_new = (c W + (1/c) J V J) / 2,  J V J = [[−V22, V21], [V12, −V11]].
            for j in 0..n2 {
                let mut col_change = 0.0;
                let mut col_norm = 0.0;
                for i in 0..n2 {
                    let jvj = match (i < n, j < n) {
                        (true, true) => -v[(i + n, j + n)],
                        (true, false) => v[(i + n, j - n)],
                        (false, true) => v[(i - n, j + n)],
                        (false, false) => -v[(i - n, j - n)],
                    };
                    let new = 0.5 * (c * w[(i, j)] + jvj / c);
                    col_change += (new - w[(i, j)]).abs();
                    col_norm += new.abs();
                    w[(i, j)] = new;
                }
                change = change.max(col_change);
                wnorm = wnorm.max(col_norm);
            }
        }
        symmetrize(&mut w);
        if !wnorm.is_finite() {
            return Err(SignFail::Numerical);
        }
        let rel = change / wnorm;
        if rel < 1e-2 {
            scaling = false;
        }
        if rel <= tol || (rel <= 1e-7 && rel > 0.5 * prev_change && !scaling) {
            break;
        }
        prev_change = rel;
    }
    // S = sign(H) = J⁻¹ W = −J W = [[−W21, −W22], [W11, W12]].
    // Stable subspace: (S + I)[I; P̃] = 0  ⇒  [S12; S22 + I] P̃ = −[S11 + I; S21].
    let mut lhs = DMatrix::<f64>::zeros(n2, n);
    let mut rhs = DMatrix::<f64>::zeros(n2, n);
    for j in 0..n {
        for i in 0..n {
            let id = if i == j { 1.0 } else { 0.0 };
            // S12 = −W22, S22 = W12, S11 = −W21, S21 = W11
            lhs[(i, j)] = -w[(n + i, n + j)];
            lhs[(n + i, j)] = w[(i, n + j)] + id;
            rhs[(i, j)] = -(-w[(n + i, j)] + id);
            rhs[(n + i, j)] = -w[(i, j)];
        }
    }
    let qr = lhs.qr();
    let rmat = qr.r();
    let dmax = (0..n).map(|i| rmat[(i, i)].abs()).fold(0.0, f64::max);
    let dmin = (0..n).map(|i| rmat[(i, i)].abs()).fold(f64::INFINITY, f64::min);
    if dmin.is_nan() || dmin <= 1e-12 * dmax {
        // Stable subspace not (numerically) of graph form [I; P].
        return Err(SignFail::NotGraph);
    }
    let qtb = qr.q().tr_mul(&rhs);
    let mut p = match rmat.solve_upper_triangular(&qtb) {
        Some(p) => p,
        None => return Err(SignFail::NotGraph),
    };
    p *= sigma;
    symmetrize(&mut p);
    if !p.iter().all(|x| x.is_finite()) {
        return Err(SignFail::NotGraph);
    }
    Ok((p, iterations))
}

/// In-place Gauss–Jordan inversion with partial pivoting of a column-major
/// n×n matrix.  Returns `ln|det|`, or `None` if singular / non-finite.
fn gauss_jordan_inverse(a: &mut [f64], n: usize, piv: &mut [usize]) -> Option<f64> {
    // |det| = mant · 2^expo, renormalised each step (no per-pivot logarithm).
    let mut mant = 1.0f64;
    let mut expo = 0i64;
    for k in 0..n {
        // Pivot search in column k.
        let col = &a[k * n..(k + 1) * n];
        let mut p = k;
        let mut best = col[k].abs();
        for (i, v) in col.iter().enumerate().skip(k + 1) {
            if v.abs() > best {
                best = v.abs();
                p = i;
            }
        }
        if !best.is_finite() || best <= 0.0 {
            return None;
        }
        piv[k] = p;
        if p != k {
            for j in 0..n {
                a.swap(j * n + k, j * n + p);
            }
        }
        let d = 1.0 / a[k * n + k];
        mant *= best;
        let bits = mant.to_bits();
        let e = ((bits >> 52) & 0x7ff) as i64;
        if e == 0 || e == 0x7ff {
            return None;
        }
        expo += e - 1023;
        mant = f64::from_bits((bits & !(0x7ffu64 << 52)) | (1023u64 << 52));
        // For every column j ≠ k: scale the pivot-row entry, then eliminate
        // a[i, j] -= a[i, k] · a[k, j] (the pivot row entry is restored).
        let (before, rest) = a.split_at_mut(k * n);
        let (colk, after) = rest.split_at_mut(n);
        for cj in before.chunks_exact_mut(n).chain(after.chunks_exact_mut(n)) {
            let akj = cj[k] * d;
            for (c, v) in cj.iter_mut().zip(colk.iter()) {
                *c -= v * akj;
            }
            cj[k] = akj;
        }
        for v in colk.iter_mut() {
            *v *= -d;
        }
        colk[k] = d;
    }
    // Undo the row interchanges as column interchanges, in reverse order.
    for k in (0..n).rev() {
        let p = piv[k];
        if p != k {
            let (lo, hi) = a.split_at_mut(p.max(k) * n);
            let lo_start = p.min(k) * n;
            lo[lo_start..lo_start + n].swap_with_slice(&mut hi[..n]);
        }
    }
    let logdet = mant.ln() + expo as f64 * std::f64::consts::LN_2;
    if logdet.is_finite() { Some(logdet) } else { None }
}

// ---------------------------------------------------------------------------
// Fallback stabilising gain and stabilisability diagnosis
// ---------------------------------------------------------------------------

/// Bass' method: with β > max(−Re λ(A)) solve
/// `(A+βI)Z + Z(A+βI)ᵀ = 2BBᵀ`; if `Z ≻ 0` then `K = BᵀZ⁻¹` places all
/// closed-loop eigenvalues on `Re λ = −β`.
fn bass_gain(prob: &Problem) -> Option<DMatrix<f64>> {
    let n = prob.n;
    let mut sch = RealSchur::new(n);
    if !sch.compute_eigenvalues(prob.a.as_slice()) {
        return None;
    }
    let min_re = sch.wr.iter().copied().fold(f64::INFINITY, f64::min);
    let scale = prob.a_norm.max(1.0);
    let beta = (-min_re).max(0.0) + 0.1 * scale;
    // F = −(A + βI)ᵀ is Hurwitz; FᵀZ + ZF + 2BBᵀ = 0 ⇔ (A+βI)Z + Z(A+βI)ᵀ = 2BBᵀ.
    let mut f = -prob.a.transpose();
    for i in 0..n {
        f[(i, i)] -= beta;
    }
    let c = (&prob.b * prob.b.transpose()) * 2.0;
    let z = solve_lyapunov(&f, &c).ok()?;
    let chol = Cholesky::new(z)?;
    // K = Bᵀ Z⁻¹ = (Z⁻¹ B)ᵀ
    let zinv_b = chol.solve(&prob.b);
    let k = zinv_b.transpose();
    if k.iter().all(|v| v.is_finite()) { Some(k) } else { None }
}

/// PBH test: for every eigenvalue λ of A with Re λ ≥ −tol, requires
/// σ_min([A − λI, B]) > tol_rank.
fn is_stabilizable(prob: &Problem) -> bool {
    let n = prob.n;
    let m = prob.m;
    let mut sch = RealSchur::new(n);
    if !sch.compute_eigenvalues(prob.a.as_slice()) {
        return true; // cannot decide; report the solver failure instead
    }
    let scale = prob.a_norm + prob.b.norm();
    let tol_re = 1e-8 * prob.a_norm.max(f64::MIN_POSITIVE);
    let tol_rank = 1e-8 * scale.max(f64::MIN_POSITIVE);
    for idx in 0..n {
        let (re, im) = (sch.wr[idx], sch.wi[idx]);
        if re < -tol_re || im < 0.0 {
            continue;
        }
        let smin = if im == 0.0 {
            let mut mtx = DMatrix::<f64>::zeros(n, n + m);
            mtx.view_mut((0, 0), (n, n)).copy_from(&prob.a);
            for i in 0..n {
                mtx[(i, i)] -= re;
            }
            mtx.view_mut((0, n), (n, m)).copy_from(&prob.b);
            min_singular_value(mtx)
        } else {
            // Real embedding of [A − λI, B], λ = re + i·im:
            // [[A − re I, B, im I, 0], [−im I, 0, A − re I, B]].
            let w = n + m;
            let mut mtx = DMatrix::<f64>::zeros(2 * n, 2 * w);
            for blk in 0..2 {
                let (r0, c0) = (blk * n, blk * w);
                mtx.view_mut((r0, c0), (n, n)).copy_from(&prob.a);
                for i in 0..n {
                    mtx[(r0 + i, c0 + i)] -= re;
                }
                mtx.view_mut((r0, c0 + n), (n, m)).copy_from(&prob.b);
            }
            for i in 0..n {
                mtx[(i, w + i)] = im;
                mtx[(n + i, i)] = -im;
            }
            min_singular_value(mtx)
        };
        match smin {
            Some(s) if s > tol_rank => {}
            Some(_) => return false,
            None => {}
        }
    }
    true
}

fn min_singular_value(m: DMatrix<f64>) -> Option<f64> {
    let svd = nalgebra::SVD::try_new(m, false, false, f64::EPSILON, 10_000)?;
    svd.singular_values.iter().copied().reduce(f64::min)
}

// ---------------------------------------------------------------------------
// Real Schur decomposition (Hessenberg reduction + Francis double-shift QR,
// after LAPACK DGEHD2 / DLAHQR / DLANV2)
// ---------------------------------------------------------------------------

const KEXSH: usize = 10;
const DAT1: f64 = 0.75;
const DAT2: f64 = -0.4375;

/// Workspace and result of a real Schur decomposition `M = Z T Zᵀ`.
struct RealSchur {
    n: usize,
    /// Quasi-upper-triangular factor in standard form (column-major).
    t: DMatrix<f64>,
    /// Orthogonal factor (column-major).
    z: DMatrix<f64>,
    wr: Vec<f64>,
    wi: Vec<f64>,
    v: Vec<f64>,
    w: Vec<f64>,
}

impl RealSchur {
    fn new(n: usize) -> Self {
        RealSchur {
            n,
            t: DMatrix::zeros(n, n),
            z: DMatrix::zeros(n, n),
            wr: vec![0.0; n],
            wi: vec![0.0; n],
            v: vec![0.0; n],
            w: vec![0.0; n],
        }
    }

    /// Full Schur form of the column-major n×n matrix `a` (T and, if `want_z`,
    /// Z).  Returns `false` if the QR iteration fails to converge.
    fn compute(&mut self, a: &[f64], want_z: bool) -> bool {
        let n = self.n;
        self.t.as_mut_slice().copy_from_slice(a);
        if want_z {
            self.z.fill_with_identity();
        }
        hessenberg(
            self.t.as_mut_slice(),
            if want_z { Some(self.z.as_mut_slice()) } else { None },
            n,
            &mut self.v,
            &mut self.w,
        );
        hqr(
            self.t.as_mut_slice(),
            if want_z { Some(self.z.as_mut_slice()) } else { None },
            n,
            true,
            &mut self.wr,
            &mut self.wi,
        )
    }

    /// Eigenvalues only (stored in `wr`, `wi`); T is not a valid Schur form
    /// afterwards.
    fn compute_eigenvalues(&mut self, a: &[f64]) -> bool {
        let n = self.n;
        self.t.as_mut_slice().copy_from_slice(a);
        hessenberg(self.t.as_mut_slice(), None, n, &mut self.v, &mut self.w);
        hqr(self.t.as_mut_slice(), None, n, false, &mut self.wr, &mut self.wi)
    }

    fn abscissa(&self) -> f64 {
        self.wr.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    }
}

fn spectral_abscissa_slice(a: &[f64], n: usize) -> Option<f64> {
    let mut s = RealSchur::new(n);
    if s.compute_eigenvalues(a) { Some(s.abscissa()) } else { None }
}

/// Householder vector: on entry `v = [α, x…]`; on exit `v = [β, u…]` with
/// `(I − τ [1; u][1; u]ᵀ)[α; x] = [β; 0]`.  Returns τ.
#[inline]
fn larfg(v: &mut [f64]) -> f64 {
    // Plain sums of squares are used when they neither overflow nor underflow
    // (`hypot` is an order of magnitude slower and dominated the QR sweeps).
    const SAFE_LO: f64 = f64::MIN_POSITIVE / f64::EPSILON;
    const SAFE_HI: f64 = f64::MAX / 4.0;
    let alpha = v[0];
    let ss: f64 = v[1..].iter().map(|x| x * x).sum();
    if ss == 0.0 && v[1..].iter().all(|x| *x == 0.0) {
        return 0.0;
    }
    let tot = ss + alpha * alpha;
    let norm = if ss > SAFE_LO && tot < SAFE_HI {
        tot.sqrt()
    } else {
        let xnorm = v[1..].iter().fold(0.0f64, |acc, x| acc.hypot(*x));
        if xnorm == 0.0 {
            return 0.0;
        }
        alpha.hypot(xnorm)
    };
    let beta = -norm.copysign(alpha);
    let tau = (beta - alpha) / beta;
    let scal = 1.0 / (alpha - beta);
    for x in &mut v[1..] {
        *x *= scal;
    }
    v[0] = beta;
    tau
}

/// Reduces the column-major n×n matrix `h` to upper Hessenberg form
/// `h ← Qᵀ h Q`; if `z` is given, `z ← z Q`.
fn hessenberg(h: &mut [f64], mut z: Option<&mut [f64]>, n: usize, v: &mut [f64], w: &mut [f64]) {
    if n < 3 {
        return;
    }
    for k in 0..n - 2 {
        let len = n - k - 1; // rows k+1..n
        v[..len].copy_from_slice(&h[k * n + k + 1..k * n + n]);
        let tau = larfg(&mut v[..len]);
        if tau == 0.0 {
            continue;
        }
        h[k * n + k + 1] = v[0];
        for x in &mut h[k * n + k + 2..k * n + n] {
            *x = 0.0;
        }
        v[0] = 1.0;
        let vv = &v[..len];
        // Left: h[k+1.., j] -= τ v (vᵀ h[k+1.., j]) for j = k+1..n.
        for j in k + 1..n {
            let col = &mut h[j * n + k + 1..j * n + n];
            let s: f64 = col.iter().zip(vv).map(|(a, b)| a * b).sum();
            let ts = tau * s;
            for (c, vi) in col.iter_mut().zip(vv) {
                *c -= ts * vi;
            }
        }
        // Right: h[:, k+1..] -= τ (h[:, k+1..] v) vᵀ.
        apply_right(h, n, k + 1, vv, tau, w);
        if let Some(z) = z.as_deref_mut() {
            apply_right(z, n, k + 1, vv, tau, w);
        }
    }
}

/// `m[:, c0..c0+len] -= τ (m[:, c0..c0+len] v) vᵀ` for a column-major n×n `m`.
#[inline]
fn apply_right(m: &mut [f64], n: usize, c0: usize, v: &[f64], tau: f64, w: &mut [f64]) {
    let w = &mut w[..n];
    w.fill(0.0);
    for (jj, vj) in v.iter().enumerate() {
        let col = &m[(c0 + jj) * n..(c0 + jj + 1) * n];
        for (wi, c) in w.iter_mut().zip(col) {
            *wi += c * vj;
        }
    }
    for (jj, vj) in v.iter().enumerate() {
        let f = tau * vj;
        let col = &mut m[(c0 + jj) * n..(c0 + jj + 1) * n];
        for (c, wi) in col.iter_mut().zip(w.iter()) {
            *c -= f * wi;
        }
    }
}

/// Standardises a 2×2 block `[[a, b], [c, d]]` (LAPACK DLANV2).  Returns
/// `(a, b, c, d, rt1r, rt1i, rt2r, rt2i, cs, sn)`.
#[allow(clippy::many_single_char_names, clippy::type_complexity)]
fn lanv2(
    mut a: f64,
    mut b: f64,
    mut c: f64,
    mut d: f64,
) -> (f64, f64, f64, f64, f64, f64, f64, f64, f64, f64) {
    let eps = f64::EPSILON;
    let (mut cs, mut sn);
    if c == 0.0 {
        cs = 1.0;
        sn = 0.0;
    } else if b == 0.0 {
        cs = 0.0;
        sn = 1.0;
        std::mem::swap(&mut a, &mut d);
        b = -c;
        c = 0.0;
    } else if (a - d) == 0.0 && b.signum() != c.signum() {
        cs = 1.0;
        sn = 0.0;
    } else {
        let temp = a - d;
        let mut p = 0.5 * temp;
        let bcmax = b.abs().max(c.abs());
        let bcmis = b.abs().min(c.abs()) * b.signum() * c.signum();
        let scale = p.abs().max(bcmax);
        let mut zz = (p / scale) * p + (bcmax / scale) * bcmis;
        if zz >= 4.0 * eps {
            // Real eigenvalues.
            zz = p + (scale.sqrt() * zz.sqrt()).copysign(p);
            a = d + zz;
            d -= (bcmax / zz) * bcmis;
            let tau = c.hypot(zz);
            cs = zz / tau;
            sn = c / tau;
            b -= c;
            c = 0.0;
        } else {
            // Complex or nearly equal real eigenvalues: make diagonal equal.
            let sigma = b + c;
            let tau = sigma.hypot(temp);
            cs = (0.5 * (1.0 + sigma.abs() / tau)).sqrt();
            sn = -(p / (tau * cs)) * 1.0f64.copysign(sigma);
            let aa = a * cs + b * sn;
            let bb = -a * sn + b * cs;
            let cc = c * cs + d * sn;
            let dd = -c * sn + d * cs;
            a = aa * cs + cc * sn;
            b = bb * cs + dd * sn;
            c = -aa * sn + cc * cs;
            d = -bb * sn + dd * cs;
            let temp = 0.5 * (a + d);
            a = temp;
            d = temp;
            if c != 0.0 {
                if b != 0.0 {
                    if b.signum() == c.signum() {
                        // Real eigenvalues: reduce to upper triangular form.
                        let sab = b.abs().sqrt();
                        let sac = c.abs().sqrt();
                        p = (sab * sac).copysign(c);
                        let tau = 1.0 / (b + c).abs().sqrt();
                        a = temp + p;
                        d = temp - p;
                        b -= c;
                        c = 0.0;
                        let cs1 = sab * tau;
                        let sn1 = sac * tau;
                        let t = cs * cs1 - sn * sn1;
                        sn = cs * sn1 + sn * cs1;
                        cs = t;
                    }
                } else {
                    b = -c;
                    c = 0.0;
                    let t = cs;
                    cs = -sn;
                    sn = t;
                }
            }
        }
    }
    let (rt1r, rt2r) = (a, d);
    let (rt1i, rt2i) = if c == 0.0 {
        (0.0, 0.0)
    } else {
        let v = b.abs().sqrt() * c.abs().sqrt();
        (v, -v)
    };
    (a, b, c, d, rt1r, rt1i, rt2r, rt2i, cs, sn)
}

/// Francis double-shift QR on an upper Hessenberg column-major n×n matrix
/// (LAPACK DLAHQR with ILO = 1, IHI = N).  With `wantt` the full Schur form
/// is computed (2×2 blocks standardised: a non-zero subdiagonal entry always
/// means a complex-conjugate pair); with `z`, transformations are accumulated
/// into it.  Eigenvalues go to `wr`, `wi`.  Returns `false` on failure.
fn hqr(
    h: &mut [f64],
    mut z: Option<&mut [f64]>,
    n: usize,
    wantt: bool,
    wr: &mut [f64],
    wi: &mut [f64],
) -> bool {
    macro_rules! hh {
        ($i:expr, $j:expr) => {
            h[($i) + ($j) * n]
        };
    }
    if n == 0 {
        return true;
    }
    if n == 1 {
        wr[0] = h[0];
        wi[0] = 0.0;
        return h[0].is_finite();
    }
    if !h.iter().all(|x| x.is_finite()) {
        return false;
    }
    for j in 0..n.saturating_sub(3) {
        hh!(j + 2, j) = 0.0;
        hh!(j + 3, j) = 0.0;
    }
    if n >= 3 {
        hh!(n - 1, n - 3) = 0.0;
    }
    let ulp = f64::EPSILON;
    let safmin = f64::MIN_POSITIVE;
    let smlnum = safmin * (n as f64 / ulp);
    let (mut i1, mut i2) = (0usize, n - 1);
    let itmax = 30 * n.max(10);
    let mut kdefl = 0usize;
    let mut i = n - 1; // active block is l..=i
    loop {
        let mut l = 0usize;
        let mut converged = false;
        for _its in 0..=itmax {
            // Look for a single small subdiagonal element.
            let mut k = i;
            while k > l {
                let hkk1 = hh!(k, k - 1).abs();
                if hkk1 <= smlnum {
                    break;
                }
                let mut tst = hh!(k - 1, k - 1).abs() + hh!(k, k).abs();
                if tst == 0.0 {
                    if k >= 2 {
                        tst += hh!(k - 1, k - 2).abs();
                    }
                    if k + 1 < n {
                        tst += hh!(k + 1, k).abs();
                    }
                }
                if hkk1 <= ulp * tst {
                    let hk1k = hh!(k - 1, k).abs();
                    let ab = hkk1.max(hk1k);
                    let ba = hkk1.min(hk1k);
                    let dkk = (hh!(k - 1, k - 1) - hh!(k, k)).abs();
                    let aa = hh!(k, k).abs().max(dkk);
                    let bb = hh!(k, k).abs().min(dkk);
                    let s = aa + ab;
                    if ba * (ab / s) <= smlnum.max(ulp * (bb * (aa / s))) {
                        break;
                    }
                }
                k -= 1;
            }
            l = k;
            if l > 0 {
                hh!(l, l - 1) = 0.0;
            }
            if l + 1 >= i {
                converged = true;
                break;
            }
            kdefl += 1;
            if !wantt {
                i1 = l;
                i2 = i;
            }
            let (mut h11, mut h12, mut h21, mut h22);
            if kdefl.is_multiple_of(2 * KEXSH) {
                let s = hh!(i, i - 1).abs() + hh!(i - 1, i - 2).abs();
                h11 = DAT1 * s + hh!(i, i);
                h12 = DAT2 * s;
                h21 = s;
                h22 = h11;
            } else if kdefl.is_multiple_of(KEXSH) {
                let s = hh!(l + 1, l).abs() + hh!(l + 2, l + 1).abs();
                h11 = DAT1 * s + hh!(l, l);
                h12 = DAT2 * s;
                h21 = s;
                h22 = h11;
            } else {
                h11 = hh!(i - 1, i - 1);
                h21 = hh!(i, i - 1);
                h12 = hh!(i - 1, i);
                h22 = hh!(i, i);
            }
            let s = h11.abs() + h12.abs() + h21.abs() + h22.abs();
            let (rt1r, rt1i, rt2r, rt2i);
            if s == 0.0 {
                rt1r = 0.0;
                rt1i = 0.0;
                rt2r = 0.0;
                rt2i = 0.0;
            } else {
                h11 /= s;
                h21 /= s;
                h12 /= s;
                h22 /= s;
                let tr = 0.5 * (h11 + h22);
                let det = (h11 - tr) * (h22 - tr) - h12 * h21;
                let rtdisc = det.abs().sqrt();
                if det >= 0.0 {
                    rt1r = tr * s;
                    rt2r = rt1r;
                    rt1i = rtdisc * s;
                    rt2i = -rt1i;
                } else {
                    let a1 = tr + rtdisc;
                    let a2 = tr - rtdisc;
                    let r = if (a1 - h22).abs() <= (a2 - h22).abs() { a1 * s } else { a2 * s };
                    rt1r = r;
                    rt2r = r;
                    rt1i = 0.0;
                    rt2i = 0.0;
                }
            }
            // Look for two consecutive small subdiagonal elements.
            let mut m = i - 2;
            let mut v = [0.0f64; 3];
            loop {
                let h21s0 = hh!(m + 1, m);
                let s = (hh!(m, m) - rt2r).abs() + rt2i.abs() + h21s0.abs();
                let h21s = hh!(m + 1, m) / s;
                v[0] = h21s * hh!(m, m + 1) + (hh!(m, m) - rt1r) * ((hh!(m, m) - rt2r) / s)
                    - rt1i * (rt2i / s);
                v[1] = h21s * (hh!(m, m) + hh!(m + 1, m + 1) - rt1r - rt2r);
                v[2] = h21s * hh!(m + 2, m + 1);
                let s = v[0].abs() + v[1].abs() + v[2].abs();
                v[0] /= s;
                v[1] /= s;
                v[2] /= s;
                if m == l {
                    break;
                }
                let h00 = hh!(m - 1, m - 1).abs();
                if hh!(m, m - 1).abs() * (v[1].abs() + v[2].abs())
                    <= ulp * v[0].abs() * (h00 + hh!(m, m).abs() + hh!(m + 1, m + 1).abs())
                {
                    break;
                }
                m -= 1;
            }
            // Double-shift QR step.
            for k in m..i {
                let nr = 3.min(i - k + 1);
                if k > m {
                    for (r, vr) in v.iter_mut().enumerate().take(nr) {
                        *vr = hh!(k + r, k - 1);
                    }
                }
                let t1 = larfg(&mut v[..nr]);
                if k > m {
                    hh!(k, k - 1) = v[0];
                    hh!(k + 1, k - 1) = 0.0;
                    if k + 1 < i {
                        hh!(k + 2, k - 1) = 0.0;
                    }
                } else if m > l {
                    hh!(k, k - 1) *= 1.0 - t1;
                }
                let v2 = v[1];
                let t2 = t1 * v2;
                if nr == 3 {
                    let v3 = v[2];
                    let t3 = t1 * v3;
                    for j in k..=i2 {
                        let c = &mut h[j * n + k..j * n + k + 3];
                        let sum = c[0] + v2 * c[1] + v3 * c[2];
                        c[0] -= sum * t1;
                        c[1] -= sum * t2;
                        c[2] -= sum * t3;
                    }
                    let jmax = (k + 3).min(i);
                    let (c0, c1, c2) = three_cols(h, n, k);
                    for j in i1..=jmax {
                        let sum = c0[j] + v2 * c1[j] + v3 * c2[j];
                        c0[j] -= sum * t1;
                        c1[j] -= sum * t2;
                        c2[j] -= sum * t3;
                    }
                    if let Some(z) = z.as_deref_mut() {
                        let (c0, c1, c2) = three_cols(z, n, k);
                        for j in 0..n {
                            let sum = c0[j] + v2 * c1[j] + v3 * c2[j];
                            c0[j] -= sum * t1;
                            c1[j] -= sum * t2;
                            c2[j] -= sum * t3;
                        }
                    }
                } else if nr == 2 {
                    for j in k..=i2 {
                        let c = &mut h[j * n + k..j * n + k + 2];
                        let sum = c[0] + v2 * c[1];
                        c[0] -= sum * t1;
                        c[1] -= sum * t2;
                    }
                    let (c0, c1) = two_cols(h, n, k);
                    for j in i1..=i {
                        let sum = c0[j] + v2 * c1[j];
                        c0[j] -= sum * t1;
                        c1[j] -= sum * t2;
                    }
                    if let Some(z) = z.as_deref_mut() {
                        let (c0, c1) = two_cols(z, n, k);
                        for j in 0..n {
                            let sum = c0[j] + v2 * c1[j];
                            c0[j] -= sum * t1;
                            c1[j] -= sum * t2;
                        }
                    }
                }
            }
        }
        if !converged {
            return false;
        }
        if l == i {
            wr[i] = hh!(i, i);
            wi[i] = 0.0;
        } else {
            // l == i − 1: standardise the 2×2 block.
            let (a, b, c, d, rt1r, rt1i, rt2r, rt2i, cs, sn) =
                lanv2(hh!(i - 1, i - 1), hh!(i - 1, i), hh!(i, i - 1), hh!(i, i));
            hh!(i - 1, i - 1) = a;
            hh!(i - 1, i) = b;
            hh!(i, i - 1) = c;
            hh!(i, i) = d;
            wr[i - 1] = rt1r;
            wi[i - 1] = rt1i;
            wr[i] = rt2r;
            wi[i] = rt2i;
            if wantt {
                // Rows i−1, i over columns i+1..=i2.
                for j in i + 1..=i2 {
                    let x = hh!(i - 1, j);
                    let y = hh!(i, j);
                    hh!(i - 1, j) = cs * x + sn * y;
                    hh!(i, j) = cs * y - sn * x;
                }
                // Columns i−1, i over rows i1..i−1.
                let (c0, c1) = two_cols(h, n, i - 1);
                for j in i1..i - 1 {
                    let x = c0[j];
                    let y = c1[j];
                    c0[j] = cs * x + sn * y;
                    c1[j] = cs * y - sn * x;
                }
            }
            if let Some(z) = z.as_deref_mut() {
                let (c0, c1) = two_cols(z, n, i - 1);
                for j in 0..n {
                    let x = c0[j];
                    let y = c1[j];
                    c0[j] = cs * x + sn * y;
                    c1[j] = cs * y - sn * x;
                }
            }
        }
        kdefl = 0;
        if l == 0 {
            break;
        }
        i = l - 1;
        if i == 0 {
            wr[0] = hh!(0, 0);
            wi[0] = 0.0;
            break;
        }
    }
    wr.iter().chain(wi.iter()).all(|x| x.is_finite())
}

#[inline]
fn two_cols(m: &mut [f64], n: usize, k: usize) -> (&mut [f64], &mut [f64]) {
    let (a, b) = m[k * n..(k + 2) * n].split_at_mut(n);
    (a, b)
}

#[inline]
fn three_cols(m: &mut [f64], n: usize, k: usize) -> (&mut [f64], &mut [f64], &mut [f64]) {
    let (a, rest) = m[k * n..(k + 3) * n].split_at_mut(n);
    let (b, c) = rest.split_at_mut(n);
    (a, b, c)
}

// ---------------------------------------------------------------------------
// Bartels–Stewart Lyapunov solver on a real Schur form
// ---------------------------------------------------------------------------

struct LyapWork {
    w: DMatrix<f64>,
    tmp: DMatrix<f64>,
    zt: DMatrix<f64>,
    blocks: Vec<(usize, usize)>,
}

impl LyapWork {
    fn new(n: usize) -> Self {
        LyapWork {
            w: DMatrix::zeros(n, n),
            tmp: DMatrix::zeros(n, n),
            zt: DMatrix::zeros(n, n),
            blocks: Vec::with_capacity(n),
        }
    }

    /// Solves `FᵀX + XF + C = 0` with `F = Z T Zᵀ` given by `schur`; `C`
    /// symmetric.  Writes the symmetrised `X` to `x`.
    fn solve(&mut self, schur: &RealSchur, c: &DMatrix<f64>, x: &mut DMatrix<f64>) -> bool {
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

// ---------------------------------------------------------------------------
// Unit tests of the internal kernels
// ---------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(s: &mut u64) -> f64 {
        *s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    #[test]
    fn schur_reconstructs_and_is_quasi_triangular() {
        let mut s = 7u64;
        for n in [1usize, 2, 3, 4, 7, 12, 20, 30] {
            for _ in 0..20 {
                let a = DMatrix::from_fn(n, n, |_, _| lcg(&mut s));
                let mut sch = RealSchur::new(n);
                assert!(sch.compute(a.as_slice(), true));
                let t = &sch.t;
                let z = &sch.z;
                let recon = z * t * z.transpose();
                assert!((&recon - &a).norm() <= 1e-13 * a.norm().max(1.0), "n={n}");
                let orth = (z.transpose() * z - DMatrix::identity(n, n)).norm();
                assert!(orth < 1e-13, "n={n} orth={orth}");
                for j in 0..n {
                    for i in j + 2..n {
                        assert_eq!(t[(i, j)], 0.0);
                    }
                }
                // No two consecutive non-zero subdiagonal entries, and 2x2
                // blocks are complex pairs with equal diagonals.
                for i in 0..n.saturating_sub(1) {
                    if t[(i + 1, i)] != 0.0 {
                        if i + 2 < n {
                            assert_eq!(t[(i + 2, i + 1)], 0.0);
                        }
                        assert!(t[(i, i + 1)] * t[(i + 1, i)] < 0.0);
                    }
                }
                // Eigenvalues agree with nalgebra's.
                let mut ours: Vec<(f64, f64)> =
                    sch.wr.iter().copied().zip(sch.wi.iter().copied()).collect();
                let mut theirs: Vec<(f64, f64)> =
                    a.complex_eigenvalues().iter().map(|c| (c.re, c.im)).collect();
                let key = |x: &(f64, f64)| {
                    (x.0 * 1e6).round() as i64 * 1_000_000 + (x.1 * 1e3).round() as i64
                };
                ours.sort_by_key(key);
                theirs.sort_by_key(key);
                for (o, t) in ours.iter().zip(&theirs) {
                    assert!(
                        (o.0 - t.0).abs() + (o.1 - t.1).abs() < 1e-8 * a.norm().max(1.0),
                        "{o:?} vs {t:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn schur_handles_hard_matrices() {
        // Cyclic permutation (stalls plain Francis shifts), zero matrix,
        // Jordan block, and a matrix with a huge dynamic range.
        let n = 6;
        let perm = DMatrix::from_fn(n, n, |i, j| if i == (j + 1) % n { 1.0 } else { 0.0 });
        let zero = DMatrix::<f64>::zeros(n, n);
        let jordan = DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                -1.0
            } else if j == i + 1 {
                1.0
            } else {
                0.0
            }
        });
        let graded = DMatrix::from_fn(n, n, |i, j| {
            10f64.powi(i as i32 - j as i32) * ((i + 2 * j) as f64).sin()
        });
        for a in [perm, zero, jordan, graded] {
            let mut sch = RealSchur::new(n);
            assert!(sch.compute(a.as_slice(), true));
            let recon = &sch.z * &sch.t * sch.z.transpose();
            assert!((&recon - &a).norm() <= 1e-12 * a.norm().max(1.0));
        }
    }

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

    #[test]
    fn gauss_jordan_inverse_is_inverse() {
        let mut s = 3u64;
        for n in [1usize, 2, 5, 24] {
            let a = DMatrix::from_fn(n, n, |_, _| lcg(&mut s));
            let mut inv = a.clone();
            let mut piv = vec![0; n];
            let logdet = gauss_jordan_inverse(inv.as_mut_slice(), n, &mut piv).unwrap();
            let err = (&a * &inv - DMatrix::identity(n, n)).norm();
            assert!(err < 1e-10, "n={n} err={err}");
            let det = a.clone().lu().determinant();
            assert!((det.abs().ln() - logdet).abs() < 1e-9);
        }
        let mut sing = DMatrix::<f64>::zeros(3, 3);
        let mut piv = vec![0; 3];
        assert!(gauss_jordan_inverse(sing.as_mut_slice(), 3, &mut piv).is_none());
    }
}
