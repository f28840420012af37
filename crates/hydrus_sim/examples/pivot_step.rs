//! The benchmarks/bench_sim.py pivot scene stepped open loop in Rust (for profiling).
//!
//! `cargo run --release -p hydrus_sim --example pivot_step -- [steps] [repeats]`; prints the
//! best µs/step over the repeats, a hash of the whole recorded trajectory and the final state's
//! bits (bit-identity checks across changes).

use std::time::Instant;

use hydrus_core::{BoxParams, RobotParams};
use hydrus_sim::{InitialState, OpenLoop, SimParams, SimWorld, run};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

// From bench_sim.scene(): grasp_shape(robot, box.width), grasp_placement(...), 0.8 × hover.
/// Joint angles of the grasp shape.
pub const Q: [f64; 3] = [1.35, 1.3525921795515305, 1.35];
/// Root pose [x, y, z, qx, qy, qz, qw].
pub const POSE: [f64; 7] = [
    1.119804128901558,
    -0.20399111765154884,
    0.19,
    0.0,
    0.0,
    0.22578608347772716,
    -0.974176906166323,
];
/// Rotor thrusts, N (80 % of hover).
pub const THRUST: [f64; 4] =
    [9.112243966277061, 6.29463695274166, 6.439533869722933, 9.257140883258344];

/// The scene, rotors spun up.
pub fn world() -> SimWorld {
    let robot = RobotParams::hydrus(4, true).unwrap();
    let b = BoxParams::paper();
    let init = InitialState {
        q: Q.to_vec(),
        robot_position: Vector3::new(POSE[0], POSE[1], POSE[2]),
        robot_orientation: UnitQuaternion::from_quaternion(Quaternion::new(
            POSE[6], POSE[3], POSE[4], POSE[5],
        )),
        box_pose: None,
    };
    let mut w = SimWorld::new(&robot, Some(&b), &SimParams::default(), &init).unwrap();
    w.set_rotor_state(&THRUST).unwrap();
    w
}

fn main() {
    let args: Vec<usize> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let steps = args.first().copied().unwrap_or(10_000);
    let repeats = args.get(1).copied().unwrap_or(5);
    let thrust: Vec<f64> = THRUST.iter().copied().cycle().take(steps * 4).collect();
    let target: Vec<f64> = Q.iter().copied().cycle().take(steps * 3).collect();
    let mut best = f64::INFINITY;
    let mut checksum = String::new();
    for _ in 0..repeats {
        let mut w = world();
        let t0 = Instant::now();
        let mut ctl = OpenLoop::new(&thrust, &target, 4).unwrap();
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
