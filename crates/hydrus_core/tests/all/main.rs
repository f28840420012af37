//! The integration tests of `hydrus_core`, one binary (linked once): one module per property
//! of the model, the planners and the controllers, each opening with what it checks.

mod care_common;

mod capability_limits;
mod care_errors;
mod care_robustness;
mod grasp_equilibrium;
mod lab_reference;
mod lqi_closed_loop;
mod multi_plan;
mod pivot_estimator;
mod rotor_loss;
mod statics_balance;
mod tumble;
