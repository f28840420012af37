//! The world with several robots: a second robot far away leaves the first one's physics alone
//! and draws its own sensor noise; bad inputs name the robot (and a one-robot world names none);
//! and two robots holding a box at rest on its edge (the statics of the cooperative pivot): the
//! contact forces the world measures balance the box's weight and moment. Robots collide with
//! each other (and the world counts it); a held box stays put and then falls freely.

use crate::common::*;
use hydrus_core::control::Controller;
use hydrus_core::planning::grasp_config::{BodySide, grasp_pose_at};
use hydrus_core::{BoxParams, HydrusError, Progress, RobotModel, RobotParams};
use hydrus_sim::{
    BodyRef, InitialState, Load, OpenLoop, RobotSpec, Runner, SimParams, SimWorld, Trajectory,
    World, robot_seed, run,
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

/// Runs `controllers` (one per robot) in `world` for `steps` ticks, recording every tick.
fn run_all<C: Controller>(world: &mut World, controllers: Vec<C>, steps: usize) -> Vec<Trajectory> {
    let mut runner = Runner::new(world, controllers, Some(1), steps).unwrap();
    runner.advance(world, steps, &Progress::new(), &mut ()).unwrap();
    runner.into_parts().1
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
        World::new(&[spec(&robot, &init), spec(&robot, &far)], Some(&b), None, &p).unwrap();
    let c0 = OpenLoop::new(&thrust, &target, 4).unwrap();
    let c1 = OpenLoop::new(&thrust, &target, 4).unwrap();
    let m = run_all(&mut multi, vec![c0, c1], steps);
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
    let err = World::new(&[], Some(&b), None, &p).err().unwrap();
    assert!(err.to_string().contains("robots"), "{err}");
    let mut short = spec(&robot, &init);
    short.q.pop();
    let err = World::new(&[spec(&robot, &init), short], Some(&b), None, &p).err().unwrap();
    match &err {
        HydrusError::InvalidParams { field, .. } => assert_eq!(field, "robots[1].q"),
        other => panic!("{other}"),
    }
    // Robot 1 moved 10 cm across: a sphere 7 cm inside the box.
    let inside = InitialState {
        robot_position: init.robot_position + Vector3::new(0.0, 0.1, 0.0),
        ..init.clone()
    };
    let err = World::new(&[spec(&robot, &init), spec(&robot, &inside)], Some(&b), None, &p)
        .err()
        .unwrap();
    assert!(err.to_string().contains("robot 1"), "{err}");
    let mut w = World::new(&[spec(&robot, &init)], Some(&b), None, &p).unwrap();
    let cmd = idle(4, &init.q);
    let err = w.step(&[cmd.clone(), cmd]).err().unwrap();
    assert!(err.to_string().contains("commands"), "{err}");
    assert!(w.set_load(1, BodyRef::Link(0), None).is_err());
    assert!(w.set_load(0, BodyRef::Link(4), None).is_err());
    let nan = Some(Load::at_com(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros()));
    assert!(w.set_load(0, BodyRef::Link(0), nan).is_err());
    // A one-robot world names no robot: the field as the one-robot world's.
    let mut short = spec(&robot, &init);
    short.q.pop();
    match World::new(&[short], Some(&b), None, &p).err().unwrap() {
        HydrusError::InvalidParams { field, .. } => assert_eq!(field, "q"),
        other => panic!("{other}"),
    }
}

/// Where a robot of shape `q` grasps the box at box coordinates `(a, bb)` at angle `theta`:
/// level, the spheres on the side faces along y, its CoG towards +x (`flip`: towards −x).
fn placed(model: &RobotModel, q: &[f64], a: f64, bb: f64, theta: f64, flip: bool) -> RobotSpec {
    let g =
        Vector3::new(a * theta.cos() - bb * theta.sin(), 0.0, a * theta.sin() + bb * theta.cos());
    let side = if flip { BodySide::MinusX } else { BodySide::PlusX };
    let (position, orientation) = grasp_pose_at(model, q, g, side).unwrap();
    RobotSpec { params: model.params().clone(), q: q.to_vec(), position, orientation }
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
        placed(&model, &q, b.length - b.grasp_from_end, b.height / 2.0, theta, false),
        placed(&model, &q, 0.6, b.height / 2.0, theta, true),
    ];
    let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -theta);
    let centre = rot * Vector3::new(b.length / 2.0, 0.0, b.height / 2.0);
    let p = quiet();
    let mut w = World::new(&specs, Some(&b), Some((centre, rot)), &p).unwrap();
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
            let s =
                [w.robot(r).sphere_position(0).unwrap(), w.robot(r).sphere_position(1).unwrap()];
            let inward = (s[1] - s[0]).normalize();
            for i in 0..4 {
                let v = w.robot(r);
                let (x, rq) = v.link_pose(i);
                let (vel, omega) = v.link_twist(i);
                let (x0, r0) = start[r][i];
                let mut f = Vector3::new(0.0, 0.0, w.robot(r).link_mass(i).unwrap() * g)
                    + (x0 - x) * kp
                    - vel * kd;
                if i == 0 {
                    f += inward * squeeze;
                }
                if i == 3 {
                    f -= inward * squeeze;
                }
                let tq = (r0 * rq.inverse()).scaled_axis() * kr - omega * kw;
                w.set_load(r, BodyRef::Link(i), Some(Load::at_com(f, tq))).unwrap();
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
                    let s = w.robot(r).sphere_position(kk).unwrap();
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

/// A robot dropped from 0.3 m onto another standing on the ground lands on it, instead of passing
/// through to the ground: robots collide, and the world counts the contact. The same drop beside
/// the other robot reaches the ground with no robot–robot contact.
#[test]
fn robots_collide_with_each_other_and_the_world_counts_it() {
    let p = quiet();
    let (robot, _, init) = grasp_init();
    let stand = InitialState {
        robot_position: Vector3::new(0.0, 0.0, robot.leg_length),
        box_pose: None,
        ..init.clone()
    };
    let drop = |offset: Vector3<f64>| {
        let above = InitialState { robot_position: stand.robot_position + offset, ..stand.clone() };
        let mut w =
            World::new(&[spec(&robot, &stand), spec(&robot, &above)], None, None, &p).unwrap();
        let cmd = idle(4, &stand.q);
        for _ in 0..1500 {
            w.step(&[cmd.clone(), cmd.clone()]).unwrap();
        }
        (w.robot(1).link_pose(0).0.z, w.robot_contact())
    };
    let (z, (steps, force)) = drop(Vector3::new(0.0, 0.0, 0.3));
    let weight = RobotModel::new(robot.clone())
        .unwrap()
        .at(&stand.q, Vector3::zeros(), Vector3::zeros())
        .unwrap()
        .total_mass
        * robot.gravity;
    eprintln!(
        "on top: link 1 at {z:.3} m, {steps} steps in contact, largest {force:.1} N (weight {weight:.1} N)"
    );
    // It comes to rest tilted, partly on the lower robot's parts (its feet land on the other's
    // beams and tip off them): above its standing height, where it would be had it fallen
    // through (the drop beside the other robot below).
    assert!(z > robot.leg_length + 0.02, "the upper robot fell through to {z:.3} m");
    assert!(steps > 1000 && force > 0.5 * weight, "{steps} steps, {force} N");
    let (z, contact) = drop(Vector3::new(0.0, 3.0, 0.3));
    eprintln!("beside: link 1 at {z:.3} m, contact {contact:?}");
    assert!((z - robot.leg_length).abs() < 0.01, "lands on its legs: {z:.3} m");
    assert_eq!(contact, (0, 0.0));
}

/// The box held by `hold_box_until` stays where it is, robots or not, then falls freely from
/// rest: the symplectic-Euler drop `g dt² n (n + 1) / 2` after n free steps.
#[test]
fn a_held_box_stays_put_then_falls_freely() {
    let p = quiet();
    let (robot, b, init) = grasp_init();
    // The robot 3 m away, the box 1 m up.
    let far = InitialState {
        robot_position: init.robot_position + Vector3::new(0.0, 3.0, 0.0),
        ..init.clone()
    };
    let z0 = 1.0;
    let pose = (Vector3::new(0.5, 0.0, z0), UnitQuaternion::identity());
    let mut w = World::new(&[spec(&robot, &far)], Some(&b), Some(pose), &p).unwrap();
    assert!(w.hold_box_until(f64::NAN).is_err());
    let release = 0.2;
    w.hold_box_until(release).unwrap();
    let cmd = idle(4, &init.q);
    let held = (release / p.dt).round() as usize;
    for _ in 0..held {
        assert!(w.box_held());
        w.step(std::slice::from_ref(&cmd)).unwrap();
    }
    assert_eq!(w.box_state().unwrap().position.z, z0, "the held box moved");
    let free = 300;
    for _ in 0..free {
        w.step(std::slice::from_ref(&cmd)).unwrap();
    }
    assert!(!w.box_held());
    let n = free as f64;
    let expected = z0 - robot.gravity * p.dt * p.dt * n * (n + 1.0) / 2.0;
    let z = w.box_state().unwrap().position.z;
    eprintln!("after {free} free steps: z {z:.9} m, expected {expected:.9} m");
    assert!((z - expected).abs() < 1e-9, "{z} vs {expected}");
    // No box, no hold; rotor states are checked.
    let mut bare = World::new(&[spec(&robot, &far)], None, None, &p).unwrap();
    assert!(bare.hold_box_until(1.0).is_err());
    assert!(bare.set_rotor_state(1, &[1.0; 4]).is_err());
    let e = bare.set_rotor_state(0, &[1.0, 1.0, -1.0, 1.0]).err().unwrap();
    assert!(e.to_string().contains("rotor_state"), "{e}");
    bare.set_rotor_state(0, &[5.0; 4]).unwrap();
}
