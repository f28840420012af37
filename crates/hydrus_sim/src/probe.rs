//! Validation probes: the box held on its pivot edge at a fixed angle by a feedback force at
//! its grasp point, so that the holding force and the ground reaction of the engine can be
//! read and compared with the statics of the pivot (paper eq. (7)–(8)).
//!
//! The holding force acts at the grasp point (`BoxParams::grasp_from_end` from the far end, at
//! mid-thickness). It has two parts in the pivot plane (world x–z): a fixed **radial** part
//! along the line from the pivot edge to the grasp point, which has no moment about the edge,
//! and a **tangential** part (perpendicular to that line, positive where it lifts the box) set
//! every physics step by a PID on the angle error. In equilibrium the tangential part is then
//! the one that balances gravity's moment about the edge, and the radial part decides how the
//! ground's reaction splits into normal force and friction.

use nalgebra::Vector3;

use hydrus_core::Progress;
use hydrus_core::control::Command;
use hydrus_core::error::{HydrusError, Result};

use crate::trajectory::Trajectory;
use crate::world::{BodyRef, Disturbance, SimWorld};

/// The controller signals a [`hold_box`] run records (as `ctrl_<name>` columns): the radial
/// and tangential holding force (N), the holding force in world x and z (N) and the angle
/// error θ* − θ (rad).
pub const HOLD_SIGNALS: [&str; 5] =
    ["hold_radial", "hold_tangential", "hold_force_x", "hold_force_z", "hold_angle_error"];

/// How [`hold_box`] holds the box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxHold {
    /// Box angle θ* to hold, rad, in [0, π) (architecture.md §3.5).
    pub angle: f64,
    /// Radial part of the holding force, N: along the line from the pivot edge to the grasp
    /// point, positive away from the edge.
    pub radial_force: f64,
    /// PID gains of the tangential part on the angle error θ* − θ: proportional (N/rad),
    /// integral (N/(rad·s)) and derivative (N·s/rad).
    pub gains: [f64; 3],
    /// Tangential force at the start, N: the integrator's initial state (a start near the
    /// equilibrium shortens the transient; the equilibrium itself does not depend on it).
    pub initial_tangential: f64,
}

impl BoxHold {
    /// Errors naming the field unless the angle is in [0, π) and every value is finite (gains
    /// ≥ 0).
    pub fn check(&self) -> Result<()> {
        if !(self.angle.is_finite() && (0.0..std::f64::consts::PI).contains(&self.angle)) {
            return Err(HydrusError::invalid("angle", self.angle, "must be in [0, π) rad"));
        }
        if !self.radial_force.is_finite() {
            return Err(HydrusError::invalid("radial_force", self.radial_force, "must be finite"));
        }
        if !self.initial_tangential.is_finite() {
            return Err(HydrusError::invalid(
                "initial_tangential",
                self.initial_tangential,
                "must be finite",
            ));
        }
        if let Some(g) = self.gains.iter().find(|g| !(g.is_finite() && **g >= 0.0)) {
            return Err(HydrusError::invalid("gains", *g, "must be finite and >= 0"));
        }
        Ok(())
    }
}

/// The box's planar angle θ (rad, from +x towards +z, valid past π/2) and its rate (rad/s).
fn planar_angle(world: &SimWorld) -> Option<(f64, f64)> {
    let b = world.box_state()?;
    let axis = b.orientation * Vector3::x();
    // θ turns the box by −θ about y_W, so θ̇ = −ω_y.
    Some((axis.z.atan2(axis.x), -b.angular_velocity.y))
}

/// Holds the box at `hold.angle` for `steps` physics steps (robot rotors off, joints held at
/// their current angles), recording every `record_every`-th step and the last one, with the
/// [`HOLD_SIGNALS`] as controller signals. The holding force is applied as scripted
/// disturbance on the box, replaced every step.
///
/// Errors on a world without a box, bad `hold` values or `record_every` = 0 (before anything
/// runs), and with [`HydrusError::Interrupted`] once `progress` is cancelled.
pub fn hold_box(
    world: &mut SimWorld,
    hold: &BoxHold,
    steps: usize,
    record_every: usize,
    progress: &Progress,
) -> Result<Trajectory> {
    hold.check()?;
    if record_every == 0 {
        return Err(HydrusError::invalid("record_every", 0, "must be >= 1"));
    }
    let Some(b) = world.box_params().cloned() else {
        return Err(HydrusError::invalid("box", "none", "the world has no box to hold"));
    };
    // The grasp point in the box frame (centre origin).
    let point = Vector3::new(b.length / 2.0 - b.grasp_from_end, 0.0, 0.0);
    let n = world.model().n_links();
    let (q, _) = world.joint_state();
    let cmd = Command::new(n, &q);
    let slot = world.disturbance_count();
    let load = |force: Vector3<f64>| Disturbance {
        body: BodyRef::Box,
        force,
        torque: Vector3::zeros(),
        point: Some(point),
        start: 0.0,
        end: f64::INFINITY,
    };
    world.add_disturbance(load(Vector3::zeros()))?;
    let run = hold_loop(world, hold, steps, record_every, progress, &cmd, &|w, f| {
        w.replace_disturbance(slot, load(f))
    });
    // The probe's load ends with the probe, also when it stopped early.
    world.replace_disturbance(slot, load(Vector3::zeros()))?;
    run
}

/// The stepping loop of [`hold_box`]; `apply` sets the holding force (world, N) for a step.
fn hold_loop(
    world: &mut SimWorld,
    hold: &BoxHold,
    steps: usize,
    record_every: usize,
    progress: &Progress,
    cmd: &Command,
    apply: &dyn Fn(&mut SimWorld, Vector3<f64>) -> Result<()>,
) -> Result<Trajectory> {
    let Some(b) = world.box_params().cloned() else {
        return Err(HydrusError::invalid("box", "none", "the world has no box to hold"));
    };
    let lever = Vector3::new(b.length - b.grasp_from_end, 0.0, b.height / 2.0);
    let n = world.model().n_links();
    let mut traj = Trajectory::new(n, true, steps / record_every + 1);
    traj.add_signal_columns(&HOLD_SIGNALS);
    progress.expect(steps as u64);
    let dt = world.params().dt;
    let [kp, ki, kd] = hold.gains;
    // The integrator holds ∫e dt; it starts where its term gives the initial tangential force.
    let mut integral = if ki > 0.0 { hold.initial_tangential / ki } else { 0.0 };
    let offset = if ki > 0.0 { 0.0 } else { hold.initial_tangential };
    for k in 0..steps {
        progress.check()?;
        let (theta, rate) = planar_angle(world).expect("the world has a box");
        let orientation = world.box_state().expect("the world has a box").orientation;
        let e_r = (orientation * lever).normalize();
        // The tangential direction in which a point on the lever moves as θ grows.
        let e_t = (-Vector3::y()).cross(&e_r);
        let error = hold.angle - theta;
        integral += error * dt;
        let tangential = offset + kp * error + ki * integral - kd * rate;
        let force = e_r * hold.radial_force + e_t * tangential;
        apply(world, force)?;
        world.step(cmd)?;
        if (k + 1) % record_every == 0 || k + 1 == steps {
            traj.record(world);
            traj.record_signals(&[hold.radial_force, tangential, force.x, force.z, error]);
        }
        progress.advance(1);
    }
    Ok(traj)
}
