//! Downwash in the world: rotors hovering over the flat box press it onto the ground by the
//! documented jet load (an independent fine-grid integral written here), and gain 0 removes it.

use crate::common::*;
use hydrus_core::{BoxParams, RobotModel, RobotParams};
use hydrus_sim::{InitialState, SimParams, SimWorld};
use nalgebra::{UnitQuaternion, Vector3};

const Q0: [f64; 3] = [std::f64::consts::FRAC_PI_2; 3];

/// ½ ρ C_d ∫ u² dA of one jet straight down on the box's top face (fine midpoint rule).
fn top_face_load(
    rotor: Vector3<f64>,
    thrust: f64,
    b: &BoxParams,
    p: &SimParams,
    radius: f64,
) -> f64 {
    let v_h = (thrust / (2.0 * p.air_density * std::f64::consts::PI * radius * radius)).sqrt();
    let s = rotor.z - b.height;
    let width = radius + p.jet_spread * s;
    let n = 600;
    let (dx, dy) = (b.length / n as f64, b.width / n as f64);
    let mut total = 0.0;
    for i in 0..n {
        for j in 0..n {
            let x = (i as f64 + 0.5) * dx;
            let y = -b.width / 2.0 + (j as f64 + 0.5) * dy;
            let r2 = (x - rotor.x).powi(2) + (y - rotor.y).powi(2);
            let u = 2.0 * v_h * radius / width * (-r2 / (width * width)).exp();
            total += 0.5 * p.air_density * p.box_drag_coefficient * u * u * dx * dy;
        }
    }
    total
}

fn hover_over_box(gain: f64, aero_rate: f64) -> (f64, f64, f64) {
    let robot = RobotParams::default();
    let b = BoxParams::paper();
    let p = SimParams { downwash_gain: gain, aero_rate, ground_effect: false, ..quiet() };
    let init = InitialState {
        q: Q0.to_vec(),
        robot_position: Vector3::new(0.24, -0.3, 0.76),
        robot_orientation: UnitQuaternion::identity(),
        box_pose: None,
    };
    let mut w = SimWorld::new(&robot, Some(&b), &p, &init).unwrap();
    let model = RobotModel::new(robot.clone()).unwrap();
    let hover = model.at(&Q0, Vector3::zeros(), Vector3::zeros()).unwrap().hover_thrust;
    w.set_rotor_state(0, &hover).unwrap();
    let mut cmd = idle(4, &Q0);
    cmd.thrust.copy_from_slice(&hover);
    // Let the box settle on the ground under the load, then average.
    let mut normal = 0.0;
    let mut reported = 0.0;
    for k in 0..60 {
        w.step(&cmd).unwrap();
        if k >= 40 {
            normal += w.contacts().ground_force.z / 20.0;
            reported += -w.downwash().0.z / 20.0;
        }
    }
    let mut expected = 0.0;
    for i in 0..4 {
        let (pos, rot) = w.link_pose(i);
        let rotor = pos + rot * Vector3::from(robot.links[i].rotor);
        expected += top_face_load(rotor, w.rotor_thrust().0[i], &b, &p, robot.rotor_radius);
    }
    (normal - b.mass * robot.gravity, reported, expected * gain)
}

#[test]
fn downwash_presses_the_box_by_the_documented_load() {
    let (extra, reported, expected) = hover_over_box(1.0, SimParams::default().aero_rate);
    eprintln!(
        "downwash: ground sees +{extra:.4} N, model reports {reported:.4} N, formula {expected:.4} N"
    );
    assert!(expected > 0.05, "the jets reach the box: {expected} N");
    assert!((reported - expected).abs() < 0.03 * expected, "{reported} vs {expected}");
    assert!((extra - reported).abs() < 0.01 * reported + 1e-3, "{extra} vs {reported}");
    let (extra, reported, _) = hover_over_box(0.0, SimParams::default().aero_rate);
    assert_eq!(reported, 0.0);
    assert!(extra.abs() < 1e-3, "gain 0: ground carries only the weight (+{extra} N)");
}

#[test]
fn holding_the_downwash_between_evaluations_keeps_the_load() {
    // Evaluated every step (1 kHz) or held at the default rate: the same mean load on the box.
    let (extra_fast, reported_fast, _) = hover_over_box(1.0, 1000.0);
    let (extra_held, reported_held, _) = hover_over_box(1.0, SimParams::default().aero_rate);
    eprintln!(
        "downwash every step {reported_fast:.4} N (ground +{extra_fast:.4}), held {reported_held:.4} N (ground +{extra_held:.4})"
    );
    assert!(
        (reported_fast - reported_held).abs() < 0.01 * reported_fast,
        "{reported_fast} vs {reported_held}"
    );
    assert!(
        (extra_fast - extra_held).abs() < 0.01 * extra_fast + 1e-3,
        "{extra_fast} vs {extra_held}"
    );
}
