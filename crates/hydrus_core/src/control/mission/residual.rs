//! The residual: an external correction of the mission's set point while it carries the box
//! (a learned policy's action), and its checks.

use nalgebra::Vector3;

use super::phases::Phase;
use crate::control::reference::Setpoint;
use crate::error::{HydrusError, Result};

/// An external correction of the mission's set point while it carries the box (take-off, hover,
/// pivot), e.g. a learned policy's action; the default (all zero, no override) leaves the
/// mission exactly as it is. Ground, release, retreat and abort are never changed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Residual {
    /// Offset of the CoG position set point (the admittance's `p_d`) in world x and z, m.
    pub position: [f64; 2],
    /// Offset of the planned force on the box `f_R` in world x and z, N (the force target on
    /// the robot, `f_d = −f_R`, moves by minus this, half on each end effector).
    pub force: [f64; 2],
    /// Replaces the set point's CoG position (world, m), yaw (rad) and joint targets (rad, n − 1)
    /// with zero velocity; the offsets above then act on it.
    pub setpoint: Option<(Vector3<f64>, f64, Vec<f64>)>,
}

impl Residual {
    /// `sp` corrected in `phase` (the phase the update started in).
    pub(super) fn apply(&self, phase: Phase, mut sp: Setpoint) -> Setpoint {
        if *self == Self::default() || !phase.carries_box() {
            return sp;
        }
        if let Some((p, yaw, q)) = &self.setpoint
            && q.len() == sp.joints.len()
        {
            sp.position = *p;
            sp.velocity = Vector3::zeros();
            sp.yaw = *yaw;
            sp.joints.copy_from_slice(q);
        }
        sp.position.x += self.position[0];
        sp.position.z += self.position[1];
        for f in &mut sp.ee_force {
            f.x -= self.force[0] / 2.0;
            f.z -= self.force[1] / 2.0;
        }
        sp
    }

    /// Errors naming the field unless every value is finite and the joint targets (when set)
    /// are `n_joints`.
    pub(super) fn check(&self, n_joints: usize) -> Result<()> {
        let (p, yaw, q) = match &self.setpoint {
            Some((p, yaw, q)) => (p.as_slice(), *yaw, q.as_slice()),
            None => (&[][..], 0.0, &[][..]),
        };
        if q.len() != n_joints && self.setpoint.is_some() {
            return Err(HydrusError::invalid(
                "residual.joints",
                format!("{} values", q.len()),
                format!("expected {n_joints} joint targets"),
            ));
        }
        let fields = [
            ("residual.position", &self.position[..]),
            ("residual.force", &self.force[..]),
            ("residual.setpoint_position", p),
            ("residual.yaw", &[yaw][..]),
            ("residual.joints", q),
        ];
        for (name, v) in fields {
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(HydrusError::invalid(name, x, "must be finite"));
            }
        }
        Ok(())
    }
}
