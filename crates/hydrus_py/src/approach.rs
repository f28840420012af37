//! The approach planner of the grasp from flight (`plan_approach`, `max_separation`) and the
//! mission's `approach` argument.

use hydrus_core::control::mission::Regrasp;
use hydrus_core::planning::approach::{
    ApproachParams, ApproachPlan, ApproachStart, BoxEnd, BoxPose, max_separation as core_max,
    plan_approach as core_plan,
};
use hydrus_sim::mission::ApproachSpec;
use nalgebra::Vector3;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::conv;
use crate::errors::to_py;
use crate::model::PyRobotModel;
use crate::params::{PyApproachParams, PyBoxParams, params_arg};

/// The box end from its name.
fn end_arg(end: &str) -> PyResult<BoxEnd> {
    BoxEnd::parse(end).map_err(to_py)
}

/// The mission's `approach` keywords as an [`ApproachSpec`] (`None`: the robot starts grasped).
pub(crate) fn approach_arg(
    approach: Option<&Bound<'_, PyAny>>,
    end: &str,
    then_pivot: bool,
    then_regrasp: bool,
    box_offset: Option<&Bound<'_, PyAny>>,
) -> PyResult<Option<ApproachSpec>> {
    let Some(a) = approach.filter(|a| !a.is_none()) else { return Ok(None) };
    let params = params_arg::<_, PyApproachParams>(Some(a), "approach", ApproachParams::default)?;
    let offset = match box_offset {
        Some(o) if !o.is_none() => {
            let v = conv::vector(o, "box_offset", 2)?;
            [v[0], v[1]]
        }
        _ => [0.0, 0.0],
    };
    Ok(Some(ApproachSpec {
        params,
        end: end_arg(end)?,
        then_pivot,
        box_offset: offset,
        then_regrasp,
    }))
}

/// The plan as a dict of arrays (see `_core.pyi`).
pub(crate) fn plan_dict<'py>(py: Python<'py>, p: &ApproachPlan) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let keys = p.reference.keys();
    let nj = p.q_open.len();
    d.set_item("time", conv::to_array1(py, &keys.iter().map(|k| k.time).collect::<Vec<_>>()))?;
    let pos: Vec<Vector3<f64>> = keys.iter().map(|k| Vector3::from(k.position)).collect();
    d.set_item("position", conv::vec3s(py, &pos)?)?;
    d.set_item("yaw", conv::to_array1(py, &keys.iter().map(|k| k.yaw).collect::<Vec<_>>()))?;
    let joints: Vec<f64> = keys.iter().flat_map(|k| k.joints.iter().copied()).collect();
    d.set_item("joints", conv::to_array2(py, keys.len(), nj, joints)?)?;
    d.set_item("q_open", conv::to_array1(py, &p.q_open))?;
    d.set_item("q_grasp", conv::to_array1(py, &p.q_grasp))?;
    d.set_item("descent_start", p.descent_start)?;
    d.set_item("touchdown_time", p.touchdown_time)?;
    d.set_item("duration", p.duration)?;
    d.set_item("landed_cog", conv::to_array1(py, p.landed_cog.as_slice()))?;
    d.set_item("landed_yaw", p.landed_yaw)?;
    let (r, q) = p.grasp_root;
    d.set_item("grasp_root", conv::to_array1(py, &[r.x, r.y, r.z, q.i, q.j, q.k, q.w]))?;
    d.set_item("grasp_points", conv::vec3s(py, &p.grasp_points)?)?;
    d.set_item("face_normals", conv::vec3s(py, &p.face_normals)?)?;
    let c = &p.clearance;
    d.set_item(
        "clearance_time",
        conv::to_array1(py, &c.iter().map(|s| s.time).collect::<Vec<_>>()),
    )?;
    d.set_item("clearance", conv::to_array1(py, &c.iter().map(|s| s.parts).collect::<Vec<_>>()))?;
    d.set_item(
        "sphere_clearance",
        conv::to_array1(py, &c.iter().map(|s| s.spheres).collect::<Vec<_>>()),
    )?;
    d.set_item("min_clearance", p.min_clearance)?;
    d.set_item("peak_tilt", p.peak_tilt)?;
    d.set_item("transit_z", p.transit_z)?;
    d.set_item("gate_z", p.gate_z)?;
    Ok(d)
}

/// One grasp from flight's outcome as a dict (see `Sim.run_mission` in `_core.pyi`).
pub(crate) fn regrasp_dict<'py>(py: Python<'py>, g: &Regrasp) -> PyResult<Bound<'py, PyDict>> {
    let a = PyDict::new(py);
    a.set_item("plan", plan_dict(py, &g.plan)?)?;
    a.set_item("attempts", g.attempts())?;
    a.set_item("closed_at", g.closed_at)?;
    a.set_item("touchdown_at", g.touchdown_at)?;
    a.set_item("failures", g.failures.clone())?;
    match g.check {
        Some(c) => {
            let cd = PyDict::new(py);
            cd.set_item("squeeze_error", c.squeeze_error)?;
            cd.set_item("normal_angle_deg", c.normal_angle_deg)?;
            cd.set_item("slip_m", c.slip)?;
            cd.set_item("skew_m", c.skew)?;
            a.set_item("check", cd)?;
        }
        None => a.set_item("check", py.None())?,
    }
    Ok(a)
}

/// Plans the approach (see `_core.pyi`).
#[pyfunction]
#[pyo3(signature = (model, r#box, q_grasp, start_root, start_yaw, start_q, box_pose = None, end = "far", params = None, upright = false))]
#[allow(clippy::too_many_arguments)]
pub fn plan_approach<'py>(
    py: Python<'py>,
    model: PyRef<'py, PyRobotModel>,
    r#box: PyRef<'py, PyBoxParams>,
    q_grasp: &Bound<'py, PyAny>,
    start_root: &Bound<'py, PyAny>,
    start_yaw: f64,
    start_q: &Bound<'py, PyAny>,
    box_pose: Option<&Bound<'py, PyAny>>,
    end: &str,
    params: Option<&Bound<'py, PyAny>>,
    upright: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let m = &model.inner;
    let b = &r#box.inner;
    let nj = m.n_links() - 1;
    let q = conv::vector(q_grasp, "q_grasp", nj)?;
    let root = conv::vector(start_root, "start_root", 3)?;
    let start = ApproachStart {
        root: Vector3::new(root[0], root[1], root[2]),
        yaw: start_yaw,
        q: conv::vector(start_q, "start_q", nj)?,
    };
    let pose = match box_pose {
        Some(p) if !p.is_none() => {
            let v = conv::vector(p, "box_pose", 3)?;
            BoxPose { x: v[0], y: v[1], yaw: v[2], upright }
        }
        // Where a world puts a box without a pose: flat with its pivot edge at the origin.
        _ => BoxPose { x: b.length / 2.0, y: 0.0, yaw: 0.0, upright },
    };
    let p = params_arg::<_, PyApproachParams>(params, "params", ApproachParams::default)?;
    let end = end_arg(end)?;
    let plan = py.detach(|| core_plan(m, b, pose, end, &q, &start, &p)).map_err(to_py)?;
    plan_dict(py, &plan)
}

/// The widest the spheres open, centre to centre, m (see `_core.pyi`).
#[pyfunction]
pub fn max_separation(model: PyRef<'_, PyRobotModel>) -> f64 {
    core_max(&model.inner)
}
