//! The planner's physics in the simulator: a box resting on its pivot edge with the planned grasp
//! force f_R(θ) applied at the grasp point (no robot) is in equilibrium, and the ground carries
//! the planned f_e. A weaker force lets it fall back; too little friction lets the pivot slide.

use crate::common::*;
use hydrus_core::planning::{PlanOptions, plan_pivot};
use hydrus_core::{BoxParams, RobotParams};
use hydrus_sim::{BodyRef, Disturbance};
use nalgebra::{UnitQuaternion, Vector3};

const Q0: [f64; 3] = [std::f64::consts::FRAC_PI_2; 3];

struct Outcome {
    rotation_deg: f64,
    slip: f64,
    ground_force: Vector3<f64>,
}

/// Box on its pivot edge at `theta` with a constant world force `f` (x, z) at the grasp point.
fn hold(theta: f64, f: [f64; 2], mu: f64, seconds: f64) -> Outcome {
    let b = BoxParams { mu, ..BoxParams::paper() };
    let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -theta);
    let centre = rot * Vector3::new(b.length / 2.0, 0.0, b.height / 2.0);
    let mut w = box_on_edge_world(&b, theta, &quiet());
    w.add_disturbance(
        0,
        Disturbance {
            body: BodyRef::Box,
            force: Vector3::new(f[0], 0.0, f[1]),
            torque: Vector3::zeros(),
            point: Some(Vector3::new(b.length / 2.0 - b.grasp_from_end, 0.0, 0.0)),
            start: 0.0,
            end: 1e9,
        },
    )
    .unwrap();
    let edge = Vector3::new(-b.length / 2.0, 0.0, -b.height / 2.0);
    let edge0 = centre + rot * edge;
    let cmd = idle(4, &Q0);
    let steps = (seconds / 0.001).round() as usize;
    let mut ground = Vector3::zeros();
    for k in 0..steps {
        w.step(&cmd).unwrap();
        if k >= steps - 50 {
            ground += w.contacts().ground_force / 50.0;
        }
    }
    let bs = w.box_state().unwrap();
    let (c, r) = (bs.position, bs.orientation);
    Outcome {
        rotation_deg: (w.box_angle().unwrap() - theta).to_degrees(),
        slip: ((c + r * edge) - edge0).xy().norm(),
        ground_force: ground,
    }
}

#[test]
fn planned_forces_hold_the_box_in_equilibrium() {
    let b = BoxParams::paper();
    let plan = plan_pivot(&b, &PlanOptions::new(&RobotParams::default(), &b).unwrap()).unwrap();
    for deg in [10, 30, 60, 80] {
        let k = plan.angle.iter().position(|a| (a.to_degrees() - deg as f64).abs() < 1e-9).unwrap();
        let out = hold(plan.angle[k], plan.grasp_force[k], b.mu, 0.2);
        assert!(out.rotation_deg.abs() < 0.5, "θ = {deg}°: rotated {:.3}°", out.rotation_deg);
        assert!(out.slip < 1e-3, "θ = {deg}°: pivot slipped {:.2} mm", out.slip * 1e3);
        let fe = Vector3::new(plan.ground_force[k][0], 0.0, plan.ground_force[k][1]);
        let err = (out.ground_force - fe).norm() / fe.norm();
        eprintln!(
            "θ = {deg}°: rotation {:.4}°, pivot slip {:.4} mm, ground force error {:.3} %",
            out.rotation_deg,
            out.slip * 1e3,
            err * 100.0
        );
        assert!(err < 0.02, "θ = {deg}°: ground force {:?} vs plan {fe:?}", out.ground_force);
    }
}

#[test]
fn a_weaker_force_lets_the_box_fall_back_and_low_friction_lets_it_slide() {
    let b = BoxParams::paper();
    let plan = plan_pivot(&b, &PlanOptions::new(&RobotParams::default(), &b).unwrap()).unwrap();
    let k = 30;
    let f = plan.grasp_force[k];
    let weak = hold(plan.angle[k], [0.9 * f[0], 0.9 * f[1]], b.mu, 0.3);
    eprintln!("90 % force: {:.2}° in 0.3 s", weak.rotation_deg);
    assert!(weak.rotation_deg < -2.0, "falls back: {:.2}°", weak.rotation_deg);
    // At 80° the plan needs |f_e,x| / f_e,z of friction; a quarter of it cannot hold the pivot.
    let k = 80;
    let need = plan.ground_force[k][0].abs() / plan.ground_force[k][1];
    let slide = hold(plan.angle[k], plan.grasp_force[k], 0.25 * need, 0.3);
    eprintln!("μ = {:.4}: pivot slid {:.1} mm in 0.3 s", 0.25 * need, slide.slip * 1e3);
    assert!(slide.slip > 5e-3, "pivot slides: {:.2} mm", slide.slip * 1e3);
}
