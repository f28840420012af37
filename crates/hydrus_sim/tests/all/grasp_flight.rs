//! The grasp from flight in Rust: a robot hovering away from the box flies the approach, lands
//! around the far end, closes and verifies the grasp, then pivots; the run is the same, bit for
//! bit, when flown twice.

use hydrus_core::control::mission::Phase;
use hydrus_core::planning::approach::{ApproachParams, BoxEnd};
use hydrus_core::{BoxParams, RobotModel, RobotParams};
use hydrus_sim::mission::ApproachSpec;
use hydrus_sim::{InitialState, SimParams, SimWorld};
use nalgebra::{UnitQuaternion, Vector3};

use crate::common::paper_mission;

/// The paper box flat at its default pose, the robot hovering 1.5 m beyond its far end, 1 m
/// up, every joint at 90°, its rotors spun up at hover.
fn hovering_world(robot: &RobotParams, b: &BoxParams) -> SimWorld {
    let q0 = vec![std::f64::consts::FRAC_PI_2; 3];
    let model = RobotModel::new(robot.clone()).unwrap();
    let c = model.at(&q0, Vector3::zeros(), Vector3::zeros()).unwrap();
    let cog = Vector3::new(b.length + 1.5, 0.0, 1.0);
    let init = InitialState {
        q: q0,
        robot_position: cog - c.cog,
        robot_orientation: UnitQuaternion::identity(),
        box_pose: None,
    };
    let mut w = SimWorld::new(robot, Some(b), &SimParams::default(), &init).unwrap();
    w.set_rotor_state(0, &c.hover_thrust).unwrap();
    w
}

/// The default grasp from flight of the far end, then the pivot or not.
fn far_end(then_pivot: bool) -> Option<ApproachSpec> {
    let params = ApproachParams::default();
    Some(ApproachSpec {
        params,
        end: BoxEnd::Far,
        then_pivot,
        box_offset: [0.0, 0.0],
        then_regrasp: false,
    })
}

#[test]
fn a_hovering_robot_grasps_the_far_end_and_pivots_it_upright() {
    let (robot, b, _, mut mission) = paper_mission();
    mission.approach = far_end(true);
    let mut world = hovering_world(&robot, &b);
    let run = mission.fly(&mut world, 90.0, 10).unwrap();
    let c = &run.controller;
    let phases: Vec<Phase> = c.transitions().iter().map(|(_, p)| *p).collect();
    let expect = [Phase::Approach, Phase::Descend, Phase::Close, Phase::Verify, Phase::Ground];
    assert_eq!(&phases[..5], &expect, "{phases:?}");
    assert_eq!(c.phase(), Phase::Done, "{:?}", c.abort_reason());
    let g = c.regrasp_state().unwrap();
    assert_eq!(g.attempts(), 1);
    assert!(g.check.unwrap().squeeze_error <= 0.1, "{:?}", g.check);
    // No part but the spheres touched the box, and it ends upright.
    let rbf = &run.trajectory.column("robot_box_force").unwrap().data;
    assert!(rbf.iter().all(|f| *f == 0.0));
    let angle = &run.trajectory.column("box_angle").unwrap().data;
    assert!(angle.last().unwrap().to_degrees() > 85.0);
}

#[test]
fn the_grasp_from_flight_is_deterministic() {
    let (robot, b, _, mut mission) = paper_mission();
    mission.approach = far_end(false);
    let fly = || {
        let mut world = hovering_world(&robot, &b);
        mission.fly(&mut world, 40.0, 50).unwrap().trajectory
    };
    let (a, b) = (fly(), fly());
    assert!(a.len() > 500);
    // Bit for bit (NaN signals compare equal as bits).
    for col in a.columns() {
        let bits = |t: &hydrus_sim::Trajectory| -> Vec<u64> {
            t.column(&col.name).unwrap().data.iter().map(|v| v.to_bits()).collect()
        };
        assert!(bits(&a) == bits(&b), "column {} differs", col.name);
    }
}
