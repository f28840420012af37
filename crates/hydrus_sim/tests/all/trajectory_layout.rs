//! Every recorded column holds what its name says (with and without a box).

use crate::common::*;
use hydrus_core::RobotParams;
use hydrus_sim::{OpenLoop, SimParams, run};

#[test]
fn columns_match_the_world_accessors() {
    let p = SimParams { noise: false, ..SimParams::default() };
    let robot = RobotParams::default();
    let q = [1.5, 1.4, 1.5];
    for with_box in [false, true] {
        let mut w = if with_box { grasp_scene(&p).0 } else { in_air(&robot, &q, 3.0, &p) };
        let (q0, _) = w.joint_state();
        let thrust = vec![4.0, 5.0, 6.0, 7.0];
        let cmd: Vec<f64> = thrust.iter().copied().cycle().take(4 * 20).collect();
        let target: Vec<f64> = q0.iter().copied().cycle().take(3 * 20).collect();
        let mut ctl = OpenLoop::new(&cmd, &target, 4).unwrap();
        let t = run(&mut w, &mut ctl, 20, 1).unwrap();
        let last = |name: &str| {
            let c = t.column(name).unwrap_or_else(|| panic!("missing {name}"));
            let width: usize = c.shape.iter().product::<usize>().max(1);
            c.data[c.data.len() - width..].to_vec()
        };
        assert_eq!(last("time"), vec![w.time()]);
        assert_eq!(last("thrust_cmd"), thrust);
        assert_eq!(last("thrust"), w.rotor_thrust().0.to_vec());
        assert_eq!(last("ground_effect"), w.rotor_thrust().1.to_vec());
        assert_eq!(last("joint_angle"), w.joint_state().0);
        assert_eq!(last("joint_torque"), w.rig().last_command().1.to_vec());
        let (pos, rot) = w.link_pose(2);
        assert_eq!(last("link_position")[6..9], [pos.x, pos.y, pos.z]);
        assert_eq!(last("link_quaternion")[8..12], [rot.i, rot.j, rot.k, rot.w]);
        let s = w.sensors();
        assert_eq!(last("imu_gyro"), s.imu.gyro.as_slice().to_vec());
        assert_eq!(last("imu_accel"), s.imu.accel.as_slice().to_vec());
        assert_eq!(last("encoder"), s.joint_angle);
        assert_eq!(last("ft_tail")[..3], *s.ft[1].force.as_slice());
        let c = w.contacts();
        assert_eq!(last("ee_force")[3..], *c.ee_force[1].as_slice());
        assert_eq!(t.column("box_angle").is_some(), with_box);
        if with_box {
            assert_eq!(last("box_angle"), vec![w.box_angle().unwrap()]);
            assert_eq!(last("ground_force"), c.ground_force.as_slice().to_vec());
            assert_eq!(last("downwash_force"), w.downwash().0.as_slice().to_vec());
        }
    }
}
