//! The validation probes: holding the box on its edge reaches the moment balance of the
//! pivot, bad holds are refused before anything runs, and the read-backs return what the
//! world was built from.

use crate::common::*;
use hydrus_core::{BoxParams, Progress, RobotModel, RobotParams};
use hydrus_sim::probe::{BoxHold, hold_box};
use hydrus_sim::world::ShapeReadback;
use hydrus_sim::{BodyRef, Load, SimWorld};
use nalgebra::Vector3;

const Q0: [f64; 3] = [std::f64::consts::FRAC_PI_2; 3];

/// The paper's box on its pivot edge at `theta`, the robot 5 m away.
fn box_on_edge(theta: f64) -> SimWorld {
    box_on_edge_world(&BoxParams::paper(), theta, &quiet())
}

fn gains(b: &BoxParams) -> ([f64; 3], f64) {
    let inertia = b.mass * (b.length.powi(2) + b.height.powi(2)) / 3.0;
    let lever = (b.length - b.grasp_from_end).hypot(b.height / 2.0);
    let kp = inertia * 400.0 / lever;
    ([kp, kp * 5.0, 40.0 * inertia / lever], lever)
}

#[test]
fn holding_the_box_reaches_the_moment_balance_about_the_edge() {
    let b = BoxParams::paper();
    let theta = 30f64.to_radians();
    let mut w = box_on_edge(theta);
    let (g, lever) = gains(&b);
    let hold = BoxHold { angle: theta, radial_force: -1.0, gains: g, initial_tangential: 0.0 };
    let traj = hold_box(&mut w, &hold, 1500, 1, &Progress::new()).unwrap();
    let col = |name: &str| traj.column(name).unwrap().data.clone();
    let tangential = col("ctrl_hold_tangential");
    let (fx, fz) = (col("ctrl_hold_force_x"), col("ctrl_hold_force_z"));
    let last = |v: &[f64]| v[v.len() - 300..].iter().sum::<f64>() / 300.0;
    // f_t |p_R| = m g x_g, independent of the radial part.
    let x_g = b.length / 2.0 * theta.cos() - b.height / 2.0 * theta.sin();
    let weight = b.mass * hydrus_core::params::GRAVITY;
    assert!((last(&tangential) - weight * x_g / lever).abs() < 1e-3, "{}", last(&tangential));
    // The ground carries the rest (eq. (7)).
    let ground = w.contacts().ground_force;
    assert!((ground.x + fx[fx.len() - 1]).abs() < 1e-3, "{ground:?}");
    assert!((ground.z + fz[fz.len() - 1] - weight).abs() < 1e-3, "{ground:?}");
    // The probe's load ends with the probe.
    let before = w.box_state().unwrap();
    for _ in 0..50 {
        w.step(&idle(4, &Q0)).unwrap();
    }
    assert!(w.box_state().unwrap().angular_velocity.norm() > before.angular_velocity.norm());
}

#[test]
fn bad_holds_are_refused_before_anything_runs() {
    let mut w = box_on_edge(0.3);
    let p = Progress::new();
    let ok =
        BoxHold { angle: 0.3, radial_force: 0.0, gains: [1.0, 0.0, 0.0], initial_tangential: 0.0 };
    for (bad, field) in [
        (BoxHold { angle: f64::NAN, ..ok }, "angle"),
        (BoxHold { angle: 4.0, ..ok }, "angle"),
        (BoxHold { radial_force: f64::INFINITY, ..ok }, "radial_force"),
        (BoxHold { gains: [1.0, -1.0, 0.0], ..ok }, "gains"),
        (BoxHold { initial_tangential: f64::NAN, ..ok }, "initial_tangential"),
    ] {
        let e = hold_box(&mut w, &bad, 10, 1, &p).unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
    assert!(hold_box(&mut w, &ok, 10, 0, &p).unwrap_err().to_string().contains("record_every"));
    assert_eq!(w.steps(), 0);
    let mut no_box = in_air(&RobotParams::default(), &Q0, 2.0, &quiet());
    assert!(hold_box(&mut no_box, &ok, 10, 1, &p).unwrap_err().to_string().contains("box"));
    // The load the probe sets: only on bodies that can carry one, only finite.
    let nan = Load::at_com(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros());
    assert!(w.set_load(0, BodyRef::Box, Some(nan)).is_err());
    assert!(w.set_load(0, BodyRef::Payload, None).is_err());
    assert!(w.set_load(0, BodyRef::Link(9), None).is_err());
    assert!(w.set_load(1, BodyRef::Link(0), None).is_err());
    assert!(no_box.set_load(0, BodyRef::Box, None).is_err());
    w.set_load(0, BodyRef::Box, Some(Load::at_com(Vector3::z(), Vector3::zeros()))).unwrap();
}

#[test]
fn read_backs_return_what_the_world_was_built_from() {
    let w = box_on_edge(0.0);
    let model = RobotModel::new(RobotParams::default()).unwrap();
    for i in 0..4 {
        let m = w.mass_readback(0, BodyRef::Link(i)).unwrap();
        assert!((m.mass - model.body_mass(i)).abs() < 1e-12);
        assert!((m.com - model.body_com(i)).norm() < 1e-12);
        assert!((m.inertia - model.body_inertia(i)).norm() < 1e-12);
    }
    let b = BoxParams::paper();
    let m = w.mass_readback(0, BodyRef::Box).unwrap();
    assert!(
        (m.inertia[(0, 0)] - b.mass * (b.width.powi(2) + b.height.powi(2)) / 12.0).abs() < 1e-12
    );
    assert!(w.mass_readback(0, BodyRef::Payload).is_none());
    let c = w.collider_readback(0);
    // Ground, box, per link a capsule, a guard and a foot (two on the tail), two spheres.
    assert_eq!(c.len(), 2 + 4 * 3 + 1 + 2);
    assert!(c[0].body.is_none() && c[1].body == Some(BodyRef::Box));
    let spheres: Vec<_> = c.iter().filter(|c| c.end_effector).collect();
    assert_eq!(spheres.len(), 2);
    let r = RobotParams::default().end_effector.unwrap().sphere_radius;
    for s in spheres {
        assert_eq!(s.shape, ShapeReadback::Ball { radius: r });
    }
}
