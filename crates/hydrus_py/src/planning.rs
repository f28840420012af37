//! `plan_pivot` and the `PivotPlan` it returns: the Rust plan, wrapped, read as numpy arrays.

use hydrus_core::planning::force_plan::PLAN_STATUSES;
use hydrus_core::planning::{
    ForceLimit, GraspContact, MultiPlan, MultiPlanOptions, PivotContact, PivotPlan, PlanOptions,
    PlanSolver, PlannerWeights, WarmStart, plan_pivot as core_plan, plan_pivot_multi as plan_multi,
};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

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
        let known = |s: &&String| PLAN_STATUSES.contains(&s.as_str());
        if let Some((k, bad)) = inner.status.iter().enumerate().find(|(_, s)| !known(s)) {
            return Err(invalid(
                &format!("status[{k}]"),
                format!("{bad:?}"),
                &format!("expected one of {}", PLAN_STATUSES.join(", ")),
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

/// The plan options from the binding's arguments, around `base` (robot and box defaults).
#[allow(clippy::too_many_arguments)]
fn options(
    base: PlanOptions,
    mu: f64,
    step_deg: f64,
    v_eps: f64,
    w_r: &Bound<'_, PyAny>,
    w_delta: &Bound<'_, PyAny>,
    warm_start: &str,
    squeeze_safety: f64,
    min_margin: f64,
    min_normal: f64,
    solver: &str,
) -> PyResult<PlanOptions> {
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
    Ok(PlanOptions {
        mu,
        step_deg,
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
        ..base
    })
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
    let b = box_params.inner.clone();
    let base = PlanOptions { grasp_from_end, ..PlanOptions::new(&robot.inner, &b).map_err(to_py)? };
    let opts = options(
        base,
        mu,
        step_deg,
        v_eps,
        w_r,
        w_delta,
        warm_start,
        squeeze_safety,
        min_margin,
        min_normal,
        solver,
    )?;
    let plan = py.detach(|| core_plan(&b, &opts)).map_err(to_py)?;
    Ok(PyPivotPlan { inner: plan })
}

fn limit_arg(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<ForceLimit> {
    let v = conv::vector(obj, field, 3)?;
    Ok(ForceLimit { center: [v[0], v[1]], radius: v[2] })
}

/// `(n, k, 2)` array from per-step rows of k pairs.
fn triples<'py>(py: Python<'py>, v: &[Vec<[f64; 2]>], k: usize) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = v.iter().flatten().flatten().copied().collect();
    Ok(PyArray1::from_vec(py, flat).reshape([v.len(), k, 2])?.into_any())
}

/// Runs the k-contact planner; the arguments and the returned arrays are documented in
/// `_core.pyi`.
#[pyfunction]
#[pyo3(signature = (robot, box_params, points, limits, squeeze_max, pivot, pivot_point, pivot_limit, pivot_squeeze_max, mu, step_deg, v_eps, w_r, w_delta, warm_start, squeeze_safety, min_margin, min_normal, solver, share_weight, polygon_sides))]
#[allow(clippy::too_many_arguments)]
pub fn plan_pivot_multi<'py>(
    py: Python<'py>,
    robot: PyRef<'_, PyRobotParams>,
    box_params: PyRef<'_, PyBoxParams>,
    points: &Bound<'_, PyAny>,
    limits: Option<&Bound<'_, PyAny>>,
    squeeze_max: Option<&Bound<'_, PyAny>>,
    pivot: &str,
    pivot_point: &Bound<'_, PyAny>,
    pivot_limit: Option<&Bound<'_, PyAny>>,
    pivot_squeeze_max: Option<f64>,
    mu: f64,
    step_deg: f64,
    v_eps: f64,
    w_r: &Bound<'_, PyAny>,
    w_delta: &Bound<'_, PyAny>,
    warm_start: &str,
    squeeze_safety: f64,
    min_margin: f64,
    min_normal: f64,
    solver: &str,
    share_weight: f64,
    polygon_sides: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let (k, pts) = conv::matrix(points, "points", None, 2)?;
    let lims = match limits {
        Some(l) if !l.is_none() => {
            let (_, v) = conv::matrix(l, "limits", Some(k), 3)?;
            v.chunks_exact(3)
                .map(|c| Some(ForceLimit { center: [c[0], c[1]], radius: c[2] }))
                .collect()
        }
        _ => vec![None; k],
    };
    let squeeze = match squeeze_max {
        Some(s) if !s.is_none() => {
            conv::vector(s, "squeeze_max", k)?.into_iter().map(Some).collect()
        }
        _ => vec![None; k],
    };
    let contacts: Vec<GraspContact> = (0..k)
        .map(|i| GraspContact {
            point: [pts[2 * i], pts[2 * i + 1]],
            limit: lims[i],
            squeeze_max: squeeze[i],
        })
        .collect();
    let pivot = match pivot {
        "ground" => PivotContact::Ground,
        "none" => PivotContact::None,
        "grasp" => {
            let p = conv::vector(pivot_point, "pivot_point", 2)?;
            PivotContact::Grasp(GraspContact {
                point: [p[0], p[1]],
                limit: match pivot_limit {
                    Some(l) if !l.is_none() => Some(limit_arg(l, "pivot_limit")?),
                    _ => None,
                },
                squeeze_max: pivot_squeeze_max,
            })
        }
        other => {
            return Err(invalid(
                "pivot",
                format!("{other:?}"),
                "must be \"ground\", \"grasp\" or \"none\"",
            ));
        }
    };
    let b = box_params.inner.clone();
    let single = PlanOptions::new(&robot.inner, &b).map_err(to_py)?;
    let base = options(
        single,
        mu,
        step_deg,
        v_eps,
        w_r,
        w_delta,
        warm_start,
        squeeze_safety,
        min_margin,
        min_normal,
        solver,
    )?;
    let opts = MultiPlanOptions { base, share_weight, polygon_sides, tilt_limit: None };
    let plan = py.detach(|| plan_multi(&b, &contacts, &pivot, &opts)).map_err(to_py)?;
    multi_plan_dict(py, &plan, k)
}

/// A k-contact plan as a dict of arrays (`n` steps, `k` grasps; keys as `_core.pyi`'s
/// `plan_pivot_multi`): N, m and s as the plan holds them.
pub fn multi_plan_dict<'py>(
    py: Python<'py>,
    plan: &MultiPlan,
    k: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("angle", conv::to_array1(py, &plan.angle))?;
    d.set_item("grasp_force", triples(py, &plan.grasp_force, k)?)?;
    d.set_item("pivot_force", pairs(py, &plan.pivot_force)?)?;
    d.set_item("friction_residual", conv::to_array1(py, &plan.friction_residual))?;
    d.set_item("grasp_point", triples(py, &plan.grasp_point, k)?)?;
    d.set_item("pivot_point", pairs(py, &plan.pivot_point)?)?;
    d.set_item("box_com", pairs(py, &plan.box_com)?)?;
    let rows = |v: &[Vec<f64>]| v.iter().flatten().copied().collect::<Vec<f64>>();
    let n = plan.angle.len();
    d.set_item("squeeze_force", conv::to_array2(py, n, k, rows(&plan.squeeze_force))?)?;
    d.set_item("pivot_squeeze", conv::to_array1(py, &plan.pivot_squeeze))?;
    d.set_item("utilisation", conv::to_array2(py, n, k, rows(&plan.utilisation))?)?;
    let it: Vec<i64> = plan.iterations.iter().map(|&i| i64::from(i)).collect();
    d.set_item("iterations", PyArray1::from_vec(py, it))?;
    d.set_item("status", plan.status.clone())?;
    d.set_item("solve_time", conv::to_array1(py, &plan.solve_time))?;
    Ok(d)
}
