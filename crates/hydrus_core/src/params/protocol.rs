//! The one protocol every parameter type follows: serde, `Default`, `validate()`, and the TOML,
//! JSON and nested-`replace` round trips written once here.
//!
//! A parameter type derives `Serialize`, `Deserialize` (with `#[serde(deny_unknown_fields,
//! default)]` so partial documents fill in from `Default`), `Default`, `Clone` and `PartialEq`,
//! and implements [`Params::validate`]. Everything else comes from the trait's default methods,
//! so a new field needs an edit in one place: the struct (and its `Default`).

use std::collections::HashMap;
use std::sync::OnceLock;

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

use crate::error::{HydrusError, Result, parse_json, parse_toml, path_error};

/// The physical range of one numeric field: values outside `[lo, hi]` are refused.
///
/// Every type's ranges live in one table, `params/ranges.toml` (its header says how it reads);
/// docs/physics.md §10 lists them with their units (a test keeps that table and these in step).
#[derive(Debug, Clone, PartialEq)]
pub struct FieldRange {
    /// Dotted path of the field; `[*]` stands for every element of an array (`xy_pid[*]`),
    /// and a path under an optional part (`end_effector.mass`) is checked when the part is
    /// there.
    pub field: String,
    /// Smallest allowed value.
    pub lo: f64,
    /// Largest allowed value.
    pub hi: f64,
    /// Unit, as written in the docs (`m`, `kg`, `N`, `1` for dimensionless).
    pub unit: String,
}

/// The table of `params/ranges.toml`, by type name.
type RangeTable = HashMap<String, Vec<FieldRange>>;

/// Parses `params/ranges.toml`; an error names the type and the row.
pub(crate) fn parse_ranges(text: &str) -> std::result::Result<RangeTable, String> {
    let doc: toml::Table = toml::from_str(text).map_err(|e| format!("ranges.toml: {e}"))?;
    let mut table = RangeTable::new();
    for (name, rows) in doc {
        let rows = rows.as_array().ok_or_else(|| format!("ranges.toml: {name} is no list"))?;
        let parsed = rows
            .iter()
            .enumerate()
            .map(|(k, row)| {
                parse_row(row).ok_or_else(|| format!("ranges.toml: {name}[{k}] = {row}"))
            })
            .collect::<std::result::Result<Vec<_>, _>>()?;
        table.insert(name, parsed);
    }
    Ok(table)
}

/// `[field, lo, hi, unit]` with `lo <= hi`.
fn parse_row(row: &toml::Value) -> Option<FieldRange> {
    let number = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    match row.as_array()?.as_slice() {
        [field, lo, hi, unit] => {
            let r = FieldRange {
                field: field.as_str()?.to_owned(),
                lo: number(lo)?,
                hi: number(hi)?,
                unit: unit.as_str()?.to_owned(),
            };
            (r.lo <= r.hi).then_some(r)
        }
        _ => None,
    }
}

/// The whole table of `params/ranges.toml`.
fn range_table() -> &'static RangeTable {
    static TABLE: OnceLock<RangeTable> = OnceLock::new();
    TABLE.get_or_init(|| {
        // Built into the library and parsed by its unit tests: it cannot fail at run time.
        parse_ranges(include_str!("ranges.toml")).expect("params/ranges.toml parses")
    })
}

/// The ranges of the type named `name` (none for a type the table does not list).
pub fn ranges_of(name: &str) -> &'static [FieldRange] {
    range_table().get(name).map_or(&[], Vec::as_slice)
}

/// The type names `params/ranges.toml` lists, sorted (a test checks each is a parameter type).
pub fn range_table_names() -> Vec<&'static str> {
    let mut names: Vec<&'static str> = range_table().keys().map(String::as_str).collect();
    names.sort_unstable();
    names
}

/// A typed, validated parameter set (robot, box, simulator, controller, mission).
pub trait Params:
    Serialize + DeserializeOwned + Default + Clone + PartialEq + std::fmt::Debug
{
    /// The type's name as users see it (the Python class name), for messages.
    const NAME: &'static str;

    /// The physical range of each numeric field (checked by [`Params::check_ranges`]), from
    /// `params/ranges.toml`.
    fn ranges() -> &'static [FieldRange] {
        ranges_of(Self::NAME)
    }

    /// Whether a document (TOML file, JSON, dict) must give every field. True for the robot
    /// and the box: a file describing a physical object that left out its mass would otherwise
    /// silently get the paper's. Settings (simulator, controllers, mission) are overrides of
    /// their defaults and may give any subset.
    const COMPLETE_DOCUMENTS: bool = false;

    /// Optional parts a complete document may leave out (absent means "none": the robot's
    /// `end_effector`).
    const OPTIONAL_PARTS: &'static [&'static str] = &[];

    /// With [`Params::COMPLETE_DOCUMENTS`], an error listing every field `doc` leaves out.
    fn check_complete(doc: &Value) -> Result<()> {
        if !Self::COMPLETE_DOCUMENTS {
            return Ok(());
        }
        let mut missing = Vec::new();
        missing_fields(&Self::default().to_value(), doc, "", Self::OPTIONAL_PARTS, &mut missing);
        if missing.is_empty() {
            return Ok(());
        }
        Err(HydrusError::invalid(
            missing[0].clone(),
            "",
            format!(
                "missing from the {} document ({} must give every field; missing: {})",
                Self::NAME,
                Self::NAME,
                missing.join(", ")
            ),
        ))
    }

    /// The range of `field` (as written in [`Params::ranges`]).
    fn range_of(field: &str) -> Option<&'static FieldRange> {
        Self::ranges().iter().find(|r| r.field == field)
    }

    /// Checks every field of [`Params::ranges`]: finite and inside its range, or an error
    /// naming the field, the value and the range with its unit.
    fn check_ranges(&self) -> Result<()> {
        let value = self.to_value();
        for r in Self::ranges() {
            let mut found = Vec::new();
            lookup(&value, &r.field, String::new(), &mut found);
            for (path, v) in found {
                // JSON has no NaN or infinity: a non-finite number serialises to null.
                if v.is_null() {
                    return Err(HydrusError::invalid(path, "NaN or inf", "must be finite"));
                }
                let Some(x) = v.as_f64() else { continue };
                if !(x >= r.lo && x <= r.hi) {
                    let unit = if r.unit == "1" { String::new() } else { format!(" {}", r.unit) };
                    return Err(HydrusError::invalid(
                        path,
                        x,
                        format!("must be in [{}, {}]{unit}", r.lo, r.hi),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Checks every field; the error names the first offending field, its value and the rule.
    fn validate(&self) -> Result<()>;

    /// Parses TOML and validates; errors name the field path (e.g. `links[1].com`).
    fn from_toml(text: &str) -> Result<Self> {
        let doc: toml::Table = parse_toml(text)?;
        let value = serde_json::to_value(doc).map_err(|e| {
            HydrusError::invalid("toml", "<document>", format!("not representable: {e}"))
        })?;
        if !Self::COMPLETE_DOCUMENTS {
            // Overrides of the defaults, nested tables included (see `from_value`).
            return Self::from_value(value);
        }
        // Parsed from the text itself, so a bad value's error keeps its line and caret; unknown
        // and mistyped keys are reported before missing ones.
        let p: Self = parse_toml(text)?;
        Self::check_complete(&value)?;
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
        let doc: Value = parse_json(text)?;
        Self::from_value(doc)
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
    ///
    /// A settings document (not [`Params::COMPLETE_DOCUMENTS`]) overrides the type's defaults
    /// field by field, nested tables included: a partial `[admittance_params]` keeps the
    /// mission's own admittance defaults for the fields it leaves out, as `replace` does.
    fn from_value(value: Value) -> Result<Self> {
        let p: Self = if Self::COMPLETE_DOCUMENTS || !value.is_object() {
            let p = serde_path_to_error::deserialize(value.clone()).map_err(path_error)?;
            Self::check_complete(&value)?;
            p
        } else {
            let mut base = Self::default().to_value();
            merge(&mut base, &value);
            serde_path_to_error::deserialize(base).map_err(path_error)?
        };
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

/// The values at `path` in `v` (several for `[*]`), with their concrete paths; none when an
/// optional part on the way is `null` or absent.
fn lookup<'a>(v: &'a Value, path: &str, at: String, out: &mut Vec<(String, &'a Value)>) {
    if path.is_empty() {
        out.push((at, v));
        return;
    }
    let (head, rest) = path.split_once('.').unwrap_or((path, ""));
    let key = head.trim_end_matches("[*]");
    let depth = (head.len() - key.len()) / "[*]".len();
    let Some(child) = v.get(key) else { return };
    let here = if at.is_empty() { key.to_string() } else { format!("{at}.{key}") };
    each_element(child, depth, here, &mut |item, at| lookup(item, rest, at, out));
}

/// Paths of the map fields of `full` that `doc` lacks (recursing into maps both have; the
/// elements of arrays are the types' own business: serde requires their fields).
fn missing_fields(full: &Value, doc: &Value, at: &str, optional: &[&str], out: &mut Vec<String>) {
    let (Value::Object(f), Value::Object(d)) = (full, doc) else { return };
    for (k, v) in f {
        let path = if at.is_empty() { k.clone() } else { format!("{at}.{k}") };
        match d.get(k) {
            None if optional.contains(&path.as_str()) => {}
            None => out.push(path),
            Some(dv) => missing_fields(v, dv, &path, optional, out),
        }
    }
}

/// Calls `f` on every element `depth` array levels down in `v` (on `v` itself for depth 0).
fn each_element<'a>(v: &'a Value, depth: usize, at: String, f: &mut dyn FnMut(&'a Value, String)) {
    if depth == 0 {
        f(v, at);
    } else if let Some(items) = v.as_array() {
        for (i, item) in items.iter().enumerate() {
            each_element(item, depth - 1, format!("{at}[{i}]"), f);
        }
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
    fn lookup_walks_arrays_and_skips_absent_parts() {
        let v = json!({"a": [[1, 2], [3]], "b": null, "c": {"d": 4}});
        let mut out = Vec::new();
        lookup(&v, "a[*][*]", String::new(), &mut out);
        let paths: Vec<_> = out.iter().map(|(p, x)| (p.as_str(), x.as_i64().unwrap())).collect();
        assert_eq!(paths, [("a[0][0]", 1), ("a[0][1]", 2), ("a[1][0]", 3)]);
        out.clear();
        lookup(&v, "b.e", String::new(), &mut out);
        lookup(&v, "z", String::new(), &mut out);
        assert!(out.is_empty());
        lookup(&v, "c.d", String::new(), &mut out);
        assert_eq!(out[0].0, "c.d");
    }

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
