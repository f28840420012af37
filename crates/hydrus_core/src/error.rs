//! The one error type of `hydrus_core`.

use std::fmt::Display;

/// Every fallible operation of the crate returns this error.
///
/// The Python binding maps [`HydrusError::InvalidParams`] to `InvalidParamsError` (also a
/// `ValueError`), [`HydrusError::Infeasible`] to `InfeasibleError`, and the rest to `HydrusError`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HydrusError {
    /// Bad input: a parameter or argument that is non-finite, out of range or badly shaped.
    #[error("invalid `{field}` = {value}: {reason}")]
    InvalidParams {
        /// Dotted path of the offending field, e.g. `links[1].mass`.
        field: String,
        /// The offending value as text.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A well-posed request that has no solution (no force plan, no grasp, thrust saturation).
    #[error("infeasible: {0}")]
    Infeasible(String),
    /// A numerical routine failed (solver breakdown); never silently turned into NaN.
    #[error("numerical failure: {0}")]
    Numerical(String),
}

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, HydrusError>;

impl HydrusError {
    /// Builds an [`HydrusError::InvalidParams`] naming `field`, its `value` and the `reason`.
    pub fn invalid(
        field: impl Into<String>,
        value: impl Display,
        reason: impl Into<String>,
    ) -> Self {
        Self::InvalidParams { field: field.into(), value: value.to_string(), reason: reason.into() }
    }
}

/// Checks that `value` is finite; otherwise an error naming `field`.
pub(crate) fn check_finite(field: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(HydrusError::invalid(field, value, "must be finite"))
    }
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn check_positive(field: &str, value: f64) -> Result<()> {
    check_finite(field, value)?;
    if value > 0.0 { Ok(()) } else { Err(HydrusError::invalid(field, value, "must be > 0")) }
}

/// Checks that `value` is finite and non-negative.
pub(crate) fn check_non_negative(field: &str, value: f64) -> Result<()> {
    check_finite(field, value)?;
    if value >= 0.0 { Ok(()) } else { Err(HydrusError::invalid(field, value, "must be >= 0")) }
}
