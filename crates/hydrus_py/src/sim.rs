//! The `Sim` wrapper: the simulated world, run from Python once per batch.

use std::sync::Mutex;

use hydrus_core::control::flight::FlightParams;
use hydrus_core::control::interaction::InteractionParams;
use hydrus_core::control::mission::{MissionController, MissionParams};
use hydrus_core::control::reference::{Keyframe, Reference};
use hydrus_core::{HydrusError, RobotParams};
use hydrus_sim::convert::xyzw;
use hydrus_sim::faults::Fault;
use hydrus_sim::probe::{BoxHold, hold_box};
use hydrus_sim::world::ShapeReadback;
use hydrus_sim::{
    BodyRef, Disturbance, Event, InitialState, OpenLoop, PivotMission, Scheduled, SimParams,
    SimWorld, Trajectory, fly_with, run_with,
};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::conv;
use crate::errors::{invalid, to_py};
use crate::interrupt::watched;
use crate::params::{
    PyBoxParams, PyFlightParams, PyInteractionParams, PyMissionParams, PyRobotParams, PySimParams,
    params_arg,
};
use crate::planning::PyPivotPlan;

/// Parses `[{"time": .., "kind": "attach_payload", "mass": .., "radius": ..}, {"time": .., "kind": "release_payload"}]`.
fn events_arg(obj: &Bound<'_, PyAny>) -> PyResult<Vec<Scheduled>> {
    let mut out = Vec::new();
    for (i, item) in obj.try_iter()?.enumerate() {
        let item = item?;
        let d = item
            .cast::<PyDict>()
            .map_err(|_| invalid(&format!("events[{i}]"), "?", "must be a dict"))?;
        let get_f = |k: &str, default: Option<f64>| -> PyResult<f64> {
            match d.get_item(k)? {
                Some(v) => v
                    .extract::<f64>()
                    .map_err(|_| invalid(&format!("events[{i}].{k}"), "?", "must be a number")),
                None => default
                    .ok_or_else(|| invalid(&format!("events[{i}].{k}"), "missing", "is required")),
            }
        };
        let kind: String = d
            .get_item("kind")?
            .ok_or_else(|| invalid(&format!("events[{i}].kind"), "missing", "is required"))?
            .extract()?;
        let event = match kind.as_str() {
            "attach_payload" => Event::AttachPayload {
                mass: get_f("mass", None)?,
                radius: get_f("radius", Some(0.015))?,
                weld: match d.get_item("weld")? {
                    Some(v) => v.extract::<bool>().map_err(|_| {
                        invalid(&format!("events[{i}].weld"), "?", "must be a bool")
                    })?,
                    None => true,
                },
            },
            "release_payload" => Event::ReleasePayload,
            other => {
                return Err(invalid(
                    &format!("events[{i}].kind"),
                    format!("{other:?}"),
                    "expected \"attach_payload\" or \"release_payload\"",
                ));
            }
        };
        out.push(Scheduled { time: get_f("time", None)?, event });
    }
    Ok(out)
}

/// `record_every` as a step count (>= 1), named in the error otherwise.
fn record_every_arg(k: i64) -> PyResult<usize> {
    usize::try_from(k)
        .ok()
        .filter(|&k| k >= 1)
        .ok_or_else(|| invalid("record_every", k, "must be a whole number >= 1"))
}

/// A pose argument: `(3,)` position or `(7,)` position + quaternion `[x, y, z, w]`.
fn pose_arg(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<(Vector3<f64>, UnitQuaternion<f64>)> {
    let a = conv::array(obj, field)?;
    let v = a.as_slice()?.to_vec();
    let p = match v.len() {
        3 | 7 => Vector3::new(v[0], v[1], v[2]),
        n => {
            return Err(invalid(
                field,
                format!("{n} values"),
                "expected (3,) position or (7,) position + quaternion [x, y, z, w]",
            ));
        }
    };
    if !v.iter().all(|x| x.is_finite()) {
        return Err(invalid(field, format!("{v:?}"), "must be finite"));
    }
    let q = if v.len() == 7 {
        let raw = Quaternion::new(v[6], v[3], v[4], v[5]);
        if (raw.norm() - 1.0).abs() > 1e-6 {
            return Err(invalid(field, format!("{v:?}"), "quaternion must have unit norm"));
        }
        UnitQuaternion::from_quaternion(raw)
    } else {
        UnitQuaternion::identity()
    };
    Ok((p, q))
}

/// A body argument: `"box"`, `"payload"` or a link index (0-based).
fn body_arg(body: &Bound<'_, PyAny>) -> PyResult<BodyRef> {
    if let Ok(s) = body.extract::<String>() {
        return match s.as_str() {
            "box" => Ok(BodyRef::Box),
            "payload" => Ok(BodyRef::Payload),
            other => Err(invalid(
                "body",
                format!("{other:?}"),
                "expected \"box\", \"payload\" or a link index",
            )),
        };
    }
    Ok(BodyRef::Link(
        body.extract::<usize>()
            .map_err(|_| invalid("body", "?", "expected \"box\" or a link index"))?,
    ))
}

/// A mission's trajectory (as [`trajectory_dict`]) with its controller's outcome: `phase_times`
/// (phase name -> s), `abort_reason`, `final_phase`, `gain_updates` (s), `replans`, the fault
/// monitor's `detections` and `weak_rotor`, and `degraded` (the weak rotor the mission
/// degraded around: rotor, believed efficiency, time s).
pub fn mission_dict<'py>(
    py: Python<'py>,
    t: Trajectory,
    ctl: &MissionController,
) -> PyResult<Bound<'py, PyDict>> {
    let d = trajectory_dict(py, t)?;
    let phases = PyDict::new(py);
    for (t, p) in ctl.transitions() {
        phases.set_item(p.name(), *t)?;
    }
    d.set_item("phase_times", phases)?;
    let transitions: Vec<(f64, &str)> =
        ctl.transitions().iter().map(|(t, p)| (*t, p.name())).collect();
    d.set_item("transitions", transitions)?;
    d.set_item("abort_reason", ctl.abort_reason().map(|r| r.name()))?;
    d.set_item("final_phase", ctl.phase().name())?;
    d.set_item("gain_updates", conv::to_array1(py, ctl.interaction().flight().gain_updates()))?;
    d.set_item("replans", ctl.replans())?;
    let detections: Vec<(&str, f64)> = ctl.detections().iter().map(|d| (d.kind, d.time)).collect();
    d.set_item("detections", detections)?;
    let weak = ctl.weak_rotor().map(|w| (w.rotor, w.efficiency, w.time));
    d.set_item("weak_rotor", weak)?;
    d.set_item("degraded", ctl.degraded())?;
    Ok(d)
}

/// Converts a trajectory to a dict of `(T, *shape)` float64 arrays.
pub fn trajectory_dict<'py>(py: Python<'py>, t: Trajectory) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let rows = t.len();
    for col in t.into_columns() {
        let mut shape = vec![rows];
        shape.extend(&col.shape);
        // The column's buffer becomes the array's (no copy); the reshape is a view.
        let arr = PyArray1::from_vec(py, col.data).reshape(shape)?;
        d.set_item(&col.name, arr)?;
    }
    Ok(d)
}

/// A list of fault specs (dicts) for a robot of `n` links, each checked (errors name
/// `faults[i].key`).
pub(crate) fn faults_arg(obj: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<Fault>> {
    let v = conv::to_value(obj, "faults")?;
    let Some(list) = v.as_array() else {
        return Err(crate::errors::invalid("faults", "<object>", "expected a list of dicts"));
    };
    list.iter()
        .enumerate()
        .map(|(i, f)| Fault::from_value(f, n, &format!("faults[{i}]")))
        .collect::<hydrus_core::Result<Vec<_>>>()
        .map_err(to_py)
}

/// The keywords of `Sim.add_disturbance` as a [`Disturbance`] (see `_core.pyi`).
pub(crate) fn disturbance_arg(
    body: &Bound<'_, PyAny>,
    force: &Bound<'_, PyAny>,
    torque: Option<&Bound<'_, PyAny>>,
    point: Option<&Bound<'_, PyAny>>,
    start: f64,
    end: f64,
) -> PyResult<Disturbance> {
    let body = body_arg(body)?;
    let point = match point {
        Some(p) if !p.is_none() => Some(Vector3::from_column_slice(&conv::vector(p, "point", 3)?)),
        _ => None,
    };
    Ok(Disturbance {
        body,
        force: Vector3::from_column_slice(&conv::vector(force, "force", 3)?),
        torque: conv::vec3_or_zero(torque, "torque")?,
        point,
        start,
        end,
    })
}

/// The keywords of `Sim.run_mission` (and `PivotStepper`) as the [`PivotMission`] for `world`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn mission_arg(
    world: &SimWorld,
    plan: &PyPivotPlan,
    q_grasp: &Bound<'_, PyAny>,
    mission: Option<&Bound<'_, PyAny>>,
    flight: Option<&Bound<'_, PyAny>>,
    box_model: Option<PyRef<'_, PyBoxParams>>,
    believed_pivot_offset: f64,
    squeeze_safety: Option<f64>,
) -> PyResult<PivotMission> {
    let n = world.model().n_links();
    let mut m = PivotMission::new(&plan.inner, conv::vector(q_grasp, "q_grasp", n - 1)?);
    m.params = params_arg::<_, PyMissionParams>(mission, "mission", MissionParams::default)?;
    m.flight = params_arg::<_, PyFlightParams>(flight, "flight", FlightParams::contact)?;
    m.box_model = box_model.map(|b| b.inner.clone());
    m.believed_pivot_offset = believed_pivot_offset;
    if let Some(safety) = squeeze_safety {
        m.set_replan_squeeze_safety(world, safety).map_err(to_py)?;
    }
    Ok(m)
}

/// The simulated world (see `_core.pyi`).
#[pyclass(name = "Sim", module = "hydrus_pivot._core")]
pub struct PySim {
    inner: Mutex<SimWorld>,
}

impl PySim {
    /// The world, taken out of the wrapper.
    pub(crate) fn into_world(self) -> PyResult<SimWorld> {
        self.inner.into_inner().map_err(|_| {
            pyo3::exceptions::PyRuntimeError::new_err("the simulator panicked earlier")
        })
    }

    fn world(&self) -> PyResult<std::sync::MutexGuard<'_, SimWorld>> {
        self.inner.lock().map_err(|_| {
            pyo3::exceptions::PyRuntimeError::new_err("the simulator panicked earlier")
        })
    }
}

#[pymethods]
impl PySim {
    #[new]
    #[pyo3(signature = (robot = None, box_params = None, sim = None, q0 = None, robot_pose = None, box_pose = None))]
    pub(crate) fn py_new(
        robot: Option<&Bound<'_, PyAny>>,
        box_params: Option<PyRef<'_, PyBoxParams>>,
        sim: Option<&Bound<'_, PyAny>>,
        q0: Option<&Bound<'_, PyAny>>,
        robot_pose: Option<&Bound<'_, PyAny>>,
        box_pose: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let robot = params_arg::<_, PyRobotParams>(robot, "robot", RobotParams::default)?;
        let r = &robot;
        let nj = r.n_joints();
        let q = match q0 {
            Some(o) if !o.is_none() => conv::vector(o, "q0", nj)?,
            _ => r.default_shape(),
        };
        let (robot_position, robot_orientation) = match robot_pose {
            Some(o) if !o.is_none() => pose_arg(o, "robot_pose")?,
            _ => (Vector3::new(0.0, 0.0, r.leg_length), UnitQuaternion::identity()),
        };
        let box_pose = match box_pose {
            Some(o) if !o.is_none() => Some(pose_arg(o, "box_pose")?),
            _ => None,
        };
        let params = params_arg::<_, PySimParams>(sim, "sim", SimParams::default)?;
        let init = InitialState { q, robot_position, robot_orientation, box_pose };
        let world = SimWorld::new(r, box_params.as_ref().map(|b| &b.inner), &params, &init)
            .map_err(|e| to_py(start_field_named_q0(e)))?;
        Ok(Self { inner: Mutex::new(world) })
    }

    #[pyo3(signature = (thrust_cmd, joint_target, record_every = 1, progress = None))]
    fn run_open_loop<'py>(
        &self,
        py: Python<'py>,
        thrust_cmd: &Bound<'py, PyAny>,
        joint_target: &Bound<'py, PyAny>,
        record_every: i64,
        progress: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let every = record_every_arg(record_every)?;
        let mut world = self.world()?;
        let n = world.model().n_links();
        let (steps, thrust) = conv::matrix(thrust_cmd, "thrust_cmd", None, n)?;
        let target = {
            let a = conv::array(joint_target, "joint_target")?;
            if a.ndim() == 1 {
                let row = conv::vector(joint_target, "joint_target", n - 1)?;
                row.iter().copied().cycle().take(steps * (n - 1)).collect()
            } else {
                conv::matrix(joint_target, "joint_target", Some(steps), n - 1)?.1
            }
        };
        let w: &mut SimWorld = &mut world;
        let traj = watched(py, progress, |p| {
            let mut ctl = OpenLoop::new(&thrust, &target, n)?;
            run_with(w, &mut ctl, steps, every, p)
        })?;
        trajectory_dict(py, traj)
    }

    #[pyo3(signature = (duration, reference, flight = None, events = None, record_every = 10, interaction = None, progress = None))]
    fn run_flight<'py>(
        &self,
        py: Python<'py>,
        duration: f64,
        reference: &Bound<'py, PyAny>,
        flight: Option<&Bound<'py, PyAny>>,
        events: Option<&Bound<'py, PyAny>>,
        record_every: i64,
        interaction: Option<&Bound<'py, PyAny>>,
        progress: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let every = record_every_arg(record_every)?;
        let mut world = self.world()?;
        let n = world.model().n_links();
        let keys: Vec<Keyframe> = serde_json::from_value(conv::to_value(reference, "reference")?)
            .map_err(|e| {
            invalid(
                "reference",
                "<list>",
                &format!(
                    "each keyframe needs time, position, yaw, joints (and optional ee_force): {e}"
                ),
            )
        })?;
        let reference = Reference::new(keys, n - 1).map_err(to_py)?;
        let events = match events {
            Some(e) if !e.is_none() => events_arg(e)?,
            _ => Vec::new(),
        };
        let params = params_arg::<_, PyFlightParams>(flight, "flight", FlightParams::default)?;
        let interaction = match interaction {
            Some(obj) if !obj.is_none() => Some(params_arg::<_, PyInteractionParams>(
                Some(obj),
                "interaction",
                InteractionParams::default,
            )?),
            _ => None,
        };
        let w: &mut SimWorld = &mut world;
        let (traj, gain_updates) = watched(py, progress, |p| {
            fly_with(w, reference, params, interaction.as_ref(), events, duration, every, p)
        })?;
        let d = trajectory_dict(py, traj)?;
        d.set_item("gain_updates", conv::to_array1(py, &gain_updates))?;
        Ok(d)
    }

    /// Runs the pivot mission (see `_core.pyi`).
    #[pyo3(signature = (max_duration, plan, q_grasp, mission = None, flight = None, record_every = 10, box_model = None, progress = None, believed_pivot_offset = 0.0, squeeze_safety = None, approach = None, end = "far", then_pivot = false, box_offset = None, then_regrasp = false, tumble = None, tumbles = 1, stand_up = false, regrasp = None))]
    fn run_mission<'py>(
        &self,
        py: Python<'py>,
        max_duration: f64,
        plan: PyRef<'py, PyPivotPlan>,
        q_grasp: &Bound<'py, PyAny>,
        mission: Option<&Bound<'py, PyAny>>,
        flight: Option<&Bound<'py, PyAny>>,
        record_every: i64,
        box_model: Option<PyRef<'py, PyBoxParams>>,
        progress: Option<&Bound<'py, PyAny>>,
        believed_pivot_offset: f64,
        squeeze_safety: Option<f64>,
        approach: Option<&Bound<'py, PyAny>>,
        end: &str,
        then_pivot: bool,
        box_offset: Option<&Bound<'py, PyAny>>,
        then_regrasp: bool,
        tumble: Option<&Bound<'py, PyAny>>,
        tumbles: i64,
        stand_up: bool,
        regrasp: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let every = record_every_arg(record_every)?;
        let tumble = crate::tumble::tumble_arg(tumble, tumbles, stand_up, regrasp)?;
        let spec =
            crate::approach::approach_arg(approach, end, then_pivot, then_regrasp, box_offset)?;
        let mut world = self.world()?;
        let mut m = mission_arg(
            &world,
            &plan,
            q_grasp,
            mission,
            flight,
            box_model,
            believed_pivot_offset,
            squeeze_safety,
        )?;
        m.approach = spec;
        m.tumble = tumble;
        let w: &mut SimWorld = &mut world;
        let run = watched(py, progress, |p| m.fly_with(w, max_duration, every, p))?;
        let ctl = run.controller;
        let d = mission_dict(py, run.trajectory, &ctl)?;
        d.set_item("estimated_box", ctl.estimated_box().map(PyBoxParams::from))?;
        let grasps: Vec<_> = ctl
            .earlier_grasps()
            .iter()
            .chain(ctl.regrasp_state())
            .map(|g| crate::approach::regrasp_dict(py, g))
            .collect::<PyResult<_>>()?;
        if let Some(t) = ctl.tumble_state() {
            d.set_item("tumble", crate::tumble::state_dict(py, t)?)?;
            d.set_item("regrasps", grasps)?;
            d.set_item("chain_error", ctl.chain_error())?;
        } else if let Some((first, later)) = grasps.split_first() {
            d.set_item("approach", first)?;
            d.set_item("chained", later)?;
            d.set_item("chain_error", ctl.chain_error())?;
        }
        Ok(d)
    }

    /// Injects faults (see `_core.pyi`).
    fn add_faults(&self, faults: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut world = self.world()?;
        // Every spec is checked before any is added: nothing half-added on a bad one.
        for f in faults_arg(faults, world.model().n_links())? {
            world.add_fault(0, f).map_err(to_py)?;
        }
        Ok(())
    }

    fn set_rotor_state(&self, thrust: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut world = self.world()?;
        let n = world.model().n_links();
        let v = conv::vector(thrust, "thrust", n)?;
        world.set_rotor_state(0, &v).map_err(to_py)
    }

    #[pyo3(signature = (body, force, torque = None, point = None, start = 0.0, end = f64::INFINITY))]
    fn add_disturbance(
        &self,
        body: &Bound<'_, PyAny>,
        force: &Bound<'_, PyAny>,
        torque: Option<&Bound<'_, PyAny>>,
        point: Option<&Bound<'_, PyAny>>,
        start: f64,
        end: f64,
    ) -> PyResult<()> {
        let d = disturbance_arg(body, force, torque, point, start, end)?;
        self.world()?.add_disturbance(0, d).map_err(to_py)
    }

    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let world = self.world()?;
        let mut t = Trajectory::new(world.model().n_links(), world.box_params().is_some(), 1);
        t.record(&world.rig());
        let d = trajectory_dict(py, t)?;
        // A snapshot: drop the leading length-1 time axis.
        let out = PyDict::new(py);
        for (k, v) in d.iter() {
            out.set_item(k, v.get_item(0)?)?;
        }
        Ok(out)
    }

    #[getter]
    fn time(&self) -> PyResult<f64> {
        Ok(self.world()?.time())
    }

    #[getter]
    fn steps(&self) -> PyResult<u64> {
        Ok(self.world()?.steps())
    }

    /// Holds the box at an angle with a feedback force at its grasp point (see `_core.pyi`).
    #[pyo3(signature = (angle, radial_force, gains, steps, initial_tangential = 0.0, record_every = 1, progress = None))]
    fn hold_box<'py>(
        &self,
        py: Python<'py>,
        angle: f64,
        radial_force: f64,
        gains: &Bound<'py, PyAny>,
        steps: i64,
        initial_tangential: f64,
        record_every: i64,
        progress: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let every = record_every_arg(record_every)?;
        let steps = usize::try_from(steps)
            .ok()
            .filter(|&k| k >= 1)
            .ok_or_else(|| invalid("steps", steps, "must be a whole number >= 1"))?;
        let g = conv::vector(gains, "gains", 3)?;
        let hold = BoxHold { angle, radial_force, gains: [g[0], g[1], g[2]], initial_tangential };
        let mut world = self.world()?;
        let w: &mut SimWorld = &mut world;
        let traj = watched(py, progress, |p| hold_box(w, &hold, steps, every, p))?;
        trajectory_dict(py, traj)
    }

    /// The mass properties the engine holds for a body (see `_core.pyi`).
    fn mass_properties<'py>(
        &self,
        py: Python<'py>,
        body: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let b = body_arg(body)?;
        let world = self.world()?;
        if let BodyRef::Link(i) = b
            && i >= world.model().n_links()
        {
            return Err(invalid("body", i, "no such link"));
        }
        let m = world
            .mass_readback(0, b)
            .ok_or_else(|| invalid("body", format!("{b:?}"), "the world has no such body"))?;
        let d = PyDict::new(py);
        d.set_item("mass", m.mass)?;
        d.set_item("com", conv::to_array1(py, m.com.as_slice()))?;
        d.set_item("inertia", conv::mat3(py, &m.inertia)?)?;
        Ok(d)
    }
    /// The world's colliders as the engine holds them (see `_core.pyi`).
    fn colliders<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let world = self.world()?;
        let mut out = Vec::new();
        for c in world.collider_readback(0) {
            let d = PyDict::new(py);
            match c.body {
                None => d.set_item("body", "ground")?,
                Some(BodyRef::Box) => d.set_item("body", "box")?,
                Some(BodyRef::Payload) => d.set_item("body", "payload")?,
                Some(BodyRef::Link(i)) => d.set_item("body", i)?,
            }
            d.set_item("end_effector", c.end_effector)?;
            match c.shape {
                ShapeReadback::Ball { radius } => {
                    d.set_item("shape", "ball")?;
                    d.set_item("radius", radius)?;
                }
                ShapeReadback::Capsule { a, b, radius } => {
                    d.set_item("shape", "capsule")?;
                    d.set_item("segment", conv::vec3s(py, &[a, b])?)?;
                    d.set_item("radius", radius)?;
                }
                ShapeReadback::Cylinder { half_height, radius } => {
                    d.set_item("shape", "cylinder")?;
                    d.set_item("half_height", half_height)?;
                    d.set_item("radius", radius)?;
                }
                ShapeReadback::Cuboid { half_extents } => {
                    d.set_item("shape", "cuboid")?;
                    d.set_item("half_extents", conv::to_array1(py, half_extents.as_slice()))?;
                }
            }
            d.set_item("position", conv::to_array1(py, c.position.as_slice()))?;
            d.set_item("quaternion", conv::to_array1(py, &xyzw(&c.orientation)))?;
            d.set_item("friction", c.friction)?;
            out.push(d);
        }
        Ok(out)
    }
}

/// `e` with the initial joint angles' field named as the argument `q0` (`q[2]` → `q0[2]`).
fn start_field_named_q0(e: HydrusError) -> HydrusError {
    match e {
        HydrusError::InvalidParams { field, value, reason }
            if field == "q" || field.starts_with("q[") =>
        {
            HydrusError::InvalidParams { field: format!("q0{}", &field[1..]), value, reason }
        }
        other => other,
    }
}
