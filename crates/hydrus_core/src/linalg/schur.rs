//! Real Schur decomposition `M = Z T Zᵀ` of a column-major n×n matrix:
//! Householder reduction to upper Hessenberg form (LAPACK DGEHD2), then the
//! Francis double-shift QR iteration (DLAHQR, with exceptional shifts every
//! `KEXSH` iterations and an iteration cap, so it always terminates) with
//! the 2×2 blocks standardised (DLANV2): `T` is quasi-upper-triangular and a
//! non-zero subdiagonal entry always means a complex-conjugate pair.

use nalgebra::DMatrix;

const KEXSH: usize = 10;
const DAT1: f64 = 0.75;
const DAT2: f64 = -0.4375;

/// Workspace and result of a real Schur decomposition `M = Z T Zᵀ`.
pub(crate) struct RealSchur {
    pub(crate) n: usize,
    /// Quasi-upper-triangular factor in standard form (column-major).
    pub(crate) t: DMatrix<f64>,
    /// Orthogonal factor (column-major).
    pub(crate) z: DMatrix<f64>,
    pub(crate) wr: Vec<f64>,
    pub(crate) wi: Vec<f64>,
    v: Vec<f64>,
    w: Vec<f64>,
}

impl RealSchur {
    pub(crate) fn new(n: usize) -> Self {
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
    pub(crate) fn compute(&mut self, a: &[f64], want_z: bool) -> bool {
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
    pub(crate) fn compute_eigenvalues(&mut self, a: &[f64]) -> bool {
        let n = self.n;
        self.t.as_mut_slice().copy_from_slice(a);
        hessenberg(self.t.as_mut_slice(), None, n, &mut self.v, &mut self.w);
        hqr(self.t.as_mut_slice(), None, n, false, &mut self.wr, &mut self.wi)
    }

    pub(crate) fn abscissa(&self) -> f64 {
        self.wr.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    }
}

pub(crate) fn spectral_abscissa_slice(a: &[f64], n: usize) -> Option<f64> {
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
///
/// A line-by-line port of the reference algorithm, kept in its shape (one function of about
/// 290 lines with LAPACK's loop structure) so that it can be checked against DLAHQR; the one
/// function of the crates above 150 lines.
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::lcg;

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
}
