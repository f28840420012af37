//! The simulated world: ground, box and the HYDRUS chain in rapier3d-f64, with actuators,
//! aerodynamics, sensors and scripted disturbances.
//!
//! This file holds the `SimWorld` type, its state queries and [`SimWorld::step`], which runs the
//! stages of one step in order; each stage lives in the submodule its name says:
//!
//! | stage                                 | file                   |
//! |---------------------------------------|------------------------|
//! | build the world (`SimWorld::new`)     | `world/build.rs`       |
//! | apply scheduled events (payload)      | `world/events.rs`      |
//! | reset forces, downwash, disturbances  | `world/loads.rs`       |
//! | rotors, joint servos                  | `world/actuators.rs`   |
//! | physics step                          | rapier's pipeline      |
//! | contact-force readout                 | `world/contacts.rs`    |
//! | sensors                               | `world/sensors.rs`     |
//!
//! Contact model (measured on this scene before committing): impulse revolute joints (half the
//! step cost of multibody joints, and multibody contacts creep on the grasp), contact recycling
//! off (otherwise the grasp creeps ~20 mm per radian), Coulomb friction (so tangential forces
//! can be read), contact softness 200 Hz / ζ = 1 (0.08 mm penetration at 20 N). Friction
//! coefficients combine by multiplication with the box's own coefficient set to 1: box–ground
//! is exactly `BoxParams::mu` and sphere–box exactly `EndEffectorParams::friction`.

mod actuators;
mod build;
mod contacts;
mod events;
mod loads;
mod multi;
mod probe;
mod sensors;

use nalgebra::{UnitQuaternion, Vector3};
use rapier3d_f64::prelude::*;

use hydrus_core::control::{Command, Sensors};
use hydrus_core::error::Result;
use hydrus_core::{BoxParams, RobotModel};

use crate::convert::{rot_to_n, to_n};
use crate::params::SimParams;
use crate::sensors::{ForceTorque, Imu, Mocap};

use actuators::{RotorState, check_command};
pub use contacts::Contacts;
use contacts::PairWrench;
use events::Payload;
pub use events::{Event, Scheduled};
pub use loads::Disturbance;
pub use multi::{MultiWorld, RobotSpec, RobotView, robot_seed};
pub use probe::{ColliderReadback, MassReadback, ShapeReadback};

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
    /// Advances the world by one time step with command `cmd`.
    ///
    /// The stages run in this order: events due at the step's start, then the forces of the
    /// step are cleared and applied anew (rotors, servos, downwash, disturbances), rapier
    /// steps, and the contact forces and the sensors are read from the new state.
    pub fn step(&mut self, cmd: &Command) -> Result<()> {
        check_command(cmd, self.links.len())?;
        let t = self.time();
        self.apply_scheduled_events(t);
        self.reset_forces();
        self.drive_rotors(cmd);
        self.drive_servos(cmd);
        self.apply_downwash();
        self.apply_disturbances(t);
        self.world.step();
        self.step += 1;
        self.read_contacts();
        self.read_sensors();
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

    /// The rapier body of `b`, if it exists (a box or a payload may not).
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
}

impl crate::trajectory::RecordSource for SimWorld {
    fn model(&self) -> &RobotModel {
        SimWorld::model(self)
    }
    fn time(&self) -> f64 {
        SimWorld::time(self)
    }
    fn link_pose(&self, i: usize) -> (Vector3<f64>, UnitQuaternion<f64>) {
        SimWorld::link_pose(self, i)
    }
    fn link_twist(&self, i: usize) -> (Vector3<f64>, Vector3<f64>) {
        SimWorld::link_twist(self, i)
    }
    fn robot_com(&self) -> (f64, Vector3<f64>, Vector3<f64>) {
        SimWorld::robot_com(self)
    }
    fn joint_truth(&self) -> &[(f64, f64)] {
        &self.joint_truth
    }
    fn last_command(&self) -> (&[f64], &[f64]) {
        SimWorld::last_command(self)
    }
    fn rotor_thrust(&self) -> (&[f64], &[f64]) {
        SimWorld::rotor_thrust(self)
    }
    fn contacts(&self) -> &Contacts {
        SimWorld::contacts(self)
    }
    fn sensors(&self) -> &Sensors {
        SimWorld::sensors(self)
    }
    fn box_state(&self) -> Option<BodyState> {
        SimWorld::box_state(self)
    }
    fn box_angle(&self) -> Option<f64> {
        SimWorld::box_angle(self)
    }
    fn downwash(&self) -> (Vector3<f64>, Vector3<f64>) {
        SimWorld::downwash(self)
    }
    fn payload_attached(&self) -> bool {
        SimWorld::payload_attached(self)
    }
}
