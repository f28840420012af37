//! The cooperative mission's machinery with one robot: a k = 1 plan from the k-contact planner,
//! one mission controller on the multi-robot world, must fly the single pivot mission (without
//! online estimation, which the cooperative mission does not run) bit for bit: the same phases
//! at the same times and every recorded column the same.

use hydrus_core::control::flight::FlightParams;
use hydrus_core::control::mission::{AbortReason, MissionParams, Phase};
use hydrus_core::planning::grasp_config::{BodySide, grasp_placement};
use hydrus_core::planning::{
    GraspContact, MultiPlanOptions, PivotContact, PlanOptions, plan_pivot, plan_pivot_multi,
};
use hydrus_core::{BoxParams, Progress, RobotModel, RobotParams};
use hydrus_sim::{
    BodyRef, CoopGrasp, CoopMission, CoopRole, CoopRun, Disturbance, PivotMission, RobotSpec,
    SimParams, Trajectory, World, grasp_world,
};

fn column<'a>(t: &'a Trajectory, name: &str) -> &'a [f64] {
    &t.column(name).unwrap_or_else(|| panic!("no {name}")).data
}

fn worst_force_error(t: &Trajectory) -> f64 {
    column(t, "ctrl_phase")
        .iter()
        .zip(column(t, "ctrl_force_error"))
        .filter(|(p, _)| **p == Phase::Pivot as usize as f64)
        .map(|(_, e)| *e)
        .fold(0.0_f64, f64::max)
}

#[test]
fn one_robot_cooperative_mission_flies_the_single_mission() {
    let robot = RobotParams::default();
    let b = BoxParams::paper();
    let opts = PlanOptions { squeeze_safety: 3.0, ..PlanOptions::new(&robot, &b).unwrap() };
    let plan = plan_pivot(&b, &opts).unwrap();
    let model = RobotModel::new(robot.clone()).unwrap();
    let q = paper_grasp(&robot);
    let params = MissionParams { estimation: false, ..MissionParams::default() };
    let p = SimParams { seed: 5, ..SimParams::default() };

    let mut single = PivotMission::new(&plan, q.clone());
    single.params = params.clone();
    let mut w = grasp_world(&robot, &b, &p, &q).unwrap();
    let a = single.fly(&mut w, 80.0, 10).unwrap();

    let point = [b.length - b.grasp_from_end, b.height / 2.0];
    let multi = plan_pivot_multi(
        &b,
        &[GraspContact::at(point)],
        &PivotContact::Ground,
        &MultiPlanOptions::new(opts.clone()),
    )
    .unwrap();
    let (position, orientation) = grasp_placement(&model, &q, &b, 0.0).unwrap();
    let spec = RobotSpec { params: robot.clone(), q: q.clone(), position, orientation };
    let mut mw = World::new(std::slice::from_ref(&spec), Some(&b), None, &p).unwrap();
    let coop = CoopMission {
        plan: multi,
        roles: vec![CoopRole::Grasp(0)],
        grasps: vec![CoopGrasp { point, side: BodySide::PlusX, q: q.clone() }],
        pivot_box: [0.0, 0.0],
        hold_box: false,
        hold_at_end: false,
        start: vec![spec.clone()],
        box_pose: None,
        params,
        flight: FlightParams::contact(),
    };
    let m = coop.fly(&mut mw, 80.0, 10, &Progress::new()).unwrap();

    assert_eq!(a.controller.phase(), Phase::Done, "single: {:?}", a.controller.abort_reason());
    assert_eq!(m.controllers[0].phase(), Phase::Done, "{:?}", m.controllers[0].abort_reason());
    assert_eq!(a.controller.transitions(), m.controllers[0].transitions());
    let t = &m.trajectories[0];
    assert_eq!(a.trajectory.len(), t.len());
    assert_eq!(a.trajectory.columns().len(), t.columns().len());
    for (x, y) in a.trajectory.columns().iter().zip(t.columns()) {
        assert_eq!(x.name, y.name);
        let same = x.data.iter().zip(&y.data).all(|(u, v)| u.to_bits() == v.to_bits());
        assert!(same, "column {} differs", x.name);
    }
    eprintln!(
        "bit for bit over {} rows; worst force error {:.4} N; final angle {:.3}°",
        t.len(),
        worst_force_error(t),
        column(t, "box_angle").last().unwrap().to_degrees()
    );
}

/// Where the box point `local` (box frame, from the box's centre, m) is at sample `i`, world, m.
fn box_point(t: &Trajectory, i: usize, local: nalgebra::Vector3<f64>) -> nalgebra::Vector3<f64> {
    let (p, q) = (column(t, "box_position"), column(t, "box_quaternion"));
    let rot = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q[4 * i + 3],
        q[4 * i],
        q[4 * i + 1],
        q[4 * i + 2],
    ));
    nalgebra::Vector3::new(p[3 * i], p[3 * i + 1], p[3 * i + 2]) + rot * local
}

/// Largest horizontal displacement of the box's pivot edge from its start, m.
fn pivot_slip(t: &Trajectory, b: &BoxParams) -> f64 {
    let edge =
        |i: usize| box_point(t, i, nalgebra::Vector3::new(-b.length / 2.0, 0.0, -b.height / 2.0));
    let e0 = edge(0);
    (0..t.len()).map(|i| (edge(i) - e0).xy().norm()).fold(0.0, f64::max)
}

/// The grasp shape the optimizer picks for one quad and the paper's box (about the share each
/// robot carries in these tests).
fn paper_grasp(robot: &RobotParams) -> Vec<f64> {
    let paper = BoxParams::paper();
    let single = plan_pivot(
        &paper,
        &PlanOptions { squeeze_safety: 3.0, ..PlanOptions::new(robot, &paper).unwrap() },
    )
    .unwrap();
    hydrus_core::planning::grasp_config::mission_grasp(robot, &paper, &single).unwrap()
}

/// The two-quad ground layout: robot A at the far end (L − 0.05 m, mid-thickness), its body
/// beyond the end, standing; robot B at (0.90 m, H − 0.02 m), its body over the box towards
/// the pivot edge, its links just above the box's top face, in the air.
fn ground_layout(b: &BoxParams, q: &[f64]) -> Vec<CoopGrasp> {
    vec![
        CoopGrasp {
            point: [b.length - b.grasp_from_end, b.height / 2.0],
            side: BodySide::PlusX,
            q: q.to_vec(),
        },
        CoopGrasp { point: [0.90, b.height - 0.02], side: BodySide::MinusX, q: q.to_vec() },
    ]
}

/// Two quads in [`ground_layout`] and the box of `mass` kg: the world and the cooperative
/// mission.
fn two_quads(mass: f64, seed: u64) -> (World, CoopMission, BoxParams) {
    let robot = RobotParams::default();
    let b = BoxParams { mass, ..BoxParams::paper() };
    let q = paper_grasp(&robot);
    let coop = CoopMission::ground(&robot, &b, &ground_layout(&b, &q), 3.0).unwrap();
    let p = SimParams { seed, ..SimParams::default() };
    let w = coop.world(&b, &p).unwrap();
    (w, coop, b)
}

/// Too heavy for two: the plan is refused naming both robots' force limits; bad distances name
/// the robot.
#[test]
fn the_ground_mission_refuses_bad_inputs_and_a_box_too_heavy_for_two() {
    let robot = RobotParams::default();
    let b = BoxParams { mass: 30.0, ..BoxParams::paper() };
    let q = [1.35, 1.45, 1.35];
    let layout = ground_layout(&b, &q);
    let e = CoopMission::ground(&robot, &b, &layout, 3.0).err().unwrap();
    assert!(e.to_string().contains("force limit"), "{e}");
    let mut off = layout.clone();
    off[1].point[0] = 2.0;
    let e = CoopMission::ground(&robot, &b, &off, 3.0).err().unwrap();
    assert!(e.to_string().contains("grasps[1].point[0]"), "{e}");
    let mut short = layout.clone();
    short[0].q = vec![1.0];
    let e = CoopMission::ground(&robot, &b, &short, 3.0).err().unwrap();
    assert!(e.to_string().contains("grasps[0]"), "{e}");
    let e = CoopMission::ground(&robot, &b, &[], 3.0).err().unwrap();
    assert!(e.to_string().contains("grasps"), "{e}");
    // Both robots at the same grasp: the world refuses the overlap, naming both robots.
    let light = BoxParams { mass: 2.0, ..BoxParams::paper() };
    let real = ground_layout(&light, &paper_grasp(&robot));
    let same = vec![real[0].clone(), real[0].clone()];
    let coop = CoopMission::ground(&robot, &light, &same, 3.0).unwrap();
    let e = coop.world(&light, &SimParams::default()).err().unwrap();
    assert!(e.to_string().contains("robot 0") && e.to_string().contains("robot 1"), "{e}");
    let e = CoopMission::air(&robot, &light, &q, &q, f64::NAN, 3.0).err().unwrap();
    assert!(e.to_string().contains("height"), "{e}");
}

/// One robot's part of a cooperative run.
#[derive(Debug)]
struct PerRobot {
    phase: Phase,
    abort: Option<AbortReason>,
    /// Worst force-tracking error while pivoting, N.
    force_error: f64,
    /// A rotor command reached the thrust limit.
    saturated: bool,
    /// Largest force of a robot part other than the spheres on the box, N (should stay 0).
    part_on_box: f64,
    /// When a robot part other than the spheres first pushed on the box, s.
    part_first: Option<f64>,
}

/// Per robot, the box's final angle (deg) and its pivot slip (m).
type Outcome = (Vec<PerRobot>, f64, f64);

fn outcome(run: &CoopRun, b: &BoxParams) -> Outcome {
    let thrust_max = RobotParams::default().thrust_max;
    let per = run
        .controllers
        .iter()
        .zip(&run.trajectories)
        .map(|(c, t)| {
            let f = column(t, "robot_box_force");
            PerRobot {
                phase: c.phase(),
                abort: c.abort_reason(),
                force_error: worst_force_error(t),
                saturated: column(t, "thrust_cmd").iter().any(|f| *f >= thrust_max - 1e-9),
                part_on_box: f
                    .chunks(3)
                    .map(|v| v.iter().map(|x| x * x).sum::<f64>().sqrt())
                    .fold(0.0, f64::max),
                part_first: f
                    .chunks(3)
                    .position(|v| v.iter().any(|x| *x != 0.0))
                    .map(|i| column(t, "time")[i]),
            }
        })
        .collect();
    let t = &run.trajectories[0];
    let angle = column(t, "box_angle").last().unwrap().to_degrees();
    (per, angle, pivot_slip(t, b))
}

/// The acceptance row of the cooperative ground pivot (3 seeds, downwash and noise on): a box
/// of 2.0 kg, 1.35× the quad's single-robot pivot limit of 1.48 kg (physics.md §12), pivoted
/// by two quads in [`ground_layout`] (physics.md §13.3): robot A beyond the far end, robot B over
/// the box. Robots collide with each other and with the box; neither may touch the box with
/// anything but its spheres, nor the other robot.
#[test]
fn two_quads_pivot_a_box_too_heavy_for_one() {
    for seed in [0, 1, 2] {
        let (mut w, coop, b) = two_quads(2.0, seed);
        let run = coop.fly(&mut w, 90.0, 10, &Progress::new()).unwrap();
        let (per, angle, slip) = outcome(&run, &b);
        eprintln!("seed {seed}: final angle {angle:.3}°, pivot slip {:.3} mm", slip * 1e3);
        for (r, c) in run.controllers.iter().enumerate() {
            eprintln!("  robot {r} phases: {:?}", c.transitions());
        }
        for (r, p) in per.iter().enumerate() {
            eprintln!("  robot {r}: {p:?}");
            assert_eq!(p.phase, Phase::Done, "seed {seed}, robot {r}: {:?}", p.abort);
            assert!(p.force_error > 0.0 && p.force_error <= 1.5, "seed {seed}, robot {r}: {p:?}");
            assert!(!p.saturated, "seed {seed}, robot {r} saturates");
            assert!(
                p.part_on_box < 1e-9,
                "seed {seed}, robot {r}: a part hits the box at {:?} s",
                p.part_first
            );
        }
        assert!(angle >= 88.0, "seed {seed}: final angle {angle:.2}°");
        assert!(slip <= 0.01, "seed {seed}: pivot slipped {:.1} mm", slip * 1e3);
        let dw = column(&run.trajectories[0], "downwash_force")
            .chunks(3)
            .map(|v| v.iter().map(|x| x * x).sum::<f64>().sqrt())
            .fold(0.0, f64::max);
        eprintln!(
            "  robot-robot contact {:?}, largest downwash on the box {dw:.2} N",
            run.robot_contact
        );
        assert_eq!(run.robot_contact, (0, 0.0), "seed {seed}: the robots touched");
        // Robot 1 hovers over the box: its jets must reach the top face, and by no more than
        // the README's documented 0.8 N (Known limits of the cooperative pivot).
        assert!(dw > 0.1 && dw <= 0.8, "seed {seed}: downwash on the box {dw:.3} N");
    }
}

/// Robot 1 is pulled sideways off the box mid-pivot: it loses its grasp and aborts, robot 0
/// aborts with it at the next tick (the shared phase clock); both release and hover (5 s later
/// both hold still in the air), and the run ends without a non-finite state.
#[test]
fn one_robot_losing_its_grasp_aborts_both() {
    let (mut w, mut coop, b) = two_quads(2.0, 0);
    // Hover 5 s after the abort before the run ends: long enough to see both settle.
    coop.params.final_hover_time = 5.0;
    let push = 14.0;
    for link in 0..4 {
        w.add_disturbance(
            1,
            Disturbance {
                body: BodyRef::Link(link),
                force: nalgebra::Vector3::new(0.0, 5.0, 0.0),
                torque: nalgebra::Vector3::zeros(),
                point: None,
                start: push,
                end: push + 0.5,
            },
        )
        .unwrap();
    }
    let run = coop.fly(&mut w, 60.0, 10, &Progress::new()).unwrap();
    let (per, angle, _) = outcome(&run, &b);
    let aborted_at = |r: usize| {
        let tr = run.controllers[r].transitions();
        tr.iter().find(|(_, p)| *p == Phase::Aborted).map(|(t, _)| *t).unwrap()
    };
    let pivot_at = |r: usize| {
        let tr = run.controllers[r].transitions();
        tr.iter().find(|(_, p)| *p == Phase::Pivot).map(|(t, _)| *t).unwrap()
    };
    let (t0, t1) = (aborted_at(0), aborted_at(1));
    eprintln!(
        "{per:?}\nrobot 1 aborted at {t1:.3} s, robot 0 at {t0:.3} s, final angle {angle:.2}°"
    );
    assert!(pivot_at(0) < push && pivot_at(1) < push, "the push comes mid-pivot");
    // The grasp gives way during the push or as the robot swings back after it.
    assert!(t1 > push && t1 < push + 2.0, "robot 1 aborts after the push: {t1}");
    assert!(t0 - t1 > 0.0 && t0 - t1 <= 0.0015, "robot 0 follows at the next tick: {t0} vs {t1}");
    for (r, c) in run.controllers.iter().enumerate() {
        assert_eq!(c.phase(), Phase::Aborted, "robot {r}");
        assert_eq!(c.abort_reason(), Some(AbortReason::GraspLost), "robot {r}");
        let t = &run.trajectories[r];
        for col in t.columns().iter().filter(|c| c.name != "ground_point") {
            let bad = col.data.iter().any(|v| !v.is_finite()) && !col.name.starts_with("ctrl_");
            assert!(!bad, "robot {r}: {} is not finite", col.name);
        }
        let z = column(t, "robot_position");
        let v = column(t, "robot_velocity");
        let (zl, vl) = (z[z.len() - 1], &v[v.len() - 3..]);
        let speed = vl.iter().map(|x| x * x).sum::<f64>().sqrt();
        eprintln!("robot {r}: CoG at {zl:.2} m, speed {speed:.3} m/s at the end");
        assert!(zl > 0.3 && speed < 0.2, "robot {r} hovers: CoG at {zl:.2} m, {speed:.2} m/s");
    }
}

/// Lowest point of the box over the run (its eight corners), m above the ground.
fn box_lowest(t: &Trajectory, b: &BoxParams) -> f64 {
    let corner = |k: usize| {
        let s = |bit: usize| if k & bit == 0 { -0.5 } else { 0.5 };
        nalgebra::Vector3::new(s(1) * b.length, s(2) * b.width, s(4) * b.height)
    };
    (0..t.len())
        .flat_map(|i| (0..8).map(move |k| box_point(t, i, corner(k)).z))
        .fold(f64::INFINITY, f64::min)
}

/// The acceptance row of pivoting in the air (3 seeds, downwash and noise on): the paper's box
/// at 0.8 kg starts flat with its bottom 0.5 m up, held by robot A near its pivot end and robot
/// B near its far end; B turns it upright about A's grasp. The box never touches the ground,
/// the edge A holds (its grasp point, world) moves at most 3 cm, every robot's worst force error
/// is within 1.5 N and no rotor saturates.
#[test]
fn two_quads_pivot_the_paper_box_in_the_air() {
    let robot = RobotParams::default();
    let b = BoxParams { mass: 0.8, ..BoxParams::paper() };
    let q = paper_grasp(&robot);
    for seed in [0, 1, 2] {
        let coop = CoopMission::air(&robot, &b, &q, &q, 0.5, 3.0).unwrap();
        let mut w = coop.world(&b, &SimParams { seed, ..SimParams::default() }).unwrap();
        let run = coop.fly(&mut w, 60.0, 10, &Progress::new()).unwrap();
        let (per, angle, _) = outcome(&run, &b);
        let t = &run.trajectories[0];
        let low = box_lowest(t, &b);
        let ground = column(t, "ground_force").iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        eprintln!(
            "seed {seed}: final angle {angle:.3}°, box lowest {low:.3} m, ground force {ground:.3} N"
        );
        for (r, c) in run.controllers.iter().enumerate() {
            eprintln!("  robot {r} phases: {:?}", c.transitions());
            eprintln!("  robot {r}: {:?}", per[r]);
        }
        let held = point_motion(t, &b, coop.pivot_box);
        eprintln!(
            "  robot-robot contact {:?}, A's edge moved {:.1} mm",
            run.robot_contact,
            held * 1e3
        );
        for (r, p) in per.iter().enumerate() {
            assert_eq!(p.phase, Phase::Done, "seed {seed}, robot {r}: {:?}", p.abort);
            assert!(p.force_error > 0.0 && p.force_error <= 1.5, "seed {seed}, robot {r}: {p:?}");
            assert!(!p.saturated, "seed {seed}, robot {r} saturates");
            assert!(p.part_on_box < 1e-9, "seed {seed}, robot {r}: a part hits the box");
        }
        assert!(angle >= 88.0, "seed {seed}: final angle {angle:.2}°");
        assert!(low > 0.3 && ground == 0.0, "seed {seed}: the box touched the ground");
        assert!(held <= 0.03, "seed {seed}: the held edge moved {:.1} mm", held * 1e3);
        assert_eq!(run.robot_contact, (0, 0.0), "seed {seed}: the robots touched");
    }
}

/// Largest distance the box point `point` (box coordinates a, b, m; at mid-width) moves from
/// where it starts, m.
fn point_motion(t: &Trajectory, b: &BoxParams, point: [f64; 2]) -> f64 {
    let local = nalgebra::Vector3::new(point[0] - b.length / 2.0, 0.0, point[1] - b.height / 2.0);
    let p0 = box_point(t, 0, local);
    (0..t.len()).map(|i| (box_point(t, i, local) - p0).norm()).fold(0.0, f64::max)
}
