//! The flight controller flying the simulated robot (sensor noise on).

use hydrus_core::control::flight::{FlightController, FlightParams};
use hydrus_core::control::reference::Reference;
use hydrus_core::{RobotModel, RobotParams};
use hydrus_sim::{InitialState, SimParams, SimWorld, run};
use nalgebra::{UnitQuaternion, Vector3};

const Q0: [f64; 3] = [std::f64::consts::FRAC_PI_2; 3];

fn hover_world(seed: u64, z: f64) -> (SimWorld, FlightController) {
    let robot = RobotParams::default();
    let model = RobotModel::new(robot.clone()).unwrap();
    let p = SimParams { seed, ..SimParams::default() };
    let init = InitialState {
        q: Q0.to_vec(),
        robot_position: Vector3::new(0.0, 0.0, z),
        robot_orientation: UnitQuaternion::identity(),
        box_pose: None,
    };
    let mut w = SimWorld::new(&robot, None, &p, &init).unwrap();
    let c = model.at(&Q0, Vector3::zeros(), Vector3::zeros()).unwrap();
    w.set_rotor_state(0, &c.hover_thrust).unwrap();
    let cog = c.cog + Vector3::new(0.0, 0.0, z);
    let reference = Reference::hold([cog.x, cog.y, cog.z], 0.0, Q0.to_vec());
    let ctl = FlightController::new(model, FlightParams::default(), reference, &Q0).unwrap();
    (w, ctl)
}

#[test]
fn closed_loop_hover_holds_position_within_two_centimetres() {
    for seed in [0, 1] {
        let (mut w, mut ctl) = hover_world(seed, 1.0);
        let target = ctl.reference().at(0.0).position;
        let t = run(&mut w, &mut ctl, 12_000, 10).unwrap();
        let pos = &t.column("robot_position").unwrap().data;
        let thrust = &t.column("thrust").unwrap().data;
        let rows = t.len();
        let mut sq = 0.0;
        let mut count = 0;
        for r in 200..rows {
            let p = Vector3::new(pos[3 * r], pos[3 * r + 1], pos[3 * r + 2]);
            sq += (p - target).norm_squared();
            count += 1;
        }
        let rms = (sq / count as f64).sqrt();
        let (fmin, fmax) = (1.0, 20.0);
        let sat = thrust
            .iter()
            .skip(200 * 4)
            .filter(|f| **f <= fmin + 1e-9 || **f >= fmax - 1e-9)
            .count();
        eprintln!("seed {seed}: hover RMS error {:.4} m, saturated samples {sat}", rms);
        assert!(rms < 0.02, "RMS {rms}");
        assert_eq!(sat, 0);
    }
}
