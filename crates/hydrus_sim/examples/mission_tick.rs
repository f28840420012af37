//! The default pivot mission flown tick by tick in Rust (for profiling the controller's share
//! of a tick against the world's step).
//!
//! The paper's box, its force plan and the grasp optimizer's shape (squeeze safety 3, as
//! `hydrus-pivot pivot`), the mission's controller and its world stepped by hand: each tick one
//! `Controller::update` and one `World::step`, nothing recorded.
//!
//! `cargo run --release -p hydrus_sim --example mission_tick -- [ticks]`; prints the phase the
//! run ended in and the final box angle (a check that it flew).

use hydrus_core::control::{Command, Controller};
use hydrus_core::planning::grasp_config::mission_grasp;
use hydrus_core::planning::{PlanOptions, plan_pivot};
use hydrus_core::{BoxParams, RobotParams};
use hydrus_sim::{PivotMission, SimParams, grasp_world};

fn main() {
    let ticks: usize = std::env::args().nth(1).map_or(10_000, |a| a.parse().unwrap());
    let robot = RobotParams::default();
    let b = BoxParams::paper();
    let opts = PlanOptions { squeeze_safety: 3.0, ..PlanOptions::new(&robot, &b).unwrap() };
    let plan = plan_pivot(&b, &opts).unwrap();
    let q = mission_grasp(&robot, &b, &plan).unwrap();
    let mission = PivotMission::new(&plan, q);
    let mut world = grasp_world(&robot, &b, &SimParams::default(), &mission.q_grasp).unwrap();
    let mut c = mission.controller(&world).unwrap();
    let mut cmd = Command::new(robot.n_links(), &world.rig().joint_state().0);
    for _ in 0..ticks {
        c.update(world.rig().sensors(), &mut cmd);
        world.step(&cmd).unwrap();
    }
    let angle = world.box_angle().unwrap_or(f64::NAN);
    println!("{ticks} ticks: phase {:?}, box angle {:.2} deg", c.phase(), angle.to_degrees());
}
