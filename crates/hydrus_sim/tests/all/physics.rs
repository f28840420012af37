//! Physics of the simulated world against closed forms (each test can fail).

use crate::common::*;
use approx::assert_relative_eq;
use hydrus_core::control::{Command, JointMode};
use hydrus_core::{BoxParams, RobotModel, RobotParams};
use hydrus_sim::{BodyRef, Disturbance, InitialState, SimParams, SimWorld};
use nalgebra::{UnitQuaternion, Vector3};
use std::f64::consts::FRAC_PI_2;

const Q0: [f64; 3] = [FRAC_PI_2; 3];

/// Free fall with the rotors off. Rapier integrates with symplectic Euler on `iters` substeps of
/// `h = dt / iters`, so the discrete solution is exactly `z_k = z0 − g h² k (k + 1) / 2` and it
/// trails the continuous `z0 − g t²/2` by `g t h / 2` (0.37 mm after 0.3 s at dt = 1 ms,
/// 4 substeps): the test checks the first to 1e-9 relative and bounds the second.
#[test]
fn free_fall_follows_the_integrator_and_the_closed_form() {
    let robot = RobotParams::default();
    let p = quiet();
    let mut w = in_air(&robot, &Q0, 5.0, &p);
    let (_, z0, _) = w.robot_com();
    let cmd = idle(4, &Q0);
    let g = robot.gravity;
    let h = p.dt / p.solver_iterations as f64;
    for k in 1..=300 {
        w.step(&cmd).unwrap();
        let (_, com, v) = w.robot_com();
        let substeps = (k * p.solver_iterations) as f64;
        let discrete = z0.z - g * h * h * substeps * (substeps + 1.0) / 2.0;
        assert_relative_eq!(com.z, discrete, max_relative = 1e-9);
        let t = k as f64 * p.dt;
        assert!((com.z - (z0.z - g * t * t / 2.0)).abs() <= 1.01 * g * t * h / 2.0);
        assert_relative_eq!(v.z, -g * t, max_relative = 1e-9);
        let drift = ((com.x - z0.x).powi(2) + (com.y - z0.y).powi(2)).sqrt();
        assert!(drift < 1e-9, "horizontal drift {drift} m");
    }
}

#[test]
fn resting_on_the_legs_the_ground_carries_the_weight() {
    let robot = RobotParams::default();
    let mut w = in_air(&robot, &Q0, robot.leg_length, &quiet());
    let cmd = idle(4, &Q0);
    for _ in 0..1500 {
        w.step(&cmd).unwrap();
    }
    let (m, _, v) = w.robot_com();
    let f = w.contacts().robot_ground_force;
    assert_relative_eq!(f.z, m * robot.gravity, max_relative = 0.005);
    // The feet push sideways on each other through the ground; what is left over is < 0.1 %.
    assert!(f.xy().norm() < 1e-3 * m * robot.gravity && v.norm() < 1e-4, "{f:?} {v:?}");
}

#[test]
fn simulated_mass_properties_equal_the_model() {
    let robot = RobotParams::default();
    let model = RobotModel::new(robot.clone()).unwrap();
    for q in [[FRAC_PI_2; 3], [0.785, 1.571, 0.785], [1.2, 0.6, 1.2], [-0.5, 1.0, 0.3]] {
        let mut w = in_air(&robot, &q, 5.0, &quiet());
        // rapier updates mass properties at the first step; in free fall the shape is rigid.
        w.step(&idle(4, &q)).unwrap();
        let c = model.at(&q, Vector3::zeros(), Vector3::zeros()).unwrap();
        let (m, com, _) = w.robot_com();
        assert_relative_eq!(m, c.total_mass, max_relative = 1e-12);
        let (root, rot) = w.link_pose(0);
        let cog_root = rot.inverse() * (com - root);
        assert!((cog_root - c.cog).norm() < 1e-9, "{cog_root} vs {}", c.cog);
        // Model inertia is in the baselink axes; rotate to the world.
        let rc = rot * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), c.cog_yaw);
        let r = rc.to_rotation_matrix().into_inner();
        let expected = r * c.inertia * r.transpose();
        let sim = w.rig().robot_inertia();
        assert!((sim - expected).norm() < 1e-9 * expected.norm(), "{sim} vs {expected}");
    }
}

#[test]
fn open_loop_hover_thrust_holds_the_robot() {
    // Pre-spun at the model's hover thrust, no ground effect at 5 m (switched off to isolate
    // the allocation): the CoM's vertical acceleration over the first 20 ms is zero up to the
    // integrator's round-off (bound 1e-6 m/s²), and the attitude stays level.
    let robot = RobotParams::default();
    let model = RobotModel::new(robot.clone()).unwrap();
    let c = model.at(&Q0, Vector3::zeros(), Vector3::zeros()).unwrap();
    let p = SimParams { ground_effect: false, ..quiet() };
    let mut w = in_air(&robot, &Q0, 5.0, &p);
    w.set_rotor_state(0, &c.hover_thrust).unwrap();
    let mut cmd = idle(4, &Q0);
    cmd.thrust.copy_from_slice(&c.hover_thrust);
    for _ in 0..20 {
        w.step(&cmd).unwrap();
    }
    let (_, _, v) = w.robot_com();
    let a = v.z / (20.0 * p.dt);
    assert!(a.abs() < 1e-6, "vertical acceleration {a} m/s²");
    let (_, rot) = w.link_pose(1);
    assert!(rot.angle() - (rot.euler_angles().2).abs() < 1e-6, "roll/pitch stay zero");
}

fn box_world(mu: f64, pose: Option<(Vector3<f64>, UnitQuaternion<f64>)>) -> SimWorld {
    // The robot stands far away on its legs; only the box matters here.
    let robot = RobotParams::default();
    let b = BoxParams { mu, ..BoxParams::paper() };
    let init = InitialState {
        q: Q0.to_vec(),
        robot_position: Vector3::new(-5.0, 0.0, robot.leg_length),
        robot_orientation: UnitQuaternion::identity(),
        box_pose: pose,
    };
    SimWorld::new(&robot, Some(&b), &quiet(), &init).unwrap()
}

#[test]
fn box_sticks_below_and_slides_above_the_friction_limit() {
    let b = BoxParams::paper();
    let g = hydrus_core::params::GRAVITY;
    let limit = b.mu * b.mass * g;
    let cmd = idle(4, &Q0);
    // Below: 80 % of μ m g for 2 s, drift < 1 mm.
    let mut w = box_world(b.mu, None);
    let x0 = w.box_state().unwrap().position;
    w.add_disturbance(
        0,
        Disturbance {
            body: BodyRef::Box,
            force: Vector3::new(0.8 * limit, 0.0, 0.0),
            torque: Vector3::zeros(),
            point: None,
            start: 0.0,
            end: 10.0,
        },
    )
    .unwrap();
    for _ in 0..2000 {
        w.step(&cmd).unwrap();
    }
    assert!((w.box_state().unwrap().position - x0).norm() < 1e-3);
    // Above: 1.5 μ m g; acceleration (F − μ m g)/m within 5 %.
    let mut w = box_world(b.mu, None);
    let f = 1.5 * limit;
    w.add_disturbance(
        0,
        Disturbance {
            body: BodyRef::Box,
            force: Vector3::new(f, 0.0, 0.0),
            torque: Vector3::zeros(),
            point: Some(Vector3::new(0.0, 0.0, -b.height / 2.0 + 0.01)), // low: no tipping moment
            start: 0.0,
            end: 10.0,
        },
    )
    .unwrap();
    for _ in 0..100 {
        w.step(&cmd).unwrap();
    }
    let v0 = w.box_state().unwrap().velocity.x;
    for _ in 0..400 {
        w.step(&cmd).unwrap();
    }
    let a = (w.box_state().unwrap().velocity.x - v0) / 0.4;
    assert_relative_eq!(a, (f - limit) / b.mass, max_relative = 0.05);
}

#[test]
fn rotor_lag_reaches_63_percent_at_one_time_constant_and_saturates() {
    let robot = RobotParams::default();
    let p = quiet();
    let mut w = in_air(&robot, &Q0, 5.0, &SimParams { ground_effect: false, ..p.clone() });
    w.set_rotor_state(0, &[5.0; 4]).unwrap();
    let mut cmd = idle(4, &Q0);
    cmd.thrust = vec![15.0, 15.0, 30.0, 0.0];
    let steps = (p.rotor_time_constant / p.dt).round() as usize;
    for _ in 0..steps {
        w.step(&cmd).unwrap();
    }
    let (thrust, _) = w.rotor_thrust();
    assert_relative_eq!(thrust[0], 5.0 + 10.0 * (1.0 - (-1.0f64).exp()), max_relative = 1e-9);
    for _ in 0..200 {
        w.step(&cmd).unwrap();
    }
    let (thrust, _) = w.rotor_thrust();
    assert_relative_eq!(thrust[0], 15.0, max_relative = 1e-4);
    assert_eq!(thrust[2], robot.thrust_max, "saturates at the upper limit");
    assert!(thrust[3] < 1e-3, "a disarmed rotor spins down to zero");
}

#[test]
fn ground_effect_raises_thrust_near_the_ground() {
    let robot = RobotParams::default();
    let mut w = in_air(&robot, &Q0, 0.3, &quiet());
    w.set_rotor_state(0, &[9.0; 4]).unwrap();
    let mut cmd = idle(4, &Q0);
    cmd.thrust = vec![9.0; 4];
    w.step(&cmd).unwrap();
    let (thrust, factor) = w.rotor_thrust();
    let (pos, rot) = w.link_pose(0);
    let h = (pos + rot * Vector3::from(robot.links[0].rotor)).z;
    let r = robot.rotor_radius;
    let expected = 1.0 / (1.0 - (r / (4.0 * h)).powi(2));
    assert_relative_eq!(factor[0], expected, max_relative = 1e-6);
    assert_relative_eq!(thrust[0], 9.0 * expected, max_relative = 1e-6);
    assert!(factor[0] > 1.02);
    let mut off = in_air(&robot, &Q0, 0.3, &SimParams { ground_effect: false, ..quiet() });
    off.set_rotor_state(0, &[9.0; 4]).unwrap();
    off.step(&cmd).unwrap();
    assert_eq!(off.rotor_thrust().1[0], 1.0);
}

#[test]
fn bad_inputs_are_rejected_before_anything_runs() {
    let robot = RobotParams::default();
    let mut w = in_air(&robot, &Q0, 5.0, &quiet());
    let mut cmd = idle(4, &Q0);
    cmd.thrust = vec![1.0; 3];
    assert!(w.step(&cmd).unwrap_err().to_string().contains("thrust"));
    cmd.thrust = vec![1.0, f64::NAN, 1.0, 1.0];
    assert!(w.step(&cmd).unwrap_err().to_string().contains("finite"));
    let mut cmd = idle(4, &Q0);
    cmd.joint_mode = JointMode::Torque;
    cmd.joint_torque = vec![0.0; 2];
    assert!(w.step(&cmd).unwrap_err().to_string().contains("joint_torque"));
    assert_eq!(w.steps(), 0, "nothing ran");
    let bad = SimParams { dt: 0.0, ..quiet() };
    let init = InitialState {
        q: Q0.to_vec(),
        robot_position: Vector3::new(0.0, 0.0, 5.0),
        robot_orientation: UnitQuaternion::identity(),
        box_pose: None,
    };
    assert!(SimWorld::new(&robot, None, &bad, &init).err().unwrap().to_string().contains("dt"));
    // The robot standing on the flat box's footprint overlaps it.
    let overlap = InitialState { robot_position: Vector3::new(0.2, -0.3, 0.19), ..init.clone() };
    let e = SimWorld::new(&robot, Some(&BoxParams::paper()), &quiet(), &overlap).err().unwrap();
    assert!(e.to_string().contains("overlap") || e.to_string().contains("inside"), "{e}");
    let short = InitialState { q: vec![1.0; 2], ..init };
    assert!(SimWorld::new(&robot, None, &quiet(), &short).err().unwrap().to_string().contains("q"));
}

#[test]
fn joint_servo_holds_its_target_and_respects_the_effort_limit() {
    let robot = RobotParams::default();
    // In free fall (no leg friction on the ground) the PD servo has no load to fight.
    let mut w = in_air(&robot, &Q0, 30.0, &quiet());
    let mut cmd = idle(4, &Q0);
    cmd.joint_target = vec![1.3, 1.5, 1.3];
    for _ in 0..2000 {
        w.step(&cmd).unwrap();
    }
    let (q, _) = w.joint_state();
    for (a, b) in q.iter().zip(&cmd.joint_target) {
        assert!((a - b).abs() < 1e-3, "{q:?}");
    }
    cmd.joint_mode = JointMode::Torque;
    cmd.joint_torque = vec![50.0, -50.0, 0.0];
    w.step(&cmd).unwrap();
    assert_eq!(w.rig().last_command().1, &[10.0, -10.0, 0.0]);
    let _ = Command::new(4, &Q0);
}
