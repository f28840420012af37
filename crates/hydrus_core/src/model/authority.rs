//! Control authority mt(q) (Sec. IV-B) and the lab's fc_t_min / fc_rp_min metrics.

#[cfg(test)]
use clarabel::algebra::CscMatrix;
#[cfg(test)]
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};
use nalgebra::{Matrix3, Matrix4, Vector4};

/// Largest symmetric torque per axis (roll, pitch, yaw), N·m, such that the hover thrust `f`
/// plus the thrust change producing that torque alone (total thrust and the other two torques
/// unchanged) stays inside `[fmin, fmax]` for both signs.
///
/// n = 4: closed form with the columns of Q⁻¹. n = 3: roll and pitch only (yaw is 0). n > 4:
/// per axis and sign the LP `max s : Q u = ±s e_k, fmin ≤ f + u ≤ fmax`, the smaller of the two
/// signs, solved exactly by [`zonotope_ray`] (the LP's optimum is where the ray ±s e_k leaves
/// the zonotope of reachable wrench changes; a Clarabel LP gives the same to its tolerance, see
/// the tests).
pub(crate) fn control_authority(
    cols: &[Vector4<f64>],
    f: &[f64],
    fmin: f64,
    fmax: f64,
) -> [f64; 3] {
    let margin = |i: usize| (fmax - f[i]).min(f[i] - fmin).max(0.0);
    let along = |d: &dyn Fn(usize) -> f64, n: usize| {
        (0..n)
            .filter(|&i| d(i).abs() > 1e-15)
            .map(|i| margin(i) / d(i).abs())
            .fold(f64::INFINITY, f64::min)
    };
    match cols.len() {
        3 => {
            let a = Matrix3::from_fn(|r, c| cols[c][[0, 1, 3][r]]);
            let Some(inv) = a.try_inverse() else { return [0.0; 3] };
            let mut out = [0.0; 3];
            for (k, o) in out.iter_mut().take(2).enumerate() {
                *o = along(&|i| inv[(i, k)], 3);
            }
            out
        }
        4 => {
            let q = Matrix4::from_columns(&[cols[0], cols[1], cols[2], cols[3]]);
            let Some(inv) = q.try_inverse() else { return [0.0; 3] };
            let mut out = [0.0; 3];
            for (k, o) in out.iter_mut().enumerate() {
                *o = along(&|i| inv[(i, k)], 4);
            }
            out
        }
        _ => {
            let lo: smallvec::SmallVec<[f64; 8]> =
                (0..cols.len()).map(|i| -(f[i] - fmin).max(0.0)).collect();
            let hi: smallvec::SmallVec<[f64; 8]> =
                (0..cols.len()).map(|i| (fmax - f[i]).max(0.0)).collect();
            zonotope_ray(cols, &lo, &hi)
        }
    }
}

/// For each axis k of roll, pitch, yaw: the largest s ≥ 0 with both `+s e_k` and `−s e_k` in
/// the zonotope `Z = {Q u : lo ≤ u ≤ hi}` (4-D, generators the columns of Q; `lo ≤ 0 ≤ hi`).
///
/// Every facet of Z is orthogonal to three linearly independent generators, so Z is the
/// intersection of the half-spaces `v·x ≤ h(v)` over the normals `v` of all independent
/// triples (and their negatives), with the support `h(v) = Σ_i max(lo_i v·q_i, hi_i v·q_i)`.
/// A normal that is not a facet's still bounds Z, so the ray leaves Z at
/// `min over v with v_k > 0 of h(v) / v_k`, exact. n generators give C(n, 3) normals (20 for
/// n = 6, 56 for n = 8): microseconds, against ~0.1 ms for an interior-point LP. A Q of rank
/// below 3 bounds nothing and gives 0 (the allocation is singular there anyway).
pub(crate) fn zonotope_ray(cols: &[Vector4<f64>], lo: &[f64], hi: &[f64]) -> [f64; 3] {
    let n = cols.len();
    let scale = cols.iter().map(|c| c.norm()).fold(0.0, f64::max).max(1e-300);
    let mut best = [f64::INFINITY; 3];
    for a in 0..n {
        for b in a + 1..n {
            for c in b + 1..n {
                let v = cross4(&cols[a], &cols[b], &cols[c]);
                if v.norm() <= 1e-12 * scale.powi(3) {
                    continue;
                }
                let (mut hp, mut hm) = (0.0, 0.0);
                for i in 0..n {
                    let d = v.dot(&cols[i]);
                    hp += (lo[i] * d).max(hi[i] * d);
                    hm += (-lo[i] * d).max(-hi[i] * d);
                }
                for (k, bk) in best.iter_mut().enumerate() {
                    let vk = v[k];
                    if vk.abs() <= 1e-12 * v.norm() {
                        continue;
                    }
                    // The ray +s e_k is bounded by the normal with a positive k-th component,
                    // the ray −s e_k by the one with a negative k-th component.
                    let (up, down) = if vk > 0.0 { (hp, hm) } else { (hm, hp) };
                    *bk = bk.min(up / vk.abs()).min(down / vk.abs());
                }
            }
        }
    }
    best.map(|s| if s.is_finite() { s.max(0.0) } else { 0.0 })
}

/// The generalised cross product in R⁴: the vector orthogonal to `a`, `b`, `c` whose components
/// are the signed 3×3 minors (zero when they are linearly dependent).
fn cross4(a: &Vector4<f64>, b: &Vector4<f64>, c: &Vector4<f64>) -> Vector4<f64> {
    let m = |i: usize, j: usize, k: usize| {
        Matrix3::new(a[i], a[j], a[k], b[i], b[j], b[k], c[i], c[j], c[k]).determinant()
    };
    Vector4::new(m(1, 2, 3), -m(0, 2, 3), m(0, 1, 3), -m(0, 1, 2))
}

/// `max s  s.t.  Q u − sign·s e_k = 0,  fmin − f ≤ u ≤ fmax − f,  s ≥ 0` with Clarabel (the
/// independent check of [`zonotope_ray`]).
#[cfg(test)]
fn authority_lp(
    cols: &[Vector4<f64>],
    f: &[f64],
    fmin: f64,
    fmax: f64,
    k: usize,
    sign: f64,
) -> f64 {
    let n = cols.len();
    let nv = n + 1;
    // Rows: 4 equalities, n upper bounds, n lower bounds, 1 for s >= 0.
    let m = 4 + 2 * n + 1;
    let mut colptr = Vec::with_capacity(nv + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for (i, c) in cols.iter().enumerate() {
        for r in 0..4 {
            if c[r] != 0.0 {
                rowval.push(r);
                nzval.push(c[r]);
            }
        }
        rowval.push(4 + i);
        nzval.push(1.0);
        rowval.push(4 + n + i);
        nzval.push(-1.0);
        colptr.push(rowval.len());
    }
    rowval.push(k);
    nzval.push(-sign);
    rowval.push(4 + 2 * n);
    nzval.push(-1.0);
    colptr.push(rowval.len());
    let a = CscMatrix::new(m, nv, colptr, rowval, nzval);
    let mut b = vec![0.0; m];
    for i in 0..n {
        b[4 + i] = fmax - f[i];
        b[4 + n + i] = f[i] - fmin;
    }
    let p = CscMatrix::zeros((nv, nv));
    let mut q = vec![0.0; nv];
    q[n] = -1.0;
    let cones = [ZeroConeT(4), NonnegativeConeT(2 * n + 1)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .max_iter(100)
        .build()
        .expect("valid settings");
    let Ok(mut solver) = DefaultSolver::new(&p, &q, &a, &b, &cones, settings) else { return 0.0 };
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => solver.solution.x[n].max(0.0),
        _ => 0.0,
    }
}

fn torque_vectors(cols: &[Vector4<f64>]) -> impl Iterator<Item = nalgebra::Vector3<f64>> + '_ {
    cols.iter().map(|c| nalgebra::Vector3::new(c[0], c[1], c[2]))
}

/// fc_t_min (docs/physics.md §2.3): distance from the origin to the nearest face of the torque
/// zonotope `{Σ λ_k v_k, 0 ≤ λ ≤ f_max}` over ordered rotor pairs, N·m.
pub(crate) fn fc_t_min(cols: &[Vector4<f64>], fmax: f64) -> f64 {
    let v: smallvec::SmallVec<[nalgebra::Vector3<f64>; 8]> = torque_vectors(cols).collect();
    let n = v.len();
    let mut best = f64::INFINITY;
    for i in 0..n {
        for j in 0..n {
            if i == j {
                continue;
            }
            let cr = v[i].cross(&v[j]);
            let norm = cr.norm();
            if norm < 1e-12 {
                continue;
            }
            let d: f64 = (0..n)
                .filter(|&k| k != i && k != j)
                .map(|k| (fmax * cr.dot(&v[k]) / norm).max(0.0))
                .sum();
            best = best.min(d);
        }
    }
    if best.is_finite() { best } else { 0.0 }
}

/// fc_rp_min (docs/physics.md §2.3): the 2-D roll/pitch version with `v_z = 0`, N·m.
pub(crate) fn fc_rp_min(cols: &[Vector4<f64>], fmax: f64) -> f64 {
    let n = cols.len();
    let mut best = f64::INFINITY;
    for i in 0..n {
        let (ax, ay) = (cols[i][0], cols[i][1]);
        let norm = ax.hypot(ay);
        if norm < 1e-12 {
            continue;
        }
        let (ux, uy) = (ax / norm, ay / norm);
        let d: f64 = (0..n)
            .filter(|&j| j != i)
            .map(|j| (fmax * (cols[j][0] * uy - cols[j][1] * ux)).max(0.0))
            .sum();
        best = best.min(d);
    }
    if best.is_finite() { best } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact zonotope ray equals the Clarabel LP for 6 and 8 rotors in random layouts, with
    /// hover thrusts inside and at the limits.
    #[test]
    fn zonotope_ray_equals_the_lp() {
        let mut seed = 7u64;
        let mut rnd = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for n in [5usize, 6, 8] {
            for _ in 0..40 {
                let cols: Vec<Vector4<f64>> = (0..n)
                    .map(|i| {
                        let s = if i % 2 == 0 { -0.0172 } else { 0.0172 };
                        Vector4::new(rnd() - 0.5, rnd() - 0.5, s, 1.0)
                    })
                    .collect();
                let f: Vec<f64> =
                    (0..n).map(|i| if i == 0 { 20.0 } else { 1.0 + 19.0 * rnd() }).collect();
                let fast = control_authority(&cols, &f, 1.0, 20.0);
                for k in 0..3 {
                    let lp = authority_lp(&cols, &f, 1.0, 20.0, k, 1.0)
                        .min(authority_lp(&cols, &f, 1.0, 20.0, k, -1.0));
                    assert!(
                        (fast[k] - lp).abs() <= 1e-6 * (1.0 + lp),
                        "n {n} axis {k}: {} vs {lp}",
                        fast[k]
                    );
                }
            }
        }
    }
}
