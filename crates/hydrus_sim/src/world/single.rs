//! The one-robot world: a [`World`] with exactly one robot, stepped with one command, whose
//! robot queries read robot 0. Everything else (the box, the loads, the events, the
//! read-backs) is the world's own API, reached through `Deref`.

use std::ops::{Deref, DerefMut};

use nalgebra::{UnitQuaternion, Vector3};

use hydrus_core::control::{Command, Sensors};
use hydrus_core::error::Result;
use hydrus_core::{BoxParams, RobotModel, RobotParams};

use super::{Contacts, RobotSpec, RobotView, World};
use crate::params::SimParams;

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

/// The world with one robot (robot 0 of its [`World`]).
pub struct SimWorld {
    world: World,
}

impl SimWorld {
    /// Builds the world; errors on bad parameters, a wrong `q` length or overlapping bodies
    /// (the fields named as they are here, without a robot index).
    pub fn new(
        robot: &RobotParams,
        box_params: Option<&BoxParams>,
        params: &SimParams,
        init: &InitialState,
    ) -> Result<Self> {
        let spec = RobotSpec {
            params: robot.clone(),
            q: init.q.clone(),
            position: init.robot_position,
            orientation: init.robot_orientation,
        };
        let world = World::new(std::slice::from_ref(&spec), box_params, init.box_pose, params)?;
        Ok(Self { world })
    }

    /// Advances the world by one time step with command `cmd` ([`World::step`]).
    pub fn step(&mut self, cmd: &Command) -> Result<()> {
        self.world.step(std::slice::from_ref(cmd))
    }

    /// The robot.
    pub fn rig(&self) -> RobotView<'_> {
        self.world.robot(0)
    }

    /// The robot model used to build the world.
    pub fn model(&self) -> &RobotModel {
        &self.world.robots[0].model
    }

    /// Pose (origin, orientation) of link `i`'s frame, world.
    pub fn link_pose(&self, i: usize) -> (Vector3<f64>, UnitQuaternion<f64>) {
        self.rig().link_pose(i)
    }

    /// Total mass (kg), centre of mass and its velocity (world) of the robot bodies.
    pub fn robot_com(&self) -> (f64, Vector3<f64>, Vector3<f64>) {
        self.rig().robot_com()
    }

    /// Joint angles (rad) and rates (rad/s), ground truth.
    pub fn joint_state(&self) -> (Vec<f64>, Vec<f64>) {
        self.rig().joint_state()
    }

    /// Contact forces of the last step.
    pub fn contacts(&self) -> &Contacts {
        self.rig().contacts()
    }

    /// Sensor readings after the last step.
    pub fn sensors(&self) -> &Sensors {
        self.rig().sensors()
    }

    /// Rotor thrust after lag, saturation and ground effect (N), and the ground-effect factors.
    pub fn rotor_thrust(&self) -> (&[f64], &[f64]) {
        self.rig().rotor_thrust()
    }

    /// The world of several robots this is (for the API that names a robot).
    pub fn into_world(self) -> World {
        self.world
    }
}

impl Deref for SimWorld {
    type Target = World;
    fn deref(&self) -> &World {
        &self.world
    }
}

impl DerefMut for SimWorld {
    fn deref_mut(&mut self) -> &mut World {
        &mut self.world
    }
}
