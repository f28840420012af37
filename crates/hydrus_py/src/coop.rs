//! `fly_cooperative`: a cooperative mission (several robots, one box: on the ground or in the
//! air) in one call.

use hydrus_core::control::flight::FlightParams;
use hydrus_core::control::mission::MissionParams;
use hydrus_core::planning::grasp_config::BodySide;
use hydrus_sim::{CoopGrasp, CoopMission, CoopRole, SimParams};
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

/// `[{"point": (a, b), "side": "+x" | "-x", "q": [...]}, ...]` as the grasps; in the air only
/// `q` (the layout is fixed), so a point or side there is an error rather than ignored.
fn grasps_arg(obj: &Bound<'_, PyAny>, n_joints: usize, air: bool) -> PyResult<Vec<CoopGrasp>> {
    let mut out = Vec::new();
    for (i, item) in obj.try_iter()?.enumerate() {
        let item = item?;
        let f = |k: &str| format!("grasps[{i}].{k}");
        let d = item
            .cast::<PyDict>()
            .map_err(|_| invalid(&format!("grasps[{i}]"), "?", "must be a dict"))?;
        for key in d.keys() {
            let key: String = key.extract().unwrap_or_default();
            let known = if air {
                ["q"].contains(&key.as_str())
            } else {
                ["point", "side", "q"].contains(&key.as_str())
            };
            if !known {
                let why = if air {
                    "in the air only `q` is given (A holds the pivot end, B the far end)"
                } else {
                    "expected point, side, q"
                };
                return Err(invalid(&f(&key), "given", why));
            }
        }
        let need = |k: &str| -> PyResult<Bound<'_, PyAny>> {
            d.get_item(k)?.ok_or_else(|| invalid(&f(k), "missing", "is required"))
        };
        let q = conv::vector(&need("q")?, &f("q"), n_joints)?;
        if air {
            out.push(CoopGrasp { point: [0.0, 0.0], side: BodySide::PlusX, q });
            continue;
        }
        let p = conv::vector(&need("point")?, &f("point"), 2)?;
        let side = match conv::text(&need("side")?, &f("side"))?.as_str() {
            "+x" => BodySide::PlusX,
            "-x" => BodySide::MinusX,
            other => return Err(invalid(&f("side"), other, "must be \"+x\" or \"-x\"")),
        };
        out.push(CoopGrasp { point: [p[0], p[1]], side, q });
    }
    Ok(out)
}

/// Flies a cooperative mission (see `_core.pyi`).
#[pyfunction]
#[pyo3(signature = (robot, box_params, grasps, mode = "ground", height = 0.5, sim = None, mission = None, flight = None, squeeze_safety = 3.0, max_duration = 90.0, record_every = 10, disturbances = None, progress = None))]
#[allow(clippy::too_many_arguments)]
pub fn fly_cooperative<'py>(
    py: Python<'py>,
    robot: PyRef<'py, PyRobotParams>,
    box_params: PyRef<'py, PyBoxParams>,
    grasps: &Bound<'py, PyAny>,
    mode: &str,
    height: f64,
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
    let air = match mode {
        "ground" => false,
        "air" => true,
        other => return Err(invalid("mode", other, "must be \"ground\" or \"air\"")),
    };
    let gs = grasps_arg(grasps, r.n_links() - 1, air)?;
    let mut coop = if air {
        if gs.len() != 2 {
            return Err(invalid("grasps", format!("{} grasps", gs.len()), "the air mode has two"));
        }
        CoopMission::air(&r, &b, &gs[0].q, &gs[1].q, height, squeeze_safety)
    } else {
        CoopMission::ground(&r, &b, &gs, squeeze_safety)
    }
    .map_err(to_py)?;
    coop.params = params_arg::<_, PyMissionParams>(mission, "mission", MissionParams::default)?;
    coop.flight = params_arg::<_, PyFlightParams>(flight, "flight", FlightParams::contact)?;
    let sim = sim.map_or_else(SimParams::default, |s| s.inner.clone());
    let mut world = coop.world(&b, &sim).map_err(to_py)?;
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
    let k = plan.grasp_force.first().map_or(0, Vec::len);
    let p = multi_plan_dict(py, plan, k)?;
    let n = coop.grasps.len();
    let points: Vec<f64> = coop.grasps.iter().flat_map(|g| g.point).collect();
    let out = PyDict::new(py);
    out.set_item("robots", robots)?;
    out.set_item("plan", p)?;
    out.set_item("grasp_box", PyArray1::from_vec(py, points).reshape([n, 2])?)?;
    out.set_item("pivot_box", conv::to_array1(py, &coop.pivot_box))?;
    let roles: Vec<String> = coop
        .roles
        .iter()
        .map(|r| match r {
            CoopRole::Grasp(c) => format!("grasp {c}"),
            CoopRole::Pivot => "pivot".into(),
        })
        .collect();
    out.set_item("roles", roles)?;
    out.set_item("airborne", coop.airborne())?;
    let sides: Vec<&str> =
        coop.grasps.iter().map(|g| if g.side == BodySide::PlusX { "+x" } else { "-x" }).collect();
    out.set_item("sides", sides)?;
    let q = PyList::empty(py);
    for g in &coop.grasps {
        q.append(conv::to_array1(py, &g.q))?;
    }
    out.set_item("q_grasp", q)?;
    let contact = PyDict::new(py);
    contact.set_item("steps", run.robot_contact.0)?;
    contact.set_item("max_force_n", run.robot_contact.1)?;
    out.set_item("robot_contact", contact)?;
    Ok(out)
}
