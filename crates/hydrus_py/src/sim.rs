//! `SimParams` and `Sim` wrappers: the simulated world, run from Python once per batch.

use std::sync::Mutex;

use hydrus_core::RobotModel;
use hydrus_core::control::Controller;
use hydrus_core::control::flight::{FlightController, FlightParams};
use hydrus_core::control::interaction::{InteractionController, InteractionParams};
use hydrus_core::control::reference::{Keyframe, Reference};
use hydrus_sim::{
    BodyRef, Disturbance, Event, InitialState, OpenLoop, Scheduled, SimParams, SimWorld,
    Trajectory, run,
};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyType};

use crate::conv;
use crate::errors::{invalid, to_py};
use crate::params::{
    PyBoxParams, PyRobotParams, dict_field, dict_to_json, json_to_dict, kwargs_json,
};

/// Simulation parameters (see `_core.pyi`).
#[pyclass(name = "SimParams", module = "hydrus_pivot._core", frozen, eq, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct PySimParams {
    pub inner: SimParams,
}

#[pymethods]
impl PySimParams {
    #[new]
    #[pyo3(signature = (**kwargs))]
    fn py_new(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(Self { inner: SimParams::from_json(&kwargs_json(kwargs)?).map_err(to_py)? })
    }

    #[classmethod]
    fn from_toml(_cls: &Bound<'_, PyType>, path: std::path::PathBuf) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path)?;
        Ok(Self { inner: SimParams::from_toml(&text).map_err(to_py)? })
    }

    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        json_to_dict(py, &self.inner.to_json())
    }

    #[pyo3(signature = (**changes))]
    fn replace(&self, py: Python<'_>, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let d = self.to_dict(py)?;
        if let Some(c) = changes {
            d.update(c.as_mapping())?;
        }
        Ok(Self { inner: SimParams::from_json(&dict_to_json(d.as_any())?).map_err(to_py)? })
    }

    fn __getattr__(&self, py: Python<'_>, name: &str) -> PyResult<Py<PyAny>> {
        dict_field(&self.to_dict(py)?, "SimParams", name)
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!("SimParams({})", self.to_dict(py)?.repr()?))
    }
}

/// Flight-controller parameters (see `_core.pyi`).
#[pyclass(name = "FlightParams", module = "hydrus_pivot._core", frozen, eq, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct PyFlightParams {
    pub inner: FlightParams,
}

#[pymethods]
impl PyFlightParams {
    #[new]
    #[pyo3(signature = (**kwargs))]
    fn py_new(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(Self { inner: FlightParams::from_json(&kwargs_json(kwargs)?).map_err(to_py)? })
    }

    #[classmethod]
    fn contact(_cls: &Bound<'_, PyType>) -> Self {
        Self { inner: FlightParams::contact() }
    }

    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        json_to_dict(py, &self.inner.to_json())
    }

    #[pyo3(signature = (**changes))]
    fn replace(&self, py: Python<'_>, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let d = self.to_dict(py)?;
        if let Some(c) = changes {
            d.update(c.as_mapping())?;
        }
        Ok(Self { inner: FlightParams::from_json(&dict_to_json(d.as_any())?).map_err(to_py)? })
    }

    fn __getattr__(&self, py: Python<'_>, name: &str) -> PyResult<Py<PyAny>> {
        dict_field(&self.to_dict(py)?, "FlightParams", name)
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!("FlightParams({})", self.to_dict(py)?.repr()?))
    }
}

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

/// The simulated world (see `_core.pyi`).
#[pyclass(name = "Sim", module = "hydrus_pivot._core")]
pub struct PySim {
    inner: Mutex<SimWorld>,
}

impl PySim {
    fn world(&self) -> PyResult<std::sync::MutexGuard<'_, SimWorld>> {
        self.inner.lock().map_err(|_| {
            pyo3::exceptions::PyRuntimeError::new_err("the simulator panicked earlier")
        })
    }
}

#[pymethods]
impl PySim {
    #[new]
    #[pyo3(signature = (robot, box_params = None, sim = None, q0 = None, robot_pose = None, box_pose = None))]
    fn py_new(
        robot: PyRef<'_, PyRobotParams>,
        box_params: Option<PyRef<'_, PyBoxParams>>,
        sim: Option<PyRef<'_, PySimParams>>,
        q0: Option<&Bound<'_, PyAny>>,
        robot_pose: Option<&Bound<'_, PyAny>>,
        box_pose: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let r = &robot.inner;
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
        let params = sim.map(|s| s.inner.clone()).unwrap_or_default();
        let init = InitialState { q, robot_position, robot_orientation, box_pose };
        let world = SimWorld::new(r, box_params.as_ref().map(|b| &b.inner), &params, &init)
            .map_err(to_py)?;
        Ok(Self { inner: Mutex::new(world) })
    }

    #[pyo3(signature = (thrust_cmd, joint_target, record_every = 1))]
    fn run_open_loop<'py>(
        &self,
        py: Python<'py>,
        thrust_cmd: &Bound<'py, PyAny>,
        joint_target: &Bound<'py, PyAny>,
        record_every: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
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
        let traj = py
            .detach(|| {
                let mut ctl = OpenLoop::new(&thrust, &target, n)?;
                run(w, &mut ctl, steps, record_every)
            })
            .map_err(to_py)?;
        trajectory_dict(py, traj)
    }

    #[pyo3(signature = (duration, reference, flight = None, events = None, record_every = 10, interaction = None))]
    fn run_flight<'py>(
        &self,
        py: Python<'py>,
        duration: f64,
        reference: &Bound<'py, PyAny>,
        flight: Option<PyRef<'py, PyFlightParams>>,
        events: Option<&Bound<'py, PyAny>>,
        record_every: usize,
        interaction: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut world = self.world()?;
        if !(duration.is_finite() && duration > 0.0) {
            return Err(invalid("duration", duration, "must be finite and > 0"));
        }
        let n = world.model().n_links();
        let keys: Vec<Keyframe> = serde_json::from_str(&dict_to_json(reference)?).map_err(|e| {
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
        for e in events {
            world.schedule(e).map_err(to_py)?;
        }
        let params = flight.map(|f| f.inner.clone()).unwrap_or_default();
        let model = RobotModel::new(world.model().params().clone()).map_err(to_py)?;
        let q0 = world.sensors().joint_angle.clone();
        let flight = FlightController::new(model, params, reference, &q0).map_err(to_py)?;
        let steps = (duration / world.params().dt).round() as usize;
        let w: &mut SimWorld = &mut world;
        let (traj, gain_updates) = match interaction {
            Some(obj) if !obj.is_none() => {
                let p = InteractionParams::from_json(&dict_to_json(obj)?).map_err(to_py)?;
                let mut ctl = InteractionController::new(flight, &p).map_err(to_py)?;
                let traj =
                    py.detach(|| run(w, &mut ctl as &mut dyn Controller, steps, record_every));
                (traj, ctl.flight().gain_updates().to_vec())
            }
            _ => {
                let mut ctl = flight;
                let traj = py.detach(|| run(w, &mut ctl, steps, record_every));
                (traj, ctl.gain_updates().to_vec())
            }
        };
        let d = trajectory_dict(py, traj.map_err(to_py)?)?;
        d.set_item("gain_updates", conv::to_array1(py, &gain_updates))?;
        Ok(d)
    }

    /// Runs the pivot mission (see `_core.pyi`).
    #[pyo3(signature = (max_duration, plan, q_grasp, mission = None, flight = None, record_every = 10, box_model = None))]
    fn run_mission<'py>(
        &self,
        py: Python<'py>,
        max_duration: f64,
        plan: &Bound<'py, PyAny>,
        q_grasp: &Bound<'py, PyAny>,
        mission: Option<&Bound<'py, PyAny>>,
        flight: Option<PyRef<'py, PyFlightParams>>,
        record_every: usize,
        box_model: Option<PyRef<'py, PyBoxParams>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        use hydrus_core::control::interaction::InteractionParams;
        use hydrus_core::control::mission::{MissionController, MissionParams, PivotTable};
        let mut world = self.world()?;
        if !(max_duration.is_finite() && max_duration > 0.0) {
            return Err(invalid("max_duration", max_duration, "must be finite and > 0"));
        }
        let n = world.model().n_links();
        let q = conv::vector(q_grasp, "q_grasp", n - 1)?;
        let table: PivotTable = serde_json::from_str(&dict_to_json(plan)?).map_err(|e| {
            invalid(
                "plan",
                "<dict>",
                &format!("needs angle, grasp_force, grasp_point, squeeze: {e}"),
            )
        })?;
        let params = match mission {
            Some(m) if !m.is_none() => {
                MissionParams::from_json(&dict_to_json(m)?).map_err(to_py)?
            }
            _ => MissionParams::default(),
        };
        let Some(b) = world.box_params().cloned() else {
            return Err(invalid("box", "None", "the mission needs a box in the world"));
        };
        let bs = world.box_state().expect("box exists");
        // The controller knows where it grasps (the true grasp point) and believes the box
        // dimensions of `box_model`: the pivot edge it assumes lies `length − grasp_from_end`
        // along the box and `height / 2` below that point.
        let belief = box_model.map_or_else(|| b.clone(), |m| m.inner.clone());
        let grasp_world = bs.position
            + bs.orientation * Vector3::new(b.length / 2.0 - b.grasp_from_end, 0.0, 0.0);
        let grasp_box = [belief.length - belief.grasp_from_end, belief.height / 2.0];
        let pivot = grasp_world - bs.orientation * Vector3::new(grasp_box[0], 0.0, grasp_box[1]);
        let (_, root_rot) = world.link_pose(0);
        let yaw = root_rot.euler_angles().2;
        let model = RobotModel::new(world.model().params().clone()).map_err(to_py)?;
        let mut fp = flight.map(|f| f.inner.clone()).unwrap_or_else(FlightParams::contact);
        let start_cog = world.robot_com().1;
        fp.integration_height = fp.integration_height.max(start_cog.z + 0.03);
        let q0 = world.sensors().joint_angle.clone();
        let hold = Reference::hold([start_cog.x, start_cog.y, start_cog.z], 0.0, q.clone());
        let flight = FlightController::new(model, fp, hold, &q0).map_err(to_py)?;
        let ip = InteractionParams {
            impedance: Some(params.impedance(n - 1)),
            admittance: Some(params.admittance_params.clone()),
        };
        let inter = InteractionController::new(flight, &ip).map_err(to_py)?;
        let mut ctl = MissionController::new(inter, table, params, &q, yaw, pivot, grasp_box)
            .map_err(to_py)?;
        let steps = (max_duration / world.params().dt).round() as usize;
        let w: &mut SimWorld = &mut world;
        let traj = py.detach(|| run(w, &mut ctl, steps, record_every)).map_err(to_py)?;
        let d = trajectory_dict(py, traj)?;
        let phases = PyDict::new(py);
        for (t, p) in ctl.transitions() {
            phases.set_item(p.name(), *t)?;
        }
        d.set_item("phase_times", phases)?;
        d.set_item("abort_reason", ctl.abort_reason().map(|r| r.name()))?;
        d.set_item("final_phase", ctl.phase().name())?;
        d.set_item("gain_updates", conv::to_array1(py, ctl.interaction().flight().gain_updates()))?;
        Ok(d)
    }

    fn set_rotor_state(&self, thrust: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut world = self.world()?;
        let n = world.model().n_links();
        let v = conv::vector(thrust, "thrust", n)?;
        world.set_rotor_state(&v).map_err(to_py)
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
        let body = if let Ok(s) = body.extract::<String>() {
            match s.as_str() {
                "box" => BodyRef::Box,
                "payload" => BodyRef::Payload,
                other => {
                    return Err(invalid(
                        "body",
                        format!("{other:?}"),
                        "expected \"box\", \"payload\" or a link index",
                    ));
                }
            }
        } else {
            BodyRef::Link(
                body.extract::<usize>()
                    .map_err(|_| invalid("body", "?", "expected \"box\" or a link index"))?,
            )
        };
        let point = match point {
            Some(p) if !p.is_none() => {
                Some(Vector3::from_column_slice(&conv::vector(p, "point", 3)?))
            }
            _ => None,
        };
        let d = Disturbance {
            body,
            force: Vector3::from_column_slice(&conv::vector(force, "force", 3)?),
            torque: conv::vec3_or_zero(torque, "torque")?,
            point,
            start,
            end,
        };
        self.world()?.add_disturbance(d).map_err(to_py)
    }

    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let world = self.world()?;
        let mut t = Trajectory::new(world.model().n_links(), world.box_params().is_some(), 1);
        t.record(&world);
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
}
