//! `capability` and `lift_statics`: the lift and pivot mass limits of a box shape and the
//! statics of one lift, returned as dicts.

use hydrus_core::planning::GraspOptions;
use hydrus_core::planning::capability::{
    CapabilityOptions, Check, Limit, capability as core_capability, lift_box,
    lift_check as core_lift_check, lift_statics as core_lift_statics,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::conv;
use crate::errors::{invalid, to_py};
use crate::grasp::method_arg;
use crate::interrupt::watched;
use crate::model::PyRobotModel;
use crate::params::PyBoxParams;

fn options(
    squeeze_safety: f64,
    resolution_deg: f64,
    thrust_margin: f64,
    method: Option<&Bound<'_, PyAny>>,
    mass_tolerance: f64,
) -> PyResult<CapabilityOptions> {
    Ok(CapabilityOptions {
        squeeze_safety,
        grasp: GraspOptions {
            resolution_deg,
            thrust_margin,
            method: method_arg(method)?,
            ..Default::default()
        },
        mass_tolerance,
        ..Default::default()
    })
}

fn check_dict<'py>(py: Python<'py>, c: &Check) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("mass", c.mass)?;
    d.set_item("violation", c.violation.map(|v| v.kind()))?;
    d.set_item("q", c.q.as_ref().map(|q| conv::to_array1(py, q)))?;
    let counts = PyDict::new(py);
    for (r, k) in &c.counts {
        counts.set_item(r.kind(), *k)?;
    }
    d.set_item("counts", counts)?;
    d.set_item("message", &c.message)?;
    Ok(d)
}

fn limit_dict<'py>(py: Python<'py>, l: &Limit) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("mass", l.mass)?;
    d.set_item("next_mass", l.next_mass)?;
    d.set_item("binding", l.binding.kind())?;
    d.set_item("q", l.q.as_ref().map(|q| conv::to_array1(py, q)))?;
    let checks: Vec<Bound<'py, PyDict>> =
        l.checks.iter().map(|c| check_dict(py, c)).collect::<PyResult<_>>()?;
    d.set_item("checks", checks)?;
    Ok(d)
}

fn box_arg<'py>(b: &Bound<'py, PyAny>) -> PyResult<hydrus_core::params::BoxParams> {
    let b = b
        .cast::<PyBoxParams>()
        .map_err(|_| invalid("box", conv::short_repr(b), "expected BoxParams"))?;
    Ok(b.get().inner.clone())
}

/// The lift and pivot limits of one box shape; see `hydrus_pivot.capability`.
#[pyfunction]
#[pyo3(signature = (model, box_params, squeeze_safety = 3.0, resolution_deg = 0.5, thrust_margin = 1.0, method = None, mass_tolerance = 0.01, progress = None))]
#[allow(clippy::too_many_arguments)]
pub fn capability<'py>(
    py: Python<'py>,
    model: PyRef<'py, PyRobotModel>,
    box_params: &Bound<'py, PyAny>,
    squeeze_safety: f64,
    resolution_deg: f64,
    thrust_margin: f64,
    method: Option<&Bound<'py, PyAny>>,
    mass_tolerance: f64,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let b = box_arg(box_params)?;
    let opts = options(squeeze_safety, resolution_deg, thrust_margin, method, mass_tolerance)?;
    let m = &model.inner;
    let c = watched(py, progress, |p| core_capability(m, &b, &opts, p))?;
    let d = PyDict::new(py);
    d.set_item("lift", limit_dict(py, &c.lift)?)?;
    d.set_item("pivot", limit_dict(py, &c.pivot)?)?;
    d.set_item("ratio", c.ratio())?;
    Ok(d)
}

/// The statics of lifting `box_params` (at its mass) in configuration `q`; see
/// `hydrus_pivot.capability.lift_statics`.
#[pyfunction]
#[pyo3(signature = (model, box_params, q, squeeze_safety = 3.0, thrust_margin = 1.0))]
pub fn lift_statics<'py>(
    py: Python<'py>,
    model: PyRef<'py, PyRobotModel>,
    box_params: &Bound<'py, PyAny>,
    q: &Bound<'py, PyAny>,
    squeeze_safety: f64,
    thrust_margin: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let b = box_arg(box_params)?;
    let q = conv::vector(q, "q", model.inner.n_links() - 1)?;
    let opts = options(squeeze_safety, 0.5, thrust_margin, None, 0.01)?;
    let s = core_lift_statics(&model.inner, &b, &q, &opts).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("mass", s.mass)?;
    d.set_item("q", conv::to_array1(py, &s.q))?;
    d.set_item("hover_thrust", conv::to_array1(py, &s.hover_thrust))?;
    d.set_item("joint_torque", conv::to_array1(py, &s.joint_torque))?;
    d.set_item(
        "ee_force",
        conv::to_array2(py, 2, 3, s.ee_force.iter().flatten().copied().collect())?,
    )?;
    d.set_item(
        "ee_position",
        conv::to_array2(py, 2, 3, s.ee_position.iter().flatten().copied().collect())?,
    )?;
    d.set_item("cog", conv::to_array1(py, &s.cog))?;
    d.set_item("squeeze", s.squeeze)?;
    d.set_item("friction_use", s.friction_use)?;
    d.set_item("singular_ratio", s.singular_ratio)?;
    d.set_item("violation", s.violation.map(|v| v.kind()))?;
    d.set_item("grasp_reason", s.grasp_reason.map(|r| r.kind()))?;
    d.set_item("grasp_from_end", lift_box(&b).grasp_from_end)?;
    Ok(d)
}

/// Whether `box_params` can be lifted at its mass, and the configuration; see
/// `hydrus_pivot.capability.lift_grasp`.
#[pyfunction]
#[pyo3(signature = (model, box_params, squeeze_safety = 3.0, thrust_margin = 1.0, progress = None))]
pub fn lift_check<'py>(
    py: Python<'py>,
    model: PyRef<'py, PyRobotModel>,
    box_params: &Bound<'py, PyAny>,
    squeeze_safety: f64,
    thrust_margin: f64,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let b = box_arg(box_params)?;
    let opts = options(squeeze_safety, 0.5, thrust_margin, None, 0.01)?;
    let m = &model.inner;
    let c = watched(py, progress, |p| core_lift_check(m, &b, &opts, p))?;
    check_dict(py, &c)
}
