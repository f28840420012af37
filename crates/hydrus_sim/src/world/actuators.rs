//! The actuators: rotors (first-order lag, saturation, ground effect, drag moment) and joint
//! servos (built-in PD or commanded torque), and the check of the command that drives them.

use rapier3d_f64::prelude::*;

use hydrus_core::control::{Command, JointMode};
use hydrus_core::error::{HydrusError, Result};

use super::World;
use crate::aero::{Jet, ground_effect_factor};
use crate::convert::to_n;
use crate::params::SimParams;

/// Rotors whose jets the downwash model sums: the first 16 (HYDRUS-type robots have far fewer).
const MAX_JETS: usize = 16;

/// State of the rotors between steps.
pub(super) struct RotorState {
    /// Per-step blend factor of the first-order lag.
    pub(super) alpha: f64,
    /// Lagged motor thrust before ground effect, N.
    pub(super) motor: Vec<f64>,
    /// Thrust after ground effect, N.
    pub(super) thrust: Vec<f64>,
    /// Ground-effect factor.
    pub(super) ground_factor: Vec<f64>,
    /// The rotors' jets of the last step (the first [`MAX_JETS`]), for the downwash.
    pub(super) jets: Vec<Jet>,
}

impl RotorState {
    /// `n` rotors at rest, with the lag of `params.rotor_time_constant` at `params.dt`.
    pub(super) fn new(n: usize, params: &SimParams) -> Self {
        let idle = Jet {
            origin: nalgebra::Vector3::zeros(),
            direction: -nalgebra::Vector3::z(),
            thrust: 0.0,
        };
        Self {
            alpha: if params.rotor_time_constant > 0.0 {
                1.0 - (-params.dt / params.rotor_time_constant).exp()
            } else {
                1.0
            },
            motor: vec![0.0; n],
            thrust: vec![0.0; n],
            ground_factor: vec![1.0; n],
            jets: vec![idle; n.min(MAX_JETS)],
        }
    }

    /// Sets the lagged motor thrust (N, one per rotor), e.g. to start spun up at hover; errors
    /// naming `field` unless there is one finite value ≥ 0 per rotor.
    pub(super) fn set_motor(&mut self, thrust: &[f64], field: &str) -> Result<()> {
        let n = self.motor.len();
        if thrust.len() != n || !thrust.iter().all(|f| f.is_finite() && *f >= 0.0) {
            return Err(HydrusError::invalid(
                field,
                format!("{thrust:?}"),
                format!("expected {n} finite values >= 0"),
            ));
        }
        self.motor.copy_from_slice(thrust);
        Ok(())
    }
}

impl World {
    /// Rotors stage of robot `r`: first-order lag, saturation, ground effect; thrust along the
    /// link z axis at the rotor, drag moment c_i F_i about it. A non-positive command disarms
    /// the rotor: its thrust decays to zero through the same lag instead of saturating at
    /// `thrust_min`.
    pub(super) fn drive_rotors(&mut self, r: usize, cmd: &Command) {
        let p = &self.params;
        let rig = &mut self.robots[r];
        let rp = rig.model.params();
        let t = self.step as f64 * p.dt;
        for i in 0..rig.links.len() {
            rig.thrust_cmd[i] = cmd.thrust[i];
            let armed = cmd.thrust[i] > 0.0;
            let alpha = match rig.faults.motor_lag(t, i) {
                Some(tau) if tau > 0.0 => 1.0 - (-p.dt / tau).exp(),
                Some(_) => 1.0,
                None => rig.rotors.alpha,
            };
            let m = &mut rig.rotors.motor[i];
            *m += alpha * (cmd.thrust[i].max(0.0) - *m);
            let healthy = if armed { m.clamp(rp.thrust_min, rp.thrust_max) } else { m.max(0.0) };
            // A weak rotor gives a fraction of it, a stuck one its own thrust.
            let (k, stuck) = rig.faults.rotor(t, i);
            let motor = stuck.unwrap_or(healthy * k);
            let rb = &self.physics.bodies[rig.links[i]];
            let axis = *rb.rotation() * Vector::Z;
            let at = *rb.position() * Vector::from(rp.links[i].rotor);
            let factor = if p.ground_effect {
                ground_effect_factor(at.z, rp.rotor_radius, p.ground_effect_min_height)
            } else {
                1.0
            };
            let thrust = motor * factor;
            rig.rotors.thrust[i] = thrust;
            rig.rotors.ground_factor[i] = factor;
            if let Some(jet) = rig.rotors.jets.get_mut(i) {
                *jet = Jet { origin: to_n(at), direction: -to_n(axis), thrust };
            }
            let drag = rig.model.rotor_drag(i) * motor;
            let rb = &mut self.physics.bodies[rig.links[i]];
            rb.add_force_at_point(axis * thrust, at, true);
            rb.add_torque(axis * drag, true);
        }
    }

    /// Servos stage of robot `r`: the joint torque (PD on the target or the commanded torque,
    /// clamped to the effort limit) on the child link about the parent's z, its reaction on
    /// the parent.
    pub(super) fn drive_servos(&mut self, r: usize, cmd: &Command) {
        let p = &self.params;
        let rig = &mut self.robots[r];
        let effort = rig.model.params().joint_effort;
        let t = self.step as f64 * p.dt;
        for j in 0..rig.joints.len() {
            let (q, qd) = rig.joint_truth[j];
            let (stall, k) = rig.faults.servo(t, j, q);
            let tau = match (stall, cmd.joint_mode) {
                // A stalled servo holds its angle whatever it is told.
                (Some(q0), _) => p.servo_kp * (q0 - q) - p.servo_kd * qd,
                (None, JointMode::Position) => {
                    k * (p.servo_kp * (cmd.joint_target[j] - q) - p.servo_kd * qd)
                }
                (None, JointMode::Torque) => cmd.joint_torque[j],
            }
            .clamp(-effort, effort);
            rig.joint_torque[j] = tau;
            let axis = *self.physics.bodies[rig.links[j]].rotation() * Vector::Z;
            self.physics.bodies[rig.links[j]].add_torque(-axis * tau, true);
            self.physics.bodies[rig.links[j + 1]].add_torque(axis * tau, true);
        }
    }

    /// Sets robot `r`'s rotors' lagged thrust state (N, one per rotor), e.g. to start a robot
    /// in the air already spun up at hover.
    ///
    /// # Errors
    /// [`HydrusError::InvalidParams`] naming `rotor_state` (`robots[r].rotor_state` in a world
    /// of several robots) for a bad index, a wrong length or a negative or non-finite thrust.
    pub fn set_rotor_state(&mut self, r: usize, thrust: &[f64]) -> Result<()> {
        let k = self.robots.len();
        let field = if k > 1 { format!("robots[{r}].rotor_state") } else { "rotor_state".into() };
        let Some(rig) = self.robots.get_mut(r) else {
            return Err(HydrusError::invalid("robot", r, format!("expected < {k}")));
        };
        rig.rotors.set_motor(thrust, &field)
    }
}

/// Errors unless `cmd` has `n` finite thrusts and `n − 1` finite joint values for its mode.
pub(super) fn check_command(cmd: &Command, n: usize) -> Result<()> {
    if cmd.thrust.len() != n {
        return Err(HydrusError::invalid(
            "thrust",
            format!("{} values", cmd.thrust.len()),
            format!("expected {n}"),
        ));
    }
    let (target, torque) = (&cmd.joint_target, &cmd.joint_torque);
    match cmd.joint_mode {
        JointMode::Position if target.len() != n - 1 => {
            return Err(HydrusError::invalid(
                "joint_target",
                format!("{} values", target.len()),
                format!("expected {}", n - 1),
            ));
        }
        JointMode::Torque if torque.len() != n - 1 => {
            return Err(HydrusError::invalid(
                "joint_torque",
                format!("{} values", torque.len()),
                format!("expected {}", n - 1),
            ));
        }
        _ => {}
    }
    let values = cmd.thrust.iter().chain(match cmd.joint_mode {
        JointMode::Position => target.iter(),
        JointMode::Torque => torque.iter(),
    });
    for v in values {
        if !v.is_finite() {
            return Err(HydrusError::invalid("command", v, "must be finite"));
        }
    }
    Ok(())
}
