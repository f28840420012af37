//! Matrix sign function on the Hamiltonian: the cold start of the CARE solver.
//!
//! The Newton iteration `Z ← (cZ + (cZ)⁻¹)/2` with determinant scaling is run
//! on `H = [[A, −BR⁻¹Bᵀ], [−Q, −Aᵀ]]` (after the balancing `Q → Q/σ`,
//! `G → σG`) in its symmetric form `W = JH`; the last iterations use the
//! inversion-free Newton–Schulz step.  `P` is recovered from the stable
//! invariant subspace (`(sign H + I)[I; P] = 0`) by a 2n×n least-squares (QR)
//! solve; the caller polishes it by Newton–Kleinman.

use super::CareOptions;
use super::problem::Problem;
use crate::linalg::{gauss_jordan_inverse, symmetrize};
use nalgebra::DMatrix;

/// Failure of the sign-function strategy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum SignFail {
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
pub(super) fn sign_function_care(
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
