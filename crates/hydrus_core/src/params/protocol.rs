//! The one protocol every parameter type follows: serde, `Default`, `validate()`, and the TOML,
//! JSON and nested-`replace` round trips written once here.
//!
//! A parameter type derives `Serialize`, `Deserialize` (with `#[serde(deny_unknown_fields,
//! default)]` so partial documents fill in from `Default`), `Default`, `Clone` and `PartialEq`,
//! and implements [`Params::validate`]. Everything else comes from the trait's default methods,
//! so a new field needs an edit in one place: the struct (and its `Default`).

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

use crate::error::{HydrusError, Result, parse_json, parse_toml, path_error};

/// A typed, validated parameter set (robot, box, simulator, controller, mission).
pub trait Params:
    Serialize + DeserializeOwned + Default + Clone + PartialEq + std::fmt::Debug
{
    /// The type's name as users see it (the Python class name), for messages.
    const NAME: &'static str;

    /// Checks every field; the error names the first offending field, its value and the rule.
    fn validate(&self) -> Result<()>;

    /// Parses TOML and validates; errors name the field path (e.g. `links[1].com`).
    fn from_toml(text: &str) -> Result<Self> {
        let p: Self = parse_toml(text)?;
        p.validate()?;
        Ok(p)
    }

    /// Serialises to TOML (round-trips through [`Params::from_toml`]).
    fn to_toml(&self) -> Result<String> {
        toml::to_string(self)
            .map_err(|e| HydrusError::Numerical(format!("{} to TOML: {e}", Self::NAME)))
    }

    /// Parses JSON and validates.
    fn from_json(text: &str) -> Result<Self> {
        let p: Self = parse_json(text)?;
        p.validate()?;
        Ok(p)
    }

    /// Serialises to JSON.
    fn to_json(&self) -> String {
        self.to_value().to_string()
    }

    /// The parameters as a JSON value (a map of field names).
    fn to_value(&self) -> Value {
        // Parameter types are plain data with finite numbers: serialisation cannot fail.
        serde_json::to_value(self).expect("parameter types serialise to JSON values")
    }

    /// Builds from a JSON value and validates; missing fields take their defaults.
    fn from_value(value: Value) -> Result<Self> {
        let p: Self = serde_path_to_error::deserialize(value).map_err(path_error)?;
        p.validate()?;
        Ok(p)
    }

    /// A copy with the fields named in `changes` (a JSON map) replaced, validated.
    ///
    /// Nested maps merge field by field: `replace({"lqi": {"z": [..]}})` changes `lqi.z` and
    /// keeps the other `lqi` fields. Any other value (number, list, `null`) replaces the field
    /// whole, so `{"end_effector": null}` removes an optional part.
    fn replace(&self, changes: &Value) -> Result<Self> {
        if !changes.is_object() {
            return Err(HydrusError::invalid(
                Self::NAME,
                changes,
                "changes must be a map of field names",
            ));
        }
        let mut base = self.to_value();
        merge(&mut base, changes);
        Self::from_value(base)
    }
}

/// Merges `changes` into `base`: maps recursively, everything else replaced whole.
pub fn merge(base: &mut Value, changes: &Value) {
    match (base, changes) {
        (Value::Object(b), Value::Object(c)) => {
            for (k, v) in c {
                match b.get_mut(k) {
                    Some(slot) if slot.is_object() && v.is_object() => merge(slot, v),
                    _ => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (slot, v) => *slot = v.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn merge_keeps_sibling_fields_of_a_nested_map() {
        let mut base = json!({"lqi": {"z": [1, 2, 3], "roll_pitch": [4000, 250, 20]}, "k": 1});
        merge(&mut base, &json!({"lqi": {"z": [10, 20, 10]}}));
        assert_eq!(
            base,
            json!({"lqi": {"z": [10, 20, 10], "roll_pitch": [4000, 250, 20]}, "k": 1})
        );
    }

    #[test]
    fn merge_replaces_non_maps_whole() {
        let mut base = json!({"a": {"x": 1}, "b": [1, 2]});
        merge(&mut base, &json!({"a": null, "b": [3]}));
        assert_eq!(base, json!({"a": null, "b": [3]}));
        // A map over a non-map replaces it too (the typed parse then decides).
        merge(&mut base, &json!({"a": {"y": 2}}));
        assert_eq!(base, json!({"a": {"y": 2}, "b": [3]}));
    }
}
