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

fn short_repr(obj: &Bound<'_, PyAny>) -> String {
    let r = obj.repr().map(|s| s.to_string()).unwrap_or_else(|_| "<object>".into());
    if r.len() > 60 { format!("{}...", &r[..57]) } else { r }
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
