//! Offline planning: the pivot force plan (Sec. V) and, later, the grasp configuration (Sec. IV).

pub mod force_plan;

pub use force_plan::{PivotPlan, PlanOptions, PlanSolver, PlannerWeights, WarmStart, plan_pivot};
