//! Scene builders shared by the physics tests.
#![allow(dead_code)]

use hydrus_core::control::Command;
use hydrus_core::{BoxParams, RobotModel, RobotParams};
use hydrus_sim::{InitialState, SimParams, SimWorld};
use nalgebra::{UnitQuaternion, Vector3};

/// Noise-free parameters (tests compare against closed forms).
pub fn quiet() -> SimParams {
    SimParams { noise: false, ..SimParams::default() }
}

/// The robot in the air at height `z` with joint angles `q`, no box.
pub fn in_air(robot: &RobotParams, q: &[f64], z: f64, p: &SimParams) -> SimWorld {
    let init = InitialState {
        q: q.to_vec(),
        robot_position: Vector3::new(0.0, 0.0, z),
        robot_orientation: UnitQuaternion::identity(),
        box_pose: None,
    };
    SimWorld::new(robot, None, p, &init).unwrap()
}

/// Disarmed rotors, joints held at `q`.
pub fn idle(n: usize, q: &[f64]) -> Command {
    Command::new(n, q)
}

/// A symmetric grasp q = (a, b, a) whose sphere centres are `w + 2r` apart (bisection on b).
pub fn grasp_q(model: &RobotModel, width: f64, a: f64) -> Vec<f64> {
    let ee = model.params().end_effector.clone().unwrap();
    let target = width + 2.0 * ee.sphere_radius;
    let sep = |b: f64| {
        let c = model.at(&[a, b, a], Vector3::zeros(), Vector3::zeros()).unwrap();
        let p = c.ee_positions.unwrap();
        (p[0] - p[1]).norm() - target
    };
    let (mut lo, mut hi) = (0.9, 1.57);
    assert!(sep(lo) * sep(hi) < 0.0, "bracket");
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if sep(lo) * sep(mid) <= 0.0 { hi = mid } else { lo = mid }
    }
    vec![a, 0.5 * (lo + hi), a]
}

/// Root pose putting the sphere midpoint at `grasp` (world) with the spheres along world y and
/// the robot's CoG towards +x: (root position, root yaw).
pub fn grasp_pose(model: &RobotModel, q: &[f64], grasp: Vector3<f64>) -> (Vector3<f64>, f64) {
    let c = model.at(q, Vector3::zeros(), Vector3::zeros()).unwrap();
    let p = c.ee_positions.unwrap();
    let m = (p[0] + p[1]) / 2.0;
    let e = (p[0] - p[1]).normalize();
    let mut yaw = std::f64::consts::FRAC_PI_2 - e.y.atan2(e.x);
    let rot = |yaw: f64| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
    if (rot(yaw) * (c.cog - m)).x < 0.0 {
        yaw += std::f64::consts::PI;
    }
    let r = rot(yaw);
    let ee_h = model.params().end_effector.clone().unwrap().height;
    let mut pos = grasp - r * m;
    pos.z = grasp.z - ee_h;
    (pos, yaw)
}

/// The robot, the box and the start of [`grasp_scene`].
pub fn grasp_init() -> (RobotParams, BoxParams, InitialState) {
    let robot = RobotParams::default();
    let model = RobotModel::new(robot.clone()).unwrap();
    let b = BoxParams::paper();
    let q = grasp_q(&model, b.width, 1.35);
    let grasp = Vector3::new(b.length - b.grasp_from_end, 0.0, b.height / 2.0);
    let (pos, yaw) = grasp_pose(&model, &q, grasp);
    let init = InitialState {
        q,
        robot_position: pos,
        robot_orientation: UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        box_pose: None,
    };
    (robot, b, init)
}

/// The robot standing on its legs, grasping the paper's box lying flat at its far end.
pub fn grasp_scene(p: &SimParams) -> (SimWorld, Vec<f64>) {
    let (robot, b, init) = grasp_init();
    let q = init.q.clone();
    (SimWorld::new(&robot, Some(&b), p, &init).unwrap(), q)
}

/// The paper's box, its force plan (squeeze safety 3) and the optimizer's grasp, as
/// `hydrus-pivot pivot` flies it: (robot, box, plan, mission).
pub fn paper_mission()
-> (RobotParams, BoxParams, hydrus_core::planning::PivotPlan, hydrus_sim::PivotMission) {
    use hydrus_core::planning::grasp_config::mission_grasp;
    use hydrus_core::planning::{PlanOptions, plan_pivot};
    let robot = RobotParams::default();
    let b = BoxParams::paper();
    let options = PlanOptions { squeeze_safety: 3.0, ..PlanOptions::new(&robot, &b).unwrap() };
    let plan = plan_pivot(&b, &options).unwrap();
    let q = mission_grasp(&robot, &b, &plan).unwrap();
    let mission = hydrus_sim::PivotMission::new(&plan, q);
    (robot, b, plan, mission)
}

/// Box `b` on its pivot edge at `theta` (the edge on the ground at the origin), the robot
/// standing 5 m away with every joint at 90°.
pub fn box_on_edge_world(b: &BoxParams, theta: f64, p: &SimParams) -> SimWorld {
    let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -theta);
    let centre = rot * Vector3::new(b.length / 2.0, 0.0, b.height / 2.0);
    let robot = RobotParams::default();
    let init = InitialState {
        q: vec![std::f64::consts::FRAC_PI_2; 3],
        robot_position: Vector3::new(-5.0, 0.0, robot.leg_length),
        robot_orientation: UnitQuaternion::identity(),
        box_pose: Some((centre, rot)),
    };
    SimWorld::new(&robot, Some(b), p, &init).unwrap()
}
