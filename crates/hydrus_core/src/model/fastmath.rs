//! A branch-free `sin_cos` for the grid kernel: the compiler can run it on several lanes at once
//! (the libm call cannot be vectorised and costs more than the rest of a configuration).

// The constants are fdlibm's published decimal values (`k_sin.c`, `k_cos.c`, `e_rem_pio2.c`);
// they round to the intended doubles, so the extra digits are kept as the reference prints them.
#![allow(clippy::excessive_precision)]

use std::f64::consts::FRAC_2_PI;

/// π/2 split in two (fdlibm's `pio2_1`, `pio2_1t`): the first 33 bits and the rest, so that
/// `k · PIO2_HI` is exact for |k| < 2²⁰.
const PIO2_HI: f64 = 1.570_796_326_734_125_614_17;
const PIO2_LO: f64 = 6.077_100_506_506_192_249_32e-11;
/// 1.5 · 2⁵²: adding it rounds to an integer held in the low mantissa bits.
const MAGIC: f64 = 6_755_399_441_055_744.0;
/// fdlibm `__kernel_sin` coefficients (|r| ≤ π/4, error < 1 ulp).
const S: [f64; 6] = [
    -1.666_666_666_666_663_243_48e-1,
    8.333_333_333_322_489_461_24e-3,
    -1.984_126_982_985_794_931_34e-4,
    2.755_731_370_707_006_767_89e-6,
    -2.505_076_025_340_686_341_95e-8,
    1.589_690_995_211_550_102_21e-10,
];
/// fdlibm `__kernel_cos` coefficients.
const C: [f64; 6] = [
    4.166_666_666_666_660_190_37e-2,
    -1.388_888_888_887_410_957_49e-3,
    2.480_158_728_947_672_941_78e-5,
    -2.755_731_435_139_066_330_35e-7,
    2.087_572_321_298_174_827_90e-9,
    -1.135_964_755_778_819_482_65e-11,
];

/// `a b + c`, fused (one rounding, one instruction) when `F` (the CPU has FMA), else two
/// roundings: the kernels are instantiated for both so that no CPU pays for a software FMA.
#[inline(always)]
pub(crate) fn madd<const F: bool>(a: f64, b: f64, c: f64) -> f64 {
    if F { a.mul_add(b, c) } else { a * b + c }
}

/// Whether this CPU fuses multiply–add in hardware (the choice of `F` in [`madd`]).
pub(crate) fn has_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        cfg!(target_arch = "aarch64")
    }
}

/// Largest |x| for which [`sin_cos`] is used; beyond it (or for NaN) callers fall back to libm.
pub(crate) const SIN_COS_RANGE: f64 = 1.0e5;

/// `(sin x, cos x)` for |x| < [`SIN_COS_RANGE`], within 2 ulp of libm: Cody–Waite reduction by
/// π/2, fdlibm's polynomials on [−π/4, π/4], and the quadrant applied with bit masks.
#[inline(always)]
pub(crate) fn sin_cos<const F: bool>(x: f64) -> (f64, f64) {
    let kf = x * FRAC_2_PI + MAGIC;
    let k = kf.to_bits();
    let kf = kf - MAGIC;
    let r = (x - kf * PIO2_HI) - kf * PIO2_LO;
    let z = r * r;
    let m = |a: f64, b: f64, c: f64| madd::<F>(a, b, c);
    let ps = m(z, m(z, m(z, m(z, m(z, S[5], S[4]), S[3]), S[2]), S[1]), S[0]);
    let pc = m(z, m(z, m(z, m(z, m(z, C[5], C[4]), C[3]), C[2]), C[1]), C[0]);
    let s = m(r * z, ps, r);
    let c = m(z * z, pc, 1.0 - 0.5 * z);
    // Quadrant k mod 4: 0 (s, c), 1 (c, −s), 2 (−s, −c), 3 (−c, s).
    let odd = (k & 1).wrapping_neg();
    let neg = (k & 2) << 62;
    let (sb, cb) = (s.to_bits(), c.to_bits());
    let sin = (sb & !odd) | (cb & odd);
    let cos = (cb & !odd) | ((sb ^ (1 << 63)) & odd);
    (f64::from_bits(sin ^ neg), f64::from_bits(cos ^ neg))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_cos_matches_libm() {
        let mut worst = 0.0f64;
        let mut x = -40.0;
        while x < 40.0 {
            let (s, c) = sin_cos::<false>(x);
            let (sf, cf) = sin_cos::<true>(x);
            worst = worst.max((sf - s).abs()).max((cf - c).abs());
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
            x += 0.000_731;
        }
        assert!(worst < 4e-16, "{worst:e}");
        for x in [0.0, -0.0, std::f64::consts::FRAC_PI_2, -std::f64::consts::PI, 1e4 + 0.3] {
            let (s, c) = sin_cos::<false>(x);
            assert!((s - x.sin()).abs() < 1e-12 && (c - x.cos()).abs() < 1e-12, "{x}");
        }
    }
}
