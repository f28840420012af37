//! `plan_pivot` and the `PivotPlan` it returns: the Rust plan, wrapped, read as numpy arrays.

use hydrus_core::planning::{
    PivotPlan, PlanOptions, PlanSolver, PlannerWeights, WarmStart, plan_pivot as core_plan,
};
use numpy::PyArray1;
use pyo3::prelude::*;

use crate::conv;
use crate::errors::{invalid, to_py};
use crate::params::{PyBoxParams, PyRobotParams};

fn mat2(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<[[f64; 2]; 2]> {
    let (_, v) = conv::matrix(obj, field, Some(2), 2)?;
    Ok([[v[0], v[1]], [v[2], v[3]]])
}

fn pairs<'py>(py: Python<'py>, v: &[[f64; 2]]) -> PyResult<Bound<'py, PyAny>> {
    Ok(conv::to_array2(py, v.len(), 2, v.iter().flatten().copied().collect())?.into_any())
}

/// `(N, 2)` rows of an array-like, as pairs.
fn pairs_arg(obj: &Bound<'_, PyAny>, field: &str, rows: usize) -> PyResult<Vec<[f64; 2]>> {
    let (_, v) = conv::matrix(obj, field, Some(rows), 2)?;
    Ok(v.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
}

/// The sequential force plan (see `_core.pyi`), a frozen wrapper of the Rust `PivotPlan`.
#[pyclass(name = "PivotPlan", module = "hydrus_pivot._core", frozen, eq, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct PyPivotPlan {
    /// The wrapped plan.
    pub inner: PivotPlan,
}

#[pymethods]
impl PyPivotPlan {
    /// A plan from its arrays (as read back from a file); lengths and values are checked.
    #[new]
    #[pyo3(signature = (angle, grasp_force, ground_force, friction_residual, cone_margin, grasp_point, box_com, squeeze_force, iterations, status, solve_time))]
    fn py_new(
        angle: &Bound<'_, PyAny>,
        grasp_force: &Bound<'_, PyAny>,
        ground_force: &Bound<'_, PyAny>,
        friction_residual: &Bound<'_, PyAny>,
        cone_margin: &Bound<'_, PyAny>,
        grasp_point: &Bound<'_, PyAny>,
        box_com: &Bound<'_, PyAny>,
        squeeze_force: &Bound<'_, PyAny>,
        iterations: Vec<u32>,
        status: Vec<String>,
        solve_time: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let n = conv::array(angle, "angle")?.len()?;
        let angle = conv::vector(angle, "angle", n)?;
        let vec_n = |o: &Bound<'_, PyAny>, f: &str| conv::vector(o, f, n);
        let inner = PivotPlan {
            grasp_force: pairs_arg(grasp_force, "grasp_force", n)?,
            ground_force: pairs_arg(ground_force, "ground_force", n)?,
            friction_residual: vec_n(friction_residual, "friction_residual")?,
            cone_margin: pairs_arg(cone_margin, "cone_margin", n)?,
            grasp_point: pairs_arg(grasp_point, "grasp_point", n)?,
            box_com: pairs_arg(box_com, "box_com", n)?,
            squeeze_force: vec_n(squeeze_force, "squeeze_force")?,
            solve_time: vec_n(solve_time, "solve_time")?,
            angle,
            iterations,
            status,
        };
        if inner.iterations.len() != n || inner.status.len() != n {
            return Err(invalid(
                "iterations/status",
                format!("{} / {}", inner.iterations.len(), inner.status.len()),
                &format!("expected {n} entries each"),
            ));
        }
        hydrus_core::control::mission::PivotTable::from(&inner).validate().map_err(to_py)?;
        Ok(Self { inner })
    }

    fn __len__(&self) -> usize {
        self.inner.angle.len()
    }
    #[getter]
    fn angle<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array1(py, &self.inner.angle)
    }
    #[getter]
    fn grasp_force<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pairs(py, &self.inner.grasp_force)
    }
    #[getter]
    fn ground_force<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pairs(py, &self.inner.ground_force)
    }
    #[getter]
    fn friction_residual<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array1(py, &self.inner.friction_residual)
    }
    #[getter]
    fn cone_margin<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pairs(py, &self.inner.cone_margin)
    }
    #[getter]
    fn grasp_point<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pairs(py, &self.inner.grasp_point)
    }
    #[getter]
    fn box_com<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pairs(py, &self.inner.box_com)
    }
    #[getter]
    fn squeeze_force<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array1(py, &self.inner.squeeze_force)
    }
    #[getter]
    fn iterations<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let v: Vec<i64> = self.inner.iterations.iter().map(|&i| i64::from(i)).collect();
        PyArray1::from_vec(py, v)
    }
    #[getter]
    fn status(&self) -> Vec<String> {
        self.inner.status.clone()
    }
    #[getter]
    fn solve_time<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array1(py, &self.inner.solve_time)
    }
    fn __repr__(&self) -> String {
        let a = &self.inner.angle;
        format!(
            "PivotPlan({} steps, {:.1}..{:.1} deg)",
            a.len(),
            a.first().copied().unwrap_or(f64::NAN).to_degrees(),
            a.last().copied().unwrap_or(f64::NAN).to_degrees()
        )
    }
}

/// Runs the planner; see `hydrus_pivot.planning.plan_pivot` for the documented API.
#[pyfunction]
#[pyo3(signature = (robot, box_params, mu, step_deg, grasp_from_end, v_eps, w_r, w_delta, warm_start, squeeze_safety, min_margin, min_normal, solver))]
pub fn plan_pivot(
    py: Python<'_>,
    robot: PyRef<'_, PyRobotParams>,
    box_params: PyRef<'_, PyBoxParams>,
    mu: f64,
    step_deg: f64,
    grasp_from_end: f64,
    v_eps: f64,
    w_r: &Bound<'_, PyAny>,
    w_delta: &Bound<'_, PyAny>,
    warm_start: &str,
    squeeze_safety: f64,
    min_margin: f64,
    min_normal: f64,
    solver: &str,
) -> PyResult<PyPivotPlan> {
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
        min_normal,
        solver,
        ..PlanOptions::new(&robot.inner, &b).map_err(to_py)?
    };
    let plan = py.detach(|| core_plan(&b, &opts)).map_err(to_py)?;
    Ok(PyPivotPlan { inner: plan })
}
