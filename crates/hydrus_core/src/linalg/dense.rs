//! Dense helpers on column-major matrices: symmetrisation, Gauss–Jordan
//! inversion (returning `ln|det|`), Cholesky-based definiteness tests and
//! the smallest singular value.

use nalgebra::{Cholesky, DMatrix};

/// Replaces `x` (square) by its symmetric part `(x + xᵀ)/2`.
pub(crate) fn symmetrize(x: &mut DMatrix<f64>) {
    let n = x.nrows();
    for j in 0..n {
        for i in 0..j {
            let v = 0.5 * (x[(i, j)] + x[(j, i)]);
            x[(i, j)] = v;
            x[(j, i)] = v;
        }
    }
}

/// In-place Cholesky test of a column-major symmetric matrix (lower
/// triangle used).  Returns `true` if it is (numerically) positive definite.
pub(crate) fn cholesky_in_place(a: &mut [f64], n: usize) -> bool {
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

/// PSD test tolerant to rounding: Cholesky of `P + √ε‖P‖ I`.
pub(crate) fn is_psd(p: &DMatrix<f64>) -> bool {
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

/// In-place Gauss–Jordan inversion with partial pivoting of a column-major
/// n×n matrix.  Returns `ln|det|`, or `None` if singular / non-finite.
pub(crate) fn gauss_jordan_inverse(a: &mut [f64], n: usize, piv: &mut [usize]) -> Option<f64> {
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

/// Smallest singular value of `m` (`None` if the SVD does not converge).
pub(crate) fn min_singular_value(m: DMatrix<f64>) -> Option<f64> {
    let svd = nalgebra::SVD::try_new(m, false, false, f64::EPSILON, 10_000)?;
    svd.singular_values.iter().copied().reduce(f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::lcg;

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
