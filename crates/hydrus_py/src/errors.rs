//! The one mapping from `hydrus_core::HydrusError` to the Python exception tree defined in
//! `hydrus_pivot/errors.py`.

use hydrus_core::HydrusError;
use pyo3::PyErr;

/// The Python exception classes, imported from `hydrus_pivot.errors` on first use.
mod py {
    pyo3::import_exception!(hydrus_pivot.errors, HydrusError);
    pyo3::import_exception!(hydrus_pivot.errors, InvalidParamsError);
    pyo3::import_exception!(hydrus_pivot.errors, InfeasibleError);
}

/// Converts a core error into the matching Python exception.
pub fn to_py(e: HydrusError) -> PyErr {
    let msg = e.to_string();
    with_message(e, msg)
}

/// A core error about the file at `path`, its message prefixed with the path (`PATH: invalid
/// `widht`: ...`), so that an error from a parameter file names the file.
pub fn to_py_in_file(path: &std::path::Path, e: HydrusError) -> PyErr {
    let msg = format!("{}: {e}", path.display());
    with_message(e, msg)
}

/// The Python exception of `e`'s kind carrying `msg`.
fn with_message(e: HydrusError, msg: String) -> PyErr {
    match e {
        HydrusError::InvalidParams { .. } => py::InvalidParamsError::new_err(msg),
        HydrusError::Infeasible(_) => py::InfeasibleError::new_err(msg),
        HydrusError::Numerical(_) => py::HydrusError::new_err(msg),
        HydrusError::Interrupted => pyo3::exceptions::PyKeyboardInterrupt::new_err(msg),
    }
}

/// An `InvalidParamsError` naming `field`.
pub fn invalid(field: &str, value: impl std::fmt::Display, reason: &str) -> PyErr {
    to_py(HydrusError::invalid(field, value, reason))
}
