//! The integration tests of `hydrus_sim`, one binary (linked once): one module per property
//! of the world, the run loop and the missions, each opening with what it checks.

mod common;

mod aero_world;
mod allocations;
mod closed_loop;
mod coop_mission;
mod determinism;
mod env_stepper;
mod grasp_flight;
mod grasp_sensors;
mod ground_friction;
mod mission_flight;
mod multi_world;
mod params_protocol;
mod physics;
mod pivot_statics;
mod probe;
mod robust_mission;
mod trajectory_layout;
mod tumble;
