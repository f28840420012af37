//! The pivot scene stepped open loop in Rust (for profiling and bit-identity checks).
//!
//! The robot stands at the pivot mission's grasp of the paper's box: the grasp optimizer's
//! shape over every step of the force plan (squeeze safety 3, as `hydrus-pivot pivot`), placed
//! by `grasp_placement`, rotors spun up to 80 % of the hover thrust at that shape, so the
//! squeeze and the ground contacts are all loaded. Nothing here is a number copied from Python.
//!
//! `cargo run --release -p hydrus_sim --example pivot_step -- [steps] [repeats]`; prints the
//! best µs/step over the repeats, a hash of the whole recorded trajectory and the final state's
//! bits (bit-identity checks across changes).

use std::time::Instant;

use hydrus_core::planning::grasp_config::mission_grasp;
use hydrus_core::planning::{PlanOptions, plan_pivot};
use hydrus_core::{BoxParams, RobotModel, RobotParams};
use hydrus_sim::{OpenLoop, SimParams, SimWorld, grasp_world, run};
use nalgebra::Vector3;

/// The scene: (world with the rotors spun up, grasp shape q in rad, rotor thrusts in N).
pub fn world() -> (SimWorld, Vec<f64>, Vec<f64>) {
    let robot = RobotParams::hydrus(4, true).unwrap();
    let b = BoxParams::paper();
    let opts = PlanOptions { squeeze_safety: 3.0, ..PlanOptions::new(&robot, &b).unwrap() };
    let plan = plan_pivot(&b, &opts).unwrap();
    let q = mission_grasp(&robot, &b, &plan).unwrap();
    let model = RobotModel::new(robot.clone()).unwrap();
    let hover = model.at(&q, Vector3::zeros(), Vector3::zeros()).unwrap().hover_thrust;
    let thrust: Vec<f64> = hover.iter().map(|f| 0.8 * f).collect();
    let mut w = grasp_world(&robot, &b, &SimParams::default(), &q).unwrap();
    w.set_rotor_state(0, &thrust).unwrap();
    (w, q, thrust)
}

fn main() {
    let args: Vec<usize> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let steps = args.first().copied().unwrap_or(10_000);
    let repeats = args.get(1).copied().unwrap_or(5);
    let (_, q, hover) = world();
    let thrust: Vec<f64> = hover.iter().copied().cycle().take(steps * hover.len()).collect();
    let target: Vec<f64> = q.iter().copied().cycle().take(steps * q.len()).collect();
    let mut best = f64::INFINITY;
    let mut checksum = String::new();
    for _ in 0..repeats {
        let (mut w, _, _) = world();
        let t0 = Instant::now();
        let mut ctl = OpenLoop::new(&thrust, &target, hover.len()).unwrap();
        let traj = run(&mut w, &mut ctl, steps, 1).unwrap();
        best = best.min(t0.elapsed().as_secs_f64() / steps as f64);
        let b = w.box_state().unwrap();
        let (q, _) = w.joint_state();
        let c = w.contacts();
        let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
        for col in traj.columns() {
            for x in &col.data {
                hash = (hash ^ x.to_bits()).wrapping_mul(0x0100_0000_01b3);
            }
        }
        checksum = format!(
            "trajectory hash {hash:016x}\nbox {:?} {:?} q {:?} ee {:?} rows {}",
            b.position.as_slice().iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            b.orientation.coords.as_slice().iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            q.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            c.ee_force[0].as_slice().iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            traj.len()
        );
    }
    println!("{:.3} us/step (best of {repeats} x {steps})", best * 1e6);
    println!("{checksum}");
}
