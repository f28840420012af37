//! `hydrus_pivot._core`: the compiled half of the `hydrus_pivot` Python package.
//!
//! This crate only converts types and errors; every computation lives in `hydrus_core` and
//! `hydrus_sim`. Python-facing docs are in `python/hydrus_pivot/_core.pyi`.

use pyo3::prelude::*;

mod approach;
mod capability;
mod control;
mod conv;
mod coop;
mod env;
mod errors;
mod grasp;
mod interrupt;
mod model;
mod params;
mod planning;
mod sim;
mod tumble;

/// The compiled module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("GRAVITY", hydrus_core::params::GRAVITY)?;
    let phases: Vec<&str> =
        hydrus_core::control::mission::Phase::ALL.iter().map(|p| p.name()).collect();
    m.add("PHASES", phases)?;
    m.add_class::<params::PyRobotParams>()?;
    m.add_class::<params::PyBoxParams>()?;
    m.add_class::<model::PyRobotModel>()?;
    m.add_class::<model::PyConfiguration>()?;
    m.add_class::<planning::PyPivotPlan>()?;
    m.add_function(wrap_pyfunction!(planning::plan_pivot, m)?)?;
    m.add_function(wrap_pyfunction!(planning::plan_pivot_multi, m)?)?;
    m.add_function(wrap_pyfunction!(grasp::optimize_grasp, m)?)?;
    m.add_function(wrap_pyfunction!(grasp::grasp_placement, m)?)?;
    m.add_function(wrap_pyfunction!(grasp::grasp_yaw, m)?)?;
    m.add_function(wrap_pyfunction!(capability::capability, m)?)?;
    m.add_function(wrap_pyfunction!(capability::lift_statics, m)?)?;
    m.add_function(wrap_pyfunction!(capability::lift_check, m)?)?;
    m.add_class::<params::PySimParams>()?;
    m.add_class::<params::PyFlightParams>()?;
    m.add_class::<params::PyMissionParams>()?;
    m.add_class::<params::PyInteractionParams>()?;
    m.add_class::<params::PyApproachParams>()?;
    m.add_function(wrap_pyfunction!(approach::plan_approach, m)?)?;
    m.add_function(wrap_pyfunction!(approach::max_separation, m)?)?;
    m.add_class::<params::PyTumbleParams>()?;
    m.add_function(wrap_pyfunction!(tumble::plan_tumble, m)?)?;
    m.add_function(wrap_pyfunction!(tumble::plan_tumble_sequence, m)?)?;
    m.add_class::<sim::PySim>()?;
    m.add_function(wrap_pyfunction!(coop::fly_cooperative, m)?)?;
    m.add_class::<env::PyPivotStepper>()?;
    m.add_function(wrap_pyfunction!(env::step_batch, m)?)?;
    m.add_function(wrap_pyfunction!(control::solve_care, m)?)?;
    m.add_function(wrap_pyfunction!(control::lqi_design, m)?)?;
    m.add_function(wrap_pyfunction!(control::time_care, m)?)?;
    Ok(())
}
