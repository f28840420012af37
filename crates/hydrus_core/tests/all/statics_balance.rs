//! Joint statics with end-effector forces: the quasi-static balance assumed by
//! `RobotModel::joint_torques` is exact, so summing the loads beyond a joint (distal) or before
//! it (proximal) gives the same torque, and the hover thrust balances the whole wrench.

use approx::assert_abs_diff_eq;
use hydrus_core::model::rot_z;
use hydrus_core::{RobotModel, RobotParams};
use nalgebra::Vector3;

fn moment_z(r: &Vector3<f64>, o: &Vector3<f64>, f: &Vector3<f64>) -> f64 {
    let d = r - o;
    d.x * f.y - d.y * f.x
}

#[test]
fn distal_and_proximal_sums_agree_for_unbalanced_forces() {
    let model = RobotModel::new(RobotParams::default()).unwrap();
    let g = model.params().gravity;
    let cases = [
        ([1.2, 1.3, 1.2], [Vector3::new(-2.0, -10.0, -3.0), Vector3::new(-2.5, 11.0, -2.0)]),
        ([0.9, 1.5, 0.7], [Vector3::new(1.0, 4.0, 0.5), Vector3::new(-3.0, -6.0, -4.0)]),
        ([1.5, 1.5, 1.5], [Vector3::new(0.0, 0.0, -5.0), Vector3::new(0.0, 0.0, -5.0)]),
    ];
    for (q, forces) in cases {
        let s = model.joint_torques(&q, &forces).unwrap();
        let c = model.at(&q, Vector3::zeros(), Vector3::zeros()).unwrap();
        let pos = c.ee_positions.unwrap();
        let total: f64 = s.hover_thrust.iter().sum();
        // Vertical balance and the tilt force carrying the in-plane net force.
        assert_abs_diff_eq!(total + forces[0].z + forces[1].z, c.total_mass * g, epsilon = 1e-9);
        let f_xy = Vector3::new(forces[0].x + forces[1].x, forces[0].y + forces[1].y, 0.0);
        assert_abs_diff_eq!((s.tilt_force + f_xy).norm(), 0.0, epsilon = 1e-12);
        let tilt: Vec<Vector3<f64>> =
            s.hover_thrust.iter().map(|f| s.tilt_force * (f / total)).collect();
        for j in 0..3 {
            let o = c.link_origins[j + 1];
            let mut proximal = moment_z(&pos[0], &o, &forces[0]);
            for i in 0..=j {
                proximal += model.rotor_drag(i) * s.hover_thrust[i]
                    + moment_z(&c.rotor_positions_root[i], &o, &tilt[i]);
            }
            // Proximal loads are balanced by the servo torque acting on the proximal side.
            assert_abs_diff_eq!(s.torque[j], proximal, epsilon = 1e-9);
        }
        // The moments of all vertical forces about the CoG vanish (roll/pitch balance).
        let rc = rot_z(c.cog_yaw);
        let mut m = Vector3::zeros();
        for (i, f) in s.hover_thrust.iter().enumerate() {
            m += (c.rotor_positions_root[i] - c.cog).cross(&Vector3::new(0.0, 0.0, *f));
        }
        for k in 0..2 {
            m += (pos[k] - c.cog).cross(&forces[k]);
        }
        let m_c = rc.transpose() * m;
        assert_abs_diff_eq!(m_c.x, 0.0, epsilon = 1e-9);
        assert_abs_diff_eq!(m_c.y, 0.0, epsilon = 1e-9);
    }
}
