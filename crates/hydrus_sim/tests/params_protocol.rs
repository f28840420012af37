//! Every parameter type follows the one protocol of `hydrus_core::params::Params`: its default
//! validates, round-trips through TOML and JSON unchanged, and `replace` changes only the fields
//! it names, however deep they sit.

use hydrus_core::Params;
use hydrus_core::control::flight::FlightParams;
use hydrus_core::control::interaction::InteractionParams;
use hydrus_core::control::mission::MissionParams;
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
