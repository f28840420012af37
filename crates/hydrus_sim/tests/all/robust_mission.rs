//! The pivot mission against a box that is not what the robot believes: the online estimator
//! re-plans on the estimated geometry, and the plan it flies with is exactly a fresh plan of
//! that geometry; without estimation and in the world x–z frame none of the new settings
//! reach the trajectory.

use hydrus_core::control::interaction::AdmittanceFrame;
use hydrus_core::control::mission::{MissionParams, Phase, PivotTable};
use hydrus_core::planning::{PlanOptions, PlanSolver, plan_pivot};
use hydrus_core::{BoxParams, RobotParams};
use hydrus_sim::{PivotMission, SimParams, grasp_world};

/// The mission for the paper box believed `dl` m longer, its plan options and the grasp shape.
fn setup(dl: f64) -> (RobotParams, BoxParams, PivotMission, PlanOptions, Vec<f64>) {
    let robot = RobotParams::default();
    let b = BoxParams::paper();
    let belief = BoxParams { length: b.length + dl, ..b.clone() };
    let options = PlanOptions {
        squeeze_safety: 3.0,
        solver: PlanSolver::Exact,
        ..PlanOptions::new(&robot, &belief).unwrap()
    };
    let plan = plan_pivot(&belief, &options).unwrap();
    let q = hydrus_core::planning::grasp_config::mission_grasp(&robot, &b, &plan).unwrap();
    let mut mission = PivotMission::new(&plan, q.clone());
    mission.box_model = Some(belief);
    mission.plan_options = Some(options.clone());
    (robot, b, mission, options, q)
}

#[test]
fn the_replanned_table_is_a_fresh_plan_of_the_estimated_box() {
    let (robot, b, mut mission, options, q) = setup(0.03);
    mission.params = MissionParams {
        admittance_frame: AdmittanceFrame::PivotPolar,
        estimation: true,
        ..MissionParams::default()
    };
    let mut world = grasp_world(&robot, &b, &SimParams::default(), &q).unwrap();
    let run = mission.fly(&mut world, 80.0, 10).unwrap();
    let ctl = &run.controller;
    assert_eq!(ctl.phase(), Phase::Done, "abort: {:?}", ctl.abort_reason());
    assert!(ctl.replans() >= 1, "no re-plan against a box 3 cm shorter than believed");
    let est = ctl.estimated_box().unwrap();
    // The estimate found the shorter box: within 1 cm of the true length (3 cm off believed).
    assert!((est.length - b.length).abs() < 0.01, "{} vs {}", est.length, b.length);
    let fresh = PivotTable::from(&plan_pivot(&est, &options).unwrap());
    assert_eq!(ctl.table(), &fresh);
    // The pivot it flies about is where the box's edge is (the world puts it at the origin).
    let p = ctl.pivot_edge();
    assert!(p.x.hypot(p.z) < 0.01, "{p:?}");
}

#[test]
fn world_xz_without_estimation_ignores_the_new_settings() {
    let (robot, b, mut mission, _, q) = setup(0.03);
    let fly = |m: &PivotMission| {
        let mut world = grasp_world(&robot, &b, &SimParams::default(), &q).unwrap();
        m.fly(&mut world, 80.0, 10).unwrap().trajectory
    };
    mission.params = MissionParams {
        admittance_frame: AdmittanceFrame::WorldXz,
        estimation: false,
        ..MissionParams::default()
    };
    let base = fly(&mission);
    let mut odd = mission.params.clone();
    odd.polar_stiffness = [500.0, 1.0];
    odd.polar_damping = [1.0, 300.0];
    odd.estimator.noise = 0.05;
    odd.estimator.min_arc_deg = 1.0;
    odd.replan_distance = 1e-4;
    odd.replan_moment_fraction = 1e-4;
    mission.params = odd;
    mission.plan_options = None;
    let other = fly(&mission);
    assert_eq!(base.columns().len(), other.columns().len());
    for (a, c) in base.columns().iter().zip(other.columns()) {
        assert!(
            a.data.iter().zip(&c.data).all(|(x, y)| x.to_bits() == y.to_bits()),
            "{} differs",
            a.name
        );
    }
}
