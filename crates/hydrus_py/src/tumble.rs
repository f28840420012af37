//! The tumble planner (`plan_tumble`), the sequence planner (`plan_tumble_sequence`) and the
//! mission's `tumble` argument.

use hydrus_core::control::mission::Tumble;
use hydrus_core::planning::approach::{ApproachParams, BoxPose};
use hydrus_core::planning::tumble::{
    TumbleGoal, TumbleParams, TumblePlan, TumbleSequence, plan_sequence, plan_tumble as core_plan,
};
use hydrus_core::planning::{PlanOptions, PlanSolver};
use hydrus_core::{Params, RobotModel};
use hydrus_sim::mission::TumbleSpec;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::conv;
use crate::errors::to_py;
use crate::params::{PyApproachParams, PyBoxParams, PyRobotParams, PyTumbleParams, params_arg};

/// The mission's `tumble` keywords as a [`TumbleSpec`] (`None`: the pivot).
pub(crate) fn tumble_arg(
    tumble: Option<&Bound<'_, PyAny>>,
    tumbles: i64,
    stand_up: bool,
    regrasp: Option<&Bound<'_, PyAny>>,
) -> PyResult<Option<TumbleSpec>> {
    let Some(t) = tumble.filter(|t| !t.is_none()) else { return Ok(None) };
    let params = params_arg::<_, PyTumbleParams>(Some(t), "tumble", TumbleParams::default)?;
    let approach = params_arg::<_, PyApproachParams>(regrasp, "regrasp", ApproachParams::default)?;
    let tumbles = usize::try_from(tumbles).ok().ok_or_else(|| {
        to_py(hydrus_core::HydrusError::invalid("tumbles", tumbles, "must be >= 0"))
    })?;
    Ok(Some(TumbleSpec { params, tumbles, stand_up, approach }))
}

/// A tumble plan as a dict of arrays (see `_core.pyi`).
fn plan_dict<'py>(py: Python<'py>, p: &TumblePlan) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let pairs = |v: &[[f64; 2]]| v.iter().flatten().copied().collect::<Vec<f64>>();
    let n = p.angle.len();
    d.set_item("angle", conv::to_array1(py, &p.angle))?;
    let edge: Vec<f64> = p.edge.iter().map(|e| f64::from(*e)).collect();
    d.set_item("edge", conv::to_array1(py, &edge))?;
    for (name, v) in [
        ("grasp_force", &p.grasp_force),
        ("ground_force", &p.ground_force),
        ("grasp_point", &p.grasp_point),
        ("box_com", &p.box_com),
        ("clearance", &p.clearance),
    ] {
        d.set_item(name, conv::to_array2(py, v.len(), 2, pairs(v))?)?;
    }
    for (name, v) in [
        ("friction_residual", &p.friction_residual),
        ("squeeze_force", &p.squeeze_force),
        ("tilt", &p.tilt),
        ("utilisation", &p.utilisation),
        ("edge_moment", &p.edge_moment),
    ] {
        d.set_item(name, conv::to_array1(py, v))?;
    }
    let regime: Vec<&str> = p.regime.iter().map(|r| r.name()).collect();
    d.set_item("regime", regime)?;
    d.set_item("tip_angle", p.tip_angle)?;
    d.set_item("top_angle", p.top_angle)?;
    d.set_item("release_angle", p.release_angle)?;
    d.set_item("lands_grasped", p.lands_grasped)?;
    d.set_item("release_limit", &p.release_limit)?;
    let drop = PyDict::new(py);
    drop.set_item("fall_angle", p.drop.fall_angle)?;
    drop.set_item("com_drop", p.drop.com_drop)?;
    drop.set_item("angular_speed", p.drop.angular_speed)?;
    drop.set_item("end_speed", p.drop.end_speed)?;
    d.set_item("drop", drop)?;
    d.set_item("displacement", p.displacement)?;
    d.set_item("steps", n)?;
    Ok(d)
}

/// Plans a tumble (see `_core.pyi`).
#[pyfunction]
#[pyo3(signature = (robot, r#box, q_grasp, squeeze_safety = None, params = None))]
pub fn plan_tumble<'py>(
    py: Python<'py>,
    robot: PyRef<'py, PyRobotParams>,
    r#box: PyRef<'py, PyBoxParams>,
    q_grasp: &Bound<'py, PyAny>,
    squeeze_safety: Option<f64>,
    params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let b = r#box.inner.clone();
    let model = RobotModel::new(robot.inner.clone()).map_err(to_py)?;
    let q = conv::vector(q_grasp, "q_grasp", model.n_links() - 1)?;
    let mut opts = PlanOptions {
        solver: PlanSolver::Clarabel,
        ..PlanOptions::new(&robot.inner, &b).map_err(to_py)?
    };
    if let Some(s) = squeeze_safety {
        hydrus_core::error::check_positive("squeeze_safety", s).map_err(to_py)?;
        opts.squeeze_safety = s;
    }
    let p = params_arg::<_, PyTumbleParams>(params, "params", TumbleParams::default)?;
    p.validate().map_err(to_py)?;
    let plan = py.detach(|| core_plan(&model, &b, &q, &opts, &p)).map_err(to_py)?;
    plan_dict(py, &plan)
}

fn pose_dict<'py>(py: Python<'py>, p: &BoxPose) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("x", p.x)?;
    d.set_item("y", p.y)?;
    d.set_item("yaw", p.yaw)?;
    d.set_item("upright", p.upright)?;
    Ok(d)
}

fn sequence_dict<'py>(py: Python<'py>, s: &TumbleSequence) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("tumbles", s.tumbles)?;
    d.set_item("stand_up", s.stand_up)?;
    d.set_item("direction", conv::to_array1(py, &s.direction))?;
    let steps = s
        .steps
        .iter()
        .map(|st| {
            let e = PyDict::new(py);
            e.set_item("stand_up", st.stand_up)?;
            e.set_item("pivot", conv::to_array1(py, &st.pivot))?;
            e.set_item("after", pose_dict(py, &st.after)?)?;
            Ok(e)
        })
        .collect::<PyResult<Vec<_>>>()?;
    d.set_item("steps", steps)?;
    d.set_item("final_pose", pose_dict(py, &s.final_pose)?)?;
    d.set_item("displacement", s.displacement)?;
    d.set_item("goal_error", s.goal_error)?;
    Ok(d)
}

/// Plans a sequence of tumbles (see `_core.pyi`).
#[pyfunction]
#[pyo3(signature = (r#box, start = None, tumbles = None, distance = None))]
pub fn plan_tumble_sequence<'py>(
    py: Python<'py>,
    r#box: PyRef<'py, PyBoxParams>,
    start: Option<&Bound<'py, PyAny>>,
    tumbles: Option<i64>,
    distance: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let b = &r#box.inner;
    let start = match start {
        Some(s) if !s.is_none() => {
            let v = conv::vector(s, "start", 3)?;
            BoxPose { x: v[0], y: v[1], yaw: v[2], upright: false }
        }
        _ => BoxPose { x: b.length / 2.0, y: 0.0, yaw: 0.0, upright: false },
    };
    let goal =
        match (tumbles, distance) {
            (Some(n), None) => TumbleGoal::Tumbles(usize::try_from(n).map_err(|_| {
                to_py(hydrus_core::HydrusError::invalid("tumbles", n, "must be >= 0"))
            })?),
            (None, Some(d)) => TumbleGoal::Distance(d),
            _ => {
                return Err(to_py(hydrus_core::HydrusError::invalid(
                    "tumbles",
                    format!("{tumbles:?} with distance {distance:?}"),
                    "give exactly one of tumbles and distance",
                )));
            }
        };
    let s = plan_sequence(b, start, goal).map_err(to_py)?;
    sequence_dict(py, &s)
}

/// A tumble mission's state as a dict (see `Sim.run_mission` in `_core.pyi`).
pub(crate) fn state_dict<'py>(py: Python<'py>, t: &Tumble) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("tumbles", t.total())?;
    d.set_item("stand_up", t.stand_up())?;
    d.set_item("stood_up", t.stood_up)?;
    d.set_item("top_angle", t.top_angle)?;
    d.set_item("release_angle", t.release_angle)?;
    let rel: Vec<(f64, f64, f64)> = t.releases.iter().map(|(a, b, p)| (*a, *b, p.x)).collect();
    d.set_item("releases", rel)?;
    d.set_item("switches", t.switches.clone())?;
    Ok(d)
}
