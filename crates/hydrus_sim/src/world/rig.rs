//! One robot of the world: its rig (links, joints and colliders in the physics world, the
//! actuator state, its sensors and noise streams, its contact readout) and the read-only view
//! of it that controllers, recordings and tests use.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rapier3d_f64::prelude::*;

use hydrus_core::control::Sensors;
use hydrus_core::{RobotModel, RobotParams};

use super::actuators::RotorState;
use super::contacts::{Contacts, PairWrench};
use super::loads::Load;
use super::{BodyState, World};
use crate::convert::{rot_to_n, to_n};
use crate::faults::FaultSet;
use crate::params::SimParams;
use crate::sensors::{ForceTorque, Imu, Mocap};

/// One robot of a [`World`]: its parameters and where it starts.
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
/// one-robot world draws the same noise whatever robots follow, and a SplitMix64-style mix of
/// the two for the others, so no two robots share a noise stream.
pub fn robot_seed(seed: u64, index: usize) -> u64 {
    if index == 0 {
        return seed;
    }
    let mut z = seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// What the world keeps of one robot.
pub(super) struct RobotRig {
    pub(super) model: RobotModel,
    /// The world's parameters with this robot's sensor seed.
    pub(super) params: SimParams,
    pub(super) links: Vec<RigidBodyHandle>,
    pub(super) joints: Vec<ImpulseJointHandle>,
    pub(super) spheres: Option<[ColliderHandle; 2]>,
    /// The colliders other than the spheres (beam, guard, feet of each link), insertion order.
    pub(super) parts: Vec<ColliderHandle>,
    pub(super) rotors: RotorState,
    /// Applied joint torques of the last step, N·m.
    pub(super) joint_torque: Vec<f64>,
    /// Ground-truth (angle, rate) of each joint, refreshed with the sensors after every step
    /// (the servos, the encoders and the recording all read it).
    pub(super) joint_truth: Vec<(f64, f64)>,
    /// The last thrust command, N.
    pub(super) thrust_cmd: Vec<f64>,
    pub(super) contacts: Contacts,
    /// Scratch of the contact readout, kept to avoid an allocation per step: per collider
    /// (parts, then the spheres) the wrench from the ground, the box and the payload.
    pub(super) table: Vec<[Option<PairWrench>; 3]>,
    /// Loads set on the links, applied every step while set.
    pub(super) loads: Vec<Option<Load>>,
    pub(super) mocap: Mocap,
    pub(super) imu: Imu,
    pub(super) ft: [ForceTorque; 2],
    pub(super) sensors: Sensors,
    /// The faults injected into this robot (none in a healthy run).
    pub(super) faults: FaultSet,
}

/// One robot of a [`World`] seen on its own: its state, sensors and contacts, with the box and
/// the ground it shares.
#[derive(Clone, Copy)]
pub struct RobotView<'a> {
    pub(super) world: &'a World,
    pub(super) index: usize,
}

impl<'a> RobotView<'a> {
    fn rig(&self) -> &'a RobotRig {
        &self.world.robots[self.index]
    }

    /// Which robot this is.
    pub fn index(&self) -> usize {
        self.index
    }

    /// The world the robot is in.
    pub fn world(&self) -> &'a World {
        self.world
    }

    /// The robot's model.
    pub fn model(&self) -> &'a RobotModel {
        &self.rig().model
    }

    /// The world's parameters with this robot's sensor seed.
    pub fn params(&self) -> &'a SimParams {
        &self.rig().params
    }

    /// Pose (origin, orientation) of link `i`'s frame, world.
    pub fn link_pose(&self, i: usize) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let rb = &self.world.physics.bodies[self.rig().links[i]];
        (to_n(rb.translation()), rot_to_n(*rb.rotation()))
    }

    /// Velocity of link `i`'s frame origin and its angular velocity, world.
    pub fn link_twist(&self, i: usize) -> (Vector3<f64>, Vector3<f64>) {
        let rb = &self.world.physics.bodies[self.rig().links[i]];
        (to_n(rb.velocity_at_point(rb.translation())), to_n(rb.angvel()))
    }

    /// Total mass (kg), centre of mass and its velocity (world) of the robot's bodies.
    pub fn robot_com(&self) -> (f64, Vector3<f64>, Vector3<f64>) {
        let mut m = 0.0;
        let mut c = Vector3::zeros();
        let mut v = Vector3::zeros();
        for &h in &self.rig().links {
            let rb = &self.world.physics.bodies[h];
            m += rb.mass();
            c += to_n(rb.center_of_mass()) * rb.mass();
            v += to_n(rb.linvel()) * rb.mass();
        }
        (m, c / m, v / m)
    }

    /// Robot inertia about its centre of mass, world axes, kg·m² (from rapier's bodies).
    pub fn robot_inertia(&self) -> Matrix3<f64> {
        let (_, com, _) = self.robot_com();
        let mut total = Matrix3::zeros();
        for &h in &self.rig().links {
            let rb = &self.world.physics.bodies[h];
            let local = rb.mass_properties().local_mprops.reconstruct_inertia_matrix();
            let r = rot_to_n(*rb.rotation()).to_rotation_matrix().into_inner();
            let li = Matrix3::from_fn(|i, j| local.col(j)[i]);
            let d = to_n(rb.center_of_mass()) - com;
            total += r * li * r.transpose()
                + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * rb.mass();
        }
        total
    }

    /// (angle rad, rate rad/s) of each joint, ground truth.
    pub fn joint_truth(&self) -> &'a [(f64, f64)] {
        &self.rig().joint_truth
    }

    /// Joint angles (rad) and rates (rad/s), ground truth.
    pub fn joint_state(&self) -> (Vec<f64>, Vec<f64>) {
        self.joint_truth().iter().copied().unzip()
    }

    /// The robot's contact forces of the last step (the box's ground force is the world's).
    pub fn contacts(&self) -> &'a Contacts {
        &self.rig().contacts
    }

    /// The robot's sensor readings after the last step.
    pub fn sensors(&self) -> &'a Sensors {
        &self.rig().sensors
    }

    /// The last thrust command (N) and applied joint torques (N·m).
    pub fn last_command(&self) -> (&'a [f64], &'a [f64]) {
        (&self.rig().thrust_cmd, &self.rig().joint_torque)
    }

    /// Rotor thrust after lag, saturation and ground effect (N), and the ground-effect factors.
    pub fn rotor_thrust(&self) -> (&'a [f64], &'a [f64]) {
        let r = self.rig();
        (&r.rotors.thrust, &r.rotors.ground_factor)
    }

    /// World position of end-effector sphere `k` (0 head, 1 tail), m.
    pub fn sphere_position(&self, k: usize) -> Option<Vector3<f64>> {
        let s = self.rig().spheres?;
        Some(to_n(self.world.physics.colliders[*s.get(k)?].position().translation))
    }

    /// Mass of link `link` as rapier holds it, kg.
    pub fn link_mass(&self, link: usize) -> Option<f64> {
        Some(self.world.physics.bodies[*self.rig().links.get(link)?].mass())
    }

    /// `true` while a payload bar is attached to this robot (a held, unwelded bar counts as
    /// well until it is released).
    pub fn payload_attached(&self) -> bool {
        self.world.scene.payload.as_ref().is_some_and(|p| p.robot == self.index && !p.released)
    }

    /// The box's state, if there is a box.
    pub fn box_state(&self) -> Option<BodyState> {
        self.world.box_state()
    }

    /// Box angle θ, rad, if there is a box.
    pub fn box_angle(&self) -> Option<f64> {
        self.world.box_angle()
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.world.time()
    }
}
