//! `hydrus_sim`: the world `hydrus_pivot` flies in.
//!
//! HYDRUS (one rigid body per link, revolute joints about z), the box and the ground in
//! rapier3d-f64 with `enhanced-determinism`; rotors with lag, saturation and drag moment;
//! joint servos; rotor downwash on the box and ground effect; motion capture, IMU, encoders and
//! 6-axis FT sensors with seeded noise. The run loop lives here, in Rust: Python crosses the
//! boundary once per run. Conventions are those of `hydrus_core` (SI units, z up).

pub mod aero;
pub mod convert;
pub mod coop;
pub mod env;
pub mod faults;
pub mod mission;
pub mod params;
pub mod probe;
pub mod run;
pub mod sensors;
pub mod trajectory;
pub mod world;

pub use coop::{CoopGrasp, CoopMission, CoopRole, CoopRun};
pub use env::{PivotEnv, step_batch};
pub use mission::{MissionRun, PivotMission, grasp_world};
pub use params::SimParams;
pub use run::{OpenLoop, Runner, TickHook, fly_with, run, run_with};
pub use trajectory::Trajectory;
pub use world::{
    BodyRef, BodyState, Contacts, Disturbance, Event, InitialState, Load, RobotSpec, RobotView,
    Scheduled, SimWorld, World, robot_seed,
};
