//! Tumbling in Rust: one tumble of the grasped paper box (noise and downwash on) with the
//! tumble's admittance. The ground force moves from e₀ to e₁ within a few degrees of 90° and the
//! mission's pivot edge follows it; the box lands where the sequence planner predicts, turned
//! upside down; the phases run in order and the run is the same bit for bit twice.

use hydrus_core::control::interaction::AdmittanceFrame;
use hydrus_core::control::mission::Phase;
use hydrus_core::planning::approach::{ApproachParams, BoxPose};
use hydrus_core::planning::tumble::{TumbleGoal, TumbleParams, plan_sequence};
use hydrus_sim::mission::{TumbleSpec, grasp_world};
use hydrus_sim::{SimParams, Trajectory};

use crate::common::paper_mission;

/// One tumble of the paper box from its grasped start with the tumble's mission settings (the
/// polar admittance, 1.5× its damping, the stiffer grip, 60 s a phase: the pivot runs from the
/// ground over e₁, the seat and the 5 s switch included; `experiments.tumble.DEFAULT_MISSION`).
fn one_tumble() -> (Trajectory, Vec<(f64, Phase)>, f64, f64) {
    let (robot, b, _, mut mission) = paper_mission();
    mission.params.admittance_frame = AdmittanceFrame::PivotPolar;
    mission.params.polar_damping = [22.5, 30.0];
    mission.params.impedance_gains = [40.0, 5.0];
    mission.params.phase_timeout = 60.0;
    mission.tumble = Some(TumbleSpec {
        params: TumbleParams::default(),
        tumbles: 1,
        stand_up: false,
        approach: ApproachParams::default(),
    });
    let mut world = grasp_world(&robot, &b, &SimParams::default(), &mission.q_grasp).unwrap();
    let plan = mission.tumble_plan(&world).unwrap();
    let run = mission.fly(&mut world, 80.0, 10).unwrap();
    let c = &run.controller;
    assert_eq!(c.phase(), Phase::Done, "{:?}", c.abort_reason());
    let tb = c.tumble_state().unwrap();
    assert_eq!(tb.releases.len(), 1);
    (run.trajectory, c.transitions().to_vec(), plan.release_angle, b.height)
}

#[test]
fn one_tumble_switches_edges_at_90_degrees_and_lands_where_planned() {
    let (traj, transitions, release, h) = one_tumble();
    let phases: Vec<Phase> = transitions.iter().map(|(_, p)| *p).collect();
    let expect = [
        Phase::Ground,
        Phase::TakeOff,
        Phase::Hover,
        Phase::Pivot,
        Phase::Lower,
        Phase::Release,
        Phase::Retreat,
        Phase::Done,
    ];
    assert_eq!(phases, expect);
    let col = |n: &str| traj.column(n).unwrap().data.clone();
    let (time, phase, theta) = (col("time"), col("ctrl_phase"), col("ctrl_theta_est"));
    let (gp, gf, pivot_x) = (col("ground_point"), col("ground_force"), col("ctrl_pivot_x"));
    // The ground force's point: on e₀ (x = 0) until the box stands, on e₁ (x = −H) once it
    // turns on, the change within a few degrees of 90° (the box axis's elevation).
    let elevation = col("box_angle");
    let on = |i: usize, x: f64| (gp[3 * i] - x).abs() < 0.005 && gf[3 * i + 2] > 1.0;
    let first_e1 = (0..time.len()).find(|&i| on(i, -h)).unwrap();
    let last_e0 = (0..time.len()).rev().find(|&i| on(i, 0.0) && i < first_e1).unwrap();
    for i in [first_e1, last_e0] {
        assert!(elevation[i].to_degrees() > 87.0, "{} at {}", elevation[i].to_degrees(), time[i]);
    }
    // Past the switch θ̂ is measured about the mission's e₁ (its plan's pivot less H), and the
    // measured ground point stays there within 5 mm while the box turns on.
    let mut turning = 0;
    for i in 0..time.len() {
        let past = theta[i].to_degrees() > 95.0 && phase[i] == Phase::Lower as u8 as f64;
        if past && gf[3 * i + 2] > 1.0 {
            assert!((gp[3 * i] - (pivot_x[i] - h)).abs() < 0.005, "{} at {}", gp[3 * i], time[i]);
            turning += 1;
        }
    }
    assert!(turning > 500, "{turning}");
    // The release near the planned angle; the box lands upside down where the sequence planner
    // puts it (noise on: within 2 cm), lying flat.
    let i_rel = (0..time.len()).find(|&i| phase[i] == Phase::Release as u8 as f64).unwrap();
    assert!((theta[i_rel] - release).abs().to_degrees() < 1.5);
    let b = hydrus_core::BoxParams::paper();
    let start = BoxPose { x: b.length / 2.0, y: 0.0, yaw: 0.0, upright: false };
    let s = plan_sequence(&b, start, TumbleGoal::Tumbles(1)).unwrap();
    let pos = col("box_position");
    let n = time.len();
    let (x, y, z) = (pos[3 * (n - 1)], pos[3 * (n - 1) + 1], pos[3 * (n - 1) + 2]);
    assert!((x - s.final_pose.x).abs() < 0.02 && y.abs() < 0.01, "{x} {y}");
    assert!((z - b.height / 2.0).abs() < 0.002, "{z}");
    let q = col("box_quaternion");
    // Upside down about y: the body z axis points down.
    let (qx, qy, qz, qw) =
        (q[4 * (n - 1)], q[4 * (n - 1) + 1], q[4 * (n - 1) + 2], q[4 * (n - 1) + 3]);
    let zz = 1.0 - 2.0 * (qx * qx + qy * qy);
    assert!(zz < -0.999, "{zz} {qz} {qw}");
}

#[test]
fn a_tumble_is_deterministic() {
    let (a, ..) = one_tumble();
    let (b, ..) = one_tumble();
    for col in a.columns() {
        let bits = |t: &Trajectory| -> Vec<u64> {
            t.column(&col.name).unwrap().data.iter().map(|v| v.to_bits()).collect()
        };
        assert!(bits(&a) == bits(&b), "column {} differs", col.name);
    }
}
