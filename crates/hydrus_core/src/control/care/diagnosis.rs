//! Fallback stabilising gain and failure diagnosis of the CARE solver.
//!
//! * Bass' gain: with β > max(−Re λ(A)), `(A+βI)Z + Z(A+βI)ᵀ = 2BBᵀ` and, if
//!   `Z ≻ 0`, `K = BᵀZ⁻¹` places every closed-loop eigenvalue on `Re λ = −β`.
//! * PBH stabilisability test: every eigenvalue λ of `A` with `Re λ ≥ 0` must
//!   satisfy `rank [A − λI, B] = n` (checked by the smallest singular value).

use super::problem::Problem;
use super::solve_lyapunov;
use crate::linalg::{RealSchur, min_singular_value};
use nalgebra::{Cholesky, DMatrix};

/// Bass' method: with β > max(−Re λ(A)) solve
/// `(A+βI)Z + Z(A+βI)ᵀ = 2BBᵀ`; if `Z ≻ 0` then `K = BᵀZ⁻¹` places all
/// closed-loop eigenvalues on `Re λ = −β`.
pub(super) fn bass_gain(prob: &Problem) -> Option<DMatrix<f64>> {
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
pub(super) fn is_stabilizable(prob: &Problem) -> bool {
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
