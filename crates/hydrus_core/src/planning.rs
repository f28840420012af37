//! Offline planning: the pivot force plan (Sec. V), its k-contact generalisation and the grasp
//! configuration (Sec. IV).

pub mod approach;
pub mod capability;
pub mod force_plan;
pub mod grasp_config;
pub mod multi_plan;
mod qp;
pub mod tumble;

pub use force_plan::{PivotPlan, PlanOptions, PlanSolver, PlannerWeights, WarmStart, plan_pivot};
pub use grasp_config::{
    GraspCandidates, GraspLoad, GraspMethod, GraspOptions, GraspOutcome, GraspReason, GraspResult,
    GraspTask, GraspWeights, evaluate_grasp, grasp_outcome, optimize_grasp, optimize_grasp_with,
};
pub use multi_plan::{
    ForceLimit, GraspContact, MultiPlan, MultiPlanOptions, PivotContact, plan_pivot_multi,
};
