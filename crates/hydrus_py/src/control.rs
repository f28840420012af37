//! Control functions: the Riccati solver and the LQI design, for users and for the tests that
//! check them against SciPy.

use hydrus_core::control::care::{CareOptions, solve_care_with_options};
use hydrus_core::control::lqi::{LqiDesigner, LqiWeights, lqi_system};
use nalgebra::{DMatrix, Vector3};
use numpy::PyUntypedArrayMethods;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::conv;
use crate::errors::{invalid, to_py};
use crate::model::PyRobotModel;

fn dmatrix(
    obj: &Bound<'_, PyAny>,
    field: &str,
    rows: Option<usize>,
    cols: Option<usize>,
) -> PyResult<DMatrix<f64>> {
    let a = conv::array(obj, field)?;
    let shape = a.shape().to_vec();
    if shape.len() != 2
        || rows.is_some_and(|r| r != shape[0])
        || cols.is_some_and(|c| c != shape[1])
    {
        let want = format!(
            "({}, {})",
            rows.map_or("n".into(), |r| r.to_string()),
            cols.map_or("m".into(), |c| c.to_string())
        );
        return Err(invalid(field, format!("shape {shape:?}"), &format!("expected {want}")));
    }
    let v = a.as_slice()?;
    Ok(DMatrix::from_row_slice(shape[0], shape[1], v))
}

fn to_py_matrix<'py>(py: Python<'py>, m: &DMatrix<f64>) -> PyResult<Bound<'py, PyAny>> {
    let data: Vec<f64> =
        (0..m.nrows()).flat_map(|r| (0..m.ncols()).map(move |c| m[(r, c)])).collect();
    Ok(conv::to_array2(py, m.nrows(), m.ncols(), data)?.into_any())
}

/// The CARE data `(A, B, Q, R, warm start)`, each checked against the shapes A fixes.
#[allow(clippy::type_complexity)]
fn care_args(
    a: &Bound<'_, PyAny>,
    b: &Bound<'_, PyAny>,
    q: &Bound<'_, PyAny>,
    r: &Bound<'_, PyAny>,
    warm_start: Option<&Bound<'_, PyAny>>,
) -> PyResult<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, Option<DMatrix<f64>>)> {
    let a = dmatrix(a, "a", None, None)?;
    let n = a.nrows();
    let b = dmatrix(b, "b", Some(n), None)?;
    let m = b.ncols();
    let q = dmatrix(q, "q", Some(n), Some(n))?;
    let r = dmatrix(r, "r", Some(m), Some(m))?;
    let warm = match warm_start {
        Some(w) if !w.is_none() => Some(dmatrix(w, "warm_start", Some(m), Some(n))?),
        _ => None,
    };
    Ok((a, b, q, r, warm))
}

/// Solves the continuous-time algebraic Riccati equation (see `_core.pyi`).
#[pyfunction]
#[pyo3(signature = (a, b, q, r, warm_start = None))]
pub fn solve_care<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
    q: &Bound<'py, PyAny>,
    r: &Bound<'py, PyAny>,
    warm_start: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (a, b, q, r, warm) = care_args(a, b, q, r, warm_start)?;
    let sol = py
        .detach(|| solve_care_with_options(&a, &b, &q, &r, warm.as_ref(), &CareOptions::default()))
        .map_err(|e| to_py(hydrus_core::HydrusError::Infeasible(format!("CARE: {e}"))))?;
    let d = PyDict::new(py);
    d.set_item("p", to_py_matrix(py, &sol.p)?)?;
    d.set_item("k", to_py_matrix(py, &sol.k)?)?;
    d.set_item("residual", sol.residual)?;
    d.set_item("iterations", sol.iterations)?;
    d.set_item("method", format!("{:?}", sol.method))?;
    Ok(d)
}

/// The LQI design at `q` (see `_core.pyi`).
#[pyfunction]
#[pyo3(signature = (model, q, weights = None))]
pub fn lqi_design<'py>(
    py: Python<'py>,
    model: PyRef<'py, PyRobotModel>,
    q: &Bound<'py, PyAny>,
    weights: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let weights: LqiWeights = match weights {
        Some(w) => {
            let w: LqiWeights = serde_json::from_value(conv::to_value(w.as_any(), "weights")?)
                .map_err(|e| invalid("weights", "<dict>", &e.to_string()))?;
            w.validate().map_err(to_py)?;
            w
        }
        None => LqiWeights::default(),
    };
    let q = conv::vector(q, "q", model.inner.n_links() - 1)?;
    let c = model.inner.at(&q, Vector3::zeros(), Vector3::zeros()).map_err(to_py)?;
    let (a, b, qm, r) = lqi_system(&c, &weights).map_err(to_py)?;
    let mut designer = LqiDesigner::new(weights).map_err(to_py)?;
    let g = designer.design(&c).map_err(to_py)?;
    let d = PyDict::new(py);
    for (name, m) in [("a", &a), ("b", &b), ("q", &qm), ("r", &r), ("k", &g.k), ("p", &g.p)] {
        d.set_item(name, to_py_matrix(py, m)?)?;
    }
    d.set_item("residual", g.residual)?;
    d.set_item("abscissa", g.abscissa)?;
    Ok(d)
}

/// Median wall time of `repeats` CARE solves inside Rust, s (benchmarks: no Python overhead).
#[pyfunction]
#[pyo3(signature = (a, b, q, r, warm_start = None, repeats = 200))]
pub fn time_care(
    py: Python<'_>,
    a: &Bound<'_, PyAny>,
    b: &Bound<'_, PyAny>,
    q: &Bound<'_, PyAny>,
    r: &Bound<'_, PyAny>,
    warm_start: Option<&Bound<'_, PyAny>>,
    repeats: usize,
) -> PyResult<f64> {
    let (a, b, q, r, warm) = care_args(a, b, q, r, warm_start)?;
    if repeats == 0 {
        return Err(invalid("repeats", 0, "must be >= 1"));
    }
    let opts = CareOptions::default();
    let mut times = py.detach(|| {
        (0..repeats)
            .map(|_| {
                let t0 = std::time::Instant::now();
                let _ = std::hint::black_box(solve_care_with_options(
                    &a,
                    &b,
                    &q,
                    &r,
                    warm.as_ref(),
                    &opts,
                ));
                t0.elapsed().as_secs_f64()
            })
            .collect::<Vec<f64>>()
    });
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}
