//! `RobotParams` and `BoxParams` wrappers: construction, TOML/dict round trips, read-only fields.

use std::path::PathBuf;

use hydrus_core::{BoxParams, RobotParams};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyType};

use crate::errors::to_py;

/// Serialises a serde JSON string into a Python dict via the `json` module.
pub(crate) fn json_to_dict<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyDict>> {
    Ok(py.import("json")?.call_method1("loads", (text,))?.cast_into::<PyDict>()?)
}

/// A Python object (dict, list, ...) as JSON text via the `json` module.
pub(crate) fn dict_to_json(d: &Bound<'_, PyAny>) -> PyResult<String> {
    d.py().import("json")?.call_method1("dumps", (d,))?.extract()
}

/// Keyword arguments as JSON text (`{}` when there are none).
pub(crate) fn kwargs_json(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<String> {
    kwargs.map_or_else(|| Ok("{}".into()), |d| dict_to_json(d.as_any()))
}

/// Attribute access on a parameter class through its dict: `name` or an `AttributeError`.
pub(crate) fn dict_field(d: &Bound<'_, PyDict>, class: &str, name: &str) -> PyResult<Py<PyAny>> {
    match d.get_item(name)? {
        Some(v) => Ok(v.unbind()),
        None => Err(pyo3::exceptions::PyAttributeError::new_err(format!(
            "{class} has no field {name:?}"
        ))),
    }
}

/// `base` updated with `changes`; dict values are merged one level deep.
fn merged<'py>(
    base: Bound<'py, PyDict>,
    changes: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    if let Some(changes) = changes {
        for (k, v) in changes.iter() {
            let current = base.get_item(&k)?;
            match (current.as_ref().and_then(|c| c.cast::<PyDict>().ok()), v.cast::<PyDict>()) {
                (Some(cur), Ok(new)) => {
                    let merged = cur.copy()?;
                    merged.update(new.as_mapping())?;
                    base.set_item(k, merged)?;
                }
                _ => base.set_item(k, v)?,
            }
        }
    }
    Ok(base)
}

/// Robot parameters (see `_core.pyi`).
#[pyclass(name = "RobotParams", module = "hydrus_pivot._core", frozen, eq, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct PyRobotParams {
    pub inner: RobotParams,
}

#[pymethods]
impl PyRobotParams {
    /// The default quad with end effectors.
    #[new]
    fn py_new() -> Self {
        Self { inner: RobotParams::default() }
    }

    #[classmethod]
    #[pyo3(signature = (n_links = 4, end_effectors = true))]
    fn hydrus(_cls: &Bound<'_, PyType>, n_links: usize, end_effectors: bool) -> PyResult<Self> {
        Ok(Self { inner: RobotParams::hydrus(n_links, end_effectors).map_err(to_py)? })
    }

    #[classmethod]
    fn from_toml(_cls: &Bound<'_, PyType>, path: PathBuf) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path)?;
        Ok(Self { inner: RobotParams::from_toml(&text).map_err(to_py)? })
    }

    #[classmethod]
    fn from_toml_str(_cls: &Bound<'_, PyType>, text: &str) -> PyResult<Self> {
        Ok(Self { inner: RobotParams::from_toml(text).map_err(to_py)? })
    }

    #[classmethod]
    fn from_dict(_cls: &Bound<'_, PyType>, d: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self { inner: RobotParams::from_json(&dict_to_json(d)?).map_err(to_py)? })
    }

    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        json_to_dict(py, &self.inner.to_json())
    }

    #[pyo3(signature = (**changes))]
    fn replace(&self, py: Python<'_>, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let d = merged(json_to_dict(py, &self.inner.to_json())?, changes)?;
        Ok(Self { inner: RobotParams::from_json(&dict_to_json(d.as_any())?).map_err(to_py)? })
    }

    #[getter]
    fn n_links(&self) -> usize {
        self.inner.n_links()
    }
    #[getter]
    fn n_joints(&self) -> usize {
        self.inner.n_joints()
    }
    fn default_shape(&self) -> Vec<f64> {
        self.inner.default_shape()
    }
    #[getter]
    fn link_length(&self) -> f64 {
        self.inner.link_length
    }
    #[getter]
    fn link_masses(&self) -> Vec<f64> {
        self.inner.links.iter().map(|l| l.mass).collect()
    }
    #[getter]
    fn thrust_min(&self) -> f64 {
        self.inner.thrust_min
    }
    #[getter]
    fn thrust_max(&self) -> f64 {
        self.inner.thrust_max
    }
    #[getter]
    fn joint_min(&self) -> f64 {
        self.inner.joint_min
    }
    #[getter]
    fn joint_max(&self) -> f64 {
        self.inner.joint_max
    }
    #[getter]
    fn joint_effort(&self) -> f64 {
        self.inner.joint_effort
    }
    #[getter]
    fn gravity(&self) -> f64 {
        self.inner.gravity
    }
    #[getter]
    fn m_f_rate(&self) -> f64 {
        self.inner.m_f_rate
    }
    #[getter]
    fn baselink(&self) -> usize {
        self.inner.baselink
    }
    #[getter]
    fn has_end_effectors(&self) -> bool {
        self.inner.end_effector.is_some()
    }

    fn __repr__(&self) -> String {
        format!(
            "RobotParams(n_links={}, link_length={}, link_masses={:?}, end_effectors={})",
            self.inner.n_links(),
            self.inner.link_length,
            self.link_masses(),
            self.inner.end_effector.is_some()
        )
    }
}

/// Box parameters (see `_core.pyi`).
#[pyclass(name = "BoxParams", module = "hydrus_pivot._core", frozen, eq, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct PyBoxParams {
    pub inner: BoxParams,
}

#[pymethods]
impl PyBoxParams {
    #[new]
    #[pyo3(signature = (length = 1.08, width = 0.26, height = 0.26, mass = 1.06, mu = 0.5, grasp_from_end = 0.05))]
    fn py_new(
        length: f64,
        width: f64,
        height: f64,
        mass: f64,
        mu: f64,
        grasp_from_end: f64,
    ) -> PyResult<Self> {
        let inner = BoxParams { length, width, height, mass, mu, grasp_from_end };
        inner.validate().map_err(to_py)?;
        Ok(Self { inner })
    }

    #[classmethod]
    fn paper(_cls: &Bound<'_, PyType>) -> Self {
        Self { inner: BoxParams::paper() }
    }

    #[classmethod]
    fn from_toml(_cls: &Bound<'_, PyType>, path: PathBuf) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path)?;
        Ok(Self { inner: BoxParams::from_toml(&text).map_err(to_py)? })
    }

    #[classmethod]
    fn from_toml_str(_cls: &Bound<'_, PyType>, text: &str) -> PyResult<Self> {
        Ok(Self { inner: BoxParams::from_toml(text).map_err(to_py)? })
    }

    #[classmethod]
    fn from_dict(_cls: &Bound<'_, PyType>, d: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self { inner: BoxParams::from_json(&dict_to_json(d)?).map_err(to_py)? })
    }

    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        json_to_dict(py, &self.inner.to_json())
    }

    #[pyo3(signature = (**changes))]
    fn replace(&self, py: Python<'_>, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let d = merged(json_to_dict(py, &self.inner.to_json())?, changes)?;
        Ok(Self { inner: BoxParams::from_json(&dict_to_json(d.as_any())?).map_err(to_py)? })
    }

    #[getter]
    fn length(&self) -> f64 {
        self.inner.length
    }
    #[getter]
    fn width(&self) -> f64 {
        self.inner.width
    }
    #[getter]
    fn height(&self) -> f64 {
        self.inner.height
    }
    #[getter]
    fn mass(&self) -> f64 {
        self.inner.mass
    }
    #[getter]
    fn mu(&self) -> f64 {
        self.inner.mu
    }
    #[getter]
    fn grasp_from_end(&self) -> f64 {
        self.inner.grasp_from_end
    }

    fn __repr__(&self) -> String {
        let b = &self.inner;
        format!(
            "BoxParams(length={}, width={}, height={}, mass={}, mu={}, grasp_from_end={})",
            b.length, b.width, b.height, b.mass, b.mu, b.grasp_from_end
        )
    }
}
