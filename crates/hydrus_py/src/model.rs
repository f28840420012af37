//! `RobotModel` and `Configuration` wrappers, and the free-grid evaluator behind
//! `RobotModel.evaluate_grid` (a dict of numpy arrays).

use hydrus_core::model::{GRID_REASONS, GridEvaluation, GridOutput};
use hydrus_core::{Configuration, RobotModel};
use nalgebra::Vector3;
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::conv;
use crate::errors::{invalid, to_py};
use crate::params::PyRobotParams;

/// The robot model (see `_core.pyi`).
#[pyclass(name = "RobotModel", module = "hydrus_pivot._core", frozen)]
pub struct PyRobotModel {
    pub inner: RobotModel,
}

#[pymethods]
impl PyRobotModel {
    #[new]
    fn py_new(robot: &Bound<'_, PyAny>) -> PyResult<Self> {
        let robot = robot
            .cast::<PyRobotParams>()
            .map_err(|_| invalid("robot", conv::short_repr(robot), "expected RobotParams"))?;
        Ok(Self { inner: RobotModel::new(robot.get().inner.clone()).map_err(to_py)? })
    }

    #[getter]
    fn params(&self) -> PyRobotParams {
        PyRobotParams { inner: self.inner.params().clone() }
    }

    #[getter]
    fn n_links(&self) -> usize {
        self.inner.n_links()
    }

    #[pyo3(signature = (q, external_force = None, external_torque = None))]
    fn at(
        &self,
        q: &Bound<'_, PyAny>,
        external_force: Option<&Bound<'_, PyAny>>,
        external_torque: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyConfiguration> {
        let q = conv::vector(q, "q", self.inner.n_links() - 1)?;
        let f = conv::vec3_or_zero(external_force, "external_force")?;
        let t = conv::vec3_or_zero(external_torque, "external_torque")?;
        Ok(PyConfiguration { inner: self.inner.at(&q, f, t).map_err(to_py)? })
    }

    fn joint_torques<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        ee_forces: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = conv::vector(q, "q", self.inner.n_links() - 1)?;
        let (_, f) = conv::matrix(ee_forces, "ee_forces", Some(2), 3)?;
        let forces = [Vector3::new(f[0], f[1], f[2]), Vector3::new(f[3], f[4], f[5])];
        let s = self.inner.joint_torques(&q, &forces).map_err(to_py)?;
        Ok(conv::to_array1(py, &s.torque))
    }

    // `joint_torque` is taken as any object so that a non-bool is an `InvalidParamsError`
    // naming it (pyo3's own extraction raises a bare `TypeError`); left out, it is `True`.
    #[pyo3(
        signature = (q_batch, out = None, joint_torque = None),
        text_signature = "($self, q_batch, out=None, joint_torque=True)"
    )]
    fn evaluate_grid<'py>(
        &self,
        py: Python<'py>,
        q_batch: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
        joint_torque: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let joint_torque = joint_torque.map_or(Ok(true), |j| conv::flag(j, "joint_torque"))?;
        let out = match out {
            Some(o) if !o.is_none() => Some(o.cast::<PyDict>().map_err(|_| {
                invalid("out", conv::short_repr(o), "expected a previous result (dict) or None")
            })?),
            _ => None,
        };
        evaluate_grid(&self.inner, py, q_batch, out, joint_torque)
    }

    fn link_bodies<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, pyo3::types::PyDict>>> {
        (0..self.inner.n_links())
            .map(|i| {
                let d = pyo3::types::PyDict::new(py);
                d.set_item("mass", self.inner.body_mass(i))?;
                d.set_item("com", conv::to_array1(py, self.inner.body_com(i).as_slice()))?;
                d.set_item("inertia", conv::mat3(py, &self.inner.body_inertia(i))?)?;
                Ok(d)
            })
            .collect()
    }

    fn __repr__(&self) -> String {
        format!("RobotModel(n_links={})", self.inner.n_links())
    }
}

/// A writable, C-contiguous array `out[key]` of `shape` and element type `T`.
fn out_array<'py, T: numpy::Element>(
    out: &Bound<'py, PyDict>,
    key: &str,
    shape: &[usize],
) -> PyResult<numpy::PyReadwriteArrayDyn<'py, T>> {
    let field = format!("out[{key:?}]");
    let item = out.get_item(key)?.ok_or_else(|| invalid(&field, "missing", "is required"))?;
    let arr = item.cast_into::<numpy::PyArrayDyn<T>>().map_err(|_| {
        invalid(
            &field,
            "<array>",
            &format!("must be a numpy array of {}", std::any::type_name::<T>()),
        )
    })?;
    if arr.shape() != shape || !arr.is_c_contiguous() {
        return Err(invalid(
            &field,
            format!("shape {:?}", arr.shape()),
            &format!("expected a C-contiguous array of shape {shape:?}"),
        ));
    }
    arr.try_readwrite().map_err(|e| invalid(&field, "<array>", &format!("not writable: {e}")))
}

/// The free-grid evaluator behind `RobotModel.evaluate_grid` (GIL released while it runs).
fn evaluate_grid<'py>(
    model: &RobotModel,
    py: Python<'py>,
    q_batch: &Bound<'py, PyAny>,
    out: Option<&Bound<'py, PyDict>>,
    joint_torque: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let n = model.n_links();
    let nj = n - 1;
    let arr = conv::array(q_batch, "q_batch")?;
    if arr.ndim() != 2 || arr.shape()[1] != nj {
        return Err(invalid(
            "q_batch",
            format!("shape {:?}", arr.shape()),
            &format!("expected shape (M, {nj})"),
        ));
    }
    let rows = arr.shape()[0];
    let q = arr.as_slice()?;
    let Some(d) = out else {
        let g = py
            .detach(|| {
                let mut g = GridEvaluation::default();
                model.evaluate_grid_into(q, &mut g, joint_torque).map(|()| g)
            })
            .map_err(to_py)?;
        let d = PyDict::new(py);
        d.set_item("hover_thrust", conv::to_array2(py, rows, n, g.hover_thrust)?)?;
        d.set_item("thrust_variance", PyArray1::from_vec(py, g.thrust_variance))?;
        d.set_item("authority", conv::to_array2(py, rows, 3, g.authority)?)?;
        d.set_item("feasible", PyArray1::from_vec(py, g.feasible))?;
        d.set_item("reason_code", PyArray1::from_vec(py, g.reason))?;
        d.set_item("reason_names", GRID_REASONS.to_vec())?;
        if joint_torque {
            d.set_item("joint_torque", conv::to_array2(py, rows, nj, g.joint_torque)?)?;
        }
        return Ok(d);
    };
    // Reuse the caller's arrays (e.g. the previous result): no fresh memory to fault in.
    let d = d.clone();
    let mut th = out_array::<f64>(&d, "hover_thrust", &[rows, n])?;
    let mut var = out_array::<f64>(&d, "thrust_variance", &[rows])?;
    let mut au = out_array::<f64>(&d, "authority", &[rows, 3])?;
    let mut re = out_array::<u8>(&d, "reason_code", &[rows])?;
    let mut jt =
        if joint_torque { Some(out_array::<f64>(&d, "joint_torque", &[rows, nj])?) } else { None };
    let mut fe = out_array::<bool>(&d, "feasible", &[rows])?;
    let slices = GridOutput {
        hover_thrust: th.as_slice_mut()?,
        thrust_variance: var.as_slice_mut()?,
        authority: au.as_slice_mut()?,
        reason: re.as_slice_mut()?,
        feasible: fe.as_slice_mut()?,
        joint_torque: match jt.as_mut() {
            Some(a) => a.as_slice_mut()?,
            None => &mut [],
        },
    };
    py.detach(|| model.evaluate_grid_to(q, slices)).map_err(to_py)?;
    Ok(d)
}

/// The model evaluated at one joint vector (see `_core.pyi`).
#[pyclass(name = "Configuration", module = "hydrus_pivot._core", frozen)]
pub struct PyConfiguration {
    pub inner: Configuration,
}

#[pymethods]
impl PyConfiguration {
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array1(py, &self.inner.q)
    }
    #[getter]
    fn total_mass(&self) -> f64 {
        self.inner.total_mass
    }
    #[getter]
    fn cog<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array1(py, self.inner.cog.as_slice())
    }
    #[getter]
    fn cog_yaw(&self) -> f64 {
        self.inner.cog_yaw
    }
    #[getter]
    fn inertia<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        conv::mat3(py, &self.inner.inertia)
    }
    #[getter]
    fn link_origins<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        conv::vec3s(py, &self.inner.link_origins)
    }
    #[getter]
    fn link_yaws<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array1(py, &self.inner.link_yaws)
    }
    #[getter]
    fn rotor_positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        conv::vec3s(py, &self.inner.rotor_positions)
    }
    #[getter]
    fn rotor_positions_root<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        conv::vec3s(py, &self.inner.rotor_positions_root)
    }
    #[getter]
    fn allocation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.inner.allocation.len();
        let data = (0..4).flat_map(|r| self.inner.allocation.iter().map(move |c| c[r])).collect();
        conv::to_array2(py, 4, n, data)
    }
    #[getter]
    fn external_force<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array1(py, self.inner.external_force.as_slice())
    }
    #[getter]
    fn external_torque<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array1(py, self.inner.external_torque.as_slice())
    }
    #[getter]
    fn hover_thrust<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array1(py, &self.inner.hover_thrust)
    }
    #[getter]
    fn thrust_variance(&self) -> f64 {
        self.inner.thrust_variance
    }
    #[getter]
    fn authority<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array1(py, &self.inner.authority)
    }
    #[getter]
    fn fc_t_min(&self) -> f64 {
        self.inner.fc_t_min
    }
    #[getter]
    fn fc_rp_min(&self) -> f64 {
        self.inner.fc_rp_min
    }
    #[getter]
    fn is_feasible(&self) -> bool {
        self.inner.is_feasible()
    }
    #[getter]
    fn infeasible_reason(&self) -> Option<String> {
        self.inner.infeasibility.as_ref().map(|r| r.to_string())
    }
    #[getter]
    fn infeasible_kind(&self) -> Option<&'static str> {
        self.inner.infeasibility.as_ref().map(|r| r.kind())
    }
    #[getter]
    fn ee_positions<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        self.inner.ee_positions.map(|p| conv::vec3s(py, &p)).transpose()
    }
    #[getter]
    fn ee_jacobians<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray3<f64>>>> {
        let Some(j) = &self.inner.ee_jacobians else { return Ok(None) };
        let cols = j[0].len() / 2;
        let data: Vec<f64> = j.iter().flat_map(|m| m.iter().copied()).collect();
        Ok(Some(PyArray1::from_vec(py, data).reshape([2, 2, cols])?))
    }
    #[getter]
    fn joint_torque<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array1(py, &self.inner.joint_torque)
    }

    fn __repr__(&self) -> String {
        let c = &self.inner;
        format!(
            "Configuration(q={:?}, total_mass={:.4}, hover_thrust={:?}, feasible={})",
            c.q,
            c.total_mass,
            c.hover_thrust.iter().map(|f| (f * 1e4).round() / 1e4).collect::<Vec<_>>(),
            c.is_feasible()
        )
    }
}
