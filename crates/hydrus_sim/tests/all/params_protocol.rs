//! Every parameter type follows the one protocol of `hydrus_core::params::Params`: its default
//! validates, round-trips through TOML and JSON unchanged, and `replace` changes only the fields
//! it names, however deep they sit.

use hydrus_core::Params;
use hydrus_core::control::flight::FlightParams;
use hydrus_core::control::interaction::{AdmittanceParams, ImpedanceParams, InteractionParams};
use hydrus_core::control::mission::MissionParams;
use hydrus_core::planning::approach::ApproachParams;
use hydrus_core::planning::tumble::TumbleParams;
use hydrus_core::{BoxParams, HydrusError, RobotParams};
use hydrus_sim::SimParams;
use serde_json::json;

fn round_trips<P: Params>(p: P) {
    p.validate().unwrap_or_else(|e| panic!("{}: {e}", P::NAME));
    assert_eq!(P::from_json(&p.to_json()).unwrap(), p, "{} through JSON", P::NAME);
    let toml = p.to_toml().unwrap_or_else(|e| panic!("{}: {e}", P::NAME));
    assert_eq!(P::from_toml(&toml).unwrap(), p, "{} through TOML", P::NAME);
    assert_eq!(P::from_value(p.to_value()).unwrap(), p, "{} through a value", P::NAME);
    assert_eq!(p.replace(&json!({})).unwrap(), p, "{}: an empty replace", P::NAME);
}

#[test]
fn every_parameter_type_round_trips() {
    round_trips(RobotParams::default());
    round_trips(RobotParams::hydrus(6, false).unwrap());
    round_trips(BoxParams::default());
    round_trips(SimParams::default());
    round_trips(FlightParams::default());
    round_trips(FlightParams::contact());
    round_trips(MissionParams::default());
    round_trips(InteractionParams::default());
    let mission = MissionParams::default();
    round_trips(InteractionParams {
        impedance: Some(mission.impedance(3)),
        admittance: Some(mission.admittance_params.clone()),
    });
}

/// Regression: a nested replace on the contact preset used to reset the sibling LQI weights to
/// the free-flight defaults (a one-level dict update).
#[test]
fn nested_replace_changes_only_what_it_names() {
    let contact = FlightParams::contact();
    let p = contact.replace(&json!({"lqi": {"z": [10.0, 20.0, 10.0]}})).unwrap();
    assert_eq!(p.lqi.z, [10.0, 20.0, 10.0]);
    assert_eq!(p.lqi.roll_pitch, contact.lqi.roll_pitch);
    assert_ne!(p.lqi.roll_pitch, FlightParams::default().lqi.roll_pitch);
    assert_eq!(p.lqi.yaw, contact.lqi.yaw);
    assert_eq!(p.xy_pid, contact.xy_pid);

    let robot = RobotParams::default();
    let r = robot.replace(&json!({"end_effector": {"arm_angle": 0.2}})).unwrap();
    let (ee, ee0) = (r.end_effector.unwrap(), robot.end_effector.clone().unwrap());
    assert_eq!(ee.arm_angle, 0.2);
    assert_eq!(ee.sphere_radius, ee0.sphere_radius);
    let bare = robot.replace(&json!({"end_effector": null})).unwrap();
    assert!(bare.end_effector.is_none());
}

#[test]
fn bad_replacements_name_the_field() {
    let b = BoxParams::default();
    let e = b.replace(&json!({"lenght": 1.0})).unwrap_err().to_string();
    assert!(e.contains("lenght"), "{e}");
    let e = b.replace(&json!({"mass": -1.0})).unwrap_err();
    assert!(matches!(&e, HydrusError::InvalidParams { field, .. } if field == "mass"), "{e}");
    let e = FlightParams::default().replace(&json!({"lqi": {"z": "stiff"}})).unwrap_err();
    assert!(e.to_string().contains("lqi.z"), "{e}");
    let e = SimParams::default().replace(&json!([1, 2])).unwrap_err();
    assert!(e.to_string().contains("map of field names"), "{e}");
}

/// `{"a": {"b": v}}` for the path `a.b`.
fn nested(path: &str, v: f64) -> serde_json::Value {
    path.rsplit('.').fold(json!(v), |inner, key| json!({ key: inner }))
}

/// Every plain (array-free) field of `Params::ranges` refuses a value just outside each end of its
/// range, with the field and the range in the message, and accepts both ends.
fn ranges_are_enforced<P: Params>(p: P) {
    for r in P::ranges().iter().filter(|r| !r.field.contains('[')) {
        let outside = [r.lo - (r.lo.abs() * 0.5 + 1.0), r.hi + (r.hi.abs() * 0.5 + 1.0)];
        for v in outside {
            let e = p.replace(&nested(&r.field, v)).unwrap_err();
            match &e {
                HydrusError::InvalidParams { field, reason, .. } => {
                    assert_eq!(field, &r.field, "{}: {e}", P::NAME);
                    assert!(reason.contains(&format!("[{}, {}]", r.lo, r.hi)), "{e}");
                }
                other => panic!("{}.{}: {other}", P::NAME, r.field),
            }
        }
        // The ends themselves pass the range check (other rules may still refuse them).
        for v in [r.lo, r.hi] {
            if let Err(HydrusError::InvalidParams { reason, .. }) = p.replace(&nested(&r.field, v))
            {
                assert!(
                    !reason.starts_with("must be in ["),
                    "{}.{} = {v}: {reason}",
                    P::NAME,
                    r.field
                );
            }
        }
    }
}

/// The ranges are enforced ([`ranges_are_enforced`]) and name fields of the defaults
/// ([`ranges_name_fields`]), for every type the table lists.
fn ranges_hold<P: Params>(p: P) -> &'static str {
    ranges_are_enforced(p.clone());
    ranges_name_fields(&p)
}

#[test]
fn physical_ranges_are_enforced_with_the_range_in_the_message() {
    let mut names = vec![
        ranges_hold(RobotParams::default()),
        ranges_hold(BoxParams::default()),
        ranges_hold(SimParams::default()),
        ranges_hold(FlightParams::default()),
        ranges_hold(MissionParams::default()),
        ranges_hold(InteractionParams {
            admittance: Some(AdmittanceParams::default()),
            impedance: Some(ImpedanceParams::diagonal(3, 1.0, 0.1)),
        }),
        ranges_hold(ApproachParams::default()),
        ranges_hold(TumbleParams::default()),
    ];
    names.sort_unstable();
    assert_eq!(hydrus_core::params::range_table_names(), names);
    let e = SimParams::default().replace(&json!({"downwash_gain": 1e9})).unwrap_err();
    assert_eq!(e.to_string(), "invalid `downwash_gain` = 1000000000: must be in [0, 10]");
    let e = BoxParams::default().replace(&json!({"width": 1e-9})).unwrap_err();
    assert!(e.to_string().contains("must be in [0.02, 5] m"), "{e}");
    // Array elements are named by index.
    let e = FlightParams::default().replace(&json!({"xy_pid": [1.0, -2.0, 1.0]})).unwrap_err();
    assert!(e.to_string().starts_with("invalid `xy_pid[1]` = -2: must be in [0, 1000]"), "{e}");
}

/// How many numbers the dotted path (`a.b[*].c`, `m[*][*]`) names in `v`.
fn count_at(v: &serde_json::Value, path: &str) -> usize {
    let (head, rest) = path.split_once('.').unwrap_or((path, ""));
    let key = head.trim_end_matches("[*]");
    let depth = (head.len() - key.len()) / 3;
    let mut level: Vec<&serde_json::Value> = v.get(key).into_iter().collect();
    for _ in 0..depth {
        level = level.into_iter().filter_map(|c| c.as_array()).flatten().collect();
    }
    level
        .into_iter()
        .map(|c| if rest.is_empty() { usize::from(c.is_number()) } else { count_at(c, rest) })
        .sum()
}

/// Every row of `params/ranges.toml` names numbers of its type's defaults (a misspelt path
/// would check nothing), and every type it lists is a parameter type.
fn ranges_name_fields<P: Params>(p: &P) -> &'static str {
    let value = p.to_value();
    assert!(!P::ranges().is_empty(), "{} has no ranges", P::NAME);
    for r in P::ranges() {
        assert!(count_at(&value, &r.field) > 0, "{}.{} names no number", P::NAME, r.field);
    }
    P::NAME
}

#[test]
fn range_paths_walk_arrays_and_the_table_writes_integrate_always() {
    assert_eq!(count_at(&json!({"a": [{"b": 1}, {"b": 2.5}, {"c": 3}]}), "a[*].b"), 2);
    assert_eq!(count_at(&json!({"m": [[1, 2], [3, 4]]}), "m[*][*]"), 4);
    // The table writes the flight controller's "integrate always" height as a number.
    let lo = FlightParams::range_of("integration_height").map(|r| r.lo);
    assert_eq!(lo, Some(hydrus_core::control::flight::INTEGRATE_ALWAYS));
}

/// A robot or box document must give every field (a box file with only its length used to be
/// completed with the paper's mass and friction without a word); settings may give any subset.
#[test]
fn physical_objects_need_complete_documents() {
    let e = BoxParams::from_toml("length = 1.2\n").unwrap_err().to_string();
    assert!(e.contains("missing: width, height, mass, mu, grasp_from_end"), "{e}");
    let e = BoxParams::from_value(json!({"length": 1.2, "width": 0.3})).unwrap_err().to_string();
    assert!(e.starts_with("invalid `height`: missing from the BoxParams document"), "{e}");
    // The robot's end effectors are optional: leaving the table out removes them.
    let mut doc = RobotParams::default().to_value();
    doc.as_object_mut().unwrap().remove("end_effector");
    assert!(RobotParams::from_value(doc.clone()).unwrap().end_effector.is_none());
    doc.as_object_mut().unwrap().remove("gravity");
    let e = RobotParams::from_value(doc).unwrap_err().to_string();
    assert!(e.contains("missing: gravity"), "{e}");
    // Settings are overrides of their defaults.
    let s = SimParams::from_toml("seed = 7\n").unwrap();
    assert_eq!(s, SimParams { seed: 7, ..SimParams::default() });
    // Keyword-style changes are not documents: they replace fields of a complete base.
    assert_eq!(BoxParams::default().replace(&json!({"mass": 2.0})).unwrap().mass, 2.0);
}

/// A settings file overrides the defaults field by field, nested tables included: a partial
/// `[admittance_params]` used to be completed from the admittance type's own defaults instead of
/// the mission's. TOML's `nan` is refused, naming the field.
#[test]
fn settings_files_override_nested_defaults_and_refuse_nan() {
    let m = MissionParams::from_toml("[admittance_params]\nmax_speed = 0.3\n").unwrap();
    let d = MissionParams::default();
    assert_eq!(m.admittance_params.max_speed, 0.3);
    assert_eq!(m.admittance_params.stiffness, d.admittance_params.stiffness);
    assert_eq!(m.admittance_params.damping, d.admittance_params.damping);
    assert_eq!(m, d.replace(&json!({"admittance_params": {"max_speed": 0.3}})).unwrap());
    let e = MissionParams::from_toml("[admittance_params]\nft_time_constant = nan\n").unwrap_err();
    assert!(e.to_string().contains("admittance_params.ft_time_constant"), "{e}");
    let e = InteractionParams::from_value(json!({"impedance": {"stiffness": [], "damping": []}}))
        .unwrap_err();
    assert!(e.to_string().contains("impedance.stiffness"), "{e}");
}
