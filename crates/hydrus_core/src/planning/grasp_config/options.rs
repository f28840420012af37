//! The optimizer's options: the score weights, the search method, the task and the load cases
//! (steps of the force plan) a grasp must carry.

use crate::error::{HydrusError, Result};
use crate::planning::PivotPlan;

/// Weights λ of the score J (dimensionless, ≥ 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspWeights {
    /// λ_var on the normalised thrust variance (default 1).
    pub thrust_var: f64,
    /// λ_mt on the normalised control authority (a reward; default 1).
    pub authority: f64,
    /// λ_sum on the normalised squared joint torques τᵀτ (default 1).
    pub torque_sum: f64,
    /// λ_τ on the normalised variance of the joint torques (default 1).
    pub torque_var: f64,
}

impl Default for GraspWeights {
    fn default() -> Self {
        Self { thrust_var: 1.0, authority: 1.0, torque_sum: 1.0, torque_var: 1.0 }
    }
}

/// How the three normalised authority axes are combined into mt_n(q).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AuthorityCombine {
    /// Mean of the normalised axes (default).
    Mean,
    /// The weakest normalised axis.
    Min,
}

/// How [`super::optimize_grasp`] searches the candidate family.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraspMethod {
    /// The full grid for n ≤ 4 or at most one free parameter, else the scalable search.
    Auto,
    /// Every point of the grid (exhaustive).
    Grid,
    /// Coarse sub-grid, then pattern search down to the resolution ([`super::search`]).
    Search,
}

impl GraspMethod {
    /// The method actually used for `n_links` links and `free` gridded parameters.
    pub fn resolve(self, n_links: usize, free: usize) -> Self {
        match self {
            Self::Auto if n_links <= 4 || free <= 1 => Self::Grid,
            Self::Auto => Self::Search,
            other => other,
        }
    }

    /// `auto`, `grid` or `search`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Grid => "grid",
            Self::Search => "search",
        }
    }
}

/// What the grasp must do with the box, which sets the region the robot must keep clear of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraspTask {
    /// Turn it about the pivot edge from 0° to 90°: the strip it sweeps ([`super::box_strip`]).
    Pivot,
    /// Lift it lying flat: its footprint at θ = 0 ([`super::box_footprint`]).
    Lift,
}

/// Options of [`super::optimize_grasp`].
#[derive(Debug, Clone, PartialEq)]
pub struct GraspOptions {
    /// Mirror-equal joints (S = 0) when `true` (default); the asymmetric search otherwise.
    pub symmetric: bool,
    /// Grid resolution of the free joints, degrees (> 0; default 0.5).
    pub resolution_deg: f64,
    /// Score weights.
    pub weights: GraspWeights,
    /// Thrust margin: every rotor within `[thrust_min + m, thrust_max − m]`, N (default 1).
    pub thrust_margin: f64,
    /// Half-width of link beams and arms for the box check, m (default 0.02).
    pub beam_radius: f64,
    /// How the authority axes are combined (default mean).
    pub authority_combine: AuthorityCombine,
    /// Reference configuration of the authority scales (default 2π/n per joint, clamped to
    /// the joint limits), rad.
    pub reference_q: Option<Vec<f64>>,
    /// How the family is searched (default [`GraspMethod::Auto`]).
    pub method: GraspMethod,
    /// What the grasp does with the box (default [`GraspTask::Pivot`]).
    pub task: GraspTask,
    /// Largest estimated run time accepted, s (> 0; default 60): a longer search is refused
    /// before it runs.
    pub max_seconds: f64,
}

impl Default for GraspOptions {
    fn default() -> Self {
        Self {
            symmetric: true,
            resolution_deg: 0.5,
            weights: GraspWeights::default(),
            thrust_margin: 1.0,
            beam_radius: 0.02,
            authority_combine: AuthorityCombine::Mean,
            reference_q: None,
            method: GraspMethod::Auto,
            task: GraspTask::Pivot,
            max_seconds: 60.0,
        }
    }
}

/// Largest number of grid points of the free joints (the asymmetric search of a robot with many
/// joints grows as (range / resolution)^(n − 2)).
pub const MAX_GRID_POINTS: usize = 20_000_000;

/// One load case: a step of the force plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspLoad {
    /// Box angle θ of the step, rad.
    pub angle: f64,
    /// Total force f_R of both end effectors on the box (world x along the box axis, z), N.
    pub grasp_force: [f64; 2],
    /// Squeeze force per end effector, N.
    pub squeeze_force: f64,
}

impl GraspLoad {
    /// The plan's worst step (largest |f_R|; the first of equal ones): [`GraspLoad::worst_of`]
    /// over [`GraspLoad::every_step`].
    pub fn worst(plan: &PivotPlan) -> Result<Self> {
        Self::worst_of(&Self::every_step(plan))
    }

    /// The worst of `loads`, the one with the largest |f_R| (N; the first of equal ones), e.g.
    /// the worst step of a plan given as its list of steps.
    ///
    /// Errors: [`HydrusError::InvalidParams`] naming `plan` when `loads` is empty.
    pub fn worst_of(loads: &[GraspLoad]) -> Result<Self> {
        let k = (0..loads.len())
            .max_by(|&i, &j| {
                let n = |k: usize| loads[k].grasp_force[0].hypot(loads[k].grasp_force[1]);
                n(i).total_cmp(&n(j)).then(j.cmp(&i))
            })
            .ok_or_else(|| HydrusError::invalid("plan", "0 steps", "the plan is empty"))?;
        Ok(loads[k])
    }

    /// Every step of the plan.
    pub fn every_step(plan: &PivotPlan) -> Vec<Self> {
        (0..plan.grasp_force.len()).map(|k| Self::step(plan, k)).collect()
    }

    fn step(plan: &PivotPlan, k: usize) -> Self {
        Self {
            angle: plan.angle.get(k).copied().unwrap_or(f64::NAN),
            grasp_force: plan.grasp_force[k],
            squeeze_force: plan.squeeze_force[k],
        }
    }
}
