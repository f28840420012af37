//! Control: the interface between the robot's brain and the world (sensor readings in,
//! actuator commands out) and, in later modules, the controllers themselves.
//!
//! The controller sees only [`Sensors`], never the simulator's ground truth.

use nalgebra::{UnitQuaternion, Vector3};

pub mod care;
pub mod fault_monitor;
pub mod flight;
pub mod interaction;
pub mod lqi;
pub mod mission;
pub mod pivot_estimator;
pub mod reference;

/// A 6-axis force/torque reading: force N, torque N·m, in the sensor frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    /// Force, N.
    pub force: Vector3<f64>,
    /// Torque about the sensor origin, N·m.
    pub torque: Vector3<f64>,
}

/// A motion-capture sample of the baselink frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MocapSample {
    /// Position of the baselink frame origin, world, m.
    pub position: Vector3<f64>,
    /// Orientation of the baselink frame in the world.
    pub orientation: UnitQuaternion<f64>,
    /// Linear velocity of the baselink origin, world, m/s.
    pub velocity: Vector3<f64>,
    /// Angular velocity, baselink frame, rad/s.
    pub angular_velocity: Vector3<f64>,
    /// Time the sample was taken, s.
    pub stamp: f64,
}

impl Default for MocapSample {
    fn default() -> Self {
        Self {
            position: Vector3::zeros(),
            orientation: UnitQuaternion::identity(),
            velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
            stamp: 0.0,
        }
    }
}

/// An IMU sample in the baselink frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuSample {
    /// Angular velocity, rad/s.
    pub gyro: Vector3<f64>,
    /// Specific force (acceleration minus gravity), m/s².
    pub accel: Vector3<f64>,
}

/// Everything the controller may read at one control tick.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Sensors {
    /// Simulation time, s.
    pub time: f64,
    /// The latest motion-capture sample (held between samples).
    pub mocap: MocapSample,
    /// `true` on the tick a new motion-capture sample arrived.
    pub mocap_fresh: bool,
    /// IMU sample of this tick.
    pub imu: ImuSample,
    /// Joint encoder angles, rad (n − 1).
    pub joint_angle: Vec<f64>,
    /// Joint rates from the encoders, rad/s (n − 1).
    pub joint_rate: Vec<f64>,
    /// FT sensors at the head and tail end effectors: the contact wrench on each end effector,
    /// in its link's axes at the sphere centre (filtered).
    pub ft: [Wrench; 2],
}

/// How the joint servos are driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum JointMode {
    /// The servo's own PD tracks `joint_target` (a position servo).
    #[default]
    Position,
    /// The servo applies `joint_torque` (limited by the effort limit).
    Torque,
}

/// Actuator commands for one tick.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Command {
    /// Rotor thrust commands, N (n).
    pub thrust: Vec<f64>,
    /// Joint angle targets for [`JointMode::Position`], rad (n − 1).
    pub joint_target: Vec<f64>,
    /// Joint torques for [`JointMode::Torque`], N·m (n − 1).
    pub joint_torque: Vec<f64>,
    /// Which of the two joint commands the servos follow.
    pub joint_mode: JointMode,
}

impl Command {
    /// A command for `n` links: zero thrust, the given joint targets, position mode.
    pub fn new(n: usize, joint_target: &[f64]) -> Self {
        Self {
            thrust: vec![0.0; n],
            joint_target: joint_target.to_vec(),
            joint_torque: vec![0.0; n.saturating_sub(1)],
            joint_mode: JointMode::Position,
        }
    }
}

/// A controller run by the simulator at every physics tick (it keeps its own slower rates).
pub trait Controller {
    /// Reads `sensors` and writes the actuator commands into `cmd`.
    fn update(&mut self, sensors: &Sensors, cmd: &mut Command);

    /// Names of the internal signals the controller exposes for logging.
    fn signal_names(&self) -> &[&'static str] {
        &[]
    }

    /// Values of the internal signals after the last update, in the order of the names.
    fn signals(&self) -> &[f64] {
        &[]
    }

    /// `true` once the controller's task is complete (the run loop may stop early).
    fn finished(&self) -> bool {
        false
    }
}

/// A borrowed controller is a controller: a run loop can step controllers it does not own.
impl<C: Controller + ?Sized> Controller for &mut C {
    fn update(&mut self, sensors: &Sensors, cmd: &mut Command) {
        (**self).update(sensors, cmd);
    }
    fn signal_names(&self) -> &[&'static str] {
        (**self).signal_names()
    }
    fn signals(&self) -> &[f64] {
        (**self).signals()
    }
    fn finished(&self) -> bool {
        (**self).finished()
    }
}
