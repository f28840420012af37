//! Scheduled events: a payload bar appearing between a robot's end effectors (welded or held by
//! the squeeze) and its release, and the end of a box hold, applied at the start of the first
//! step at or after their time.

use nalgebra::{UnitQuaternion, Vector3};
use rapier3d_f64::prelude::*;

use hydrus_core::error::check_positive;
use hydrus_core::error::{HydrusError, Result};

use super::World;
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
    /// The robot whose end effectors it is between.
    pub(super) robot: usize,
    /// Its body.
    pub(super) body: RigidBodyHandle,
    /// Its collider.
    pub(super) collider: ColliderHandle,
    /// The welds to the head and tail links (none for a held bar, or once released).
    joints: Vec<ImpulseJointHandle>,
    /// `true` after `ReleasePayload`.
    pub(super) released: bool,
}

impl World {
    /// Schedules an event of robot `robot` (the payload appears between its end effectors);
    /// events happen at the start of the first step at or after their time.
    ///
    /// # Errors
    /// Naming the field for a non-finite time, a bad mass or radius, or a robot without end
    /// effectors (or no such robot).
    pub fn schedule(&mut self, robot: usize, s: Scheduled) -> Result<()> {
        if !s.time.is_finite() {
            return Err(HydrusError::invalid("event.time", s.time, "must be finite"));
        }
        let Some(rig) = self.robots.get(robot) else {
            return Err(HydrusError::invalid("robot", robot, "no such robot"));
        };
        if let Event::AttachPayload { mass, radius, .. } = s.event {
            check_positive("event.mass", mass)?;
            check_positive("event.radius", radius)?;
            if rig.spheres.is_none() {
                return Err(HydrusError::invalid(
                    "event",
                    "attach_payload",
                    "the robot has no end effectors",
                ));
            }
        }
        let schedule = &mut self.scene.schedule;
        schedule.push((robot, s));
        schedule.sort_by(|a, b| a.1.time.total_cmp(&b.1.time));
        Ok(())
    }

    /// Centre of the payload bar, world, m.
    pub fn payload_position(&self) -> Option<Vector3<f64>> {
        self.scene.payload.as_ref().map(|p| to_n(self.physics.bodies[p.body].translation()))
    }

    /// Holds the box where it is (a kinematic body that nothing moves, like a fixture the box
    /// rests in) until simulated time `until` (s), then lets it go with zero velocity: a start
    /// with the box already in the robots' hands, off the ground, while their grasps close.
    /// `until` ≤ the current time frees it at the next step.
    ///
    /// # Errors
    /// [`HydrusError::InvalidParams`] without a box, or for a non-finite `until`.
    pub fn hold_box_until(&mut self, until: f64) -> Result<()> {
        if !until.is_finite() {
            return Err(HydrusError::invalid("box_hold_until", until, "must be finite"));
        }
        let Some((h, _)) = self.scene.box_handles else {
            return Err(HydrusError::invalid("box", "None", "there is no box to hold"));
        };
        let rb = &mut self.physics.bodies[h];
        rb.set_linvel(Vector::ZERO, false);
        rb.set_angvel(Vector::ZERO, false);
        rb.set_body_type(RigidBodyType::KinematicPositionBased, true);
        self.scene.box_hold = Some(until);
        Ok(())
    }

    /// Whether the box is still held by [`Self::hold_box_until`].
    pub fn box_held(&self) -> bool {
        self.scene.box_hold.is_some()
    }

    /// Scheduled-events stage: ends a box hold that is due, then applies, in time order, the
    /// events due at time `t` (s).
    pub(super) fn apply_scheduled_events(&mut self, t: f64) {
        if self.scene.box_hold.is_some_and(|until| t >= until - 0.5 * self.params.dt) {
            self.scene.box_hold = None;
            if let Some((h, _)) = self.scene.box_handles {
                self.physics.bodies[h].set_body_type(RigidBodyType::Dynamic, true);
            }
        }
        while self.scene.schedule.first().is_some_and(|e| e.1.time <= t + 1e-12) {
            let (robot, e) = self.scene.schedule.remove(0);
            match e.event {
                Event::AttachPayload { mass, radius, weld } => {
                    self.attach_payload(robot, mass, radius, weld);
                }
                Event::ReleasePayload => self.release_payload(),
            }
        }
    }

    /// Inserts the payload bar between robot `robot`'s spheres (once: a second attach does
    /// nothing).
    fn attach_payload(&mut self, robot: usize, mass: f64, radius: f64, weld: bool) {
        if self.scene.payload.is_some() {
            return;
        }
        let view = self.robot(robot);
        let model = view.model();
        let n = model.n_links();
        let local = model.ee_local().expect("checked when scheduled");
        let sr = model.params().end_effector.as_ref().map_or(0.0, |e| e.sphere_radius);
        let (ph, rh) = view.link_pose(0);
        let (pt, rt) = view.link_pose(n - 1);
        let head = ph + rh * local[0];
        let tail = pt + rt * local[1];
        let axis = tail - head;
        let length = (axis.norm() - 2.0 * sr).max(2.0 * radius);
        let centre = (head + tail) / 2.0;
        let rot = UnitQuaternion::rotation_between(&Vector3::x(), &axis.normalize())
            .unwrap_or_else(UnitQuaternion::identity);
        let body = self
            .physics
            .insert_body(RigidBodyBuilder::dynamic().pose(pose(&centre, &rot)).can_sleep(false));
        // A welded bar only meets the ground; a held one also touches the robot.
        let filter = if weld { Group::GROUP_1 } else { Group::GROUP_1 | Group::GROUP_2 };
        let collider = self.physics.insert_collider(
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
        let (bodies, colliders) = (&mut self.physics.bodies, &self.physics.colliders);
        bodies[body].recompute_mass_properties_from_colliders(colliders);
        let bar = pose(&centre, &rot);
        let mut joints = Vec::new();
        let links = &self.robots[robot].links;
        let weld_to = if weld { vec![links[0], links[n - 1]] } else { vec![] };
        for link in weld_to {
            let frame = self.physics.bodies[link].position().inverse() * bar;
            let j = FixedJointBuilder::new()
                .local_frame1(frame)
                .local_frame2(Pose::IDENTITY)
                .contacts_enabled(false);
            joints.push(self.physics.impulse_joints.insert(link, body, j, true));
        }
        self.scene.payload = Some(Payload { robot, body, collider, joints, released: false });
    }

    /// Removes the payload's welds: it falls (or stays held by the squeeze).
    fn release_payload(&mut self) {
        if let Some(p) = &mut self.scene.payload {
            for j in p.joints.drain(..) {
                self.physics.impulse_joints.remove(j, true);
            }
            p.released = true;
        }
    }
}
