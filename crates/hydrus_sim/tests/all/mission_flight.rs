//! The whole pivot mission flown from Rust alone, as `hydrus-pivot pivot` flies it: the force
//! plan, the grasp optimizer's configuration over every plan step, the grasp placement, the
//! world and the mission controller. The box must end upright (the mission's end angle), the
//! grasp must hold, and the force-tracking error must stay inside the paper's 2 N (Sec. VII-C).
//! A second flight with the same seed must give the same trajectory bit for bit.

use hydrus_core::control::mission::Phase;
use hydrus_sim::{SimParams, grasp_world};

fn column<'a>(t: &'a hydrus_sim::Trajectory, name: &str) -> &'a [f64] {
    &t.columns().iter().find(|c| c.name == name).unwrap_or_else(|| panic!("no {name}")).data
}

#[test]
fn the_paper_box_is_pivoted_upright() {
    let (robot, b, _, mission) = crate::common::paper_mission();
    let q = mission.q_grasp.clone();

    let fly = || {
        let mut world = grasp_world(&robot, &b, &SimParams::default(), &q).unwrap();
        mission.fly(&mut world, 80.0, 10).unwrap()
    };
    let run = fly();
    assert_eq!(run.controller.phase(), Phase::Done, "abort: {:?}", run.controller.abort_reason());
    let t = &run.trajectory;
    let theta = column(t, "box_angle");
    let end = *theta.last().unwrap();
    let end_deg = end.to_degrees();
    assert!(end_deg >= 88.0, "final box angle {end_deg:.2} deg");
    let phase = column(t, "ctrl_phase");
    let err = column(t, "ctrl_force_error");
    let worst = phase
        .iter()
        .zip(err)
        .filter(|(p, _)| **p == Phase::Pivot as usize as f64)
        .map(|(_, e)| *e)
        .fold(0.0_f64, f64::max);
    assert!(worst > 0.0 && worst < 2.0, "max force error while pivoting {worst:.3} N");

    let again = fly();
    for (a, b) in t.columns().iter().zip(again.trajectory.columns()) {
        assert!(
            a.data.iter().zip(&b.data).all(|(x, y)| x.to_bits() == y.to_bits()),
            "{} differs between two flights",
            a.name
        );
    }
}
