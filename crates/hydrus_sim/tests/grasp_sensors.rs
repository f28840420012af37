//! A static squeeze on the flat box: the FT readings equal the contact forces, and the squeeze
//! equals what the servo torques produce through the chain statics (5).

mod common;

use common::*;
use hydrus_core::RobotModel;
use hydrus_sim::SimParams;
use nalgebra::Vector3;

#[test]
fn ft_sensors_read_the_static_squeeze() {
    let p = SimParams { ..SimParams::default() }; // noise on: the reading agrees within noise
    let (mut w, q) = grasp_scene(&p);
    let model = RobotModel::new(w.model().params().clone()).unwrap();
    let squeeze = 12.0;
    // Servo torques for ±squeeze along the line between the spheres (pushing them apart).
    let c = model.at(&q, Vector3::zeros(), Vector3::zeros()).unwrap();
    let pe = c.ee_positions.unwrap();
    let u = (pe[0] - pe[1]).normalize();
    let tau = model.joint_torques(&q, &[u * squeeze, -u * squeeze]).unwrap().torque;
    let base = model.joint_torques(&q, &[Vector3::zeros(), Vector3::zeros()]).unwrap().torque;
    let mut cmd = idle(4, &q);
    for j in 0..3 {
        cmd.joint_target[j] = q[j] + (tau[j] - base[j]) / p.servo_kp;
    }
    for _ in 0..800 {
        w.step(&cmd).unwrap();
    }
    let mut ft = [Vector3::zeros(); 2];
    let mut truth = [Vector3::zeros(); 2];
    let n = 200;
    for _ in 0..n {
        w.step(&cmd).unwrap();
        for k in 0..2 {
            let link = if k == 0 { 0 } else { 3 };
            let rot = w.link_pose(link).1;
            ft[k] += rot * w.sensors().ft[k].force / n as f64;
            truth[k] += w.contacts().ee_force[k] / n as f64;
        }
    }
    for k in 0..2 {
        // 200 samples of 0.05 N noise through a 5 ms low-pass: the mean is good to ~0.02 N.
        assert!((ft[k] - truth[k]).norm() < 0.05, "sensor {k}: {:?} vs {:?}", ft[k], truth[k]);
    }
    // Normal components along the line between the spheres equal the commanded squeeze.
    let (_, rot) = w.link_pose(0);
    let u_w = rot * u;
    let normal = [truth[0].dot(&u_w), -truth[1].dot(&u_w)];
    eprintln!(
        "squeeze {normal:?} N (commanded {squeeze}); FT error {:.4} / {:.4} N",
        (ft[0] - truth[0]).norm(),
        (ft[1] - truth[1]).norm()
    );
    for (k, f) in normal.iter().enumerate() {
        assert!(
            (f - squeeze).abs() < 0.05 * squeeze,
            "sphere {k}: squeeze {f:.3} N vs {squeeze} N"
        );
    }
    assert!(w.contacts().robot_box_force.norm() < 1e-9, "only the spheres touch the box");
}
