//! `hydrus_core`: the brain of `hydrus_pivot`.
//!
//! Everything that would run on the real HYDRUS lives here, free of Python and of the physics
//! engine: parameters ([`params`]), the configuration-dependent rigid-body model ([`model`]),
//! and (in later modules) the pivot force planner, the grasp optimizer and the controllers.
//!
//! Conventions (DESIGN.md §3): SI units, radians, world frame z up, link frames
//! `L_{i+1} = L_i · Trans(l, 0, 0) · RotZ(q_i)` with `L_1` at the head end of the chain, and the
//! CoG frame `C` at the total centre of mass with the baselink's axes.

pub mod control;
pub mod error;
pub mod linalg;
pub mod model;
pub mod params;
pub mod planning;

pub use error::{HydrusError, Result};
pub use model::{Configuration, Infeasibility, Part, RobotModel};
pub use params::{BoxParams, EndEffectorParams, LinkParams, RobotParams};
