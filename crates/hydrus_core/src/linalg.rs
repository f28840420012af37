//! Dense linear algebra kernels on small column-major matrices (n ≲ 30),
//! written for the Riccati solver of the controller.
//!
//! * `schur`: real Schur decomposition `M = Z T Zᵀ` (Hessenberg reduction +
//!   Francis double-shift QR, after LAPACK DGEHD2 / DLAHQR / DLANV2) and the
//!   spectral abscissa `max Re λ(M)`.
//! * `lyapunov`: solvers of `FᵀX + XF + C = 0` — Bartels–Stewart on a real
//!   Schur form (a quasi-triangular Sylvester solve) and the matrix-sign
//!   iteration of Roberts, which also certifies that `F` is Hurwitz.
//! * `dense`: symmetrisation, Gauss–Jordan inversion with `ln|det|`,
//!   Cholesky-based definiteness tests and the smallest singular value.
//!
//! Only [`spectral_abscissa`] is public; the kernels are crate-internal.

mod dense;
mod lyapunov;
mod schur;

pub(crate) use dense::{
    cholesky_in_place, gauss_jordan_inverse, is_psd, min_singular_value, symmetrize,
};
pub(crate) use lyapunov::{LyapWork, SignLyap, SignLyapWork};
pub(crate) use schur::{RealSchur, spectral_abscissa_slice};

use nalgebra::DMatrix;

/// Spectral abscissa `max Re λ(M)` of a square matrix (same units as `M`),
/// computed from a real Schur form.  Returns `None` if `M` is not square, not
/// finite, empty, or the QR iteration fails to converge.
pub fn spectral_abscissa(m: &DMatrix<f64>) -> Option<f64> {
    if !m.is_square() || m.nrows() == 0 || !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    spectral_abscissa_slice(m.as_slice(), m.nrows())
}

/// Deterministic pseudo-random numbers in [−1, 1) for the unit tests (64-bit LCG).
#[cfg(test)]
pub(crate) fn lcg(s: &mut u64) -> f64 {
    *s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    ((*s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}
