//! Grasp geometry: the region the box sweeps in the robot plane over the pivot, planar
//! distances, and the contact constraint D = 0 solved for the dependent joint.

use nalgebra::Vector2;

use crate::error::{HydrusError, Result};
use crate::model::RobotModel;
use crate::params::{BoxParams, Params};

/// The region the box occupies in the robot's link plane over the whole pivot, θ ∈ [0°, 90°].
///
/// Grasp-frame coordinates in the link plane: origin at the grasp point (the midpoint of the two
/// sphere centres), x' along the box axis, positive towards the far end (the robot's side), y'
/// along the line between the spheres. The robot stays level and follows the grasp point, so in
/// this frame the box turns by θ about the grasp axis (the y' axis). The link plane lies
/// `link_height` above the grasp point (`-end_effector.height`: 0.06 m by default, inside the
/// paper's 0.26 m thick box). A box point at (u, v) from the grasp point (u along the axis
/// towards the far end, `u ∈ [-(L - g), g]` with g = `grasp_from_end`; v across the thickness,
/// `|v| ≤ h/2`) is at `x' = u cosθ - v sinθ`, `z' = u sinθ + v cosθ`. The box's cross-section at
/// `z' = link_height` is an interval of x' for each θ; the strip spans the hull of their union:
/// `x' ∈ [x_near, x_far]`, `|y'| ≤ w/2`.
///
/// For the paper's box and the default arm height, `x_far = g = 0.05 m` (reached lying flat: the
/// section's far end moves towards the grasp axis as the box turns up, because the link plane
/// lies above the grasp point by more than g; at 90° the plane passes above the box) and
/// `x_near ≈ -(L - g) - 0.006 m = -1.036 m` (the top edge near the pivot swings out a little at
/// small θ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxStrip {
    /// Near end of the strip (towards the pivot edge), m; negative.
    pub x_near: f64,
    /// Far end of the strip (the robot's side), m.
    pub x_far: f64,
    /// Half the box width, m.
    pub half_width: f64,
    /// Height of the link plane above the grasp point, m.
    pub link_height: f64,
    /// Box angle at which `x_far` is reached, rad.
    pub theta_far: f64,
}

/// The box's section interval `[lo, hi]` of x' at height `d` above the grasp axis at angle θ.
fn section(b: &BoxParams, d: f64, theta: f64) -> Option<(f64, f64)> {
    let (s, c) = theta.sin_cos();
    let (u0, u1) = (-(b.length - b.grasp_from_end), b.grasp_from_end);
    let (v0, v1) = (-b.height / 2.0, b.height / 2.0);
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    // u = x' c + d s must lie in [u0, u1]; v = -x' s + d c in [v0, v1].
    if c > 1e-12 {
        lo = lo.max((u0 - d * s) / c);
        hi = hi.min((u1 - d * s) / c);
    } else if !(u0..=u1).contains(&(d * s)) {
        return None;
    }
    if s > 1e-12 {
        lo = lo.max((d * c - v1) / s);
        hi = hi.min((d * c - v0) / s);
    } else if !(v0..=v1).contains(&(d * c)) {
        return None;
    }
    (lo <= hi).then_some((lo, hi))
}

/// Golden-section refinement of `f` (larger is better) on `[a, b]`; returns (argmax, max).
fn golden_max(f: &dyn Fn(f64) -> f64, mut a: f64, mut b: f64) -> (f64, f64) {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let mut x1 = b - r * (b - a);
    let mut x2 = a + r * (b - a);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..80 {
        if f1 < f2 {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + r * (b - a);
            f2 = f(x2);
        } else {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - r * (b - a);
            f1 = f(x1);
        }
    }
    if f1 > f2 { (x1, f1) } else { (x2, f2) }
}

/// The strip the box sweeps in the link plane (see [`BoxStrip`]); `None` if the link plane never
/// cuts the box during the pivot (links far above or below it: no box collision is possible).
///
/// The section's ends are sampled every 0.005° over [0°, 90°] and the extreme refined by
/// golden-section search around the best sample, so both ends are exact to ~1e-12 m.
pub fn box_strip(b: &BoxParams, link_height: f64) -> Result<Option<BoxStrip>> {
    b.validate()?;
    if !link_height.is_finite() {
        return Err(HydrusError::invalid("link_height", link_height, "must be finite"));
    }
    const SAMPLES: usize = 18_000;
    let step = std::f64::consts::FRAC_PI_2 / SAMPLES as f64;
    let theta = |k: usize| (k as f64 * step).min(std::f64::consts::FRAC_PI_2);
    let hi = |t: f64| section(b, link_height, t).map_or(f64::NEG_INFINITY, |s| s.1);
    let neg_lo = |t: f64| section(b, link_height, t).map_or(f64::NEG_INFINITY, |s| -s.0);
    let best = |f: &dyn Fn(f64) -> f64| {
        let k = (0..=SAMPLES)
            .max_by(|&i, &j| f(theta(i)).total_cmp(&f(theta(j))))
            .expect("non-empty range");
        let (a, bb) = (theta(k.saturating_sub(1)), theta((k + 1).min(SAMPLES)));
        let sampled = (theta(k), f(theta(k)));
        let refined = golden_max(f, a, bb);
        if refined.1 > sampled.1 { refined } else { sampled }
    };
    let (theta_far, x_far) = best(&hi);
    if !x_far.is_finite() {
        return Ok(None);
    }
    let (_, neg_near) = best(&neg_lo);
    Ok(Some(BoxStrip {
        x_near: -neg_near,
        x_far,
        half_width: b.width / 2.0,
        link_height,
        theta_far,
    }))
}

/// The box's footprint in the link plane lying flat (θ = 0 only, no sweep): the strip a lift
/// needs to keep clear, in the same grasp frame as [`box_strip`]; `None` when the link plane
/// passes above or below the box.
pub fn box_footprint(b: &BoxParams, link_height: f64) -> Result<Option<BoxStrip>> {
    b.validate()?;
    if !link_height.is_finite() {
        return Err(HydrusError::invalid("link_height", link_height, "must be finite"));
    }
    Ok(section(b, link_height, 0.0).map(|(x_near, x_far)| BoxStrip {
        x_near,
        x_far,
        half_width: b.width / 2.0,
        link_height,
        theta_far: 0.0,
    }))
}

impl BoxStrip {
    /// Distance from point `p` (grasp frame) to the strip, m (0 inside).
    pub fn point_distance(&self, p: Vector2<f64>) -> f64 {
        let dx = (self.x_near - p.x).max(p.x - self.x_far).max(0.0);
        let dy = (p.y.abs() - self.half_width).max(0.0);
        dx.hypot(dy)
    }

    /// Whether segment `a`–`b` (grasp frame) crosses the strip (Liang–Barsky clipping).
    pub fn segment_crosses(&self, a: Vector2<f64>, b: Vector2<f64>) -> bool {
        let d = b - a;
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let bounds = [
            (-d.x, a.x - self.x_near),
            (d.x, self.x_far - a.x),
            (-d.y, a.y + self.half_width),
            (d.y, self.half_width - a.y),
        ];
        for (p, q) in bounds {
            if p == 0.0 {
                if q < 0.0 {
                    return false;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
                if t0 > t1 {
                    return false;
                }
            }
        }
        true
    }

    /// Distance from segment `a`–`b` (grasp frame) to the strip, m (0 if they intersect).
    ///
    /// Both are convex: if they do not intersect, the closest pair has an endpoint of the
    /// segment or a corner of the strip.
    pub fn segment_distance(&self, a: Vector2<f64>, b: Vector2<f64>) -> f64 {
        if self.segment_crosses(a, b) {
            return 0.0;
        }
        let corners = [
            Vector2::new(self.x_near, -self.half_width),
            Vector2::new(self.x_near, self.half_width),
            Vector2::new(self.x_far, -self.half_width),
            Vector2::new(self.x_far, self.half_width),
        ];
        corners
            .iter()
            .map(|c| point_segment_distance(*c, a, b))
            .fold(self.point_distance(a).min(self.point_distance(b)), f64::min)
    }
}

/// Distance from `p` to segment `a`–`b`, m.
pub fn point_segment_distance(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    let d = b - a;
    let len2 = d.norm_squared();
    let t = if len2 > 0.0 { ((p - a).dot(&d) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (a + d * t - p).norm()
}

/// Planar sphere centres (head, tail) in the root frame at `q` (allocation-free; `q` unchecked).
pub fn sphere_centres(model: &RobotModel, q: &[f64]) -> Option<[Vector2<f64>; 2]> {
    let local = model.ee_local()?;
    let l = model.params().link_length;
    let mut o = Vector2::zeros();
    let mut yaw = 0.0f64;
    for qi in q {
        o += Vector2::new(yaw.cos(), yaw.sin()) * l;
        yaw += qi;
    }
    let (s, c) = yaw.sin_cos();
    let t = Vector2::new(c * local[1].x - s * local[1].y, s * local[1].x + c * local[1].y);
    Some([Vector2::new(local[0].x, local[0].y), o + t])
}

/// Sphere-centre distance at `q`, m.
pub fn separation(model: &RobotModel, q: &[f64]) -> f64 {
    sphere_centres(model, q).map_or(f64::NAN, |p| (p[0] - p[1]).norm())
}

/// The sphere centres relative to joint `dep`, both in link `dep`'s frame at `q[dep] = 0`:
/// `(P, T)` with `D(q_dep) = |P − R(q_dep) T|` (the distal half turns rigidly about the joint).
pub fn dependent_arms(
    model: &RobotModel,
    q: &[f64],
    dep: usize,
) -> Option<(Vector2<f64>, Vector2<f64>)> {
    let local = model.ee_local()?;
    let l = model.params().link_length;
    let rot = |yaw: f64, v: Vector2<f64>| {
        let (s, c) = yaw.sin_cos();
        Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
    };
    // Proximal: links 0..=dep with joints 0..dep; joint `dep` sits at the end of link `dep`.
    let mut o = Vector2::zeros();
    let mut yaw = 0.0f64;
    for &qi in &q[..dep] {
        o += Vector2::new(yaw.cos(), yaw.sin()) * l;
        yaw += qi;
    }
    let joint = o + Vector2::new(yaw.cos(), yaw.sin()) * l;
    let p = rot(-yaw, Vector2::new(local[0].x, local[0].y) - joint);
    // Distal: from the joint in link dep + 1's frame (yaw 0 at the joint).
    let mut od = Vector2::zeros();
    let mut yd = 0.0f64;
    for &qi in &q[dep + 1..] {
        od += Vector2::new(yd.cos(), yd.sin()) * l;
        yd += qi;
    }
    Some((p, od + rot(yd, Vector2::new(local[1].x, local[1].y))))
}

/// Solutions of `separation(q) = target` for the single joint `dep` (the other joints of `q`
/// fixed; `q[dep]` is ignored), in closed form, wrapped to (−π, π] and sorted.
///
/// With `(P, T)` from [`dependent_arms`], `D² = |P|² + |T|² − 2|P||T| cos(q + φ_T − φ_P)`:
/// none, one or two roots. Returns how many were written to `out`.
pub fn solve_single_joint(
    model: &RobotModel,
    q: &[f64],
    dep: usize,
    target: f64,
    out: &mut [f64; 2],
) -> usize {
    let Some((p, t)) = dependent_arms(model, q, dep) else { return 0 };
    let (np, nt) = (p.norm(), t.norm());
    if np < 1e-12 || nt < 1e-12 {
        return 0;
    }
    let kappa = (np * np + nt * nt - target * target) / (2.0 * np * nt);
    if kappa.abs() > 1.0 + 1e-12 {
        return 0;
    }
    let phase = p.y.atan2(p.x) - t.y.atan2(t.x);
    let a = kappa.clamp(-1.0, 1.0).acos();
    let wrap = |x: f64| {
        let y = (x + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU);
        if y == 0.0 { std::f64::consts::PI } else { y - std::f64::consts::PI }
    };
    out[0] = wrap(phase + a);
    if a < 1e-12 {
        return 1;
    }
    out[1] = wrap(phase - a);
    if out[1] < out[0] {
        out.swap(0, 1);
    }
    2
}

/// All roots in `[lo, hi]` of a continuous `f`: sign changes (and exact zeros) on `n_sub`
/// equal sub-intervals, each bisected until its bracket is below 1e-13 (in the argument).
/// Roots closer together than one sub-interval (or touching zeros without a sign change) can
/// be missed. Returns how many were written to `out` (at most `out.len()`).
pub fn roots_bisect(
    f: &dyn Fn(f64) -> f64,
    lo: f64,
    hi: f64,
    n_sub: usize,
    out: &mut [f64],
) -> usize {
    let mut count = 0;
    let x = |k: usize| if k == n_sub { hi } else { lo + (hi - lo) * k as f64 / n_sub as f64 };
    let mut fa = f(lo);
    if fa == 0.0 && count < out.len() {
        out[count] = lo;
        count += 1;
    }
    for k in 0..n_sub {
        let (mut a, mut b) = (x(k), x(k + 1));
        let fb = f(b);
        if fb == 0.0 {
            if count < out.len() {
                out[count] = b;
                count += 1;
            }
        } else if fa != 0.0 && (fa < 0.0) != (fb < 0.0) {
            let mut fa_loc = fa;
            while b - a > 1e-13 {
                let m = 0.5 * (a + b);
                let fm = f(m);
                if fm == 0.0 {
                    a = m;
                    b = m;
                    break;
                }
                if (fm < 0.0) == (fa_loc < 0.0) {
                    a = m;
                    fa_loc = fm;
                } else {
                    b = m;
                }
            }
            if count < out.len() {
                out[count] = 0.5 * (a + b);
                count += 1;
            }
        }
        fa = fb;
    }
    count
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::RobotParams;
    use approx::assert_abs_diff_eq;

    #[test]
    fn strip_of_the_paper_box_ends_at_the_far_end() {
        let b = BoxParams::paper();
        let s = box_strip(&b, 0.06).unwrap().unwrap();
        assert_abs_diff_eq!(s.x_far, b.grasp_from_end, epsilon = 1e-12);
        assert_abs_diff_eq!(s.theta_far, 0.0, epsilon = 1e-9);
        assert!(s.x_near <= -(b.length - b.grasp_from_end));
        assert!(s.x_near > -(b.length - b.grasp_from_end) - 0.01, "{}", s.x_near);
    }

    #[test]
    fn strip_at_grasp_height_reaches_the_corner_radius() {
        // With the link plane through the grasp axis the far top corner sweeps a circle of
        // radius sqrt(g² + (h/2)²) and crosses the plane at that distance.
        let b = BoxParams::paper();
        let s = box_strip(&b, 0.0).unwrap().unwrap();
        let r = b.grasp_from_end.hypot(b.height / 2.0);
        assert_abs_diff_eq!(s.x_far, r, epsilon = 1e-9);
        assert_abs_diff_eq!(s.theta_far.tan(), b.height / 2.0 / b.grasp_from_end, epsilon = 1e-6);
        // A plane far above the box never cuts it.
        assert!(box_strip(&b, 5.0).unwrap().is_none());
    }

    #[test]
    fn segment_distance_matches_dense_sampling() {
        let s = BoxStrip {
            x_near: -1.0,
            x_far: 0.05,
            half_width: 0.13,
            link_height: 0.06,
            theta_far: 0.0,
        };
        let segs = [
            ((0.2, 0.3), (0.4, -0.5)),
            ((0.1, 0.2), (0.1, 0.5)),
            ((-0.5, 0.3), (0.3, 0.14)),
            ((0.0, 0.0), (0.3, 0.0)),
            ((0.07, 0.2), (0.07, 0.2)),
        ];
        for ((ax, ay), (bx, by)) in segs {
            let (a, b) = (Vector2::new(ax, ay), Vector2::new(bx, by));
            let sampled = (0..=20_000)
                .map(|k| s.point_distance(a + (b - a) * (k as f64 / 20_000.0)))
                .fold(f64::INFINITY, f64::min);
            assert_abs_diff_eq!(s.segment_distance(a, b), sampled, epsilon = 1e-4);
        }
    }

    #[test]
    fn closed_form_contact_agrees_with_bisection() {
        let model = RobotModel::new(RobotParams::default()).unwrap();
        let target = 0.32;
        for (q0, q2) in [(1.35, 1.35), (1.2, 1.5), (-1.4, -1.3), (0.3, 0.9)] {
            let mut out = [0.0; 2];
            let n = solve_single_joint(&model, &[q0, 0.0, q2], 1, target, &mut out);
            let f = |b: f64| separation(&model, &[q0, b, q2]) - target;
            let mut bis = [0.0; 4];
            let m = roots_bisect(&f, -std::f64::consts::PI, std::f64::consts::PI, 720, &mut bis);
            assert_eq!(n, m, "({q0}, {q2})");
            for k in 0..n {
                assert_abs_diff_eq!(out[k], bis[k], epsilon = 1e-9);
                assert_abs_diff_eq!(f(out[k]), 0.0, epsilon = 1e-12);
            }
        }
    }
}
