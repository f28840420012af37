//! `optimize_grasp`: the grasp optimizer, its candidates returned as a dict of numpy arrays;
//! `grasp_placement` and `grasp_yaw`: the root pose of the grasp.

use hydrus_core::planning::grasp_config::{
    AuthorityCombine, GraspLoad, GraspMethod, GraspOptions, GraspWeights,
    grasp_placement as core_placement, grasp_yaw as core_yaw, optimize_grasp_with,
};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::conv;
use crate::errors::{invalid, to_py};
use crate::interrupt::watched;
use crate::model::PyRobotModel;
use crate::params::PyBoxParams;

/// A `(rows, cols)` array from row-major data (empty-safe).
fn array2<'py>(
    py: Python<'py>,
    rows: usize,
    cols: usize,
    data: Vec<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    Ok(conv::to_array2(py, rows, cols, data)?.into_any())
}

/// The root (link 1) pose of the grasp as `[x, y, z, qx, qy, qz, qw]` (m; quaternion xyzw).
#[pyfunction]
#[pyo3(signature = (model, q, r#box, theta = 0.0))]
pub fn grasp_placement<'py>(
    py: Python<'py>,
    model: PyRef<'py, PyRobotModel>,
    q: &Bound<'py, PyAny>,
    r#box: PyRef<'py, PyBoxParams>,
    theta: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let q = conv::vector(q, "q", model.inner.n_links() - 1)?;
    let (p, r) = core_placement(&model.inner, &q, &r#box.inner, theta).map_err(to_py)?;
    Ok(conv::to_array1(py, &[p.x, p.y, p.z, r.i, r.j, r.k, r.w]))
}

/// The root yaw of the grasp, rad.
#[pyfunction]
pub fn grasp_yaw(model: PyRef<'_, PyRobotModel>, q: &Bound<'_, PyAny>) -> PyResult<f64> {
    let q = conv::vector(q, "q", model.inner.n_links() - 1)?;
    core_yaw(&model.inner, &q).map_err(to_py)
}

/// The search method from its name (`None`: `auto`).
pub fn method_arg(method: Option<&Bound<'_, PyAny>>) -> PyResult<GraspMethod> {
    let Some(m) = method.filter(|m| !m.is_none()) else { return Ok(GraspMethod::Auto) };
    match conv::text(m, "method")?.as_str() {
        "auto" => Ok(GraspMethod::Auto),
        "grid" => Ok(GraspMethod::Grid),
        "search" => Ok(GraspMethod::Search),
        other => {
            Err(invalid("method", format!("{other:?}"), "must be \"auto\", \"grid\" or \"search\""))
        }
    }
}

/// Runs the optimizer; see `hydrus_pivot.grasp.optimize_grasp` for the documented API.
#[pyfunction]
#[pyo3(signature = (model, box_params, angle, grasp_force, squeeze_force, load_case, symmetric, resolution_deg, weights, thrust_margin, beam_radius, authority_combine, reference_q = None, progress = None, method = None, max_seconds = 60.0))]
pub fn optimize_grasp<'py>(
    py: Python<'py>,
    model: PyRef<'py, PyRobotModel>,
    box_params: &Bound<'py, PyAny>,
    angle: &Bound<'py, PyAny>,
    grasp_force: &Bound<'py, PyAny>,
    squeeze_force: &Bound<'py, PyAny>,
    load_case: &Bound<'py, PyAny>,
    symmetric: bool,
    resolution_deg: f64,
    weights: (f64, f64, f64, f64),
    thrust_margin: f64,
    beam_radius: f64,
    authority_combine: &Bound<'py, PyAny>,
    reference_q: Option<&Bound<'py, PyAny>>,
    progress: Option<&Bound<'py, PyAny>>,
    method: Option<&Bound<'py, PyAny>>,
    max_seconds: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let method = method_arg(method)?;
    // The box and the option names are taken as any object so that a wrong type is an
    // `InvalidParamsError` naming the argument, not pyo3's bare `TypeError`.
    let box_params = box_params
        .cast::<PyBoxParams>()
        .map_err(|_| invalid("box", conv::short_repr(box_params), "expected BoxParams"))?;
    let load_case = conv::text(load_case, "load_case")?;
    let authority_combine = conv::text(authority_combine, "authority_combine")?;
    let (steps, f) = conv::matrix(grasp_force, "plan.grasp_force", None, 2)?;
    let squeeze = conv::vector(squeeze_force, "plan.squeeze_force", steps)?;
    let angle = conv::vector(angle, "plan.angle", steps)?;
    let all: Vec<GraspLoad> = (0..steps)
        .map(|k| GraspLoad {
            angle: angle[k],
            grasp_force: [f[2 * k], f[2 * k + 1]],
            squeeze_force: squeeze[k],
        })
        .collect();
    let loads = match load_case.as_str() {
        "worst" => vec![GraspLoad::worst_of(&all).map_err(to_py)?],
        "all" => all,
        other => {
            return Err(invalid("load_case", format!("{other:?}"), "must be \"worst\" or \"all\""));
        }
    };
    let authority_combine = match authority_combine.as_str() {
        "mean" => AuthorityCombine::Mean,
        "min" => AuthorityCombine::Min,
        other => {
            return Err(invalid(
                "authority_combine",
                format!("{other:?}"),
                "must be \"mean\" or \"min\"",
            ));
        }
    };
    let nj = model.inner.n_links() - 1;
    let reference_q = match reference_q {
        Some(o) if !o.is_none() => Some(conv::vector(o, "reference_q", nj)?),
        _ => None,
    };
    let opts = GraspOptions {
        symmetric,
        resolution_deg,
        weights: GraspWeights {
            thrust_var: weights.0,
            authority: weights.1,
            torque_sum: weights.2,
            torque_var: weights.3,
        },
        thrust_margin,
        beam_radius,
        authority_combine,
        reference_q,
        method,
        max_seconds,
        ..Default::default()
    };
    let b = box_params.get().inner.clone();
    let m = &model.inner;
    let r = watched(py, progress, |p| optimize_grasp_with(m, &b, &loads, &opts, p))?;
    let c = r.candidates;
    let k = c.len();
    let n = nj + 1;
    let d = PyDict::new(py);
    d.set_item("best", r.best)?;
    d.set_item("method", r.method.name())?;
    d.set_item("q", array2(py, k, nj, c.q)?)?;
    let grid_point: Vec<i64> = c.grid_point.iter().map(|&g| g as i64).collect();
    d.set_item("grid_point", PyArray1::from_vec(py, grid_point))?;
    d.set_item("separation_error", PyArray1::from_vec(py, c.separation_error))?;
    d.set_item("score", PyArray1::from_vec(py, c.score))?;
    d.set_item("terms", array2(py, k, 4, c.terms.iter().flatten().copied().collect())?)?;
    d.set_item("thrust_variance", PyArray1::from_vec(py, c.thrust_variance))?;
    d.set_item("authority", array2(py, k, 3, c.authority.iter().flatten().copied().collect())?)?;
    d.set_item("torque_sum", PyArray1::from_vec(py, c.torque_sum))?;
    d.set_item("torque_variance", PyArray1::from_vec(py, c.torque_variance))?;
    d.set_item("hover_thrust", array2(py, k, n, c.hover_thrust)?)?;
    d.set_item("joint_torque", array2(py, k, nj, c.joint_torque)?)?;
    d.set_item("cog_offset", PyArray1::from_vec(py, c.cog_offset))?;
    let load_index: Vec<i64> = c.load_index.iter().map(|&g| g as i64).collect();
    d.set_item("load_index", PyArray1::from_vec(py, load_index))?;
    let reasons: Vec<&str> = c.reason.iter().map(|r| r.map_or("", |r| r.kind())).collect();
    d.set_item("reason", reasons)?;
    let s = PyDict::new(py);
    s.set_item("thrust_var", r.scales.thrust_var)?;
    s.set_item("authority", conv::to_array1(py, &r.scales.authority))?;
    s.set_item("torque_sum", r.scales.torque_sum)?;
    s.set_item("torque_var", r.scales.torque_var)?;
    s.set_item("reference_q", conv::to_array1(py, &r.scales.reference_q))?;
    d.set_item("scales", s)?;
    match r.strip {
        Some(st) => {
            let sd = PyDict::new(py);
            sd.set_item("x_near", st.x_near)?;
            sd.set_item("x_far", st.x_far)?;
            sd.set_item("half_width", st.half_width)?;
            sd.set_item("link_height", st.link_height)?;
            sd.set_item("theta_far", st.theta_far)?;
            d.set_item("strip", sd)?;
        }
        None => d.set_item("strip", py.None())?,
    }
    d.set_item("free_joints", r.free_joints)?;
    d.set_item("dependent_joints", r.dependent_joints)?;
    let gv: Vec<Bound<'py, PyArray1<f64>>> =
        r.grid_values.iter().map(|v| conv::to_array1(py, v)).collect();
    d.set_item("grid_values", gv)?;
    d.set_item("target_separation", r.target_separation)?;
    let ld = PyDict::new(py);
    ld.set_item("angle", PyArray1::from_vec(py, r.loads.iter().map(|l| l.angle).collect()))?;
    let gf: Vec<f64> = r.loads.iter().flat_map(|l| l.grasp_force).collect();
    ld.set_item("grasp_force", array2(py, r.loads.len(), 2, gf)?)?;
    ld.set_item(
        "squeeze_force",
        PyArray1::from_vec(py, r.loads.iter().map(|l| l.squeeze_force).collect()),
    )?;
    d.set_item("loads", ld)?;
    Ok(d)
}
