//! Control authority mt(q) (Sec. IV-B) and the lab's fc_t_min / fc_rp_min metrics.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};
use nalgebra::{Matrix3, Matrix4, Vector4};

/// Largest symmetric torque per axis (roll, pitch, yaw), N·m, such that the hover thrust `f`
/// plus the thrust change producing that torque alone (total thrust and the other two torques
/// unchanged) stays inside `[fmin, fmax]` for both signs.
///
/// n = 4: closed form with the columns of Q⁻¹. n = 3: roll and pitch only (yaw is 0). n > 4:
/// per axis and sign a small LP `max s : Q u = ±s e_k, fmin ≤ f + u ≤ fmax` (Clarabel), and the
/// smaller of the two signs.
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
            let mut out = [0.0; 3];
            for (k, o) in out.iter_mut().enumerate() {
                let plus = authority_lp(cols, f, fmin, fmax, k, 1.0);
                let minus = authority_lp(cols, f, fmin, fmax, k, -1.0);
                *o = plus.min(minus);
            }
            out
        }
    }
}

/// `max s  s.t.  Q u − sign·s e_k = 0,  fmin − f ≤ u ≤ fmax − f,  s ≥ 0` with Clarabel.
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
