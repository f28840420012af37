//! Offline planning: the pivot force plan (Sec. V) and the grasp configuration (Sec. IV).

pub mod capability;
pub mod force_plan;
pub mod grasp_config;

pub use force_plan::{PivotPlan, PlanOptions, PlanSolver, PlannerWeights, WarmStart, plan_pivot};
pub use grasp_config::{
    GraspCandidates, GraspLoad, GraspMethod, GraspOptions, GraspOutcome, GraspReason, GraspResult,
    GraspTask, GraspWeights, evaluate_grasp, grasp_outcome, optimize_grasp, optimize_grasp_with,
};
