//! The ground's friction under the robot's feet, with and without a box.
//!
//! Friction coefficients multiply. With a box the ground carries the box's μ (so box–ground is
//! exactly `BoxParams::mu`); without one it carries a fixed μ of 0.5. Either way the feet meet
//! `μ_ground × SimParams::robot_friction`: a sideways push on the robot standing on its legs
//! holds below that limit and, above it, accelerates the robot by `(F − μ m g) / m`.

use crate::common::*;
use approx::assert_relative_eq;
use hydrus_core::{BoxParams, RobotParams};
use hydrus_sim::{BodyRef, Disturbance, InitialState, SimWorld};
use nalgebra::{UnitQuaternion, Vector3};
use std::f64::consts::FRAC_PI_2;

const Q0: [f64; 3] = [FRAC_PI_2; 3];

/// The robot on its legs, with a box of friction `mu` 5 m away or no box at all.
fn standing(box_mu: Option<f64>) -> SimWorld {
    let robot = RobotParams::default();
    let b = box_mu.map(|mu| BoxParams { mu, ..BoxParams::paper() });
    let init = InitialState {
        q: Q0.to_vec(),
        robot_position: Vector3::new(0.0, 0.0, robot.leg_length),
        robot_orientation: UnitQuaternion::identity(),
        box_pose: Some((Vector3::new(5.0, 0.0, 0.13), UnitQuaternion::identity())),
    };
    SimWorld::new(&robot, b.as_ref(), &quiet(), &init).unwrap()
}

/// Pushes every link along +x with `fraction` of its weight for 0.5 s after 0.5 s of
/// settling; returns the CoG displacement along x (m) and the mean acceleration over the
/// last 0.4 s (m/s²).
fn push(mut w: SimWorld, fraction: f64) -> (f64, f64) {
    let g = w.model().params().gravity;
    let n = w.model().n_links();
    let cmd = idle(n, &Q0);
    for i in 0..n {
        let mass = w.model().body_mass(i);
        w.add_disturbance(
            0,
            Disturbance {
                body: BodyRef::Link(i),
                force: Vector3::new(fraction * mass * g, 0.0, 0.0),
                torque: Vector3::zeros(),
                point: None,
                start: 0.5,
                end: 1.0,
            },
        )
        .unwrap();
    }
    let dt = w.params().dt;
    let steps = |s: f64| (s / dt).round() as usize;
    for _ in 0..steps(0.5) {
        w.step(&cmd).unwrap();
    }
    let (_, x0, _) = w.robot_com();
    for _ in 0..steps(0.1) {
        w.step(&cmd).unwrap();
    }
    let (_, _, v0) = w.robot_com();
    for _ in 0..steps(0.4) {
        w.step(&cmd).unwrap();
    }
    let (_, x1, v1) = w.robot_com();
    ((x1 - x0).x, (v1 - v0).x / 0.4)
}

fn check_feet_friction(box_mu: Option<f64>, ground_mu: f64) {
    let mu = ground_mu * quiet().robot_friction;
    let g = RobotParams::default().gravity;
    let (dx, _) = push(standing(box_mu), 0.8 * mu);
    assert!(dx.abs() < 1e-3, "μ_ground {ground_mu}: the feet slid {dx} m at 80 % of the limit");
    let (dx, a) = push(standing(box_mu), 1.5 * mu);
    assert!(dx > 0.01, "μ_ground {ground_mu}: the feet held ({dx} m) at 150 % of the limit");
    assert_relative_eq!(a, 0.5 * mu * g, max_relative = 0.05);
}

#[test]
fn without_a_box_the_feet_meet_a_ground_of_mu_one_half() {
    check_feet_friction(None, 0.5);
}

#[test]
fn with_a_box_the_feet_meet_the_box_mu() {
    check_feet_friction(Some(0.8), 0.8);
}
