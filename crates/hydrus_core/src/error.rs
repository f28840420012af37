//! The one error type of `hydrus_core`.

use std::fmt::Display;

/// Every fallible operation of the crate returns this error.
///
/// The Python binding maps [`HydrusError::InvalidParams`] to `InvalidParamsError` (also a
/// `ValueError`), [`HydrusError::Infeasible`] to `InfeasibleError`, and the rest to `HydrusError`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HydrusError {
    /// Bad input: a parameter or argument that is non-finite, out of range or badly shaped.
    #[error("invalid `{field}`{}: {reason}", shown(value))]
    InvalidParams {
        /// Dotted path of the offending field, e.g. `links[1].mass`.
        field: String,
        /// The offending value as text (empty when the reason already shows it).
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
    /// The caller cancelled a long computation (see [`crate::progress::Progress`]); nothing
    /// partial is returned.
    #[error("interrupted")]
    Interrupted,
}

/// ` = value`, or nothing for an empty value.
fn shown(value: &str) -> String {
    if value.is_empty() { String::new() } else { format!(" = {value}") }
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

    /// The error with an [`HydrusError::InvalidParams`] field put under `prefix`
    /// (`length` → `box_model.length`); any other error unchanged.
    #[must_use]
    pub fn under(self, prefix: &str) -> Self {
        match self {
            Self::InvalidParams { field, value, reason } => {
                Self::InvalidParams { field: format!("{prefix}.{field}"), value, reason }
            }
            other => other,
        }
    }
}

/// Checks that `value` is finite; otherwise an error naming `field`.
pub fn check_finite(field: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(HydrusError::invalid(field, value, "must be finite"))
    }
}

/// Checks that `value` is finite and strictly positive.
pub fn check_positive(field: &str, value: f64) -> Result<()> {
    check_finite(field, value)?;
    if value > 0.0 { Ok(()) } else { Err(HydrusError::invalid(field, value, "must be > 0")) }
}

/// Checks that `value` is finite and non-negative.
pub fn check_non_negative(field: &str, value: f64) -> Result<()> {
    check_finite(field, value)?;
    if value >= 0.0 { Ok(()) } else { Err(HydrusError::invalid(field, value, "must be >= 0")) }
}

/// Parses JSON into `T`; a bad field is named by its path (e.g. `links[1].com`).
pub fn parse_json<T: serde::de::DeserializeOwned>(text: &str) -> Result<T> {
    let mut de = serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(&mut de).map_err(path_error)
}

/// Parses TOML into `T`; a bad field is named by its path.
pub fn parse_toml<T: serde::de::DeserializeOwned>(text: &str) -> Result<T> {
    let de = toml::Deserializer::parse(text)
        .map_err(|e| HydrusError::invalid("toml", "<document>", one_line(&e.to_string())))?;
    serde_path_to_error::deserialize(de).map_err(path_error)
}

/// A deserialisation error at a field path, as [`HydrusError::InvalidParams`] naming the path.
pub fn path_error<E: Display>(e: serde_path_to_error::Error<E>) -> HydrusError {
    let path = e.path().to_string();
    let field = if path.is_empty() || path == "." { "<document>".to_string() } else { path };
    HydrusError::invalid(field, "", plain_serde_reason(&e.inner().to_string()))
}

/// serde's message in the words of the parameter docs: the offending value stays, the Rust
/// type names and the JSON position (always line 1 of a generated document) go.
fn plain_serde_reason(msg: &str) -> String {
    let mut m = msg.trim().to_string();
    // serde_json appends " at line L column C"; TOML's position ("at line L, column C") points
    // into the user's file and stays, on one line with the reason (the caret drawing goes).
    if let Some(i) = m.rfind(" at line ") {
        let mut words = m[i + " at line ".len()..].split(' ');
        let numeric = |w: Option<&str>| w.is_some_and(|w| w.chars().all(|c| c.is_ascii_digit()));
        if numeric(words.next()) && words.next() == Some("column") && numeric(words.next()) {
            m.truncate(i);
        }
    }
    for (rust, plain) in [
        ("expected f64", "expected a number"),
        ("expected u64", "expected a whole number >= 0"),
        ("expected usize", "expected a whole number >= 0"),
        ("expected u32", "expected a whole number >= 0"),
        ("expected a boolean", "expected true or false"),
    ] {
        m = m.replace(rust, plain);
    }
    one_line(&m)
}

/// A parser message on one line: TOML's caret drawing (lines of `|`, `2 | text`, `^^^`) is
/// dropped and the remaining lines are joined with ": ", so a CLI error stays one line.
pub(crate) fn one_line(msg: &str) -> String {
    let drawing = |l: &str| {
        let t = l.trim_start().trim_start_matches(|c: char| c.is_ascii_digit()).trim_start();
        t.is_empty() || t.starts_with('|')
    };
    let lines: Vec<&str> = msg.lines().filter(|l| !drawing(l)).map(str::trim).collect();
    lines.join(": ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct P {
        seed: u64,
        mu: f64,
    }

    #[test]
    fn parse_errors_name_the_field_without_the_json_layer() {
        let e = parse_json::<P>(r#"{"seed": -5, "mu": 0.5}"#).unwrap_err().to_string();
        assert_eq!(e, "invalid `seed`: invalid value: integer `-5`, expected a whole number >= 0");
        let e = parse_json::<P>(r#"{"seed": 1, "mu": "x"}"#).unwrap_err().to_string();
        assert_eq!(e, "invalid `mu`: invalid type: string \"x\", expected a number");
        // TOML keeps its position and caret: they point into the user's file.
        let e = parse_toml::<P>("seed = 1\nmu = \"x\"\n").unwrap_err().to_string();
        assert!(e.starts_with("invalid `mu`: "), "{e}");
        assert!(e.contains("line 2"), "{e}");
        assert!(!e.contains('\n') && !e.contains('|'), "one line, no caret drawing: {e}");
        assert!(e.ends_with("expected a number"), "{e}");
        let e = parse_toml::<P>("seed = \nmu = 1\n").unwrap_err().to_string();
        assert!(e.starts_with("invalid `toml`") && e.contains("line 1"), "{e}");
        assert!(!e.contains('\n'), "one line: {e}");
    }
}
