//! The simulated world: ground, box and the HYDRUS chain in rapier3d-f64, with actuators,
//! aerodynamics, sensors and scripted disturbances.
//!
//! Contact model (measured on this scene before committing, DESIGN.md §4.5): impulse revolute
//! joints (half the step cost of multibody joints, and multibody contacts creep on the grasp),
//! contact recycling off (otherwise the grasp creeps ~20 mm per radian), Coulomb friction (so
//! tangential forces can be read), contact softness 200 Hz / ζ = 1 (0.08 mm penetration at
//! 20 N). Friction coefficients combine by multiplication with the box's own coefficient set to
//! 1: box–ground is exactly `BoxParams::mu` and sphere–box exactly `EndEffectorParams::friction`.

use nalgebra::{UnitQuaternion, Vector3};
use rapier3d_f64::parry::query;
use rapier3d_f64::prelude::*;
use rapier3d_f64::utils::OrthonormalBasis;

use hydrus_core::control::{Command, JointMode, Sensors, Wrench};
use hydrus_core::error::{HydrusError, Result};
use hydrus_core::model::rot_z;
use hydrus_core::{BoxParams, Params, RobotModel, RobotParams};

use crate::aero::{DownwashModel, Jet, ground_effect_factor};
use crate::convert::{mat_to_g, pose, rot_to_n, to_g, to_n};
use crate::params::SimParams;
use crate::sensors::{ForceTorque, Imu, Mocap, RATE_RESOLUTION, Truth, encoder};

/// Radius of the link beam capsules, m.
const LINK_RADIUS: f64 = 0.015;
/// Half thickness of the rotor-guard discs, m.
const GUARD_HALF_HEIGHT: f64 = 0.01;
/// Radius of the leg feet, m.
const FOOT_RADIUS: f64 = 0.01;
/// Lateral offset of the lab's end legs from the link ends, m (`leg1` at 0.04116 on link1).
const END_LEG_OFFSET: f64 = 0.04116;
/// Allowed initial penetration between bodies, m.
const OVERLAP_TOLERANCE: f64 = 1e-3;

fn ground_groups() -> InteractionGroups {
    InteractionGroups::new(Group::GROUP_1, Group::ALL, InteractionTestMode::And)
}
fn robot_groups() -> InteractionGroups {
    // Robot parts touch the ground and the box (and a payload), never each other: self-collision
    // is the model's business (rotor guards), not the contact solver's.
    InteractionGroups::new(
        Group::GROUP_2,
        Group::GROUP_1 | Group::GROUP_3 | Group::GROUP_4,
        InteractionTestMode::And,
    )
}
fn box_groups() -> InteractionGroups {
    InteractionGroups::new(Group::GROUP_3, Group::ALL, InteractionTestMode::And)
}

/// Where the robot and the box start.
#[derive(Debug, Clone, PartialEq)]
pub struct InitialState {
    /// Joint angles, rad (n − 1).
    pub q: Vec<f64>,
    /// Root (link 1) frame origin, world, m.
    pub robot_position: Vector3<f64>,
    /// Root frame orientation.
    pub robot_orientation: UnitQuaternion<f64>,
    /// Box centre and orientation; `None` puts the box flat with its pivot edge at the origin.
    pub box_pose: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
}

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

struct Payload {
    body: RigidBodyHandle,
    collider: ColliderHandle,
    joints: Vec<ImpulseJointHandle>,
    released: bool,
}

/// A body of the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyRef {
    /// Link `i` of the robot (0-based).
    Link(usize),
    /// The box.
    Box,
    /// The payload bar; a disturbance on it acts only while the bar exists.
    Payload,
}

/// Pose and twist of a rigid body (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// Position of the body frame origin (the box centre), m.
    pub position: Vector3<f64>,
    /// Orientation.
    pub orientation: UnitQuaternion<f64>,
    /// Linear velocity, m/s.
    pub velocity: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub angular_velocity: Vector3<f64>,
}

/// Contact forces of one step (world frame, N).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Contacts {
    /// Contact force on each end-effector sphere (from the box and the ground).
    pub ee_force: [Vector3<f64>; 2],
    /// Contact torque on each sphere about its centre.
    pub ee_torque: [Vector3<f64>; 2],
    /// Force of the ground on the box.
    pub ground_force: Vector3<f64>,
    /// Force-weighted centroid of the box–ground contact points (the pivot), m.
    pub ground_point: Vector3<f64>,
    /// Force of robot parts other than the spheres on the box (should stay zero).
    pub robot_box_force: Vector3<f64>,
    /// Total ground force on the robot (legs and any other part).
    pub robot_ground_force: Vector3<f64>,
}

/// Force and torque (world) on one collider from one contact partner.
type PairWrench = (Vector3<f64>, Vector3<f64>);

struct RotorState {
    /// Per-step blend factor of the first-order lag.
    alpha: f64,
    /// Lagged motor thrust before ground effect, N.
    motor: Vec<f64>,
    /// Thrust after ground effect, N.
    thrust: Vec<f64>,
    /// Ground-effect factor.
    ground_factor: Vec<f64>,
}

/// The simulated world.
pub struct SimWorld {
    model: RobotModel,
    box_params: Option<BoxParams>,
    params: SimParams,
    world: PhysicsWorld,
    links: Vec<RigidBodyHandle>,
    joints: Vec<ImpulseJointHandle>,
    spheres: Option<[ColliderHandle; 2]>,
    robot_parts: Vec<ColliderHandle>,
    ground: ColliderHandle,
    box_handles: Option<(RigidBodyHandle, ColliderHandle)>,
    rotors: RotorState,
    joint_torque: Vec<f64>,
    /// Ground-truth (angle, rate) of each joint at the current state, refreshed with the sensors
    /// after every step (the servos, the encoders and the recording all read it).
    joint_truth: Vec<(f64, f64)>,
    thrust_cmd: Vec<f64>,
    downwash: (Vector3<f64>, Vector3<f64>),
    contacts: Contacts,
    /// Scratch of `read_contacts`, kept to avoid an allocation per step.
    contact_table: Vec<[Option<PairWrench>; 3]>,
    disturbances: Vec<Disturbance>,
    schedule: Vec<Scheduled>,
    payload: Option<Payload>,
    mocap: Mocap,
    imu: Imu,
    ft: [ForceTorque; 2],
    sensors: Sensors,
    step: u64,
}

impl SimWorld {
    /// Builds the world; errors on bad parameters, a wrong `q` length or overlapping bodies.
    pub fn new(
        robot: &RobotParams,
        box_params: Option<&BoxParams>,
        params: &SimParams,
        init: &InitialState,
    ) -> Result<Self> {
        params.validate()?;
        if let Some(b) = box_params {
            b.validate()?;
        }
        let model = RobotModel::new(robot.clone())?;
        model.check_q(&init.q)?;
        for (name, v) in [("robot_position", init.robot_position)] {
            if !v.iter().all(|x| x.is_finite()) {
                return Err(HydrusError::invalid(
                    name,
                    format!("{:?}", v.as_slice()),
                    "must be finite",
                ));
            }
        }
        let n = model.n_links();
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -robot.gravity);
        {
            let ip = &mut world.integration_parameters;
            ip.dt = params.dt;
            ip.num_solver_iterations = params.solver_iterations;
            ip.contact_recycling = false;
            ip.friction_model = FrictionModel::Coulomb;
            let soft =
                SpringCoefficients::new(params.contact_frequency, params.contact_damping_ratio);
            ip.contact_softness = soft;
            ip.static_contact_softness = soft;
            ip.friction_in_bias_pass = true;
            ip.max_ccd_substeps = 0;
        }
        let mu_ground = box_params.map_or(0.5, |b| b.mu);
        let (_, ground) = world.insert(
            RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -0.5)),
            ColliderBuilder::cuboid(50.0, 50.0, 0.5)
                .friction(mu_ground)
                .friction_combine_rule(CoefficientCombineRule::Multiply)
                .collision_groups(ground_groups()),
        );
        let box_handles = box_params.map(|b| {
            let (centre, rot) = init.box_pose.unwrap_or_else(|| {
                (Vector3::new(b.length / 2.0, 0.0, b.height / 2.0), UnitQuaternion::identity())
            });
            world.insert(
                RigidBodyBuilder::dynamic().pose(pose(&centre, &rot)).can_sleep(false),
                ColliderBuilder::cuboid(b.length / 2.0, b.width / 2.0, b.height / 2.0)
                    .mass(b.mass)
                    .friction(1.0)
                    .friction_combine_rule(CoefficientCombineRule::Multiply)
                    .collision_groups(box_groups()),
            )
        });

        // Robot links at the initial configuration.
        let cfg = model.at(&init.q, Vector3::zeros(), Vector3::zeros())?;
        let mut links = Vec::with_capacity(n);
        let mut robot_parts = Vec::new();
        let part = |b: ColliderBuilder| {
            b.density(0.0)
                .friction(params.robot_friction)
                .friction_combine_rule(CoefficientCombineRule::Multiply)
                .collision_groups(robot_groups())
        };
        for i in 0..n {
            let r_local = UnitQuaternion::from_rotation_matrix(
                &nalgebra::Rotation3::from_matrix_unchecked(rot_z(cfg.link_yaws[i])),
            );
            let rot = init.robot_orientation * r_local;
            let origin = init.robot_position + init.robot_orientation * cfg.link_origins[i];
            let mp = MassProperties::with_inertia_matrix(
                to_g(&model.body_com(i)),
                model.body_mass(i),
                mat_to_g(&model.body_inertia(i)),
            );
            let h = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(pose(&origin, &rot))
                    .additional_mass_properties(mp)
                    .can_sleep(false),
            );
            let l = robot.link_length;
            robot_parts.push(
                world.insert_collider(
                    part(ColliderBuilder::capsule_x(l / 2.0 - LINK_RADIUS, LINK_RADIUS))
                        .translation(Vector::new(l / 2.0, 0.0, 0.0)),
                    Some(h),
                ),
            );
            let rp = robot.links[i].rotor;
            robot_parts.push(
                world.insert_collider(
                    part(ColliderBuilder::cylinder(GUARD_HALF_HEIGHT, robot.rotor_guard_radius))
                        .translation(Vector::new(rp[0], rp[1], rp[2]))
                        .rotation(Vector::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0)),
                    Some(h),
                ),
            );
            let mut legs = vec![if i == 0 { END_LEG_OFFSET } else { 0.0 }];
            if i == n - 1 {
                legs.push(l - END_LEG_OFFSET);
            }
            for x in legs {
                robot_parts.push(world.insert_collider(
                    part(ColliderBuilder::ball(FOOT_RADIUS)).translation(Vector::new(
                        x,
                        0.0,
                        -robot.leg_length + FOOT_RADIUS,
                    )),
                    Some(h),
                ));
            }
            links.push(h);
        }
        let spheres = match (&robot.end_effector, model.ee_local()) {
            (Some(ee), Some(local)) => {
                let mut hs = [ColliderHandle::invalid(); 2];
                for (k, (link, p)) in [(0, local[0]), (n - 1, local[1])].into_iter().enumerate() {
                    hs[k] = world.insert_collider(
                        ColliderBuilder::ball(ee.sphere_radius)
                            .translation(to_g(&p))
                            .density(0.0)
                            .friction(ee.friction)
                            .friction_combine_rule(CoefficientCombineRule::Multiply)
                            .collision_groups(robot_groups()),
                        Some(links[link]),
                    );
                }
                Some(hs)
            }
            _ => None,
        };
        let mut joints = Vec::with_capacity(n - 1);
        for i in 0..n - 1 {
            let j = RevoluteJointBuilder::new(Vector::Z)
                .local_anchor1(Vector::new(robot.link_length, 0.0, 0.0))
                .local_anchor2(Vector::ZERO)
                .contacts_enabled(false);
            joints.push(world.impulse_joints.insert(links[i], links[i + 1], j, true));
        }

        // rapier would only compute mass properties at the first step; do it now so that every
        // query (centre of mass, inertia) is valid from the start.
        let (bodies, colliders) = (&mut world.bodies, &world.colliders);
        for (_, rb) in bodies.iter_mut() {
            rb.recompute_mass_properties_from_colliders(colliders);
        }
        let mut sim = Self {
            model,
            box_params: box_params.cloned(),
            params: params.clone(),
            world,
            links,
            joints,
            spheres,
            robot_parts,
            ground,
            box_handles,
            rotors: RotorState {
                alpha: if params.rotor_time_constant > 0.0 {
                    1.0 - (-params.dt / params.rotor_time_constant).exp()
                } else {
                    1.0
                },
                motor: vec![0.0; n],
                thrust: vec![0.0; n],
                ground_factor: vec![1.0; n],
            },
            joint_torque: vec![0.0; n - 1],
            joint_truth: vec![(0.0, 0.0); n - 1],
            thrust_cmd: vec![0.0; n],
            downwash: (Vector3::zeros(), Vector3::zeros()),
            contacts: Contacts::default(),
            contact_table: Vec::new(),
            disturbances: Vec::new(),
            schedule: Vec::new(),
            payload: None,
            mocap: Mocap::new(params),
            imu: Imu::new(params),
            ft: [ForceTorque::new(params, 0), ForceTorque::new(params, 1)],
            sensors: Sensors::default(),
            step: 0,
        };
        sim.check_overlaps()?;
        sim.update_sensors();
        Ok(sim)
    }

    fn collider_name(&self, c: ColliderHandle) -> String {
        if c == self.ground {
            return "ground".into();
        }
        if self.box_handles.is_some_and(|(_, bc)| bc == c) {
            return "box".into();
        }
        if let Some(s) = self.spheres {
            if s[0] == c {
                return "head end-effector sphere".into();
            }
            if s[1] == c {
                return "tail end-effector sphere".into();
            }
        }
        let link = self.world.colliders[c]
            .parent()
            .and_then(|p| self.links.iter().position(|h| *h == p))
            .map_or(0, |i| i + 1);
        format!("a part of link {link}")
    }

    /// Errors if any two bodies that can touch start more than 1 mm inside each other.
    fn check_overlaps(&self) -> Result<()> {
        let mut movers: Vec<ColliderHandle> = self.robot_parts.clone();
        if let Some(s) = self.spheres {
            movers.extend(s);
        }
        let mut fixed = vec![self.ground];
        if let Some((_, bc)) = self.box_handles {
            fixed.push(bc);
            movers.push(bc);
        }
        for &a in &movers {
            for &b in &fixed {
                if a == b {
                    continue;
                }
                let (ca, cb) = (&self.world.colliders[a], &self.world.colliders[b]);
                if let Ok(Some(c)) =
                    query::contact(ca.position(), ca.shape(), cb.position(), cb.shape(), 0.0)
                    && c.dist < -OVERLAP_TOLERANCE
                {
                    {
                        return Err(HydrusError::invalid(
                            "initial state",
                            format!(
                                "{} inside {} by {:.1} mm",
                                self.collider_name(a),
                                self.collider_name(b),
                                -c.dist * 1e3
                            ),
                            "bodies must not overlap at the start",
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// The robot model used to build the world.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The simulation parameters.
    pub fn params(&self) -> &SimParams {
        &self.params
    }

    /// The box parameters, if there is a box.
    pub fn box_params(&self) -> Option<&BoxParams> {
        self.box_params.as_ref()
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.params.dt
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Sensor readings after the last step.
    pub fn sensors(&self) -> &Sensors {
        &self.sensors
    }

    /// Contact forces of the last step.
    pub fn contacts(&self) -> &Contacts {
        &self.contacts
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

    fn apply_event(&mut self, e: &Event) {
        match *e {
            Event::AttachPayload { mass, radius, weld } => {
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
                let body = self.world.insert_body(
                    RigidBodyBuilder::dynamic().pose(pose(&centre, &rot)).can_sleep(false),
                );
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
            Event::ReleasePayload => {
                if let Some(p) = &mut self.payload {
                    for j in p.joints.drain(..) {
                        self.world.impulse_joints.remove(j, true);
                    }
                    p.released = true;
                }
            }
        }
    }

    fn body_handle(&self, b: BodyRef) -> Option<RigidBodyHandle> {
        match b {
            BodyRef::Link(i) => Some(self.links[i]),
            BodyRef::Box => self.box_handles.map(|(h, _)| h),
            BodyRef::Payload => self.payload.as_ref().map(|p| p.body),
        }
    }

    /// Pose (origin, orientation) of link `i`'s frame, world.
    pub fn link_pose(&self, i: usize) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let rb = &self.world.bodies[self.links[i]];
        (to_n(rb.translation()), rot_to_n(*rb.rotation()))
    }

    /// Velocity of link `i`'s frame origin and its angular velocity, world.
    pub fn link_twist(&self, i: usize) -> (Vector3<f64>, Vector3<f64>) {
        let rb = &self.world.bodies[self.links[i]];
        (to_n(rb.velocity_at_point(rb.translation())), to_n(rb.angvel()))
    }

    /// Total mass (kg), centre of mass and its velocity (world) of the robot bodies.
    pub fn robot_com(&self) -> (f64, Vector3<f64>, Vector3<f64>) {
        let mut m = 0.0;
        let mut c = Vector3::zeros();
        let mut v = Vector3::zeros();
        for &h in &self.links {
            let rb = &self.world.bodies[h];
            m += rb.mass();
            c += to_n(rb.center_of_mass()) * rb.mass();
            v += to_n(rb.linvel()) * rb.mass();
        }
        (m, c / m, v / m)
    }

    /// Robot inertia about its centre of mass, world axes, kg·m² (from rapier's bodies).
    pub fn robot_inertia(&self) -> nalgebra::Matrix3<f64> {
        let (_, com, _) = self.robot_com();
        let mut total = nalgebra::Matrix3::zeros();
        for &h in &self.links {
            let rb = &self.world.bodies[h];
            let mp = rb.mass_properties().local_mprops;
            let local = mp.reconstruct_inertia_matrix();
            let r = rot_to_n(*rb.rotation()).to_rotation_matrix().into_inner();
            let li = nalgebra::Matrix3::from_fn(|i, j| local.col(j)[i]);
            let d = to_n(rb.center_of_mass()) - com;
            total += r * li * r.transpose()
                + (nalgebra::Matrix3::identity() * d.norm_squared() - d * d.transpose())
                    * rb.mass();
        }
        total
    }

    /// Joint angles (rad) and rates (rad/s), ground truth.
    pub fn joint_state(&self) -> (Vec<f64>, Vec<f64>) {
        self.joint_states().unzip()
    }

    /// (angle, rate) of each joint, ground truth, without allocating.
    pub fn joint_states(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.joint_truth.iter().copied()
    }

    /// Box centre, orientation, linear and angular velocity (world).
    pub fn box_state(&self) -> Option<BodyState> {
        self.box_handles.map(|(h, _)| {
            let rb = &self.world.bodies[h];
            BodyState {
                position: to_n(rb.translation()),
                orientation: rot_to_n(*rb.rotation()),
                velocity: to_n(rb.linvel()),
                angular_velocity: to_n(rb.angvel()),
            }
        })
    }

    /// Box angle θ: elevation of the box axis above the ground plane, rad.
    pub fn box_angle(&self) -> Option<f64> {
        self.box_state().map(|b| {
            let axis = b.orientation * Vector3::x();
            axis.z.atan2(axis.x.hypot(axis.y))
        })
    }

    /// Rotor thrust after lag, saturation and ground effect (N), and the ground-effect factors.
    pub fn rotor_thrust(&self) -> (&[f64], &[f64]) {
        (&self.rotors.thrust, &self.rotors.ground_factor)
    }

    /// Sets the rotors' lagged thrust state (N), e.g. to start already spun up at hover.
    pub fn set_rotor_state(&mut self, thrust: &[f64]) -> Result<()> {
        let n = self.links.len();
        if thrust.len() != n || !thrust.iter().all(|f| f.is_finite() && *f >= 0.0) {
            return Err(HydrusError::invalid(
                "rotor_state",
                format!("{thrust:?}"),
                format!("expected {n} finite values >= 0"),
            ));
        }
        self.rotors.motor.copy_from_slice(thrust);
        Ok(())
    }

    /// The last thrust command (N) and applied joint torques (N·m).
    pub fn last_command(&self) -> (&[f64], &[f64]) {
        (&self.thrust_cmd, &self.joint_torque)
    }

    /// Downwash force (N) and torque about the box centre (N·m) of the last step, world.
    pub fn downwash(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.downwash
    }

    /// Advances the world by one time step with command `cmd`.
    pub fn step(&mut self, cmd: &Command) -> Result<()> {
        let n = self.links.len();
        check_command(cmd, n)?;
        let t = self.time();
        while self.schedule.first().is_some_and(|e| e.time <= t + 1e-12) {
            let e = self.schedule.remove(0);
            self.apply_event(&e.event);
        }
        let p = &self.params;
        let robot = self.model.params();
        let dt = p.dt;
        // Only the dynamic bodies carry forces; touching the fixed ground too (`iter_mut`) would
        // have rapier re-register it with the islands every step.
        for b in (0..n).map(BodyRef::Link).chain([BodyRef::Box, BodyRef::Payload]) {
            if let Some(h) = self.body_handle(b) {
                let rb = &mut self.world.bodies[h];
                rb.reset_forces(false);
                rb.reset_torques(false);
            }
        }
        // Rotors: first-order lag, saturation, ground effect; thrust along the link z axis at
        // the rotor, drag moment c_i F_i about it. A non-positive command disarms the rotor: its
        // thrust decays to zero through the same lag instead of saturating at thrust_min.
        let alpha = self.rotors.alpha;
        let mut jets =
            [Jet { origin: Vector3::zeros(), direction: -Vector3::z(), thrust: 0.0 }; 16];
        let n_jets = n.min(jets.len());
        for i in 0..n {
            self.thrust_cmd[i] = cmd.thrust[i];
            let armed = cmd.thrust[i] > 0.0;
            let m = &mut self.rotors.motor[i];
            *m += alpha * (cmd.thrust[i].max(0.0) - *m);
            let motor =
                if armed { m.clamp(robot.thrust_min, robot.thrust_max) } else { m.max(0.0) };
            let rb = &self.world.bodies[self.links[i]];
            let rot = *rb.rotation();
            let axis = rot * Vector::Z;
            let at = *rb.position() * Vector::from(robot.links[i].rotor);
            let factor = if p.ground_effect {
                ground_effect_factor(at.z, robot.rotor_radius, p.ground_effect_min_height)
            } else {
                1.0
            };
            let thrust = motor * factor;
            self.rotors.thrust[i] = thrust;
            self.rotors.ground_factor[i] = factor;
            if i < n_jets {
                jets[i] = Jet { origin: to_n(at), direction: -to_n(axis), thrust };
            }
            let drag = self.model.rotor_drag(i) * motor;
            let rb = &mut self.world.bodies[self.links[i]];
            rb.add_force_at_point(axis * thrust, at, true);
            rb.add_torque(axis * drag, true);
        }
        // Joint servos: torque on the child link about the parent's z, reaction on the parent.
        for j in 0..n - 1 {
            let (q, qd) = self.joint_truth[j];
            let tau = match cmd.joint_mode {
                JointMode::Position => p.servo_kp * (cmd.joint_target[j] - q) - p.servo_kd * qd,
                JointMode::Torque => cmd.joint_torque[j],
            }
            .clamp(-robot.joint_effort, robot.joint_effort);
            self.joint_torque[j] = tau;
            let axis = *self.world.bodies[self.links[j]].rotation() * Vector::Z;
            self.world.bodies[self.links[j]].add_torque(-axis * tau, true);
            self.world.bodies[self.links[j + 1]].add_torque(axis * tau, true);
        }
        // Downwash on the box, re-evaluated at `aero_rate` and held in between (the jet moves
        // with the robot, far slower than the physics step).
        let every = ((1.0 / (p.aero_rate * dt)).round() as u64).max(1);
        if let (Some((bh, _)), Some(b)) = (self.box_handles, &self.box_params) {
            if self.step.is_multiple_of(every) {
                let model = DownwashModel {
                    radius: robot.rotor_radius,
                    spread: p.jet_spread,
                    air_density: p.air_density,
                    drag_coefficient: p.box_drag_coefficient,
                    gain: p.downwash_gain,
                };
                let rb = &self.world.bodies[bh];
                let half = Vector3::new(b.length / 2.0, b.width / 2.0, b.height / 2.0);
                self.downwash = model.box_load(
                    &jets[..n_jets],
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
        // Scripted disturbances.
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
        self.world.step();
        self.step += 1;
        self.read_contacts();
        self.update_sensors();
        Ok(())
    }

    /// Force (world) on collider `on` (one of the pair's two) from the pair's contacts, its
    /// torque about `on`'s centre, and the force-weighted contact points (Σ |f| p, Σ |f|).
    fn pair_wrench(
        &self,
        pair: &ContactPair,
        on: ColliderHandle,
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>, f64) {
        let mut f = Vector::ZERO;
        let mut torque_about_on = Vector::ZERO;
        let mut wp = Vector::ZERO;
        let mut w = 0.0;
        let dt = self.params.dt;
        let sign = if pair.collider1 == on { 1.0 } else { -1.0 };
        let c_on = &self.world.colliders[on];
        let centre = c_on.position().translation;
        for m in pair.solver_manifolds() {
            let dir1 = -m.data.normal;
            let t1 = dir1.orthonormal_vector();
            let t2 = dir1.cross(t1);
            for sc in &m.data.solver_contacts {
                let pt = &m.points[sc.contact_indices()[0] as usize];
                let fc = (dir1 * (pt.data.impulse / dt)
                    + (t1 * pt.data.tangent_impulse.x + t2 * pt.data.tangent_impulse.y) / dt)
                    * sign;
                let (p1, p2) = m.data.solver_contact_world_points(sc, &self.world.bodies);
                let point = (p1 + p2) * 0.5;
                f += fc;
                torque_about_on += (point - centre).cross(fc);
                let mag = fc.length();
                wp += point * mag;
                w += mag;
            }
        }
        (to_n(f), to_n(torque_about_on), to_n(wp), w)
    }

    /// Reads the contact forces of the last step in one pass over the narrow phase's touching
    /// pairs (a dozen), instead of one pair lookup per collider combination (~30). The sums run
    /// in the fixed order of the parts (ground, box, payload for a sphere; `robot_parts`, then
    /// the spheres, for the ground force), not the contact graph's order, and a pair without
    /// solver contacts contributes exactly zero either way, so the readout is bit-identical to
    /// summing over every combination.
    fn read_contacts(&mut self) {
        let mut c = Contacts::default();
        let ground = self.ground;
        let box_c = self.box_handles.map(|(_, c)| c);
        let payload_c = self.payload.as_ref().map(|p| p.collider);
        let np = self.robot_parts.len();
        // Per robot collider (parts, then the two spheres): the wrench on it from the ground,
        // the box and the payload (index 0, 1, 2), or, for the box column of a part, the force
        // on the box.
        let mut table = std::mem::take(&mut self.contact_table);
        table.clear();
        table.resize(np + 2, [None; 3]);
        if box_c.is_some() {
            // No box–ground contact: no pivot point.
            c.ground_point = Vector3::new(f64::NAN, f64::NAN, f64::NAN);
        }
        for pair in self.world.narrow_phase.contact_pairs() {
            if !pair.has_any_active_contact() {
                continue;
            }
            let (a, b) = (pair.collider1, pair.collider2);
            let target = |h: ColliderHandle| {
                if h == ground {
                    Some(0)
                } else if Some(h) == box_c {
                    Some(1)
                } else if Some(h) == payload_c {
                    Some(2)
                } else {
                    None
                }
            };
            let (t, robot) = match (target(a), target(b)) {
                (Some(0), Some(1)) | (Some(1), Some(0)) => {
                    let bc = box_c.expect("a box pair");
                    let (f, _, wp, w) = self.pair_wrench(pair, bc);
                    c.ground_force = f;
                    c.ground_point =
                        if w > 0.0 { wp / w } else { Vector3::new(f64::NAN, f64::NAN, f64::NAN) };
                    continue;
                }
                (Some(t), None) => (t, b),
                (None, Some(t)) => (t, a),
                _ => continue,
            };
            let Some(slot) = self.collider_slot(robot) else { continue };
            let is_sphere = slot >= np;
            let (f, tq, _, _) = if t == 1 && !is_sphere {
                // `robot_box_force` is the force on the box.
                self.pair_wrench(pair, box_c.expect("a box pair"))
            } else {
                self.pair_wrench(pair, robot)
            };
            table[slot][t] = Some((f, tq));
        }
        if self.spheres.is_some() {
            for k in 0..2 {
                for (f, tq) in table[np + k].iter().flatten() {
                    c.ee_force[k] += f;
                    c.ee_torque[k] += tq;
                }
            }
        }
        for row in &table[..np] {
            if let Some((f, _)) = row[1] {
                c.robot_box_force += f;
            }
        }
        for row in &table[..np + 2] {
            if let Some((f, _)) = row[0] {
                c.robot_ground_force += f;
            }
        }
        self.contact_table = table;
        self.contacts = c;
    }

    /// Index of a robot collider in `robot_parts`, or `robot_parts.len() + k` for sphere `k`.
    fn collider_slot(&self, h: ColliderHandle) -> Option<usize> {
        if let Some(s) = self.spheres
            && let Some(k) = s.iter().position(|x| *x == h)
        {
            return Some(self.robot_parts.len() + k);
        }
        self.robot_parts.iter().position(|x| *x == h)
    }

    fn update_sensors(&mut self) {
        let p = &self.params;
        let base = self.model.params().baselink - 1;
        let (position, orientation) = self.link_pose(base);
        let (velocity, angular_velocity) = self.link_twist(base);
        let truth = Truth { position, orientation, velocity, angular_velocity };
        let t = self.time();
        let fresh = self.mocap.update(self.step, t, &truth, p);
        let imu = self.imu.sample(&truth, self.model.params().gravity, p);
        let n = self.links.len();
        let mut ft = [Wrench::default(); 2];
        for k in 0..2 {
            let link = if k == 0 { 0 } else { n - 1 };
            let inv = self.link_pose(link).1.inverse();
            let truth = Wrench {
                force: inv * self.contacts.ee_force[k],
                torque: inv * self.contacts.ee_torque[k],
            };
            ft[k] = self.ft[k].update(&truth, p);
        }
        let s = &mut self.sensors;
        s.time = t;
        s.mocap = self.mocap.sample();
        s.mocap_fresh = fresh;
        s.imu = imu;
        s.joint_angle.clear();
        s.joint_rate.clear();
        let rate_resolution = if p.noise { RATE_RESOLUTION } else { 0.0 };
        for (j, &h) in self.joints.iter().enumerate() {
            let (q, qd) = joint_angle_rate(&self.world, &self.links, j, h);
            self.joint_truth[j] = (q, qd);
            s.joint_angle.push(encoder(q, p.encoder_resolution));
            s.joint_rate.push(encoder(qd, rate_resolution));
        }
        s.ft = ft;
    }
}

/// Angle and rate of joint `i` (handle `j`) between links `i` and `i + 1`.
fn joint_angle_rate(
    world: &PhysicsWorld,
    links: &[RigidBodyHandle],
    i: usize,
    j: ImpulseJointHandle,
) -> (f64, f64) {
    let joint = world.impulse_joints.get(j).expect("joint handles are never removed");
    let b1 = &world.bodies[links[i]];
    let b2 = &world.bodies[links[i + 1]];
    let q = joint.data.as_revolute().expect("revolute").angle(b1.rotation(), b2.rotation());
    let qd = (b2.angvel() - b1.angvel()).dot(*b1.rotation() * Vector::Z);
    (q, qd)
}

fn check_command(cmd: &Command, n: usize) -> Result<()> {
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
