//! The validated CARE problem: shape, finiteness, symmetry and definiteness
//! checks of `A`, `B`, `Q`, `R` (and of a warm-start gain), the Cholesky
//! factor of `R` and the norms the tolerances are scaled by.

use super::CareError;
use crate::linalg::symmetrize;
use nalgebra::{Cholesky, DMatrix, Dyn};

pub(super) struct Problem {
    pub(super) n: usize,
    pub(super) m: usize,
    pub(super) a: DMatrix<f64>,
    pub(super) b: DMatrix<f64>,
    pub(super) q: DMatrix<f64>,
    pub(super) r: DMatrix<f64>,
    pub(super) r_chol: Cholesky<f64, Dyn>,
    pub(super) a_norm: f64,
    pub(super) b_norm: f64,
    pub(super) q_norm: f64,
}

pub(super) fn check_shape(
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

pub(super) fn check_finite(what: &'static str, x: &DMatrix<f64>) -> Result<(), CareError> {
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
    pub(super) fn new(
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
pub(super) fn hurwitz_margin(norm: f64) -> f64 {
    100.0 * f64::EPSILON * norm.max(f64::MIN_POSITIVE)
}
