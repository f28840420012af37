//! The world with several robots: with one robot it is the single world bit for bit; a second
//! robot far away leaves the first one's physics alone and draws its own sensor noise; bad
//! inputs name the robot; and two robots holding a box at rest on its edge (the statics of the
//! cooperative pivot): the contact forces the world measures balance the box's weight and
//! moment.

mod common;

use common::*;
use hydrus_core::planning::grasp_config::grasp_placement;
use hydrus_core::{BoxParams, HydrusError, Progress, RobotModel, RobotParams};
use hydrus_sim::{
    InitialState, MultiWorld, OpenLoop, RobotSpec, SimParams, SimWorld, Trajectory, robot_seed,
    run, run_multi,
};
use nalgebra::{UnitQuaternion, Vector3};

fn spec(robot: &RobotParams, init: &InitialState) -> RobotSpec {
    RobotSpec {
        params: robot.clone(),
        q: init.q.clone(),
        position: init.robot_position,
        orientation: init.robot_orientation,
    }
}

/// The open-loop commands of `determinism.rs`: rotors at 70 % of hover, a small squeeze.
fn commands(robot: &RobotParams, q: &[f64], steps: usize) -> (Vec<f64>, Vec<f64>) {
    let model = RobotModel::new(robot.clone()).unwrap();
    let hover = model.at(q, Vector3::zeros(), Vector3::zeros()).unwrap().hover_thrust;
    let thrust: Vec<f64> = (0..steps).flat_map(|_| hover.iter().map(|f| 0.7 * f)).collect();
    let target: Vec<f64> = (0..steps).flat_map(|_| q.iter().map(|a| a + 0.05)).collect();
    (thrust, target)
}

fn bits(t: &Trajectory, name: &str) -> Vec<u64> {
    t.column(name).unwrap().data.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn one_robot_is_the_single_world_bit_for_bit() {
    let p = SimParams { seed: 7, ..SimParams::default() };
    let (robot, b, init) = grasp_init();
    let steps = 1500;
    let (thrust, target) = commands(&robot, &init.q, steps);
    let mut single = SimWorld::new(&robot, Some(&b), &p, &init).unwrap();
    let mut ctl = OpenLoop::new(&thrust, &target, 4).unwrap();
    let a = run(&mut single, &mut ctl, steps, 1).unwrap();
    let mut multi = MultiWorld::new(&[spec(&robot, &init)], Some(&b), None, &p).unwrap();
    let mut ctl = OpenLoop::new(&thrust, &target, 4).unwrap();
    let m = run_multi(&mut multi, &mut [&mut ctl], steps, 1, &Progress::new()).unwrap();
    assert_eq!(m.len(), 1);
    let m = &m[0];
    assert_eq!(a.len(), steps);
    assert_eq!(m.len(), steps);
    assert_eq!(a.columns().len(), m.columns().len());
    for col in a.columns() {
        assert_eq!(bits(&a, &col.name), bits(m, &col.name), "column {} differs", col.name);
    }
}

#[test]
fn a_second_robot_far_away_changes_nothing_and_has_its_own_noise() {
    let p = SimParams { seed: 3, ..SimParams::default() };
    let (robot, b, init) = grasp_init();
    let steps = 800;
    let (thrust, target) = commands(&robot, &init.q, steps);
    let mut single = SimWorld::new(&robot, Some(&b), &p, &init).unwrap();
    let mut ctl = OpenLoop::new(&thrust, &target, 4).unwrap();
    let a = run(&mut single, &mut ctl, steps, 1).unwrap();
    // The same robot standing 5 m away (rotors as the first one's, its jets miss the box).
    let far = InitialState {
        robot_position: init.robot_position + Vector3::new(0.0, 5.0, 0.0),
        ..init.clone()
    };
    let mut multi =
        MultiWorld::new(&[spec(&robot, &init), spec(&robot, &far)], Some(&b), None, &p).unwrap();
    let mut c0 = OpenLoop::new(&thrust, &target, 4).unwrap();
    let mut c1 = OpenLoop::new(&thrust, &target, 4).unwrap();
    let m = run_multi(&mut multi, &mut [&mut c0, &mut c1], steps, 1, &Progress::new()).unwrap();
    let col = |t: &Trajectory, name: &str| t.column(name).unwrap().data.clone();
    let mut worst = 0.0f64;
    for name in ["link_position", "box_position", "ee_force", "joint_angle", "ft_head"] {
        let (x, y) = (col(&a, name), col(&m[0], name));
        let d = x.iter().zip(&y).map(|(u, v)| (u - v).abs()).fold(0.0, f64::max);
        eprintln!("robot 0 vs the single world, {name}: largest difference {d:.3e}");
        worst = worst.max(d);
    }
    assert!(worst <= 1e-9, "the far robot changed robot 0's run by {worst:.3e}");
    // Robot 1 stands on the ground away from the box: it carries none of it.
    let ee1 = col(&m[1], "ee_force");
    assert!(ee1.iter().all(|f| *f == 0.0), "robot 1 touches the box");
    // Its own noise: the mocap error differs from robot 0's, which is the single world's.
    assert_ne!(robot_seed(3, 1), 3);
    assert_eq!(robot_seed(3, 0), 3);
    let err = |t: &Trajectory| -> Vec<f64> {
        let (mp, lp) = (col(t, "mocap_position"), col(t, "link_position"));
        // The baselink (link 2) is the mocap body: columns 3..6 of each link_position row.
        (0..t.len()).map(|r| mp[3 * r] - lp[12 * r + 3]).collect()
    };
    let (e0, e1) = (err(&m[0]), err(&m[1]));
    assert_eq!(bits(&a, "mocap_position"), bits(&m[0], "mocap_position"));
    assert!(e0.iter().zip(&e1).filter(|(u, v)| u != v).count() > steps / 2);
    let sd = |e: &[f64]| (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt();
    eprintln!("mocap x noise: robot 0 {:.2e} m, robot 1 {:.2e} m", sd(&e0), sd(&e1));
    assert!(sd(&e1) > 0.3 * sd(&e0) && sd(&e1) < 3.0 * sd(&e0), "same noise level");
}

#[test]
fn bad_inputs_name_the_robot() {
    let p = quiet();
    let (robot, b, init) = grasp_init();
    let err = MultiWorld::new(&[], Some(&b), None, &p).err().unwrap();
    assert!(err.to_string().contains("robots"), "{err}");
    let mut short = spec(&robot, &init);
    short.q.pop();
    let err = MultiWorld::new(&[spec(&robot, &init), short], Some(&b), None, &p).err().unwrap();
    match &err {
        HydrusError::InvalidParams { field, .. } => assert_eq!(field, "robots[1].q"),
        other => panic!("{other}"),
    }
    // Robot 1 moved 10 cm across: a sphere 7 cm inside the box.
    let inside = InitialState {
        robot_position: init.robot_position + Vector3::new(0.0, 0.1, 0.0),
        ..init.clone()
    };
    let err = MultiWorld::new(&[spec(&robot, &init), spec(&robot, &inside)], Some(&b), None, &p)
        .err()
        .unwrap();
    assert!(err.to_string().contains("robot 1"), "{err}");
    let mut w = MultiWorld::new(&[spec(&robot, &init)], Some(&b), None, &p).unwrap();
    let cmd = idle(4, &init.q);
    let err = w.step(&[cmd.clone(), cmd]).err().unwrap();
    assert!(err.to_string().contains("commands"), "{err}");
    assert!(w.set_link_load(1, 0, None).is_err());
    assert!(w.set_link_load(0, 4, None).is_err());
    let nan = Some((Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros()));
    assert!(w.set_link_load(0, 0, nan).is_err());
}

/// Where a robot of shape `q` grasps the box at box coordinates `(a, bb)` at angle `theta`:
/// level, the spheres on the side faces along y, its CoG towards +x (`flip`: towards −x).
fn placed(
    model: &RobotModel,
    q: &[f64],
    b: &BoxParams,
    a: f64,
    bb: f64,
    theta: f64,
    flip: bool,
) -> RobotSpec {
    let (pos, rot) = grasp_placement(model, q, b, theta).unwrap();
    let at = |a: f64, bb: f64| {
        Vector3::new(a * theta.cos() - bb * theta.sin(), 0.0, a * theta.sin() + bb * theta.cos())
    };
    let g0 = at(b.length - b.grasp_from_end, b.height / 2.0);
    let g = at(a, bb);
    let (mut pos, mut rot) = (pos + (g - g0), rot);
    if flip {
        let half = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
        pos = g + half * (pos - g);
        rot = half * rot;
    }
    RobotSpec { params: model.params().clone(), q: q.to_vec(), position: pos, orientation: rot }
}

/// What the statics run measured, averaged over its last 0.5 s.
struct Statics {
    /// Box weight m g, N.
    weight: f64,
    /// Residual force on the box: contacts, weight (and downwash), N.
    force_residual: Vector3<f64>,
    /// Residual moment about the box's centre of mass, N·m (the y component is exact).
    moment_residual: Vector3<f64>,
    /// Force each robot's spheres put on the box, N.
    robot_force: Vec<Vector3<f64>>,
    /// Ground force on the box, N.
    ground: Vector3<f64>,
    /// Box angle change over the run, rad; box speed at the end, m/s.
    drift: f64,
    speed: f64,
}

/// Two robots hold the box on its pivot edge at `theta` for 2 s: every link pinned to its start
/// pose by a stiff spring (its weight compensated), the rotors off, each end link pushing its
/// sphere onto the box face with `squeeze` N.
fn hold_with_two(theta: f64, mass: f64, squeeze: f64) -> Statics {
    let robot = RobotParams::default();
    let model = RobotModel::new(robot.clone()).unwrap();
    let b = BoxParams { mass, ..BoxParams::paper() };
    let q = grasp_q(&model, b.width, 1.35);
    let specs = [
        placed(&model, &q, &b, b.length - b.grasp_from_end, b.height / 2.0, theta, false),
        placed(&model, &q, &b, 0.6, b.height / 2.0, theta, true),
    ];
    let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -theta);
    let centre = rot * Vector3::new(b.length / 2.0, 0.0, b.height / 2.0);
    let p = quiet();
    let mut w = MultiWorld::new(&specs, Some(&b), Some((centre, rot)), &p).unwrap();
    let g = robot.gravity;
    let start: Vec<Vec<(Vector3<f64>, UnitQuaternion<f64>)>> =
        (0..2).map(|r| (0..4).map(|i| w.robot(r).link_pose(i)).collect()).collect();
    let cmds = [idle(4, &q), idle(4, &q)];
    let (kp, kd, kr, kw) = (3000.0, 80.0, 60.0, 2.0);
    let steps = 2000;
    let avg = 500;
    let theta0 = w.box_angle().unwrap();
    let mut sum_f = Vector3::zeros();
    let mut sum_m = Vector3::zeros();
    let mut sum_robot = [Vector3::zeros(); 2];
    let mut sum_ground = Vector3::zeros();
    for k in 0..steps {
        for r in 0..2 {
            let s = [w.sphere_position(r, 0).unwrap(), w.sphere_position(r, 1).unwrap()];
            let inward = (s[1] - s[0]).normalize();
            for i in 0..4 {
                let v = w.robot(r);
                let (x, rq) = v.link_pose(i);
                let (vel, omega) = v.link_twist(i);
                let (x0, r0) = start[r][i];
                let mut f = Vector3::new(0.0, 0.0, w.link_mass(r, i).unwrap() * g) + (x0 - x) * kp
                    - vel * kd;
                if i == 0 {
                    f += inward * squeeze;
                }
                if i == 3 {
                    f -= inward * squeeze;
                }
                let tq = (r0 * rq.inverse()).scaled_axis() * kr - omega * kw;
                w.set_link_load(r, i, Some((f, tq))).unwrap();
            }
        }
        w.step(&cmds).unwrap();
        if k >= steps - avg {
            let bs = w.box_state().unwrap();
            let c = bs.position;
            let (fg, pg) = w.box_ground_contact();
            let mut f = fg + Vector3::new(0.0, 0.0, -mass * g) + w.downwash().0;
            let mut m = (pg - c).cross(&fg) + w.downwash().1;
            for (r, total) in sum_robot.iter_mut().enumerate() {
                let contacts = *w.robot(r).contacts();
                assert!(contacts.robot_box_force.norm() < 1e-9, "only the spheres touch");
                for kk in 0..2 {
                    let s = w.sphere_position(r, kk).unwrap();
                    let on_box = -contacts.ee_force[kk];
                    f += on_box;
                    *total += on_box / avg as f64;
                    // The box takes −f at the contact points: about its centre of mass,
                    // −((s − c) × f + τ_s) with τ_s the torque about the sphere's centre.
                    m -= (s - c).cross(&contacts.ee_force[kk]) + contacts.ee_torque[kk];
                }
            }
            sum_f += f / avg as f64;
            sum_m += m / avg as f64;
            sum_ground += fg / avg as f64;
        }
    }
    let bs = w.box_state().unwrap();
    Statics {
        weight: mass * g,
        force_residual: sum_f,
        moment_residual: sum_m,
        robot_force: sum_robot.to_vec(),
        ground: sum_ground,
        drift: w.box_angle().unwrap() - theta0,
        speed: bs.velocity.norm() + bs.angular_velocity.norm(),
    }
}

#[test]
fn two_robots_holding_the_box_balance_its_weight_and_moment() {
    let (mass, l) = (2.0, BoxParams::paper().length);
    for deg in [30.0f64, 60.0] {
        let s = hold_with_two(deg.to_radians(), mass, 15.0);
        let scale_m = s.weight * l / 2.0;
        eprintln!(
            "θ = {deg}°: force residual {:.2e} N ({:.1e} % of m g), moment residual (about y) \
             {:.2e} N·m ({:.1e} %), robot forces {:?} N, ground {:?} N, drift {:.4}°, speed {:.1e}",
            s.force_residual.norm(),
            100.0 * s.force_residual.norm() / s.weight,
            s.moment_residual.y,
            100.0 * s.moment_residual.y.abs() / scale_m,
            s.robot_force.iter().map(|f| [f.x, f.z]).collect::<Vec<_>>(),
            [s.ground.x, s.ground.z],
            s.drift.to_degrees(),
            s.speed,
        );
        assert!(
            s.drift.abs() < 0.5f64.to_radians(),
            "box at rest: turned {:.3}°",
            s.drift.to_degrees()
        );
        assert!(s.speed < 1e-2, "box at rest: speed {:.2e}", s.speed);
        assert!(s.force_residual.norm() <= 0.01 * s.weight, "force balance {:?}", s.force_residual);
        assert!(
            s.moment_residual.y.abs() <= 0.01 * scale_m,
            "moment balance {:?}",
            s.moment_residual
        );
        // Both grasps are held (each carries a force on the box) and the edge rests on the
        // ground.
        for (r, f) in s.robot_force.iter().enumerate() {
            assert!(f.norm() > 0.05 * s.weight, "robot {r} holds the box: {f:?}");
        }
        assert!(s.ground.z > 0.05 * s.weight, "the edge rests on the ground: {:?}", s.ground);
    }
}
