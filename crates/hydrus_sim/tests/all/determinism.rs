//! The same seed gives a bit-identical trajectory; a different seed changes only the noise.

use hydrus_core::RobotModel;
use hydrus_sim::{OpenLoop, SimParams, Trajectory, run};
use nalgebra::Vector3;

fn rollout(seed: u64) -> Trajectory {
    let p = SimParams { seed, ..SimParams::default() };
    let (mut w, q) = crate::common::grasp_scene(&p);
    let model = RobotModel::new(w.model().params().clone()).unwrap();
    let hover = model.at(&q, Vector3::zeros(), Vector3::zeros()).unwrap().hover_thrust;
    let steps = 1500;
    // Spin up to 70 % hover so the feet unload, with a small squeeze.
    let thrust: Vec<f64> = (0..steps).flat_map(|_| hover.iter().map(|f| 0.7 * f)).collect();
    let target: Vec<f64> = (0..steps).flat_map(|_| q.iter().map(|a| a + 0.05)).collect();
    let mut ctl = OpenLoop::new(&thrust, &target, 4).unwrap();
    run(&mut w, &mut ctl, steps, 1).unwrap()
}

fn bits(t: &Trajectory, name: &str) -> Vec<u64> {
    t.column(name).unwrap().data.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn same_seed_same_bits_other_seed_other_noise() {
    let a = rollout(7);
    let b = rollout(7);
    let c = rollout(8);
    assert_eq!(a.len(), 1500);
    for col in a.columns() {
        // NaN (no ground contact point) compares by bits too.
        assert_eq!(bits(&a, &col.name), bits(&b, &col.name), "column {} differs", col.name);
    }
    for name in ["mocap_position", "imu_gyro", "ft_head"] {
        assert_ne!(bits(&a, name), bits(&c, name), "{name} should carry seed-dependent noise");
    }
    for name in ["link_position", "box_position", "thrust", "ee_force"] {
        assert_eq!(bits(&a, name), bits(&c, name), "{name}: open-loop physics ignores the noise");
    }
}
