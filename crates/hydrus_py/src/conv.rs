//! Conversions between Python objects and Rust values: the only place that knows numpy shapes.
//!
//! Inputs are accepted as any array-like (lists, tuples, numpy arrays of any numeric dtype),
//! converted with `numpy.ascontiguousarray(x, dtype=float64)`; shapes are checked and the
//! message names the argument. Outputs are float64 numpy arrays.

use nalgebra::{Matrix3, Vector3};
use numpy::{
    PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyAny;

use crate::errors::invalid;

/// A C-contiguous float64 view of `obj` (copied only if needed).
pub fn array<'py>(obj: &Bound<'py, PyAny>, field: &str) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    let py = obj.py();
    let np = py.import("numpy")?;
    let kwargs = pyo3::types::PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let arr = np
        .call_method("ascontiguousarray", (obj,), Some(&kwargs))
        .map_err(|e| invalid(field, short_repr(obj), &format!("not a numeric array: {e}")))?;
    let arr = arr.cast_into::<PyArrayDyn<f64>>().map_err(|_| {
        invalid(field, short_repr(obj), "could not be converted to a float64 array")
    })?;
    Ok(arr.readonly())
}

/// `repr(obj)` cut to at most 60 characters (whole characters: a repr may hold any Unicode).
pub fn short_repr(obj: &Bound<'_, PyAny>) -> String {
    let r = obj.repr().map(|s| s.to_string()).unwrap_or_else(|_| "<object>".into());
    if r.chars().count() > 60 {
        format!("{}...", r.chars().take(57).collect::<String>())
    } else {
        r
    }
}

/// A `bool` (or `numpy.bool_`) argument `field`; anything else is refused, naming `field`.
pub fn flag(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<bool> {
    obj.extract::<bool>().map_err(|_| invalid(field, short_repr(obj), "must be True or False"))
}

/// A vector of exactly `len` finite values.
pub fn vector(obj: &Bound<'_, PyAny>, field: &str, len: usize) -> PyResult<Vec<f64>> {
    let a = array(obj, field)?;
    if a.ndim() != 1 || a.len() != len {
        return Err(invalid(
            field,
            format!("shape {:?}", a.shape()),
            &format!("expected shape ({len},)"),
        ));
    }
    let v = a.as_slice()?.to_vec();
    check_finite(field, &v)?;
    Ok(v)
}

/// A 3-vector, or zeros when `obj` is `None`.
pub fn vec3_or_zero(obj: Option<&Bound<'_, PyAny>>, field: &str) -> PyResult<Vector3<f64>> {
    match obj {
        None => Ok(Vector3::zeros()),
        Some(o) if o.is_none() => Ok(Vector3::zeros()),
        Some(o) => Ok(Vector3::from_column_slice(&vector(o, field, 3)?)),
    }
}

/// A `(rows, cols)` matrix of finite values, row-major.
pub fn matrix(
    obj: &Bound<'_, PyAny>,
    field: &str,
    rows: Option<usize>,
    cols: usize,
) -> PyResult<(usize, Vec<f64>)> {
    let a = array(obj, field)?;
    let shape = a.shape().to_vec();
    let ok = shape.len() == 2 && shape[1] == cols && rows.is_none_or(|r| shape[0] == r);
    if !ok {
        let want = match rows {
            Some(r) => format!("({r}, {cols})"),
            None => format!("(N, {cols})"),
        };
        return Err(invalid(field, format!("shape {shape:?}"), &format!("expected shape {want}")));
    }
    let v = a.as_slice()?.to_vec();
    check_finite(field, &v)?;
    Ok((shape[0], v))
}

fn check_finite(field: &str, v: &[f64]) -> PyResult<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(invalid(&format!("{field}[{i}]"), v[i], "must be finite")),
        None => Ok(()),
    }
}

/// A 1-D float64 array.
pub fn to_array1<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// A `(rows, cols)` float64 array from row-major data.
pub fn to_array2<'py>(
    py: Python<'py>,
    rows: usize,
    cols: usize,
    data: Vec<f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    debug_assert_eq!(data.len(), rows * cols);
    PyArray1::from_vec(py, data).reshape([rows, cols])
}

/// A `(len, 3)` array from 3-vectors.
pub fn vec3s<'py>(py: Python<'py>, v: &[Vector3<f64>]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    to_array2(py, v.len(), 3, v.iter().flat_map(|p| p.iter().copied()).collect())
}

/// A `(3, 3)` array from a matrix.
pub fn mat3<'py>(py: Python<'py>, m: &Matrix3<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    to_array2(py, 3, 3, (0..9).map(|k| m[(k / 3, k % 3)]).collect())
}

/// A Python value (dict with str keys, list/tuple, bool, int, float, str, None, or anything with
/// `tolist()`, such as numpy arrays and scalars) as a JSON value for the parameter protocol.
///
/// `field` is the dotted path so far, so a bad entry is named where it sits (`lqi.z[1]`).
/// Non-finite numbers are refused here: JSON cannot carry them, and no parameter accepts them.
pub fn to_value(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<serde_json::Value> {
    use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
    use serde_json::Value;
    let at = |k: &str| if field.is_empty() { k.to_string() } else { format!("{field}.{k}") };
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        if let Ok(v) = obj.extract::<i64>() {
            return Ok(Value::from(v));
        }
        if let Ok(v) = obj.extract::<u64>() {
            return Ok(Value::from(v));
        }
        return Err(invalid(field, short_repr(obj), "integer out of range"));
    }
    if let Ok(f) = obj.cast::<PyFloat>() {
        let v = f.value();
        return serde_json::Number::from_f64(v)
            .map(Value::Number)
            .ok_or_else(|| invalid(field, v, "must be finite"));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_str()?.to_owned()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut map = serde_json::Map::new();
        for (k, v) in d.iter() {
            let key: String = k.extract().map_err(|_| {
                invalid(field, short_repr(&k), "dictionary keys must be field names (str)")
            })?;
            let value = to_value(&v, &at(&key))?;
            map.insert(key, value);
        }
        return Ok(Value::Object(map));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for (i, item) in obj.try_iter()?.enumerate() {
            out.push(to_value(&item?, &format!("{field}[{i}]"))?);
        }
        return Ok(Value::Array(out));
    }
    if obj.hasattr("tolist")? {
        // numpy arrays and scalars: their Python equivalents, then as above.
        return to_value(&obj.call_method0("tolist")?, field);
    }
    let kind = obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
    Err(invalid(field, short_repr(obj), &format!("unsupported type {kind}")))
}

/// A JSON value as the Python equivalent (dict, list, float, int, bool, str, None).
pub fn from_value<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use pyo3::IntoPyObjectExt;
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_bound_py_any(py)?,
        Value::Number(n) => match (n.as_i64(), n.as_u64(), n.as_f64()) {
            (Some(i), _, _) if !n.is_f64() => i.into_bound_py_any(py)?,
            (_, Some(u), _) if !n.is_f64() => u.into_bound_py_any(py)?,
            (_, _, Some(f)) => f.into_bound_py_any(py)?,
            _ => py.None().into_bound(py),
        },
        Value::String(s) => s.into_bound_py_any(py)?,
        Value::Array(a) => {
            let items: Vec<Bound<'py, PyAny>> =
                a.iter().map(|x| from_value(py, x)).collect::<PyResult<_>>()?;
            pyo3::types::PyList::new(py, items)?.into_any()
        }
        Value::Object(m) => {
            let d = pyo3::types::PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, from_value(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// Python-literal text of a JSON value (`True`, `None`, `[0.1, 0.2]`), for `__repr__`.
pub fn value_repr(v: &serde_json::Value) -> String {
    use serde_json::Value;
    match v {
        Value::Null => "None".into(),
        Value::Bool(true) => "True".into(),
        Value::Bool(false) => "False".into(),
        Value::Number(n) => n.to_string(),
        Value::String(s) => format!("{s:?}"),
        Value::Array(a) => format!("[{}]", a.iter().map(value_repr).collect::<Vec<_>>().join(", ")),
        Value::Object(m) => format!(
            "{{{}}}",
            m.iter()
                .map(|(k, x)| format!("{k:?}: {}", value_repr(x)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// A whole number >= 0 (not a bool, not a float), or an error naming `field`.
pub fn count(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<usize> {
    use pyo3::types::{PyBool, PyInt};
    if obj.is_instance_of::<PyBool>() || !obj.is_instance_of::<PyInt>() {
        return Err(invalid(field, short_repr(obj), "must be a whole number"));
    }
    obj.extract::<usize>()
        .map_err(|_| invalid(field, short_repr(obj), "must be a whole number >= 0"))
}

/// A `str` argument `field` (TOML text, option names such as `"mean"`) as Rust text, or an
/// error naming `field` (also for lone surrogates, which UTF-8 cannot carry).
pub fn text(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<String> {
    let s = obj
        .cast::<pyo3::types::PyString>()
        .map_err(|_| invalid(field, short_repr(obj), "must be a str"))?;
    s.to_str()
        .map(str::to_owned)
        .map_err(|_| invalid(field, short_repr(obj), "must be valid Unicode (no lone surrogates)"))
}

/// A file system path (`str` or `os.PathLike`), or an error naming `field`.
pub fn path(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<std::path::PathBuf> {
    obj.extract::<std::path::PathBuf>()
        .map_err(|_| invalid(field, short_repr(obj), "must be a path (str or os.PathLike)"))
}
