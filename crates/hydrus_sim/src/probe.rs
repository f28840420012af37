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
use hydrus_core::control::{Command, Controller, Sensors};
use hydrus_core::error::{HydrusError, Result};

use crate::run::{Runner, TickHook};
use crate::trajectory::Trajectory;
use crate::world::{BodyRef, Load, SimWorld, World};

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
fn planar_angle(world: &World) -> Option<(f64, f64)> {
    let b = world.box_state()?;
    let axis = b.orientation * Vector3::x();
    // θ turns the box by −θ about y_W, so θ̇ = −ω_y.
    Some((axis.z.atan2(axis.x), -b.angular_velocity.y))
}

/// Holds the box at `hold.angle` for `steps` physics steps (robot rotors off, joints held at
/// their current angles), recording every `record_every`-th step and the last one, with the
/// [`HOLD_SIGNALS`] as controller signals. The holding force is the world's load on the box,
/// set before every step by the run loop's hook and cleared when the probe ends.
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
    let Some(b) = world.box_params().cloned() else {
        return Err(HydrusError::invalid("box", "none", "the world has no box to hold"));
    };
    let probe = Probe { steps, ticks: 0, signals: [0.0; HOLD_SIGNALS.len()] };
    let rows = steps / record_every.max(1) + 1;
    let mut runner = Runner::new(world, vec![probe], Some(record_every), rows)?;
    let [_, ki, _] = hold.gains;
    let mut pid = HoldForce {
        hold: *hold,
        // The grasp point in the box frame (centre origin), and from the pivot edge.
        point: Vector3::new(b.length / 2.0 - b.grasp_from_end, 0.0, 0.0),
        lever: Vector3::new(b.length - b.grasp_from_end, 0.0, b.height / 2.0),
        // The integrator holds ∫e dt; it starts where its term gives the initial tangential
        // force.
        integral: if ki > 0.0 { hold.initial_tangential / ki } else { 0.0 },
        offset: if ki > 0.0 { 0.0 } else { hold.initial_tangential },
    };
    progress.expect(steps as u64);
    let run = runner.advance(world, steps, progress, &mut pid);
    // The probe's load ends with the probe, also when it stopped early.
    world.set_load(0, BodyRef::Box, None)?;
    run?;
    Ok(runner.into_parts().1.pop().expect("one robot, recorded"))
}

/// The probe's controller: the run loop's first command (rotors off, joints held where they
/// are) unchanged, the hold's signals of the last tick, and the end after `steps` ticks.
struct Probe {
    steps: usize,
    ticks: usize,
    signals: [f64; HOLD_SIGNALS.len()],
}

impl Controller for Probe {
    fn update(&mut self, _: &Sensors, _: &mut Command) {
        self.ticks += 1;
    }
    fn signal_names(&self) -> &[&'static str] {
        &HOLD_SIGNALS
    }
    fn signals(&self) -> &[f64] {
        &self.signals
    }
    fn finished(&self) -> bool {
        self.ticks >= self.steps
    }
}

/// The holding force's PID on the angle error, set on the box before every tick.
struct HoldForce {
    hold: BoxHold,
    /// Grasp point in the box frame (centre origin), m.
    point: Vector3<f64>,
    /// Grasp point from the pivot edge in the box frame, m.
    lever: Vector3<f64>,
    integral: f64,
    offset: f64,
}

impl TickHook<Probe> for HoldForce {
    fn before_tick(&mut self, world: &mut World, probe: &mut [Probe]) -> Result<()> {
        let (theta, rate) = planar_angle(world).expect("the world has a box");
        let orientation = world.box_state().expect("the world has a box").orientation;
        let e_r = (orientation * self.lever).normalize();
        // The tangential direction in which a point on the lever moves as θ grows.
        let e_t = (-Vector3::y()).cross(&e_r);
        let error = self.hold.angle - theta;
        self.integral += error * world.params().dt;
        let [kp, ki, kd] = self.hold.gains;
        let tangential = self.offset + kp * error + ki * self.integral - kd * rate;
        let force = e_r * self.hold.radial_force + e_t * tangential;
        let load = Load { force, torque: Vector3::zeros(), point: Some(self.point) };
        world.set_load(0, BodyRef::Box, Some(load))?;
        probe[0].signals = [self.hold.radial_force, tangential, force.x, force.z, error];
        Ok(())
    }
}
