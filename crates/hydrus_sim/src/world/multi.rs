//! Several robots in one world: the ground, one box and a list of HYDRUS chains, each with its
//! own actuators (rotor lag and limits, joint servos), its own sensors (motion capture, IMU,
//! encoders, two FT sensors) and its own contact readout. Every contact between a robot and the
//! box, the ground or another robot is a real rapier contact; a robot's own parts do not collide
//! with each other (the collision groups of `world/build.rs`: one group per robot).
//!
//! [`MultiWorld`] runs the stages of [`SimWorld::step`](super::SimWorld::step) for every robot, in the robots' order:
//!
//! - build: ground, box, then per robot its links, spheres and joints (the single world's
//!   insertion order, so one robot gives the single world's solver order);
//! - step: reset forces, rotors and servos of each robot, downwash of every robot's jets on the
//!   box, the scripted link loads, rapier's step, the contact readout, each robot's sensors.
//!
//! With one robot the world is [`SimWorld`](super::SimWorld)'s bit for bit (`tests/multi_world.rs`). Robot `i`'s
//! sensor noise is seeded with `SimParams::seed` mixed with `i` ([`robot_seed`]), so robot 0
//! draws the single world's noise and every other robot its own streams.
//!
//! Robot–robot contacts are counted ([`MultiWorld::robot_contact`]): the cooperative missions
//! plan layouts in which the robots never touch, and the count says whether they did.
//!
//! Not modelled: scripted events (payload bar), a robot's downwash on another robot, the
//! ground effect of one robot's jets under another, or of any jet on the box's top face.

use nalgebra::{UnitQuaternion, Vector3};
use rapier3d_f64::prelude::*;

use hydrus_core::control::{Command, JointMode, Sensors, Wrench};
use hydrus_core::error::{HydrusError, Result};
use hydrus_core::{BoxParams, RobotModel, RobotParams};

use super::actuators::{RotorState, check_command};
use super::build::{
    MAX_ROBOTS, checked_model, compute_mass_properties, insert_box, insert_end_effectors,
    insert_ground, insert_joints, insert_links, penetration, physics_world, robot_groups,
};
use super::contacts::{PairWrench, pair_wrench_in, sum_contact_table};
use super::loads::{add_load, box_downwash, downwash_due};
use super::sensors::joint_angle_rate;
use super::{BodyRef, BodyState, Contacts, Disturbance, InitialState};
use crate::aero::{Jet, ground_effect_factor};
use crate::convert::{rot_to_n, to_g, to_n};
use crate::params::SimParams;
use crate::sensors::{ForceTorque, Imu, Mocap, RATE_RESOLUTION, Truth, encoder};
use crate::trajectory::RecordSource;

/// One robot of a [`MultiWorld`]: its parameters and where it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSpec {
    /// The robot.
    pub params: RobotParams,
    /// Joint angles at the start, rad (n − 1).
    pub q: Vec<f64>,
    /// Root (link 1) frame origin at the start, world, m.
    pub position: Vector3<f64>,
    /// Root frame orientation at the start.
    pub orientation: UnitQuaternion<f64>,
}

/// The sensor seed of robot `index` for the world seed `seed`: `seed` itself for robot 0, so a
/// one-robot world draws the single world's noise, and a SplitMix64-style mix of the two for
/// the others, so no two robots share a noise stream.
pub fn robot_seed(seed: u64, index: usize) -> u64 {
    if index == 0 {
        return seed;
    }
    let mut z = seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// What a [`MultiWorld`] keeps of one robot.
struct Robot {
    model: RobotModel,
    /// The world's parameters with this robot's sensor seed.
    params: SimParams,
    links: Vec<RigidBodyHandle>,
    joints: Vec<ImpulseJointHandle>,
    spheres: Option<[ColliderHandle; 2]>,
    parts: Vec<ColliderHandle>,
    rotors: RotorState,
    joint_torque: Vec<f64>,
    joint_truth: Vec<(f64, f64)>,
    thrust_cmd: Vec<f64>,
    contacts: Contacts,
    /// Per collider (parts, then the spheres): the wrench from the ground and from the box.
    table: Vec<[Option<PairWrench>; 2]>,
    /// Scripted loads on the links (force and torque, world), applied every step while set.
    loads: Vec<Option<(Vector3<f64>, Vector3<f64>)>>,
    mocap: Mocap,
    imu: Imu,
    ft: [ForceTorque; 2],
    sensors: Sensors,
}

/// The world with several robots (see the module docs).
pub struct MultiWorld {
    box_params: Option<BoxParams>,
    params: SimParams,
    world: PhysicsWorld,
    ground: ColliderHandle,
    box_handles: Option<(RigidBodyHandle, ColliderHandle)>,
    robots: Vec<Robot>,
    /// Which robot and slot each collider belongs to, by collider index.
    owner: Vec<Option<(usize, usize)>>,
    /// Every robot's jets of the last step, for the downwash (robot order).
    jets: Vec<Jet>,
    downwash: (Vector3<f64>, Vector3<f64>),
    /// Ground force on the box and its force-weighted contact point, last step.
    box_ground: (Vector3<f64>, Vector3<f64>),
    /// Scripted disturbances: (robot, disturbance).
    disturbances: Vec<(usize, Disturbance)>,
    /// The box is held in place (kinematic) until this time, s; `None`: free.
    box_hold: Option<f64>,
    /// Steps with a robot–robot contact, and the largest such contact force, N.
    robot_contact: (u64, f64),
    step: u64,
}

impl MultiWorld {
    /// Builds the world: the ground, the box at `box_pose` (centre, orientation; `None`: flat
    /// with its pivot edge at the origin) and `robots` in their order.
    ///
    /// Errors (naming `robots[i].<field>`) on an empty list, bad parameters, a wrong `q`
    /// length, robots of different gravity, or a robot that starts inside the ground or the
    /// box (or a box inside the ground).
    pub fn new(
        robots: &[RobotSpec],
        box_params: Option<&BoxParams>,
        box_pose: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
        params: &SimParams,
    ) -> Result<Self> {
        if robots.is_empty() {
            return Err(HydrusError::invalid("robots", "[]", "needs at least one robot"));
        }
        if robots.len() > MAX_ROBOTS {
            return Err(HydrusError::invalid(
                "robots",
                format!("{} robots", robots.len()),
                format!("at most {MAX_ROBOTS} (one collision group each)"),
            ));
        }
        let g = robots[0].params.gravity;
        let mut models = Vec::with_capacity(robots.len());
        for (i, r) in robots.iter().enumerate() {
            let init = InitialState {
                q: r.q.clone(),
                robot_position: r.position,
                robot_orientation: r.orientation,
                box_pose,
            };
            let m = checked_model(&r.params, box_params, params, &init)
                .map_err(|e| e.under(&format!("robots[{i}]")))?;
            if r.params.gravity != g {
                return Err(HydrusError::invalid(
                    format!("robots[{i}].gravity"),
                    r.params.gravity,
                    format!("every robot must share the world's gravity {g}"),
                ));
            }
            models.push((m, init));
        }
        let mut world = physics_world(g, params);
        let ground = insert_ground(&mut world, box_params);
        let box_handles = box_params.map(|b| insert_box(&mut world, b, box_pose));
        let mut built = Vec::with_capacity(robots.len());
        for (i, (model, init)) in models.into_iter().enumerate() {
            let groups = robot_groups(Some(i));
            let (links, parts) = insert_links(&mut world, &model, params, &init, groups)
                .map_err(|e| e.under(&format!("robots[{i}]")))?;
            let spheres = insert_end_effectors(&mut world, &model, &links, groups);
            let joints = insert_joints(&mut world, &model, &links);
            let n = links.len();
            let p = SimParams { seed: robot_seed(params.seed, i), ..params.clone() };
            built.push(Robot {
                rotors: RotorState::new(n, params),
                joint_torque: vec![0.0; n - 1],
                joint_truth: vec![(0.0, 0.0); n - 1],
                thrust_cmd: vec![0.0; n],
                contacts: Contacts::default(),
                table: Vec::new(),
                loads: vec![None; n],
                mocap: Mocap::new(&p),
                imu: Imu::new(&p),
                ft: [ForceTorque::new(&p, 0), ForceTorque::new(&p, 1)],
                sensors: Sensors::default(),
                params: p,
                model,
                links,
                joints,
                spheres,
                parts,
            });
        }
        compute_mass_properties(&mut world);
        let mut owner = Vec::new();
        for (r, robot) in built.iter().enumerate() {
            let np = robot.parts.len();
            let slots =
                robot.parts.iter().copied().enumerate().chain(
                    robot.spheres.into_iter().flatten().enumerate().map(|(k, h)| (np + k, h)),
                );
            for (slot, h) in slots {
                let idx = h.into_raw_parts().0 as usize;
                if owner.len() <= idx {
                    owner.resize(idx + 1, None);
                }
                owner[idx] = Some((r, slot));
            }
        }
        let mut w = Self {
            box_params: box_params.cloned(),
            params: params.clone(),
            world,
            ground,
            box_handles,
            robots: built,
            owner,
            jets: Vec::new(),
            downwash: (Vector3::zeros(), Vector3::zeros()),
            box_ground: (Vector3::zeros(), Vector3::zeros()),
            disturbances: Vec::new(),
            box_hold: None,
            robot_contact: (0, 0.0),
            step: 0,
        };
        w.check_overlaps()?;
        for r in 0..w.robots.len() {
            w.read_sensors(r);
        }
        Ok(w)
    }

    /// Advances the world by one step, robot `i` driven by `cmds[i]`.
    ///
    /// Errors before anything moves unless there is one valid command per robot.
    pub fn step(&mut self, cmds: &[Command]) -> Result<()> {
        if cmds.len() != self.robots.len() {
            return Err(HydrusError::invalid(
                "commands",
                format!("{} commands", cmds.len()),
                format!("expected one per robot ({})", self.robots.len()),
            ));
        }
        for (i, (cmd, r)) in cmds.iter().zip(&self.robots).enumerate() {
            check_command(cmd, r.links.len()).map_err(|e| e.under(&format!("commands[{i}]")))?;
        }
        let t = self.time();
        if self.box_hold.is_some_and(|until| t >= until - 0.5 * self.params.dt) {
            self.box_hold = None;
            if let Some((h, _)) = self.box_handles {
                self.world.bodies[h].set_body_type(RigidBodyType::Dynamic, true);
            }
        }
        self.reset_forces();
        for (r, cmd) in cmds.iter().enumerate() {
            self.drive_rotors(r, cmd);
            self.drive_servos(r, cmd);
        }
        self.apply_downwash();
        self.apply_loads(t);
        self.world.step();
        self.step += 1;
        self.read_contacts();
        for r in 0..self.robots.len() {
            self.read_sensors(r);
        }
        Ok(())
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
        let Some((h, _)) = self.box_handles else {
            return Err(HydrusError::invalid("box", "None", "there is no box to hold"));
        };
        let rb = &mut self.world.bodies[h];
        rb.set_linvel(Vector::ZERO, false);
        rb.set_angvel(Vector::ZERO, false);
        rb.set_body_type(RigidBodyType::KinematicPositionBased, true);
        self.box_hold = Some(until);
        Ok(())
    }

    /// Whether the box is still held by [`Self::hold_box_until`].
    pub fn box_held(&self) -> bool {
        self.box_hold.is_some()
    }

    /// Sets robot `r`'s rotors' lagged thrust state (N, one per rotor), e.g. to start a robot
    /// in the air already spun up at hover.
    ///
    /// # Errors
    /// [`HydrusError::InvalidParams`] naming `robots[r].rotor_state` for a bad index, a wrong
    /// length or a negative or non-finite thrust.
    pub fn set_rotor_state(&mut self, r: usize, thrust: &[f64]) -> Result<()> {
        let k = self.robots.len();
        let Some(robot) = self.robots.get_mut(r) else {
            return Err(HydrusError::invalid("robot", r, format!("expected < {k}")));
        };
        robot.rotors.set_motor(thrust, &format!("robots[{r}].rotor_state"))
    }

    /// Robot–robot contacts so far: the number of steps with one, and the largest contact force
    /// between two robots, N ((0, 0) when they never touched).
    pub fn robot_contact(&self) -> (u64, f64) {
        self.robot_contact
    }

    /// Number of robots.
    pub fn robot_count(&self) -> usize {
        self.robots.len()
    }

    /// Robot `r`'s state and sensors, as one robot's world (what a recording of it reads).
    ///
    /// # Panics
    /// If `r` is not a robot of this world.
    pub fn robot(&self, r: usize) -> RobotView<'_> {
        assert!(r < self.robots.len(), "robot {r} of {}", self.robots.len());
        RobotView { world: self, index: r }
    }

    /// The simulation parameters (robot 0's sensor seed).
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

    /// Ground force on the box (world, N) and the force-weighted centroid of the box–ground
    /// contact points (m; NaN without contact), last step.
    pub fn box_ground_contact(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.box_ground
    }

    /// Downwash force (N) and torque about the box centre (N·m) of every robot's jets, last
    /// step, world.
    pub fn downwash(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.downwash
    }

    /// Sets (`Some`) or clears (`None`) a constant load on link `link` of robot `robot`: a
    /// force at the link's centre of mass (N) and a torque (N·m), world, applied every step
    /// until changed (a probe's hold, a push).
    ///
    /// Errors naming the robot or the link when either does not exist, or on non-finite
    /// values.
    pub fn set_link_load(
        &mut self,
        robot: usize,
        link: usize,
        load: Option<(Vector3<f64>, Vector3<f64>)>,
    ) -> Result<()> {
        let Some(r) = self.robots.get_mut(robot) else {
            return Err(HydrusError::invalid("robot", robot, "no such robot"));
        };
        let Some(slot) = r.loads.get_mut(link) else {
            return Err(HydrusError::invalid("link", link, "no such link"));
        };
        if let Some((f, t)) = &load
            && !f.iter().chain(t.iter()).all(|v| v.is_finite())
        {
            return Err(HydrusError::invalid("load", format!("{f:?}, {t:?}"), "must be finite"));
        }
        *slot = load;
        Ok(())
    }

    /// World position of end-effector sphere `k` (0 head, 1 tail) of robot `robot`, m.
    pub fn sphere_position(&self, robot: usize, k: usize) -> Option<Vector3<f64>> {
        let s = self.robots.get(robot)?.spheres?;
        Some(to_n(self.world.colliders[*s.get(k)?].position().translation))
    }

    /// Mass of link `link` of robot `robot` as rapier holds it, kg.
    pub fn link_mass(&self, robot: usize, link: usize) -> Option<f64> {
        let h = *self.robots.get(robot)?.links.get(link)?;
        Some(self.world.bodies[h].mass())
    }

    /// Errors if any robot starts more than 1 mm inside the ground or the box, or the box
    /// inside the ground (the single world's check, per robot).
    fn check_overlaps(&self) -> Result<()> {
        let mut fixed = vec![self.ground];
        if let Some((_, bc)) = self.box_handles {
            fixed.push(bc);
        }
        let mut movers: Vec<(Option<usize>, ColliderHandle)> = Vec::new();
        for (r, robot) in self.robots.iter().enumerate() {
            movers.extend(robot.parts.iter().map(|h| (Some(r), *h)));
            movers.extend(robot.spheres.into_iter().flatten().map(|h| (Some(r), h)));
        }
        if let Some((_, bc)) = self.box_handles {
            movers.push((None, bc));
        }
        let overlap = |who: String, b: ColliderHandle, depth: f64| {
            HydrusError::invalid(
                "initial state",
                format!("{who} inside {} by {:.1} mm", self.collider_name(b), depth * 1e3),
                "bodies must not overlap at the start",
            )
        };
        for &(r, a) in &movers {
            for &b in &fixed {
                if a == b {
                    continue;
                }
                if let Some(depth) = penetration(&self.world, a, b) {
                    let who = match r {
                        Some(r) => format!("robot {r}: {}", self.collider_name(a)),
                        None => "box".into(),
                    };
                    return Err(overlap(who, b, depth));
                }
            }
        }
        for (i, &(ra, a)) in movers.iter().enumerate() {
            for &(rb, b) in &movers[i + 1..] {
                let (Some(ra), Some(rb)) = (ra, rb) else { continue };
                if ra == rb {
                    continue;
                }
                if let Some(depth) = penetration(&self.world, a, b) {
                    return Err(HydrusError::invalid(
                        "initial state",
                        format!(
                            "robot {ra}: {} inside robot {rb}: {} by {:.1} mm",
                            self.collider_name(a),
                            self.collider_name(b),
                            depth * 1e3
                        ),
                        "robots must not overlap at the start",
                    ));
                }
            }
        }
        Ok(())
    }

    /// A readable name of collider `c` (without its robot) for error messages.
    fn collider_name(&self, c: ColliderHandle) -> String {
        if c == self.ground {
            return "ground".into();
        }
        if self.box_handles.is_some_and(|(_, bc)| bc == c) {
            return "box".into();
        }
        match self.owner.get(c.into_raw_parts().0 as usize).copied().flatten() {
            Some((r, slot)) => {
                let robot = &self.robots[r];
                let np = robot.parts.len();
                if slot == np {
                    return "head end-effector sphere".into();
                }
                if slot == np + 1 {
                    return "tail end-effector sphere".into();
                }
                let link = self.world.colliders[c]
                    .parent()
                    .and_then(|p| robot.links.iter().position(|h| *h == p))
                    .map_or(0, |i| i + 1);
                format!("a part of link {link}")
            }
            None => "a collider".into(),
        }
    }

    /// Reset-forces stage: clears the last step's forces on the links and the box.
    fn reset_forces(&mut self) {
        let links = self.robots.iter().flat_map(|r| r.links.iter().copied());
        for h in links.chain(self.box_handles.map(|(h, _)| h)) {
            let rb = &mut self.world.bodies[h];
            rb.reset_forces(false);
            rb.reset_torques(false);
        }
    }

    /// Rotors stage of robot `r` (as [`SimWorld`](super::SimWorld)'s): lag, saturation, ground effect, thrust
    /// along the link z axis at the rotor and the drag moment about it; a non-positive command
    /// disarms the rotor.
    fn drive_rotors(&mut self, r: usize, cmd: &Command) {
        let p = &self.params;
        let robot = &mut self.robots[r];
        let rp = robot.model.params();
        let alpha = robot.rotors.alpha;
        for i in 0..robot.links.len() {
            robot.thrust_cmd[i] = cmd.thrust[i];
            let armed = cmd.thrust[i] > 0.0;
            let m = &mut robot.rotors.motor[i];
            *m += alpha * (cmd.thrust[i].max(0.0) - *m);
            let motor = if armed { m.clamp(rp.thrust_min, rp.thrust_max) } else { m.max(0.0) };
            let rb = &self.world.bodies[robot.links[i]];
            let rot = *rb.rotation();
            let axis = rot * Vector::Z;
            let at = *rb.position() * Vector::from(rp.links[i].rotor);
            let factor = if p.ground_effect {
                ground_effect_factor(at.z, rp.rotor_radius, p.ground_effect_min_height)
            } else {
                1.0
            };
            let thrust = motor * factor;
            robot.rotors.thrust[i] = thrust;
            robot.rotors.ground_factor[i] = factor;
            if let Some(jet) = robot.rotors.jets.get_mut(i) {
                *jet = Jet { origin: to_n(at), direction: -to_n(axis), thrust };
            }
            let drag = robot.model.rotor_drag(i) * motor;
            let rb = &mut self.world.bodies[robot.links[i]];
            rb.add_force_at_point(axis * thrust, at, true);
            rb.add_torque(axis * drag, true);
        }
    }

    /// Servos stage of robot `r` (as [`SimWorld`](super::SimWorld)'s).
    fn drive_servos(&mut self, r: usize, cmd: &Command) {
        let p = &self.params;
        let robot = &mut self.robots[r];
        let effort = robot.model.params().joint_effort;
        for j in 0..robot.joints.len() {
            let (q, qd) = robot.joint_truth[j];
            let tau = match cmd.joint_mode {
                JointMode::Position => p.servo_kp * (cmd.joint_target[j] - q) - p.servo_kd * qd,
                JointMode::Torque => cmd.joint_torque[j],
            }
            .clamp(-effort, effort);
            robot.joint_torque[j] = tau;
            let axis = *self.world.bodies[robot.links[j]].rotation() * Vector::Z;
            self.world.bodies[robot.links[j]].add_torque(-axis * tau, true);
            self.world.bodies[robot.links[j + 1]].add_torque(axis * tau, true);
        }
    }

    /// Downwash stage: every robot's jets on the box (robot order), re-evaluated at
    /// `aero_rate` and held in between. The downwash model uses robot 0's rotor radius.
    fn apply_downwash(&mut self) {
        let (Some((bh, _)), Some(b)) = (self.box_handles, &self.box_params) else { return };
        if downwash_due(&self.params, self.step) {
            self.jets.clear();
            for r in &self.robots {
                self.jets.extend_from_slice(&r.rotors.jets);
            }
            let radius = self.robots[0].model.params().rotor_radius;
            self.downwash = box_downwash(&self.world, bh, b, &self.params, radius, &self.jets);
        }
        add_load(&mut self.world, bh, self.downwash);
    }

    /// Schedules a disturbance (the single world's [`Disturbance`]) on robot `robot`'s link
    /// (`BodyRef::Link(i)`) or on the box (`BodyRef::Box`, `robot` is then ignored).
    ///
    /// Errors naming the robot, the body or the value when it does not exist or is not finite.
    pub fn add_disturbance(&mut self, robot: usize, d: Disturbance) -> Result<()> {
        match d.body {
            BodyRef::Link(i) => {
                let Some(r) = self.robots.get(robot) else {
                    return Err(HydrusError::invalid("robot", robot, "no such robot"));
                };
                if i >= r.links.len() {
                    return Err(HydrusError::invalid("disturbance.body", i, "no such link"));
                }
            }
            BodyRef::Box if self.box_handles.is_none() => {
                return Err(HydrusError::invalid(
                    "disturbance.body",
                    "box",
                    "the world has no box",
                ));
            }
            BodyRef::Box => {}
            BodyRef::Payload => {
                return Err(HydrusError::invalid(
                    "disturbance.body",
                    "payload",
                    "a world of several robots has no payload",
                ));
            }
        }
        d.check_finite()?;
        self.disturbances.push((robot, d));
        Ok(())
    }

    /// Loads stage: the scripted link loads that are set, then the disturbances whose window
    /// holds time `t` (s).
    fn apply_loads(&mut self, t: f64) {
        for (robot, d) in &self.disturbances {
            if !(t >= d.start && t < d.end) {
                continue;
            }
            let h = match d.body {
                BodyRef::Link(i) => self.robots[*robot].links[i],
                BodyRef::Box => match self.box_handles {
                    Some((h, _)) => h,
                    None => continue,
                },
                BodyRef::Payload => continue,
            };
            d.apply_to(&mut self.world.bodies[h]);
        }
        for r in &self.robots {
            for (h, load) in r.links.iter().zip(&r.loads) {
                if let Some((f, tq)) = load {
                    let rb = &mut self.world.bodies[*h];
                    rb.add_force(to_g(f), true);
                    rb.add_torque(to_g(tq), true);
                }
            }
        }
    }

    /// Contacts-readout stage: one pass over the touching pairs, sorted into each robot's
    /// table; the sums then run in the fixed order of the parts, as in [`SimWorld`](super::SimWorld).
    fn read_contacts(&mut self) {
        let ground = self.ground;
        let box_c = self.box_handles.map(|(_, c)| c);
        let nan = Vector3::new(f64::NAN, f64::NAN, f64::NAN);
        let mut box_ground =
            (Vector3::zeros(), if box_c.is_some() { nan } else { Vector3::zeros() });
        let mut tables: Vec<_> =
            self.robots.iter_mut().map(|r| std::mem::take(&mut r.table)).collect();
        for (t, r) in tables.iter_mut().zip(&self.robots) {
            t.clear();
            t.resize(r.parts.len() + 2, [None; 2]);
        }
        let dt = self.params.dt;
        let mut robot_contact = 0.0_f64;
        let mut touching = false;
        for pair in self.world.narrow_phase.contact_pairs() {
            if !pair.has_any_active_contact() {
                continue;
            }
            let (a, b) = (pair.collider1, pair.collider2);
            let owner = |h: ColliderHandle| {
                self.owner.get(h.into_raw_parts().0 as usize).copied().flatten()
            };
            let (owner_a, owner_b) = (owner(a), owner(b));
            if let (Some((ra, _)), Some((rb, _))) = (owner_a, owner_b)
                && ra != rb
            {
                let (f, _, _, _) = pair_wrench_in(&self.world, dt, pair, a);
                touching = true;
                robot_contact = robot_contact.max(f.norm());
                continue;
            }
            let target = |h: ColliderHandle| {
                if h == ground {
                    Some(0)
                } else if Some(h) == box_c {
                    Some(1)
                } else {
                    None
                }
            };
            let (t, robot_c, robot_owner) = match (target(a), target(b)) {
                (Some(0), Some(1)) | (Some(1), Some(0)) => {
                    let bc = box_c.expect("a box pair");
                    let (f, _, wp, w) = pair_wrench_in(&self.world, dt, pair, bc);
                    box_ground = (f, if w > 0.0 { wp / w } else { nan });
                    continue;
                }
                (Some(t), None) => (t, b, owner_b),
                (None, Some(t)) => (t, a, owner_a),
                _ => continue,
            };
            let Some((r, slot)) = robot_owner else {
                continue;
            };
            let is_sphere = slot >= self.robots[r].parts.len();
            let (f, tq, _, _) = if t == 1 && !is_sphere {
                // `robot_box_force` is the force on the box.
                pair_wrench_in(&self.world, dt, pair, box_c.expect("a box pair"))
            } else {
                pair_wrench_in(&self.world, dt, pair, robot_c)
            };
            tables[r][slot][t] = Some((f, tq));
        }
        self.box_ground = box_ground;
        if touching {
            self.robot_contact.0 += 1;
            self.robot_contact.1 = self.robot_contact.1.max(robot_contact);
        }
        for (robot, table) in self.robots.iter_mut().zip(tables) {
            let np = robot.parts.len();
            let mut c = Contacts { ground_force: box_ground.0, ..Contacts::default() };
            if box_c.is_some() {
                c.ground_point = box_ground.1;
            }
            sum_contact_table(&table, np, robot.spheres.is_some(), &mut c);
            robot.contacts = c;
            robot.table = table;
        }
    }

    /// Sensors stage of robot `r` (as [`SimWorld`](super::SimWorld)'s, with the robot's own noise streams).
    fn read_sensors(&mut self, r: usize) {
        let t = self.time();
        let step = self.step;
        let view = self.robot(r);
        let base = view.model().params().baselink - 1;
        let (position, orientation) = view.link_pose(base);
        let (velocity, angular_velocity) = view.link_twist(base);
        let n = view.model().n_links();
        let inv = [view.link_pose(0).1.inverse(), view.link_pose(n - 1).1.inverse()];
        let robot = &mut self.robots[r];
        let p = &robot.params;
        let truth = Truth { position, orientation, velocity, angular_velocity };
        let fresh = robot.mocap.update(step, t, &truth, p);
        let imu = robot.imu.sample(&truth, robot.model.params().gravity, p);
        let mut ft = [Wrench::default(); 2];
        for k in 0..2 {
            let truth = Wrench {
                force: inv[k] * robot.contacts.ee_force[k],
                torque: inv[k] * robot.contacts.ee_torque[k],
            };
            ft[k] = robot.ft[k].update(&truth, p);
        }
        let s = &mut robot.sensors;
        s.time = t;
        s.mocap = robot.mocap.sample();
        s.mocap_fresh = fresh;
        s.imu = imu;
        s.joint_angle.clear();
        s.joint_rate.clear();
        let rate_resolution = if p.noise { RATE_RESOLUTION } else { 0.0 };
        for (j, &h) in robot.joints.iter().enumerate() {
            let (q, qd) = joint_angle_rate(&self.world, &robot.links, j, h);
            robot.joint_truth[j] = (q, qd);
            s.joint_angle.push(encoder(q, p.encoder_resolution));
            s.joint_rate.push(encoder(qd, rate_resolution));
        }
        s.ft = ft;
    }
}

/// One robot of a [`MultiWorld`] seen as a one-robot world: the queries of [`SimWorld`](super::SimWorld) for
/// this robot, the shared box and the ground.
#[derive(Clone, Copy)]
pub struct RobotView<'a> {
    world: &'a MultiWorld,
    index: usize,
}

impl RobotView<'_> {
    fn robot(&self) -> &Robot {
        &self.world.robots[self.index]
    }

    /// Which robot this is.
    pub fn index(&self) -> usize {
        self.index
    }

    /// The robot's model.
    pub fn model(&self) -> &RobotModel {
        &self.robot().model
    }

    /// Pose (origin, orientation) of link `i`'s frame, world.
    pub fn link_pose(&self, i: usize) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let rb = &self.world.world.bodies[self.robot().links[i]];
        (to_n(rb.translation()), rot_to_n(*rb.rotation()))
    }

    /// Velocity of link `i`'s frame origin and its angular velocity, world.
    pub fn link_twist(&self, i: usize) -> (Vector3<f64>, Vector3<f64>) {
        let rb = &self.world.world.bodies[self.robot().links[i]];
        (to_n(rb.velocity_at_point(rb.translation())), to_n(rb.angvel()))
    }

    /// Total mass (kg), centre of mass and its velocity (world) of the robot's bodies.
    pub fn robot_com(&self) -> (f64, Vector3<f64>, Vector3<f64>) {
        let mut m = 0.0;
        let mut c = Vector3::zeros();
        let mut v = Vector3::zeros();
        for &h in &self.robot().links {
            let rb = &self.world.world.bodies[h];
            m += rb.mass();
            c += to_n(rb.center_of_mass()) * rb.mass();
            v += to_n(rb.linvel()) * rb.mass();
        }
        (m, c / m, v / m)
    }

    /// (angle, rate) of each joint, ground truth.
    pub fn joint_truth(&self) -> &[(f64, f64)] {
        &self.robot().joint_truth
    }

    /// The robot's contact forces of the last step (the box's ground force is the world's).
    pub fn contacts(&self) -> &Contacts {
        &self.robot().contacts
    }

    /// The robot's sensor readings after the last step.
    pub fn sensors(&self) -> &Sensors {
        &self.robot().sensors
    }

    /// The last thrust command (N) and applied joint torques (N·m).
    pub fn last_command(&self) -> (&[f64], &[f64]) {
        (&self.robot().thrust_cmd, &self.robot().joint_torque)
    }

    /// Rotor thrust after lag, saturation and ground effect (N), and the ground-effect factors.
    pub fn rotor_thrust(&self) -> (&[f64], &[f64]) {
        let r = self.robot();
        (&r.rotors.thrust, &r.rotors.ground_factor)
    }
}

impl RecordSource for RobotView<'_> {
    fn model(&self) -> &RobotModel {
        RobotView::model(self)
    }
    fn time(&self) -> f64 {
        self.world.time()
    }
    fn link_pose(&self, i: usize) -> (Vector3<f64>, UnitQuaternion<f64>) {
        RobotView::link_pose(self, i)
    }
    fn link_twist(&self, i: usize) -> (Vector3<f64>, Vector3<f64>) {
        RobotView::link_twist(self, i)
    }
    fn robot_com(&self) -> (f64, Vector3<f64>, Vector3<f64>) {
        RobotView::robot_com(self)
    }
    fn joint_truth(&self) -> &[(f64, f64)] {
        RobotView::joint_truth(self)
    }
    fn last_command(&self) -> (&[f64], &[f64]) {
        RobotView::last_command(self)
    }
    fn rotor_thrust(&self) -> (&[f64], &[f64]) {
        RobotView::rotor_thrust(self)
    }
    fn contacts(&self) -> &Contacts {
        RobotView::contacts(self)
    }
    fn sensors(&self) -> &Sensors {
        RobotView::sensors(self)
    }
    fn box_state(&self) -> Option<BodyState> {
        self.world.box_state()
    }
    fn box_angle(&self) -> Option<f64> {
        self.world.box_angle()
    }
    fn downwash(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.world.downwash()
    }
    fn payload_attached(&self) -> bool {
        false
    }
}
