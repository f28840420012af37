//! Every parameter type is exposed the same way, by [`param_class!`]: `__init__(**fields)`,
//! `from_toml` / `from_toml_str` / `from_dict`, `to_toml` / `to_dict`, a `replace` that merges
//! nested fields, attribute access to every field and a `__repr__` from the same serde walk.
//! A new Rust field needs no edit here.

use std::path::PathBuf;

use hydrus_core::Params;
use hydrus_core::control::flight::FlightParams;
use hydrus_core::control::interaction::InteractionParams;
use hydrus_core::control::mission::MissionParams;
use hydrus_core::planning::approach::ApproachParams;
use hydrus_core::planning::tumble::TumbleParams;
use hydrus_core::{BoxParams, RobotParams};
use hydrus_sim::SimParams;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyType};

use crate::conv;
use crate::errors::{invalid, to_py, to_py_in_file};

/// Keyword arguments as a JSON map (empty when there are none).
pub(crate) fn kwargs_value(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<serde_json::Value> {
    kwargs.map_or_else(
        || Ok(serde_json::Value::Object(Default::default())),
        |d| conv::to_value(d.as_any(), ""),
    )
}

/// The text of a TOML file; a missing or unreadable file is an `OSError` naming its path
/// (`FileNotFoundError` for a missing one, as Python's `open` raises).
pub(crate) fn read_text(path: &PathBuf) -> PyResult<String> {
    std::fs::read_to_string(path).map_err(|e| {
        let reason = e.to_string();
        let strerror = reason.split(" (os error").next().unwrap_or(&reason).to_string();
        match e.raw_os_error() {
            // OSError(errno, strerror, filename) picks the subclass from errno.
            Some(errno) => {
                pyo3::exceptions::PyOSError::new_err((errno, strerror, path.display().to_string()))
            }
            None => invalid("path", path.display(), &format!("cannot be read: {reason}")),
        }
    })
}

/// A parameter object from Python: an instance of the class, a dict of fields, or `None`
/// (the default).
pub(crate) fn params_arg<P: Params, W: ParamWrapper<P>>(
    obj: Option<&Bound<'_, PyAny>>,
    field: &str,
    default: impl FnOnce() -> P,
) -> PyResult<P> {
    match obj {
        None => Ok(default()),
        Some(o) if o.is_none() => Ok(default()),
        Some(o) => {
            if let Ok(w) = o.cast::<W>() {
                return Ok(w.borrow().inner().clone());
            }
            if o.cast::<PyDict>().is_ok() {
                return default().replace(&conv::to_value(o, field)?).map_err(to_py);
            }
            Err(invalid(
                field,
                "<object>",
                &format!("expected {} or a dict of its fields", P::NAME),
            ))
        }
    }
}

/// What [`param_class!`] gives every wrapper: access to the wrapped Rust value.
pub(crate) trait ParamWrapper<P>: pyo3::PyClass {
    /// The wrapped parameters.
    fn inner(&self) -> &P;
}

/// Declares the pyclass `$py` (Python name `$name`) wrapping the parameter type `$rust`, with
/// the protocol methods and any extra `#[pymethods]` items (presets, derived properties).
macro_rules! param_class {
    ($py:ident, $rust:ty, $name:literal, { $($extra:tt)* }) => {
        #[doc = concat!("`", $name, "` (see `_core.pyi`).")]
        #[pyclass(name = $name, module = "hydrus_pivot._core", frozen, eq, from_py_object)]
        #[derive(Clone, PartialEq)]
        pub struct $py {
            /// The wrapped parameters.
            pub inner: $rust,
        }

        impl From<$rust> for $py {
            fn from(inner: $rust) -> Self {
                Self { inner }
            }
        }

        impl ParamWrapper<$rust> for $py {
            fn inner(&self) -> &$rust {
                &self.inner
            }
        }

        #[pymethods]
        impl $py {
            #[new]
            #[pyo3(signature = (**fields))]
            fn py_new(fields: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
                let inner = <$rust>::default().replace(&kwargs_value(fields)?).map_err(to_py)?;
                Ok(Self { inner })
            }

            #[classmethod]
            fn from_toml(_cls: &Bound<'_, PyType>, path: &Bound<'_, PyAny>) -> PyResult<Self> {
                let path = conv::path(path, "path")?;
                let text = read_text(&path)?;
                let inner = <$rust>::from_toml(&text).map_err(|e| to_py_in_file(&path, e))?;
                Ok(Self { inner })
            }

            #[classmethod]
            fn from_toml_str(_cls: &Bound<'_, PyType>, text: &Bound<'_, PyAny>) -> PyResult<Self> {
                let text = conv::text(text, "text")?;
                Ok(Self { inner: <$rust>::from_toml(&text).map_err(to_py)? })
            }

            #[classmethod]
            fn from_dict(_cls: &Bound<'_, PyType>, d: &Bound<'_, PyAny>) -> PyResult<Self> {
                let value = conv::to_value(d, "")?;
                Ok(Self { inner: <$rust>::from_value(value).map_err(to_py)? })
            }

            #[classmethod]
            fn ranges<'py>(_cls: &Bound<'py, PyType>) -> PyResult<Bound<'py, PyDict>> {
                let d = PyDict::new(_cls.py());
                for r in <$rust as Params>::ranges() {
                    d.set_item(&r.field, (r.lo, r.hi, &r.unit))?;
                }
                Ok(d)
            }

            fn to_toml(&self) -> PyResult<String> {
                self.inner.to_toml().map_err(to_py)
            }

            fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                conv::from_value(py, &self.inner.to_value())
            }

            #[pyo3(signature = (**changes))]
            fn replace(&self, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
                Ok(Self { inner: self.inner.replace(&kwargs_value(changes)?).map_err(to_py)? })
            }

            fn __getattr__<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
                match self.inner.to_value().get(name) {
                    Some(v) => conv::from_value(py, v),
                    None => Err(pyo3::exceptions::PyAttributeError::new_err(format!(
                        "{} has no field {name:?}",
                        $name
                    ))),
                }
            }

            fn __repr__(&self) -> String {
                let fields = match self.inner.to_value() {
                    serde_json::Value::Object(m) => m
                        .iter()
                        .map(|(k, v)| format!("{k}={}", conv::value_repr(v)))
                        .collect::<Vec<_>>()
                        .join(", "),
                    other => conv::value_repr(&other),
                };
                format!("{}({fields})", $name)
            }

            $($extra)*
        }
    };
}

param_class!(PyRobotParams, RobotParams, "RobotParams", {
    /// `hydrus_pivot.interop.robot_urdf(self, q)` (the URDF is written in Python).
    #[pyo3(signature = (q = None))]
    fn to_urdf(&self, py: Python<'_>, q: Option<&Bound<'_, PyAny>>) -> PyResult<String> {
        let f = py.import("hydrus_pivot.interop")?.getattr("robot_urdf")?;
        f.call1((self.clone(), q))?.extract()
    }

    /// `hydrus_pivot.interop.robot_mjcf(self, q, box)`.
    #[pyo3(signature = (q = None, r#box = None))]
    fn to_mjcf(
        &self,
        py: Python<'_>,
        q: Option<&Bound<'_, PyAny>>,
        r#box: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<String> {
        let f = py.import("hydrus_pivot.interop")?.getattr("robot_mjcf")?;
        f.call1((self.clone(), q, r#box))?.extract()
    }

    #[classmethod]
    #[pyo3(signature = (source, base = None, names = None))]
    fn from_urdf(
        _cls: &Bound<'_, PyType>,
        source: &Bound<'_, PyAny>,
        base: Option<PyRef<'_, PyRobotParams>>,
        names: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let names: hydrus_core::urdf::UrdfNames = match names {
            Some(n) if !n.is_none() => serde_json::from_value(conv::to_value(n, "names")?)
                .map_err(|e| invalid("names", "<dict>", &e.to_string()))?,
            _ => Default::default(),
        };
        // URDF text (it starts with '<'), else a path to a file.
        let text: Option<String> =
            source.extract::<String>().ok().filter(|s| s.trim_start().starts_with('<'));
        let base = base.as_ref().map(|b| &b.inner);
        let inner = match text {
            Some(t) => hydrus_core::urdf::robot_from_urdf_with(&t, base, &names).map_err(to_py)?,
            None => {
                let path = conv::path(source, "source")?;
                let t = read_text(&path)?;
                hydrus_core::urdf::robot_from_urdf_with(&t, base, &names)
                    .map_err(|e| to_py_in_file(&path, e))?
            }
        };
        Ok(Self { inner })
    }

    #[classmethod]
    #[pyo3(signature = (n_links = None, end_effectors = None))]
    fn hydrus(
        _cls: &Bound<'_, PyType>,
        n_links: Option<&Bound<'_, PyAny>>,
        end_effectors: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let n = n_links.map_or(Ok(4), |o| conv::count(o, "n_links"))?;
        let ee = end_effectors.map_or(Ok(true), |o| conv::flag(o, "end_effectors"))?;
        Ok(Self { inner: RobotParams::hydrus(n, ee).map_err(to_py)? })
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
    fn link_masses(&self) -> Vec<f64> {
        self.inner.links.iter().map(|l| l.mass).collect()
    }

    #[getter]
    fn has_end_effectors(&self) -> bool {
        self.inner.end_effector.is_some()
    }
});

param_class!(PyBoxParams, BoxParams, "BoxParams", {
    #[classmethod]
    fn paper(_cls: &Bound<'_, PyType>) -> Self {
        Self { inner: BoxParams::paper() }
    }
});

param_class!(PySimParams, SimParams, "SimParams", {});

param_class!(PyFlightParams, FlightParams, "FlightParams", {
    #[classmethod]
    fn contact(_cls: &Bound<'_, PyType>) -> Self {
        Self { inner: FlightParams::contact() }
    }
});

param_class!(PyMissionParams, MissionParams, "MissionParams", {});

param_class!(PyInteractionParams, InteractionParams, "InteractionParams", {});

param_class!(PyApproachParams, ApproachParams, "ApproachParams", {});

param_class!(PyTumbleParams, TumbleParams, "TumbleParams", {});
