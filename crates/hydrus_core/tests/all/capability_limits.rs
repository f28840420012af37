//! The lift and pivot limits against the statics themselves, and the scalable grasp search
//! against the exhaustive grid.

use hydrus_core::model::RobotModel;
use hydrus_core::params::{BoxParams, RobotParams};
use hydrus_core::planning::capability::{
    Binding, CapabilityOptions, Task, lift_statics, mass_limit,
};
use hydrus_core::planning::{
    GraspLoad, GraspMethod, GraspOptions, PlanOptions, optimize_grasp, plan_pivot,
};
use hydrus_core::progress::Progress;
use nalgebra::Vector3;

#[test]
fn lift_limit_balances_and_binds() {
    let p = RobotParams::default();
    let model = RobotModel::new(p.clone()).unwrap();
    let opts = CapabilityOptions::default();
    let b = BoxParams::paper();
    let lim = mass_limit(&model, &b, Task::Lift, &opts, &Progress::new()).unwrap();
    assert!(lim.next_mass - lim.mass <= opts.mass_tolerance + 1e-12);
    let q = lim.q.clone().unwrap();
    let at = BoxParams { mass: lim.mass, ..b.clone() };
    let s = lift_statics(&model, &at, &q, &opts).unwrap();
    assert_eq!(s.violation, None);
    // Robot: thrusts along +z of the level links, the box's forces at the spheres, weight.
    let c = model.at(&q, Vector3::zeros(), Vector3::zeros()).unwrap();
    let g = p.gravity;
    let ee: Vec<Vector3<f64>> = s.ee_force.iter().map(|f| Vector3::from(*f)).collect();
    let pos: Vec<Vector3<f64>> = s.ee_position.iter().map(|f| Vector3::from(*f)).collect();
    let thrust: f64 = s.hover_thrust.iter().sum();
    let net =
        Vector3::new(0.0, 0.0, thrust) + ee[0] + ee[1] - Vector3::new(0.0, 0.0, c.total_mass * g);
    assert!(net.norm() < 1e-9, "{net:?}");
    let mut moment = Vector3::zeros();
    for (i, f) in s.hover_thrust.iter().enumerate() {
        moment += (c.rotor_positions_root[i] - c.cog).cross(&Vector3::new(0.0, 0.0, *f));
        moment.z += p.links[i].rotor_direction * p.m_f_rate * f;
    }
    for j in 0..2 {
        moment += (pos[j] - c.cog).cross(&ee[j]);
    }
    assert!(moment.norm() < 1e-9, "{moment:?}");
    // Box: the weight is held, no moment about its CoM (the sphere midpoint).
    let on_box = -(ee[0] + ee[1]);
    assert!((on_box - Vector3::new(0.0, 0.0, at.mass * g)).norm() < 1e-9);
    let mid = (pos[0] + pos[1]) / 2.0;
    let m_box = (pos[0] - mid).cross(&(-ee[0])) + (pos[1] - mid).cross(&(-ee[1]));
    assert!(m_box.norm() < 1e-9, "{m_box:?}");
    // At 1.01x the named constraint is violated by the limit configuration.
    let heavy = BoxParams { mass: 1.01 * lim.mass, ..b };
    let s = lift_statics(&model, &heavy, &q, &opts).unwrap();
    assert_eq!(s.violation, Some(lim.binding));
    match lim.binding {
        Binding::JointTorque => {
            assert!(s.joint_torque.iter().any(|t| t.abs() > p.joint_effort));
        }
        Binding::RotorThrust => assert!(
            s.hover_thrust.iter().any(|f| *f < p.thrust_min + 1.0 || *f > p.thrust_max - 1.0)
        ),
        other => panic!("unexpected binding {other}"),
    }
}

#[test]
fn hexa_search_matches_the_exhaustive_grid() {
    let p = RobotParams::hydrus(6, true).unwrap();
    let model = RobotModel::new(p.clone()).unwrap();
    let b = BoxParams::paper();
    let mut po = PlanOptions::new(&p, &b).unwrap();
    po.squeeze_safety = 3.0;
    let loads = GraspLoad::every_step(&plan_pivot(&b, &po).unwrap());
    let search = optimize_grasp(&model, &b, &loads, &GraspOptions::default()).unwrap();
    assert_eq!(search.method, GraspMethod::Search);
    let grid = optimize_grasp(
        &model,
        &b,
        &loads,
        &GraspOptions { method: GraspMethod::Grid, resolution_deg: 5.0, ..Default::default() },
    )
    .unwrap();
    assert!(search.score_best() <= grid.score_best() + 1e-12);
    // A refused search names its estimate.
    let e = optimize_grasp(
        &model,
        &b,
        &loads,
        &GraspOptions { method: GraspMethod::Grid, max_seconds: 0.5, ..Default::default() },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("would take about") && e.contains("resolution_deg"), "{e}");
}
