//! `fly_cooperative`: the cooperative ground pivot (several robots, one box) in one call.

use hydrus_core::control::flight::FlightParams;
use hydrus_core::control::mission::MissionParams;
use hydrus_sim::{CoopMission, MultiWorld, SimParams};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::conv;
use crate::errors::{invalid, to_py};
use crate::interrupt::watched;
use crate::params::{
    PyBoxParams, PyFlightParams, PyMissionParams, PyRobotParams, PySimParams, params_arg,
};
use crate::planning::multi_plan_dict;
use crate::sim::{disturbance_arg, mission_dict};

/// `[{"robot": r, "body": .., "force": .., ...}]` (the keywords of `Sim.add_disturbance` and
/// the robot) as `(robot, Disturbance)`.
fn disturbances_arg(obj: &Bound<'_, PyAny>) -> PyResult<Vec<(usize, hydrus_sim::Disturbance)>> {
    let mut out = Vec::new();
    for (i, item) in obj.try_iter()?.enumerate() {
        let item = item?;
        let d = item
            .cast::<PyDict>()
            .map_err(|_| invalid(&format!("disturbances[{i}]"), "?", "must be a dict"))?;
        let need = |k: &str| -> PyResult<Bound<'_, PyAny>> {
            d.get_item(k)?
                .ok_or_else(|| invalid(&format!("disturbances[{i}].{k}"), "missing", "is required"))
        };
        let robot: usize = need("robot")?.extract().map_err(|_| {
            invalid(&format!("disturbances[{i}].robot"), "?", "must be a robot index >= 0")
        })?;
        let num = |k: &str, default: f64| -> PyResult<f64> {
            match d.get_item(k)? {
                Some(v) => v.extract::<f64>().map_err(|_| {
                    invalid(&format!("disturbances[{i}].{k}"), "?", "must be a number")
                }),
                None => Ok(default),
            }
        };
        let torque = d.get_item("torque")?;
        let point = d.get_item("point")?;
        let dist = disturbance_arg(
            &need("body")?,
            &need("force")?,
            torque.as_ref(),
            point.as_ref(),
            num("start", 0.0)?,
            num("end", f64::INFINITY)?,
        )?;
        out.push((robot, dist));
    }
    Ok(out)
}

/// Flies the cooperative ground pivot (see `_core.pyi`).
#[pyfunction]
#[pyo3(signature = (robot, box_params, q_grasp, grasp_from_end, sim = None, mission = None, flight = None, squeeze_safety = 3.0, max_duration = 90.0, record_every = 10, disturbances = None, progress = None))]
#[allow(clippy::too_many_arguments)]
pub fn fly_cooperative<'py>(
    py: Python<'py>,
    robot: PyRef<'py, PyRobotParams>,
    box_params: PyRef<'py, PyBoxParams>,
    q_grasp: &Bound<'py, PyAny>,
    grasp_from_end: &Bound<'py, PyAny>,
    sim: Option<PyRef<'py, PySimParams>>,
    mission: Option<&Bound<'py, PyAny>>,
    flight: Option<&Bound<'py, PyAny>>,
    squeeze_safety: f64,
    max_duration: f64,
    record_every: i64,
    disturbances: Option<&Bound<'py, PyAny>>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let every = usize::try_from(record_every)
        .ok()
        .filter(|&k| k >= 1)
        .ok_or_else(|| invalid("record_every", record_every, "must be a whole number >= 1"))?;
    let r = robot.inner.clone();
    let b = box_params.inner.clone();
    let q = conv::vector(q_grasp, "q_grasp", r.n_links() - 1)?;
    let from_end = conv::array(grasp_from_end, "grasp_from_end")?.as_slice()?.to_vec();
    let (mut coop, specs) =
        CoopMission::ground(&r, &b, &q, &from_end, squeeze_safety).map_err(to_py)?;
    coop.params = params_arg::<_, PyMissionParams>(mission, "mission", || MissionParams {
        estimation: false,
        ..MissionParams::default()
    })?;
    coop.flight = params_arg::<_, PyFlightParams>(flight, "flight", FlightParams::contact)?;
    let sim = sim.map_or_else(SimParams::default, |s| s.inner.clone());
    let mut world = MultiWorld::new(&specs, Some(&b), None, &sim).map_err(to_py)?;
    if let Some(ds) = disturbances.filter(|d| !d.is_none()) {
        for (robot, d) in disturbances_arg(ds)? {
            world.add_disturbance(robot, d).map_err(to_py)?;
        }
    }
    let w = &mut world;
    let c = &coop;
    let run = watched(py, progress, |p| c.fly(w, max_duration, every, p))?;
    let robots = PyList::empty(py);
    for (t, ctl) in run.trajectories.into_iter().zip(&run.controllers) {
        robots.append(mission_dict(py, t, ctl)?)?;
    }
    let plan = &coop.plan;
    let k = from_end.len();
    let p = multi_plan_dict(py, plan, k)?;
    p.set_item(
        "grasp_box",
        PyArray1::from_vec(py, coop.grasp_box.iter().flatten().copied().collect())
            .reshape([k, 2])?,
    )?;
    let out = PyDict::new(py);
    out.set_item("robots", robots)?;
    out.set_item("plan", p)?;
    out.set_item("q_grasp", conv::to_array1(py, &q))?;
    Ok(out)
}
