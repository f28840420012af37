//! A static squeeze on the flat box: the FT readings equal the contact forces, and the squeeze
//! equals what the servo torques produce through the chain statics (5).

use crate::common::*;
use hydrus_core::RobotModel;
use hydrus_sim::SimParams;
use nalgebra::Vector3;

#[test]
fn ft_sensors_read_the_static_squeeze() {
    // Frictionless feet: with the rotors off, the only horizontal loads on the chain are then the
    // two sphere forces, so the squeeze is statically determinate and the joint statics (5) can
    // be checked exactly. With friction at the feet, part of the servo torque goes into the
    // ground through the legs, by an amount the contact solver's history decides: at a 12 N
    // squeeze one sphere read 11.27, 11.50 and 11.34 N with 1, 2 and 8 solver iterations.
    let p = SimParams { robot_friction: 0.0, ..SimParams::default() }; // noise on
    let (mut w, q) = grasp_scene(&p);
    let model = RobotModel::new(w.model().params().clone()).unwrap();
    let effort = model.params().joint_effort;
    let squeeze = 8.0;
    // Servo torques for ±squeeze along the line between the spheres (pushing them apart).
    let c = model.at(&q, Vector3::zeros(), Vector3::zeros()).unwrap();
    let pe = c.ee_positions.unwrap();
    let u = (pe[0] - pe[1]).normalize();
    let tau = model.joint_torques(&q, &[u * squeeze, -u * squeeze]).unwrap().torque;
    let base = model.joint_torques(&q, &[Vector3::zeros(), Vector3::zeros()]).unwrap().torque;
    let mut cmd = idle(4, &q);
    for j in 0..3 {
        assert!((tau[j] - base[j]).abs() < 0.9 * effort, "joint {j} would saturate");
        cmd.joint_target[j] = q[j] + (tau[j] - base[j]) / p.servo_kp;
    }
    for _ in 0..800 {
        w.step(&cmd).unwrap();
    }
    let mut ft = [Vector3::zeros(); 2];
    let mut truth = [Vector3::zeros(); 2];
    let mut applied = [0.0; 3];
    let n = 200;
    for _ in 0..n {
        w.step(&cmd).unwrap();
        for k in 0..2 {
            let link = if k == 0 { 0 } else { 3 };
            let rot = w.link_pose(link).1;
            ft[k] += rot * w.sensors().ft[k].force / n as f64;
            truth[k] += w.contacts().ee_force[k] / n as f64;
        }
        for (a, t) in applied.iter_mut().zip(w.rig().last_command().1) {
            *a += t / n as f64;
        }
    }
    for k in 0..2 {
        // 200 samples of 0.05 N noise through a 5 ms low-pass: the mean is good to ~0.02 N.
        assert!((ft[k] - truth[k]).norm() < 0.05, "sensor {k}: {:?} vs {:?}", ft[k], truth[k]);
    }
    // The chain statics (5) at the settled shape map the measured sphere forces back onto the
    // torques the servos applied (the PD output at the settled shape).
    let (q_now, _) = w.joint_state();
    let (_, rot) = w.link_pose(0);
    let f_root = [rot.inverse() * truth[0], rot.inverse() * truth[1]];
    let from_forces = model.joint_torques(&q_now, &f_root).unwrap().torque;
    let base_now =
        model.joint_torques(&q_now, &[Vector3::zeros(), Vector3::zeros()]).unwrap().torque;
    // In the horizontal plane the forces are a pure squeeze: equal and opposite, along the line
    // between the spheres, of the commanded size (vertically the spheres and the feet share the
    // robot's weight).
    let u_w = rot * u;
    let normal = [truth[0].dot(&u_w), -truth[1].dot(&u_w)];
    eprintln!(
        "squeeze {normal:?} N (commanded {squeeze}); applied {applied:?} N·m; FT error {:.4} / \
         {:.4} N",
        (ft[0] - truth[0]).norm(),
        (ft[1] - truth[1]).norm()
    );
    for j in 0..3 {
        let statics = from_forces[j] - base_now[j];
        assert!(
            (statics - applied[j]).abs() < 0.01 * applied[j].abs().max(1.0),
            "joint {j}: statics of the measured forces {statics:.4} vs applied {:.4} N·m",
            applied[j]
        );
    }
    let net = truth[0] + truth[1];
    assert!(net.xy().norm() < 0.01 * squeeze, "net horizontal force {net:?}");
    for (k, f) in normal.iter().enumerate() {
        assert!(
            (f - squeeze).abs() < 0.01 * squeeze,
            "sphere {k}: squeeze {f:.4} N vs {squeeze} N"
        );
    }
    assert!(w.contacts().robot_box_force.norm() < 1e-9, "only the spheres touch the box");
}
