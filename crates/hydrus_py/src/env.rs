//! The `PivotStepper` wrapper and `step_batch`: the learning environment's Rust half, crossed
//! once per env step (or once per batch of env steps). Docs are in `_core.pyi`.

use std::sync::{Mutex, MutexGuard};

use hydrus_core::control::mission::Residual;
use hydrus_sim::env::{observation_layout, truth_layout};
use hydrus_sim::{PivotEnv, step_batch as batch};
use nalgebra::Vector3;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::conv;
use crate::errors::{invalid, to_py};
use crate::params::PyBoxParams;
use crate::planning::PyPivotPlan;
use crate::sim::{PySim, disturbance_arg, mission_arg, trajectory_dict};

/// The residual of one env step: `[dx, dz, dfx, dfz]` (m, m, N, N) and an optional set point
/// `[x, y, z, yaw, q_1 … q_{n−1}]` (m, rad).
fn residual_arg(
    residual: Option<&Bound<'_, PyAny>>,
    setpoint: Option<&Bound<'_, PyAny>>,
    nj: usize,
    field: &str,
) -> PyResult<Residual> {
    let mut r = Residual::default();
    if let Some(o) = residual.filter(|o| !o.is_none()) {
        let v = conv::vector(o, field, 4)?;
        r.position = [v[0], v[1]];
        r.force = [v[2], v[3]];
    }
    if let Some(o) = setpoint.filter(|o| !o.is_none()) {
        let v = conv::vector(o, "setpoint", 4 + nj)?;
        r.setpoint = Some((Vector3::new(v[0], v[1], v[2]), v[3], v[4..].to_vec()));
    }
    Ok(r)
}

fn layout_list(l: Vec<(&'static str, usize)>) -> Vec<(String, usize)> {
    l.into_iter().map(|(k, w)| (k.to_string(), w)).collect()
}

/// The pivot mission as a steppable environment (see `_core.pyi`).
#[pyclass(name = "PivotStepper", module = "hydrus_pivot._core")]
pub struct PyPivotStepper {
    inner: Mutex<PivotEnv>,
}

impl PyPivotStepper {
    fn env(&self) -> PyResult<MutexGuard<'_, PivotEnv>> {
        self.inner
            .lock()
            .map_err(|_| pyo3::exceptions::PyRuntimeError::new_err("the stepper panicked earlier"))
    }
}

/// (observation, truth) of `env` as two 1-D arrays.
fn readout<'py>(
    py: Python<'py>,
    env: &PivotEnv,
) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
    let (mut obs, mut truth) = (Vec::with_capacity(64), Vec::with_capacity(48));
    env.observation(&mut obs);
    env.truth(&mut truth);
    (PyArray1::from_vec(py, obs), PyArray1::from_vec(py, truth))
}

#[pymethods]
impl PyPivotStepper {
    #[new]
    #[pyo3(signature = (robot, box_params, plan, q_grasp, sim = None, robot_pose = None, mission = None, flight = None, box_model = None, believed_pivot_offset = 0.0, squeeze_safety = None, substeps = 10, record = false))]
    fn py_new(
        robot: &Bound<'_, PyAny>,
        box_params: PyRef<'_, PyBoxParams>,
        plan: PyRef<'_, PyPivotPlan>,
        q_grasp: &Bound<'_, PyAny>,
        sim: Option<&Bound<'_, PyAny>>,
        robot_pose: Option<&Bound<'_, PyAny>>,
        mission: Option<&Bound<'_, PyAny>>,
        flight: Option<&Bound<'_, PyAny>>,
        box_model: Option<PyRef<'_, PyBoxParams>>,
        believed_pivot_offset: f64,
        squeeze_safety: Option<f64>,
        substeps: i64,
        record: bool,
    ) -> PyResult<Self> {
        let substeps = usize::try_from(substeps)
            .ok()
            .filter(|&k| k >= 1)
            .ok_or_else(|| invalid("substeps", substeps, "must be a whole number >= 1"))?;
        let world =
            PySim::py_new(Some(robot), Some(box_params), sim, Some(q_grasp), robot_pose, None)?
                .into_world()?;
        let m = mission_arg(
            &world,
            &plan,
            q_grasp,
            mission,
            flight,
            box_model,
            believed_pivot_offset,
            squeeze_safety,
        )?;
        let env = PivotEnv::new(world, m, substeps, record).map_err(to_py)?;
        Ok(Self { inner: Mutex::new(env) })
    }

    #[staticmethod]
    fn observation_layout(n_links: usize) -> Vec<(String, usize)> {
        layout_list(observation_layout(n_links.max(2)))
    }

    #[staticmethod]
    fn truth_layout(n_links: usize) -> Vec<(String, usize)> {
        layout_list(truth_layout(n_links.max(2)))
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
        self.env()?.world_mut().add_disturbance(0, d).map_err(to_py)
    }

    /// Injects faults (see `_core.pyi`).
    fn add_faults(&self, faults: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut env = self.env()?;
        let n = env.world().model().n_links();
        for f in crate::sim::faults_arg(faults, n)? {
            env.world_mut().add_fault(0, f).map_err(to_py)?;
        }
        Ok(())
    }

    #[pyo3(signature = (residual = None, setpoint = None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        residual: Option<&Bound<'py, PyAny>>,
        setpoint: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let mut env = self.env()?;
        let nj = env.world().model().n_links() - 1;
        let r = residual_arg(residual, setpoint, nj, "residual")?;
        let e: &mut PivotEnv = &mut env;
        let ticks = py.detach(|| e.step(r)).map_err(to_py)?;
        let (obs, truth) = readout(py, &env);
        (obs, truth, ticks).into_pyobject(py)
    }

    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let env = self.env()?;
        readout(py, &env).into_pyobject(py)
    }

    fn recording<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let mut env = self.env()?;
        let Some(t) = env.take_recording() else { return Ok(None) };
        let d = trajectory_dict(py, t)?;
        let ctl = env.controller();
        let phases = PyDict::new(py);
        for (t, p) in ctl.transitions() {
            phases.set_item(p.name(), *t)?;
        }
        d.set_item("phase_times", phases)?;
        d.set_item("abort_reason", ctl.abort_reason().map(|r| r.name()))?;
        d.set_item("final_phase", ctl.phase().name())?;
        Ok(Some(d))
    }

    fn scene<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let env = self.env()?;
        let w = env.world();
        let quat = |q: &nalgebra::UnitQuaternion<f64>| [q.i, q.j, q.k, q.w];
        let (links, rotations): (Vec<[f64; 3]>, Vec<[f64; 4]>) = (0..w.model().n_links())
            .map(|i| {
                let (p, q) = w.link_pose(i);
                ([p.x, p.y, p.z], quat(&q))
            })
            .unzip();
        let d = PyDict::new(py);
        d.set_item("time", w.time())?;
        d.set_item("link_position", links)?;
        d.set_item("link_quaternion", rotations)?;
        if let Some(b) = w.box_state() {
            d.set_item("box_position", [b.position.x, b.position.y, b.position.z])?;
            d.set_item("box_quaternion", quat(&b.orientation))?;
        }
        d.set_item("box_angle", w.box_angle())?;
        Ok(d)
    }

    #[getter]
    fn finished(&self) -> PyResult<bool> {
        Ok(self.env()?.finished())
    }

    #[getter]
    fn time(&self) -> PyResult<f64> {
        Ok(self.env()?.world().time())
    }

    #[getter]
    fn substeps(&self) -> PyResult<usize> {
        Ok(self.env()?.substeps())
    }

    #[getter]
    fn phase(&self) -> PyResult<&'static str> {
        Ok(self.env()?.controller().phase().name())
    }

    #[getter]
    fn abort_reason(&self) -> PyResult<Option<&'static str>> {
        Ok(self.env()?.controller().abort_reason().map(|r| r.name()))
    }
}

/// Steps every stepper once, in parallel (see `_core.pyi`).
#[pyfunction]
#[pyo3(signature = (steppers, residuals = None, setpoints = None))]
pub fn step_batch<'py>(
    py: Python<'py>,
    steppers: Vec<PyRef<'py, PyPivotStepper>>,
    residuals: Option<&Bound<'py, PyAny>>,
    setpoints: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyTuple>> {
    let count = steppers.len();
    let mut guards = Vec::with_capacity(count);
    for (i, s) in steppers.iter().enumerate() {
        guards.push(
            s.inner.try_lock().map_err(|_| {
                invalid(&format!("steppers[{i}]"), "?", "is in use (listed twice?)")
            })?,
        );
    }
    let nj = guards.first().map_or(1, |g| g.world().model().n_links() - 1);
    let rows =
        |obj: Option<&Bound<'py, PyAny>>, field: &str, w: usize| -> PyResult<Option<Vec<f64>>> {
            match obj.filter(|o| !o.is_none()) {
                Some(o) => Ok(Some(conv::matrix(o, field, Some(count), w)?.1)),
                None => Ok(None),
            }
        };
    let res = rows(residuals, "residuals", 4)?;
    let sps = rows(setpoints, "setpoints", 4 + nj)?;
    let mut list = Vec::with_capacity(count);
    for i in 0..count {
        let mut r = Residual::default();
        if let Some(v) = &res {
            let v = &v[i * 4..(i + 1) * 4];
            r.position = [v[0], v[1]];
            r.force = [v[2], v[3]];
        }
        if let Some(v) = &sps {
            let w = 4 + nj;
            let v = &v[i * w..(i + 1) * w];
            r.setpoint = Some((Vector3::new(v[0], v[1], v[2]), v[3], v[4..].to_vec()));
        }
        list.push(r);
    }
    let mut envs: Vec<&mut PivotEnv> = guards.iter_mut().map(|g| &mut **g).collect();
    let ticks = py.detach(|| batch(&mut envs, list)).map_err(to_py)?;
    let (mut obs, mut truth) = (Vec::new(), Vec::new());
    let (mut o, mut t) = (Vec::new(), Vec::new());
    for e in &envs {
        e.observation(&mut o);
        e.truth(&mut t);
        obs.extend_from_slice(&o);
        truth.extend_from_slice(&t);
    }
    let (wo, wt) = (o.len(), t.len());
    let obs = conv::to_array2(py, count, wo, obs)?;
    let truth = conv::to_array2(py, count, wt, truth)?;
    let ticks: Vec<f64> = ticks.into_iter().map(|k| k as f64).collect();
    (obs, truth, conv::to_array1(py, &ticks)).into_pyobject(py)
}
