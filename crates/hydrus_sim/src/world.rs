//! The simulated world: the ground, a box and one or more HYDRUS chains in rapier3d-f64, with
//! actuators, aerodynamics, sensors and scripted loads.
//!
//! One world type serves one robot and many ([`World`]): a **scene** (the ground, the box, the
//! payload events, the downwash on the box, the scripted loads, the box hold) and a list of
//! **robot rigs** (each robot's links, actuators, sensors, contact readout and noise streams).
//! [`SimWorld`] is the one-robot view of it (robot 0). [`World::step`] runs the stages of one
//! step in order; each stage lives in the submodule its name says:
//!
//! | stage                                        | file                   |
//! |----------------------------------------------|------------------------|
//! | build the world (`World::new`)               | `world/build.rs`       |
//! | apply scheduled events (payload, box hold)   | `world/events.rs`      |
//! | reset forces, downwash, disturbances, loads  | `world/loads.rs`       |
//! | rotors, joint servos (per robot)             | `world/actuators.rs`   |
//! | physics step                                 | rapier's pipeline      |
//! | contact-force readout (every robot at once)  | `world/contacts.rs`    |
//! | sensors (per robot)                          | `world/sensors.rs`     |
//!
//! The rig and its read-only view live in `world/rig.rs`, the one-robot type in
//! `world/single.rs`, the engine read-backs for validation in `world/probe.rs`.
//!
//! Contact model (measured on this scene before committing): impulse revolute joints (half the
//! step cost of multibody joints, and multibody contacts creep on the grasp), contact recycling
//! off (otherwise the grasp creeps ~20 mm per radian), Coulomb friction (so tangential forces
//! can be read), contact softness 200 Hz / ζ = 1 (0.08 mm penetration at 20 N). Friction
//! coefficients combine by multiplication with the box's own coefficient set to 1: box–ground
//! is exactly `BoxParams::mu` and sphere–box exactly `EndEffectorParams::friction`.
//!
//! Every contact between a robot and the box, the ground or another robot is a real rapier
//! contact; a robot's own parts do not collide with each other (the collision groups of
//! `world/build.rs`: one group per robot). Robot `i`'s sensor noise is seeded with
//! `SimParams::seed` mixed with `i` ([`robot_seed`]), so robot 0 draws the one-robot world's
//! noise and every other robot its own streams. Not modelled: a robot's downwash on another
//! robot, the ground effect of one robot's jets under another, or of any jet on the box's top
//! face.

mod actuators;
mod build;
mod contacts;
mod events;
mod loads;
mod probe;
mod rig;
mod sensors;
mod single;

use nalgebra::{UnitQuaternion, Vector3};
use rapier3d_f64::prelude::*;

use hydrus_core::BoxParams;
use hydrus_core::control::Command;
use hydrus_core::error::{HydrusError, Result};

use crate::aero::Jet;
use crate::convert::{rot_to_n, to_n};
use crate::params::SimParams;

use actuators::check_command;
pub use build::MAX_ROBOTS;
pub use contacts::Contacts;
use events::Payload;
pub use events::{Event, Scheduled};
pub use loads::{Disturbance, Load};
pub use probe::{ColliderReadback, MassReadback, ShapeReadback};
use rig::RobotRig;
pub use rig::{RobotSpec, RobotView, robot_seed};
pub use single::{InitialState, SimWorld};

/// A body of the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyRef {
    /// Link `i` of a robot (0-based; which robot is given beside it).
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

/// What the world holds besides the robots: the ground, the box, the payload and the events,
/// the loads on the box, and what the contact readout finds between the robots.
struct Scene {
    box_params: Option<BoxParams>,
    ground: ColliderHandle,
    box_handles: Option<(RigidBodyHandle, ColliderHandle)>,
    /// Which robot and slot (parts, then the two spheres) each robot collider is, by collider
    /// index.
    owner: Vec<Option<(usize, usize)>>,
    /// The payload bar once it exists.
    payload: Option<Payload>,
    /// Events not yet applied (robot they concern, event), in time order.
    schedule: Vec<(usize, Scheduled)>,
    /// The box is held in place (kinematic) until this time, s; `None`: free.
    box_hold: Option<f64>,
    /// Every robot's jets of the last downwash evaluation (robot order).
    jets: Vec<Jet>,
    /// Downwash force and torque about the box centre of the last step, world, N and N·m.
    downwash: (Vector3<f64>, Vector3<f64>),
    /// Ground force on the box and its force-weighted contact centroid (NaN without
    /// contact), last step.
    box_ground: (Vector3<f64>, Vector3<f64>),
    /// Scripted disturbances: (robot whose link it loads, disturbance).
    disturbances: Vec<(usize, Disturbance)>,
    /// A load set on the box every step (a probe's holding force).
    box_load: Option<Load>,
    /// Steps with a robot–robot contact, and the largest such contact force, N.
    robot_contact: (u64, f64),
}

/// The world: the scene and its robots (see the module docs).
pub struct World {
    params: SimParams,
    physics: PhysicsWorld,
    scene: Scene,
    robots: Vec<RobotRig>,
    step: u64,
}

impl World {
    /// Advances the world by one step, robot `i` driven by `cmds[i]`.
    ///
    /// The stages run in this order: events due at the step's start, then the forces of the
    /// step are cleared and applied anew (each robot's rotors and servos, the downwash, the
    /// scripted disturbances and loads), rapier steps, and the contact forces and each robot's
    /// sensors are read from the new state. Errors before anything moves unless there is one
    /// valid command per robot.
    pub fn step(&mut self, cmds: &[Command]) -> Result<()> {
        self.check_commands(cmds)?;
        let t = self.time();
        self.apply_scheduled_events(t);
        self.reset_forces();
        for (r, cmd) in cmds.iter().enumerate() {
            // A command latency fault hands the actuators an older command.
            let delayed = self.robots[r].faults.delayed_command(t, cmd);
            let late = delayed.as_ref().unwrap_or(cmd);
            self.drive_rotors(r, late);
            self.drive_servos(r, late);
            // The recorded command is the controller's, not the one the actuators got.
            self.robots[r].thrust_cmd.copy_from_slice(&cmd.thrust);
        }
        self.apply_downwash();
        self.apply_loads(t);
        let patch = self.robots[0].faults.floor_patch(t);
        let floor = crate::faults::FloorHook { ground: self.scene.ground, patch };
        self.physics.step_with_events(&floor, &());
        self.step += 1;
        self.read_contacts();
        for r in 0..self.robots.len() {
            self.read_sensors(r);
        }
        Ok(())
    }

    fn check_commands(&self, cmds: &[Command]) -> Result<()> {
        let several = self.robots.len() > 1;
        if cmds.len() != self.robots.len() {
            return Err(HydrusError::invalid(
                "commands",
                format!("{} commands", cmds.len()),
                format!("expected one per robot ({})", self.robots.len()),
            ));
        }
        for (i, (cmd, r)) in cmds.iter().zip(&self.robots).enumerate() {
            check_command(cmd, r.links.len())
                .map_err(|e| if several { e.under(&format!("commands[{i}]")) } else { e })?;
        }
        Ok(())
    }

    /// Injects `fault` into robot `r` from the next step on (its random stream drawn from the
    /// robot's sensor seed and the fault's number).
    ///
    /// # Errors
    /// [`HydrusError::InvalidParams`] for a bad robot index.
    pub fn add_fault(&mut self, r: usize, fault: crate::faults::Fault) -> Result<()> {
        let k = self.robots.len();
        let Some(rig) = self.robots.get_mut(r) else {
            return Err(HydrusError::invalid("robot", r, format!("expected < {k}")));
        };
        let seed = rig.params.seed;
        if let crate::faults::FaultKind::SlipperyFloor(_) = fault.kind {
            let hook = ActiveHooks::MODIFY_SOLVER_CONTACTS;
            self.physics.colliders[self.scene.ground].set_active_hooks(hook);
        }
        rig.faults.add(fault, seed);
        Ok(())
    }

    /// The faults injected into robot `r`, in the order they were added.
    pub fn faults(&self, r: usize) -> Vec<crate::faults::Fault> {
        self.robots.get(r).map_or_else(Vec::new, |rig| rig.faults.faults().cloned().collect())
    }

    /// Robot `r` of this world, read-only (what a controller's sensors and a recording read).
    ///
    /// # Panics
    /// If `r` is not a robot of this world.
    pub fn robot(&self, r: usize) -> RobotView<'_> {
        assert!(r < self.robots.len(), "robot {r} of {}", self.robots.len());
        RobotView { world: self, index: r }
    }

    /// Number of robots.
    pub fn robot_count(&self) -> usize {
        self.robots.len()
    }

    /// The simulation parameters (robot 0's sensor seed).
    pub fn params(&self) -> &SimParams {
        &self.params
    }

    /// The box parameters, if there is a box.
    pub fn box_params(&self) -> Option<&BoxParams> {
        self.scene.box_params.as_ref()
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
        self.scene.box_handles.map(|(h, _)| {
            let rb = &self.physics.bodies[h];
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
        self.scene.box_ground
    }

    /// Downwash force (N) and torque about the box centre (N·m) of every robot's jets, last
    /// step, world.
    pub fn downwash(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.scene.downwash
    }

    /// Robot–robot contacts so far: the number of steps with one, and the largest contact force
    /// between two robots, N ((0, 0) when they never touched).
    pub fn robot_contact(&self) -> (u64, f64) {
        self.scene.robot_contact
    }

    /// The rapier body of `b` of robot `robot`, if it exists (a box or a payload may not; the
    /// robot index only matters for a link).
    fn body_handle(&self, robot: usize, b: BodyRef) -> Option<RigidBodyHandle> {
        match b {
            BodyRef::Link(i) => self.robots.get(robot)?.links.get(i).copied(),
            BodyRef::Box => self.scene.box_handles.map(|(h, _)| h),
            BodyRef::Payload => self.scene.payload.as_ref().map(|p| p.body),
        }
    }

    /// Errors naming the robot, the body or the value unless body `b` of robot `robot` can
    /// carry a load: an existing link, the box when there is one, or the payload (which acts
    /// only while the bar exists).
    fn check_body(&self, robot: usize, b: BodyRef, field: &str) -> Result<()> {
        match b {
            BodyRef::Link(i) => {
                let Some(r) = self.robots.get(robot) else {
                    return Err(HydrusError::invalid("robot", robot, "no such robot"));
                };
                if i >= r.links.len() {
                    return Err(HydrusError::invalid(format!("{field}.body"), i, "no such link"));
                }
            }
            BodyRef::Box if self.scene.box_handles.is_none() => {
                return Err(HydrusError::invalid(
                    format!("{field}.body"),
                    "box",
                    "the world has no box",
                ));
            }
            BodyRef::Box | BodyRef::Payload => {}
        }
        Ok(())
    }
}
