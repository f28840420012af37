//! Scheduled events: a payload bar appearing between the end effectors (welded or held by the
//! squeeze) and its release, applied at the start of the first step at or after their time.

use nalgebra::{UnitQuaternion, Vector3};
use rapier3d_f64::prelude::*;

use hydrus_core::error::{HydrusError, Result};

use super::SimWorld;
use crate::convert::{pose, to_n};

/// Something that happens at a scheduled time.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A rigid bar of `mass` kg and half-thickness `radius` m (square section) appears between
    /// the two end-effector spheres, its ends touching them. With `weld` it is fixed to the head
    /// and tail links by joints created at that instant (a payload suddenly carried); without,
    /// it is a free body held only by the friction of the squeeze (a real grasp).
    AttachPayload {
        /// Bar mass, kg.
        mass: f64,
        /// Half-thickness of the bar, m.
        radius: f64,
        /// Weld the bar to the end-effector links instead of holding it by friction.
        weld: bool,
    },
    /// The payload's joints are removed: it falls.
    ReleasePayload,
}

/// An event and the time it happens at.
#[derive(Debug, Clone, PartialEq)]
pub struct Scheduled {
    /// Time, s.
    pub time: f64,
    /// What happens.
    pub event: Event,
}

/// The payload bar once it exists.
pub(super) struct Payload {
    /// Its body.
    pub(super) body: RigidBodyHandle,
    /// Its collider.
    pub(super) collider: ColliderHandle,
    /// The welds to the head and tail links (none for a held bar, or once released).
    joints: Vec<ImpulseJointHandle>,
    /// `true` after `ReleasePayload`.
    released: bool,
}

impl SimWorld {
    /// Schedules an event; events happen at the start of the first step at or after their time.
    pub fn schedule(&mut self, s: Scheduled) -> Result<()> {
        if !s.time.is_finite() {
            return Err(HydrusError::invalid("event.time", s.time, "must be finite"));
        }
        if let Event::AttachPayload { mass, radius, .. } = s.event {
            if !(mass.is_finite() && mass > 0.0) {
                return Err(HydrusError::invalid("event.mass", mass, "must be finite and > 0"));
            }
            if !(radius.is_finite() && radius > 0.0) {
                return Err(HydrusError::invalid("event.radius", radius, "must be finite and > 0"));
            }
            if self.spheres.is_none() {
                return Err(HydrusError::invalid(
                    "event",
                    "attach_payload",
                    "the robot has no end effectors",
                ));
            }
        }
        self.schedule.push(s);
        self.schedule.sort_by(|a, b| a.time.total_cmp(&b.time));
        Ok(())
    }

    /// `true` while a payload is welded to the robot (a held, unwelded bar counts as well
    /// until it is released).
    pub fn payload_attached(&self) -> bool {
        self.payload.as_ref().is_some_and(|p| !p.released)
    }

    /// Centre of the payload bar, world, m.
    pub fn payload_position(&self) -> Option<Vector3<f64>> {
        self.payload.as_ref().map(|p| to_n(self.world.bodies[p.body].translation()))
    }

    /// Scheduled-events stage: applies, in time order, the events due at time `t` (s).
    pub(super) fn apply_scheduled_events(&mut self, t: f64) {
        while self.schedule.first().is_some_and(|e| e.time <= t + 1e-12) {
            let e = self.schedule.remove(0);
            match e.event {
                Event::AttachPayload { mass, radius, weld } => {
                    self.attach_payload(mass, radius, weld);
                }
                Event::ReleasePayload => self.release_payload(),
            }
        }
    }

    /// Inserts the payload bar between the spheres (once: a second attach does nothing).
    fn attach_payload(&mut self, mass: f64, radius: f64, weld: bool) {
        if self.payload.is_some() {
            return;
        }
        let n = self.links.len();
        let local = self.model.ee_local().expect("checked when scheduled");
        let sr = self.model.params().end_effector.as_ref().map_or(0.0, |e| e.sphere_radius);
        let (ph, rh) = self.link_pose(0);
        let (pt, rt) = self.link_pose(n - 1);
        let head = ph + rh * local[0];
        let tail = pt + rt * local[1];
        let axis = tail - head;
        let length = (axis.norm() - 2.0 * sr).max(2.0 * radius);
        let centre = (head + tail) / 2.0;
        let rot = UnitQuaternion::rotation_between(&Vector3::x(), &axis.normalize())
            .unwrap_or_else(UnitQuaternion::identity);
        let body = self
            .world
            .insert_body(RigidBodyBuilder::dynamic().pose(pose(&centre, &rot)).can_sleep(false));
        // A welded bar only meets the ground; a held one also touches the robot.
        let filter = if weld { Group::GROUP_1 } else { Group::GROUP_1 | Group::GROUP_2 };
        let collider = self.world.insert_collider(
            ColliderBuilder::cuboid(length / 2.0, radius, radius)
                .mass(mass)
                .friction(1.0)
                .friction_combine_rule(CoefficientCombineRule::Multiply)
                .collision_groups(InteractionGroups::new(
                    Group::GROUP_4,
                    filter,
                    InteractionTestMode::And,
                )),
            Some(body),
        );
        let (bodies, colliders) = (&mut self.world.bodies, &self.world.colliders);
        bodies[body].recompute_mass_properties_from_colliders(colliders);
        let bar = pose(&centre, &rot);
        let mut joints = Vec::new();
        let weld_to = if weld { vec![self.links[0], self.links[n - 1]] } else { vec![] };
        for link in weld_to {
            let frame = self.world.bodies[link].position().inverse() * bar;
            let j = FixedJointBuilder::new()
                .local_frame1(frame)
                .local_frame2(Pose::IDENTITY)
                .contacts_enabled(false);
            joints.push(self.world.impulse_joints.insert(link, body, j, true));
        }
        self.payload = Some(Payload { body, collider, joints, released: false });
    }

    /// Removes the payload's welds: it falls (or stays held by the squeeze).
    fn release_payload(&mut self) {
        if let Some(p) = &mut self.payload {
            for j in p.joints.drain(..) {
                self.world.impulse_joints.remove(j, true);
            }
            p.released = true;
        }
    }
}
