//! External loads of a step: clearing the last step's forces, the rotor downwash on the box and
//! the scripted disturbance wrenches.

use nalgebra::Vector3;
use rapier3d_f64::prelude::{PhysicsWorld, RigidBody, RigidBodyHandle};

use hydrus_core::BoxParams;
use hydrus_core::error::{HydrusError, Result};

use super::{BodyRef, SimWorld};
use crate::aero::{DownwashModel, Jet};
use crate::convert::{rot_to_n, to_g, to_n};
use crate::params::SimParams;

/// A scripted external wrench on a body over a time window.
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbance {
    /// Which body: `Link(i)` (0-based) or `Box`.
    pub body: BodyRef,
    /// Force, world, N.
    pub force: Vector3<f64>,
    /// Additional torque, world, N·m.
    pub torque: Vector3<f64>,
    /// Application point in the body's frame, m (`None`: the centre of mass).
    pub point: Option<Vector3<f64>>,
    /// Start time, s.
    pub start: f64,
    /// End time, s (exclusive).
    pub end: f64,
}

impl Disturbance {
    /// Errors unless the force, torque, point and start are finite and `end` (which may be +∞:
    /// a disturbance that never stops) is after `start`.
    pub(super) fn check_finite(&self) -> Result<()> {
        let ok = self.force.iter().chain(self.torque.iter()).all(|v| v.is_finite())
            && self.point.is_none_or(|p| p.iter().all(|v| v.is_finite()))
            && self.start.is_finite()
            && !self.end.is_nan()
            && self.end > self.start;
        if !ok {
            return Err(HydrusError::invalid("disturbance", format!("{self:?}"), "must be finite"));
        }
        Ok(())
    }

    /// Adds this wrench to body `rb` for the step: the force at `point` (body frame) when set,
    /// else at the centre of mass, and the torque.
    pub(super) fn apply_to(&self, rb: &mut RigidBody) {
        match self.point {
            Some(local) => {
                let at = *rb.position() * to_g(&local);
                rb.add_force_at_point(to_g(&self.force), at, true);
            }
            None => rb.add_force(to_g(&self.force), true),
        }
        rb.add_torque(to_g(&self.torque), true);
    }
}

impl SimWorld {
    /// Reset-forces stage: clears the forces and torques of the last step on the dynamic bodies.
    pub(super) fn reset_forces(&mut self) {
        // Only the dynamic bodies carry forces; touching the fixed ground too (`iter_mut`) would
        // have rapier re-register it with the islands every step.
        let n = self.links.len();
        for b in (0..n).map(BodyRef::Link).chain([BodyRef::Box, BodyRef::Payload]) {
            if let Some(h) = self.body_handle(b) {
                let rb = &mut self.world.bodies[h];
                rb.reset_forces(false);
                rb.reset_torques(false);
            }
        }
    }

    /// Downwash stage: the rotor jets' drag on the box, re-evaluated at `aero_rate` and held in
    /// between (the jet moves with the robot, far slower than the physics step).
    pub(super) fn apply_downwash(&mut self) {
        let (Some((bh, _)), Some(b)) = (self.box_handles, &self.box_params) else { return };
        if downwash_due(&self.params, self.step) {
            let radius = self.model.params().rotor_radius;
            self.downwash =
                box_downwash(&self.world, bh, b, &self.params, radius, &self.rotors.jets);
        }
        add_load(&mut self.world, bh, self.downwash);
    }

    /// Disturbances stage: the scripted wrenches whose window contains time `t` (s).
    pub(super) fn apply_disturbances(&mut self, t: f64) {
        for d in &self.disturbances {
            if t >= d.start && t < d.end {
                let Some(h) = self.body_handle(d.body) else { continue };
                d.apply_to(&mut self.world.bodies[h]);
            }
        }
    }

    /// Adds a scripted disturbance.
    pub fn add_disturbance(&mut self, d: Disturbance) -> Result<()> {
        if let BodyRef::Link(i) = d.body
            && i >= self.links.len()
        {
            return Err(HydrusError::invalid("disturbance.body", i, "no such link"));
        }
        if d.body == BodyRef::Box && self.box_handles.is_none() {
            return Err(HydrusError::invalid("disturbance.body", "box", "the world has no box"));
        }
        d.check_finite()?;
        self.disturbances.push(d);
        Ok(())
    }

    /// Downwash force (N) and torque about the box centre (N·m) of the last step, world.
    pub fn downwash(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.downwash
    }
}

/// Whether the downwash on the box is re-evaluated at step `step`: every 1/(`aero_rate` · `dt`)
/// steps, held in between.
pub(super) fn downwash_due(p: &SimParams, step: u64) -> bool {
    let every = ((1.0 / (p.aero_rate * p.dt)).round() as u64).max(1);
    step.is_multiple_of(every)
}

/// The drag of the rotor jets `jets` on the box body `bh` of box `b` (world force, N, and
/// torque about the box centre, N·m), with the downwash settings of `p` and rotor radius
/// `rotor_radius` m (docs/physics.md §6.1).
pub(super) fn box_downwash(
    world: &PhysicsWorld,
    bh: RigidBodyHandle,
    b: &BoxParams,
    p: &SimParams,
    rotor_radius: f64,
    jets: &[Jet],
) -> (Vector3<f64>, Vector3<f64>) {
    let model = DownwashModel {
        radius: rotor_radius,
        spread: p.jet_spread,
        air_density: p.air_density,
        drag_coefficient: p.box_drag_coefficient,
        gain: p.downwash_gain,
    };
    let rb = &world.bodies[bh];
    let half = Vector3::new(b.length / 2.0, b.width / 2.0, b.height / 2.0);
    model.box_load(jets, &to_n(rb.translation()), &rot_to_n(*rb.rotation()), &half)
}

/// Adds the load `(force, torque)` (world, N and N·m) to body `h` for this step.
pub(super) fn add_load(
    world: &mut PhysicsWorld,
    h: RigidBodyHandle,
    load: (Vector3<f64>, Vector3<f64>),
) {
    let rb = &mut world.bodies[h];
    rb.add_force(to_g(&load.0), true);
    rb.add_torque(to_g(&load.1), true);
}
