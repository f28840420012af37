//! Grasp placement: the root pose that puts the two end-effector spheres on the box's side faces
//! at the grasp point.
//!
//! With the sphere centres `p_h`, `p_t` (head, tail) and the CoG `c` in the root frame, the
//! root yaw ψ turns the sphere line `e = (p_h − p_t)/|p_h − p_t|` onto world +y,
//! `ψ = π/2 − atan2(e_y, e_x)`, and is turned by π more when the CoG would then lie on the −x side
//! of the sphere midpoint `m = (p_h + p_t)/2` (`(R_z(ψ)(c − m))_x < 0`): the robot's body stays
//! beyond the far end of the box, on the side away from the pivot edge. The robot is level and
//! the root position puts `m` at the grasp point
//!
//! ```text
//! p_R(θ) = (a cosθ − b sinθ, 0, a sinθ + b cosθ),   a = L − grasp_from_end,  b = h/2
//! ```
//!
//! (mid-thickness, `grasp_from_end` from the far end, the box pivoting about the world origin):
//! `x_root = p_R(θ) − R_z(ψ) m`.

use nalgebra::{UnitQuaternion, Vector3};

use crate::error::{HydrusError, Result};
use crate::model::{Configuration, RobotModel};
use crate::params::BoxParams;
use crate::planning::force_plan::box_points;

/// The yaw rule on an evaluated configuration: (ψ, rad; sphere midpoint m, root frame, m).
fn yaw_and_midpoint(c: &Configuration) -> Result<(f64, Vector3<f64>)> {
    let [head, tail] = c.ee_positions.ok_or_else(|| {
        HydrusError::invalid("robot.end_effector", "None", "grasping needs end effectors")
    })?;
    let mid = (head + tail) / 2.0;
    let d = head - tail;
    let e = d / d.norm();
    let mut yaw = std::f64::consts::FRAC_PI_2 - e.y.atan2(e.x);
    let arm = c.cog - mid;
    if yaw.cos() * arm.x - yaw.sin() * arm.y < 0.0 {
        yaw += std::f64::consts::PI;
    }
    Ok((yaw, mid))
}

/// Root yaw, rad, that puts the line between the two sphere centres along world y with the
/// robot's CoG on the +x side of the sphere midpoint (see the module documentation).
///
/// Errors: [`HydrusError::InvalidParams`] naming `robot.end_effector` when the robot has no end
/// effectors, or those of [`RobotModel::at`] for a bad `q` (rad, n − 1).
pub fn grasp_yaw(model: &RobotModel, q: &[f64]) -> Result<f64> {
    let c = model.at(q, Vector3::zeros(), Vector3::zeros())?;
    Ok(yaw_and_midpoint(&c)?.0)
}

/// Root (link 1) pose that puts the two end-effector spheres on the box's side faces at the
/// grasp point p_R(θ) for joint angles `q` (rad, n − 1) and box angle `theta` (rad): position
/// in the world frame, m, and orientation (a yaw, [`grasp_yaw`]; the robot is level).
///
/// Errors: [`HydrusError::InvalidParams`] naming `robot.end_effector` when the robot has no end
/// effectors, or those of [`RobotModel::at`] for a bad `q`.
pub fn grasp_placement(
    model: &RobotModel,
    q: &[f64],
    b: &BoxParams,
    theta: f64,
) -> Result<(Vector3<f64>, UnitQuaternion<f64>)> {
    let ([gx, gz], _) = box_points(b, b.grasp_from_end, theta);
    grasp_pose_at(model, q, Vector3::new(gx, 0.0, gz), BodySide::PlusX)
}

/// Which side of its grasp point a grasping robot's body (its CoG) is on, along world x.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodySide {
    /// +x: beyond the box's far end, away from the pivot edge (the paper's grasp).
    PlusX,
    /// −x: towards the pivot edge (over the box, or beyond its near end).
    MinusX,
}

/// Root (link 1) pose, level, that puts the sphere midpoint at `point` (world, m) with the line
/// between the spheres along world y and the robot's CoG on `side` of it: the rule of
/// [`grasp_placement`] at any point, turned by π for [`BodySide::MinusX`].
///
/// Errors: those of [`grasp_placement`].
pub fn grasp_pose_at(
    model: &RobotModel,
    q: &[f64],
    point: Vector3<f64>,
    side: BodySide,
) -> Result<(Vector3<f64>, UnitQuaternion<f64>)> {
    let c = model.at(q, Vector3::zeros(), Vector3::zeros())?;
    let (mut yaw, mid) = yaw_and_midpoint(&c)?;
    if side == BodySide::MinusX {
        yaw += std::f64::consts::PI;
    }
    let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
    Ok((point - rot * mid, rot))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::RobotParams;

    #[test]
    fn spheres_land_on_the_grasp_point_along_y_with_the_cog_beyond() {
        let model = RobotModel::new(RobotParams::default()).unwrap();
        let b = BoxParams::paper();
        let (mut turned, mut kept) = (0, 0);
        for q in [[1.2, 1.5, 1.2], [-1.2, -1.5, -1.2], [1.4, 1.6, 1.4], [0.9, 1.7, 1.3]] {
            let c = model.at(&q, Vector3::zeros(), Vector3::zeros()).unwrap();
            let [head, tail] = c.ee_positions.unwrap();
            let sep = (head - tail).norm();
            for theta in [0.0, 0.4, std::f64::consts::FRAC_PI_2] {
                let (pos, rot) = grasp_placement(&model, &q, &b, theta).unwrap();
                // p_R(θ): mid-thickness, grasp_from_end from the far end.
                let (a, h) = (b.length - b.grasp_from_end, b.height / 2.0);
                let p_r = Vector3::new(
                    a * theta.cos() - h * theta.sin(),
                    0.0,
                    a * theta.sin() + h * theta.cos(),
                );
                let (wh, wt) = (pos + rot * head, pos + rot * tail);
                let mid = (wh + wt) / 2.0;
                assert!((mid - p_r).norm() <= 1e-12, "q={q:?} θ={theta}: {mid} vs {p_r}");
                // The two centres at p_R ± (sep/2) ŷ: the sphere line along world y.
                let half = Vector3::new(0.0, sep / 2.0, 0.0);
                let along = (wh - p_r - half).norm().min((wh - p_r + half).norm());
                assert!(along <= 1e-12, "q={q:?}: head at {wh}, grasp {p_r}");
                assert!((wh + wt - 2.0 * p_r).norm() <= 1e-12);
                // Level: the root's z axis is world z (a pure yaw).
                assert!((rot * Vector3::z() - Vector3::z()).norm() <= 1e-15, "{rot:?}");
                // The CoG on the +x side of the sphere midpoint, off the sphere line.
                let cog = pos + rot * c.cog;
                assert!(cog.x > mid.x + 1e-3, "q={q:?} θ={theta}: CoG x {} vs {}", cog.x, mid.x);
                let yaw = grasp_yaw(&model, &q).unwrap();
                assert!(
                    rot.angle_to(&UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)) < 1e-15
                );
            }
            // Which branch of the rule: π/2 − atan2(e) as is, or turned by π.
            let e = (head - tail) / sep;
            let raw = std::f64::consts::FRAC_PI_2 - e.y.atan2(e.x);
            let yaw = grasp_yaw(&model, &q).unwrap();
            if (yaw - raw).abs() < 1e-15 {
                kept += 1;
            } else {
                assert!((yaw - raw - std::f64::consts::PI).abs() < 1e-15, "{yaw} vs {raw}");
                turned += 1;
            }
        }
        assert!(
            turned > 0 && kept > 0,
            "both branches of the yaw rule: {turned} turned, {kept} kept"
        );
    }

    #[test]
    fn no_end_effectors_is_an_error_naming_them() {
        let model = RobotModel::new(RobotParams::hydrus(4, false).unwrap()).unwrap();
        let q = [1.2, 1.5, 1.2];
        let e = grasp_placement(&model, &q, &BoxParams::paper(), 0.0).unwrap_err();
        assert!(
            matches!(e, HydrusError::InvalidParams { ref field, .. } if field == "robot.end_effector"),
            "{e}"
        );
        let e = grasp_yaw(&model, &q).unwrap_err().to_string();
        assert!(e.contains("robot.end_effector"), "{e}");
    }

    #[test]
    fn the_minus_x_side_turns_the_body_to_the_other_side_of_the_same_point() {
        let model = RobotModel::new(RobotParams::default()).unwrap();
        let q = [-1.47, -1.19, -1.47];
        let c = model.at(&q, Vector3::zeros(), Vector3::zeros()).unwrap();
        let [head, tail] = c.ee_positions.unwrap();
        let point = Vector3::new(0.9, 0.3, 0.24);
        for side in [BodySide::PlusX, BodySide::MinusX] {
            let (pos, rot) = grasp_pose_at(&model, &q, point, side).unwrap();
            let mid = pos + rot * ((head + tail) / 2.0);
            assert!((mid - point).norm() < 1e-12, "{side:?}: midpoint {mid}");
            let line = rot * (head - tail);
            assert!(line.x.abs() < 1e-12 && line.z.abs() < 1e-12, "{side:?}: {line}");
            let cog = pos + rot * c.cog;
            let towards = if side == BodySide::PlusX { 1.0 } else { -1.0 };
            assert!((cog.x - point.x) * towards > 0.1, "{side:?}: CoG x {} vs {}", cog.x, point.x);
            assert!((rot * Vector3::z() - Vector3::z()).norm() < 1e-15, "level");
        }
        // The +x side at the paper's grasp point is grasp_placement's pose.
        let b = BoxParams::paper();
        let g = Vector3::new(b.length - b.grasp_from_end, 0.0, b.height / 2.0);
        assert_eq!(
            grasp_pose_at(&model, &q, g, BodySide::PlusX).unwrap(),
            grasp_placement(&model, &q, &b, 0.0).unwrap()
        );
    }
}
