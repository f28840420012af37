//! `hydrus_core`: the brain of `hydrus_pivot`.
//!
//! Everything that would run on the real HYDRUS lives here, free of Python and of the physics
//! engine: parameters and their one protocol ([`params`]), the configuration-dependent
//! rigid-body model ([`model`]), the pivot force planner and the grasp optimizer
//! ([`planning`]), and the flight, interaction and mission controllers ([`control`]). The layers
//! and the data flow of one mission are in docs/architecture.md.
//!
//! Conventions (docs/architecture.md §3): SI units, radians, world frame z up, link frames
//! `L_{i+1} = L_i · Trans(l, 0, 0) · RotZ(q_i)` with `L_1` at the head end of the chain, and the
//! CoG frame `C` at the total centre of mass with the baselink's axes.

pub mod control;
pub mod error;
pub mod linalg;
pub mod model;
pub mod params;
pub mod planning;
pub mod progress;
pub mod urdf;

pub use error::{HydrusError, Result};
pub use model::{Configuration, Infeasibility, Part, RobotModel};
pub use params::{BoxParams, EndEffectorParams, LinkParams, Params, RobotParams};
pub use progress::Progress;
