//! External loads of a step: clearing the last step's forces, the rotor downwash on the box,
//! the scripted disturbances (over a time window) and the loads set from outside (a probe's
//! holding force, a test's feedback force), applied every step while set.

use nalgebra::Vector3;
use rapier3d_f64::prelude::{PhysicsWorld, RigidBody, RigidBodyHandle};

use hydrus_core::BoxParams;
use hydrus_core::error::{HydrusError, Result};

use super::{BodyRef, World};
use crate::aero::{DownwashModel, Jet, LINK_DRAG_AREA, box_drag_area, drag};
use crate::convert::{rot_to_n, to_g, to_n};
use crate::params::SimParams;

/// A wrench on a body: a force at a point (or the centre of mass) and a torque, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Load {
    /// Force, world, N.
    pub force: Vector3<f64>,
    /// Additional torque, world, N·m.
    pub torque: Vector3<f64>,
    /// Application point in the body's frame, m (`None`: the centre of mass).
    pub point: Option<Vector3<f64>>,
}

impl Load {
    /// A force at the centre of mass and a torque (N, N·m, world).
    pub fn at_com(force: Vector3<f64>, torque: Vector3<f64>) -> Self {
        Self { force, torque, point: None }
    }

    /// Whether every value is finite.
    fn is_finite(&self) -> bool {
        self.force.iter().chain(self.torque.iter()).all(|v| v.is_finite())
            && self.point.is_none_or(|p| p.iter().all(|v| v.is_finite()))
    }

    /// Adds this wrench to body `rb` for the step: the force at `point` (body frame) when set,
    /// else at the centre of mass, and the torque.
    fn apply_to(&self, rb: &mut RigidBody) {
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

/// A scripted external wrench on a body over a time window.
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbance {
    /// Which body: `Link(i)` (0-based, of the robot it is added for), `Box` or `Payload`.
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
    fn load(&self) -> Load {
        Load { force: self.force, torque: self.torque, point: self.point }
    }

    /// Errors unless the force, torque, point and start are finite and `end` (which may be +∞:
    /// a disturbance that never stops) is after `start`.
    fn check_finite(&self) -> Result<()> {
        let ok = self.load().is_finite()
            && self.start.is_finite()
            && !self.end.is_nan()
            && self.end > self.start;
        if !ok {
            return Err(HydrusError::invalid("disturbance", format!("{self:?}"), "must be finite"));
        }
        Ok(())
    }
}

impl World {
    /// Reset-forces stage: clears the forces and torques of the last step on the dynamic
    /// bodies (every robot's links, the box, the payload).
    pub(super) fn reset_forces(&mut self) {
        // Only the dynamic bodies carry forces; touching the fixed ground too (`iter_mut`) would
        // have rapier re-register it with the islands every step.
        let box_body = self.scene.box_handles.map(|(h, _)| h);
        let payload = self.scene.payload.as_ref().map(|p| p.body);
        let links = self.robots.iter().flat_map(|r| r.links.iter().copied());
        for h in links.chain(box_body).chain(payload) {
            let rb = &mut self.physics.bodies[h];
            rb.reset_forces(false);
            rb.reset_torques(false);
        }
    }

    /// Downwash stage: every robot's jets on the box (robot order), re-evaluated at
    /// `aero_rate` and held in between (the jets move with the robots, far slower than the
    /// physics step). The model uses robot 0's rotor radius.
    pub(super) fn apply_downwash(&mut self) {
        let s = &mut self.scene;
        let (Some((bh, _)), Some(b)) = (s.box_handles, &s.box_params) else { return };
        if downwash_due(&self.params, self.step) {
            s.jets.clear();
            for r in &self.robots {
                s.jets.extend_from_slice(&r.rotors.jets);
            }
            let radius = self.robots[0].model.params().rotor_radius;
            s.downwash = box_downwash(&self.physics, bh, b, &self.params, radius, &s.jets);
        }
        let rb = &mut self.physics.bodies[bh];
        rb.add_force(to_g(&s.downwash.0), true);
        rb.add_torque(to_g(&s.downwash.1), true);
    }

    /// Loads stage: the disturbances whose window holds time `t` (s) in the order they were
    /// added, then the loads that are set (each robot's links, then the box).
    pub(super) fn apply_loads(&mut self, t: f64) {
        for (robot, d) in &self.scene.disturbances {
            if t >= d.start && t < d.end {
                let Some(h) = self.body_handle(*robot, d.body) else { continue };
                d.load().apply_to(&mut self.physics.bodies[h]);
            }
        }
        for r in &self.robots {
            for (h, load) in r.links.iter().zip(&r.loads) {
                if let Some(l) = load {
                    l.apply_to(&mut self.physics.bodies[*h]);
                }
            }
        }
        if let (Some(l), Some((h, _))) = (&self.scene.box_load, self.scene.box_handles) {
            l.apply_to(&mut self.physics.bodies[h]);
        }
        self.apply_wind(t);
    }

    /// Wind stage (a `wind` fault of a robot): the drag of the air moving at `w − v_body`
    /// ([`crate::aero::drag`]) on each of the robot's links and, for robot 0's wind, on the box
    /// (its area seen along the relative wind), at their centres of mass.
    fn apply_wind(&mut self, t: f64) {
        let dt = self.params.dt;
        for r in 0..self.robots.len() {
            let Some(w) = self.robots[r].faults.wind(t, dt) else { continue };
            for i in 0..self.robots[r].links.len() {
                let rb = &mut self.physics.bodies[self.robots[r].links[i]];
                let rel = w - to_n(rb.linvel());
                rb.add_force(to_g(&drag(rel, LINK_DRAG_AREA)), true);
            }
            if r == 0
                && let (Some((h, _)), Some(b)) =
                    (self.scene.box_handles, self.scene.box_params.as_ref())
            {
                let rb = &mut self.physics.bodies[h];
                let rel = w - to_n(rb.linvel());
                let rot = rot_to_n(*rb.rotation());
                let u = rel.try_normalize(1e-9).unwrap_or_else(Vector3::zeros);
                rb.add_force(to_g(&drag(rel, box_drag_area(b, &rot, &u))), true);
            }
        }
    }

    /// Schedules a disturbance on robot `robot`'s link (`BodyRef::Link(i)`), on the box or on
    /// the payload (`robot` is then ignored).
    ///
    /// Errors naming the robot, the body or the value when it does not exist or is not finite.
    pub fn add_disturbance(&mut self, robot: usize, d: Disturbance) -> Result<()> {
        self.check_body(robot, d.body, "disturbance")?;
        d.check_finite()?;
        self.scene.disturbances.push((robot, d));
        Ok(())
    }

    /// Sets (`Some`) or clears (`None`) a load on body `body` of robot `robot` (a link, or the
    /// box; `robot` is then ignored), applied every step until changed: a probe's holding
    /// force, a feedback push.
    ///
    /// Errors naming the robot, the body or the value when it does not exist, is the payload,
    /// or is not finite.
    pub fn set_load(&mut self, robot: usize, body: BodyRef, load: Option<Load>) -> Result<()> {
        self.check_body(robot, body, "load")?;
        if let Some(l) = &load
            && !l.is_finite()
        {
            return Err(HydrusError::invalid("load", format!("{l:?}"), "must be finite"));
        }
        match body {
            BodyRef::Link(i) => self.robots[robot].loads[i] = load,
            BodyRef::Box => self.scene.box_load = load,
            BodyRef::Payload => {
                return Err(HydrusError::invalid(
                    "load.body",
                    "payload",
                    "the payload takes scheduled disturbances only",
                ));
            }
        }
        Ok(())
    }
}

/// Whether the downwash on the box is re-evaluated at step `step`: every 1/(`aero_rate` · `dt`)
/// steps, held in between.
fn downwash_due(p: &SimParams, step: u64) -> bool {
    let every = ((1.0 / (p.aero_rate * p.dt)).round() as u64).max(1);
    step.is_multiple_of(every)
}

/// The drag of the rotor jets `jets` on the box body `bh` of box `b` (world force, N, and
/// torque about the box centre, N·m), with the downwash settings of `p` and rotor radius
/// `rotor_radius` m (docs/physics.md §6.1).
fn box_downwash(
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
