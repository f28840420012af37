//! The learning environment's stepper against the mission run it must reproduce: with a zero
//! residual, `substeps` ticks per call record the same trajectory bit for bit as
//! `PivotMission::fly` recording every `substeps`-th step; the batched stepper gives what
//! sequential stepping gives; a residual changes the flight, and a bad one is refused.

use hydrus_core::control::mission::{Phase, Residual};
use hydrus_core::{BoxParams, RobotParams};
use hydrus_sim::env::{observation_layout, truth_layout};
use hydrus_sim::{PivotEnv, PivotMission, SimParams, Trajectory, grasp_world, step_batch};

/// The paper's box, its plan and the optimizer's grasp, as `hydrus-pivot pivot` flies it.
fn setup() -> (RobotParams, BoxParams, PivotMission) {
    let (robot, b, _, mission) = crate::common::paper_mission();
    (robot, b, mission)
}

fn env(robot: &RobotParams, b: &BoxParams, m: &PivotMission, record: bool) -> PivotEnv {
    let world = grasp_world(robot, b, &SimParams::default(), &m.q_grasp).unwrap();
    PivotEnv::new(world, m.clone(), 10, record).unwrap()
}

fn assert_same(a: &Trajectory, b: &Trajectory) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.columns().iter().zip(b.columns()) {
        assert_eq!(x.name, y.name);
        assert!(
            x.data.iter().zip(&y.data).all(|(p, q)| p.to_bits() == q.to_bits()),
            "{} differs",
            x.name
        );
    }
}

#[test]
fn zero_residual_reproduces_the_mission_and_the_batch_the_single_env() {
    let (robot, b, mission) = setup();
    // 7 s: ground, take-off, hover and the first seconds of the pivot.
    let mut world = grasp_world(&robot, &b, &SimParams::default(), &mission.q_grasp).unwrap();
    let flown = mission.fly(&mut world, 7.0, 10).unwrap();
    let mut single = env(&robot, &b, &mission, true);
    for _ in 0..700 {
        assert_eq!(single.step(Residual::default()).unwrap(), 10);
    }
    assert_eq!(single.controller().phase(), Phase::Pivot);
    let rec = single.take_recording().unwrap();
    assert_same(&flown.trajectory, &rec);
    assert!(single.take_recording().unwrap().is_empty());

    // Two worlds stepped together, one with a residual: each as if it were alone.
    let push = Residual { position: [0.0, 0.05], force: [1.0, -1.0], setpoint: None };
    let mut a = env(&robot, &b, &mission, false);
    let mut c = env(&robot, &b, &mission, false);
    let mut alone = env(&robot, &b, &mission, false);
    for _ in 0..500 {
        step_batch(&mut [&mut a, &mut c], vec![Residual::default(), push.clone()]).unwrap();
        alone.step(push.clone()).unwrap();
    }
    let (mut oa, mut oc, mut o1) = (Vec::new(), Vec::new(), Vec::new());
    a.truth(&mut oa);
    c.truth(&mut oc);
    alone.truth(&mut o1);
    let n = robot.n_links();
    assert_eq!(oa.len(), truth_layout(n).iter().map(|(_, w)| w).sum::<usize>());
    assert!(oc.iter().zip(&o1).all(|(x, y)| x.to_bits() == y.to_bits()));
    // Called from a thread of another rayon pool, the batch runs in that pool: the same again.
    let (mut d, mut e) = (env(&robot, &b, &mission, false), env(&robot, &b, &mission, false));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    pool.install(|| {
        for _ in 0..500 {
            step_batch(&mut [&mut d, &mut e], vec![push.clone(), Residual::default()]).unwrap();
        }
    });
    let (mut od, mut oe) = (Vec::new(), Vec::new());
    d.truth(&mut od);
    e.truth(&mut oe);
    assert!(od.iter().zip(&o1).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert!(oe.iter().zip(&oa).all(|(x, y)| x.to_bits() == y.to_bits()));
    // The world without the residual is the single env's at the same time (row 499).
    let angle = &flown.trajectory.column("box_angle").unwrap().data;
    assert_eq!(oa[0].to_bits(), angle[499].to_bits());
    // The residual lifts the set point by 5 cm: the robot (and the box with it) flies higher
    // (the admittance and the box's weight take part of it back).
    let com_z = 1 + 3 + 3 + 3 + 2; // box_angle, ω, position, pivot edge, then robot_com x y z
    assert!(oc[com_z] > oa[com_z] + 0.005, "{} vs {}", oc[com_z], oa[com_z]);

    let mut obs = Vec::new();
    a.observation(&mut obs);
    assert_eq!(obs.len(), observation_layout(n).iter().map(|(_, w)| w).sum::<usize>());
    assert!(obs.iter().all(|x| x.is_finite()));
    // The phase is one-hot: exactly one 1 in the last 8 entries.
    assert_eq!(obs[obs.len() - Phase::GRASPED.len()..].iter().sum::<f64>(), 1.0);

    // A bad residual is refused before anything runs.
    let t = a.world().time();
    let bad = Residual { force: [f64::NAN, 0.0], ..Residual::default() };
    assert!(a.step(bad).unwrap_err().to_string().contains("residual.force"));
    let short = Residual { setpoint: Some((Default::default(), 0.0, vec![0.0])), ..push };
    assert!(a.step(short).unwrap_err().to_string().contains("residual.joints"));
    assert_eq!(a.world().time(), t);
    let err = step_batch(&mut [&mut a], vec![]).unwrap_err().to_string();
    assert!(err.contains("residuals"), "{err}");
}
