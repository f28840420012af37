//! External loads of a step: clearing the last step's forces, the rotor downwash on the box and
//! the scripted disturbance wrenches.

use nalgebra::Vector3;

use hydrus_core::error::{HydrusError, Result};

use super::{BodyRef, SimWorld};
use crate::aero::DownwashModel;
use crate::convert::{rot_to_n, to_g, to_n};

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
        let p = &self.params;
        let every = ((1.0 / (p.aero_rate * p.dt)).round() as u64).max(1);
        if self.step.is_multiple_of(every) {
            let model = DownwashModel {
                radius: self.model.params().rotor_radius,
                spread: p.jet_spread,
                air_density: p.air_density,
                drag_coefficient: p.box_drag_coefficient,
                gain: p.downwash_gain,
            };
            let rb = &self.world.bodies[bh];
            let half = Vector3::new(b.length / 2.0, b.width / 2.0, b.height / 2.0);
            self.downwash = model.box_load(
                &self.rotors.jets,
                &to_n(rb.translation()),
                &rot_to_n(*rb.rotation()),
                &half,
            );
        }
        let (f, tq) = self.downwash;
        let rb = &mut self.world.bodies[bh];
        rb.add_force(to_g(&f), true);
        rb.add_torque(to_g(&tq), true);
    }

    /// Disturbances stage: the scripted wrenches whose window contains time `t` (s).
    pub(super) fn apply_disturbances(&mut self, t: f64) {
        for d in &self.disturbances {
            if t >= d.start && t < d.end {
                let Some(h) = self.body_handle(d.body) else { continue };
                let rb = &mut self.world.bodies[h];
                match d.point {
                    Some(local) => {
                        let at = *rb.position() * to_g(&local);
                        rb.add_force_at_point(to_g(&d.force), at, true);
                    }
                    None => rb.add_force(to_g(&d.force), true),
                }
                rb.add_torque(to_g(&d.torque), true);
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
        // `end` may be +∞ (a disturbance that never stops).
        let ok = d.force.iter().chain(d.torque.iter()).all(|v| v.is_finite())
            && d.point.is_none_or(|p| p.iter().all(|v| v.is_finite()))
            && d.start.is_finite()
            && !d.end.is_nan()
            && d.end > d.start;
        if !ok {
            return Err(HydrusError::invalid("disturbance", format!("{d:?}"), "must be finite"));
        }
        self.disturbances.push(d);
        Ok(())
    }

    /// Downwash force (N) and torque about the box centre (N·m) of the last step, world.
    pub fn downwash(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.downwash
    }
}
