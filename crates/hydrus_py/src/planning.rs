//! `plan_pivot`: the sequential grasp-force QP, returned as a dict of numpy arrays.

use hydrus_core::planning::{
    PlanOptions, PlanSolver, PlannerWeights, WarmStart, plan_pivot as core_plan,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::conv;
use crate::errors::{invalid, to_py};
use crate::params::PyBoxParams;

fn mat2(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<[[f64; 2]; 2]> {
    let (_, v) = conv::matrix(obj, field, Some(2), 2)?;
    Ok([[v[0], v[1]], [v[2], v[3]]])
}

fn pairs<'py>(py: Python<'py>, v: &[[f64; 2]]) -> PyResult<Bound<'py, PyAny>> {
    Ok(conv::to_array2(py, v.len(), 2, v.iter().flatten().copied().collect())?.into_any())
}

/// Runs the planner; see `hydrus_pivot.planning.plan_pivot` for the documented API.
#[pyfunction]
#[pyo3(signature = (box_params, mu, mu_ee, step_deg, grasp_from_end, v_eps, w_r, w_delta, warm_start, squeeze_safety, min_margin, solver))]
pub fn plan_pivot<'py>(
    py: Python<'py>,
    box_params: PyRef<'py, PyBoxParams>,
    mu: f64,
    mu_ee: f64,
    step_deg: f64,
    grasp_from_end: f64,
    v_eps: f64,
    w_r: &Bound<'py, PyAny>,
    w_delta: &Bound<'py, PyAny>,
    warm_start: &str,
    squeeze_safety: f64,
    min_margin: f64,
    solver: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let solver = match solver {
        "clarabel" => PlanSolver::Clarabel,
        "exact" => PlanSolver::Exact,
        other => {
            return Err(invalid(
                "solver",
                format!("{other:?}"),
                "must be \"clarabel\" or \"exact\"",
            ));
        }
    };
    let warm_start = match warm_start {
        "zero" => WarmStart::Zero,
        "solve" => WarmStart::Solve,
        other => {
            return Err(invalid(
                "warm_start",
                format!("{other:?}"),
                "must be \"zero\" or \"solve\"",
            ));
        }
    };
    let b = box_params.inner.clone();
    let opts = PlanOptions {
        mu,
        mu_ee,
        step_deg,
        grasp_from_end,
        weights: PlannerWeights {
            v_eps,
            w_r: mat2(w_r, "weights.w_r")?,
            w_delta: mat2(w_delta, "weights.w_delta")?,
        },
        warm_start,
        squeeze_safety,
        min_margin,
        gravity: hydrus_core::params::GRAVITY,
        solver,
    };
    let plan = py.detach(|| core_plan(&b, &opts)).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("angle", conv::to_array1(py, &plan.angle))?;
    d.set_item("grasp_force", pairs(py, &plan.grasp_force)?)?;
    d.set_item("ground_force", pairs(py, &plan.ground_force)?)?;
    d.set_item("friction_residual", conv::to_array1(py, &plan.friction_residual))?;
    d.set_item("cone_margin", pairs(py, &plan.cone_margin)?)?;
    d.set_item("grasp_point", pairs(py, &plan.grasp_point)?)?;
    d.set_item("box_com", pairs(py, &plan.box_com)?)?;
    d.set_item("squeeze_force", conv::to_array1(py, &plan.squeeze_force))?;
    d.set_item("iterations", numpy::PyArray1::from_slice(py, &plan.iterations))?;
    d.set_item("status", plan.status)?;
    d.set_item("solve_time", conv::to_array1(py, &plan.solve_time))?;
    Ok(d)
}
