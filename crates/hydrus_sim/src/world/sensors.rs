//! Sensors stage: samples each robot's motion capture, IMU, joint encoders and FT sensors (the
//! models of `crate::sensors`) from the world's state after a step.

use rapier3d_f64::prelude::*;

use hydrus_core::control::Wrench;

use super::World;
use crate::sensors::{RATE_RESOLUTION, Truth, encoder};

impl World {
    /// Sensors stage of robot `r`: samples its every sensor from the current state (with the
    /// robot's own noise streams) and refreshes its joints' ground truth (angle, rate).
    pub(super) fn read_sensors(&mut self, r: usize) {
        let t = self.time();
        let step = self.step;
        let view = self.robot(r);
        let base = view.model().params().baselink - 1;
        let (position, orientation) = view.link_pose(base);
        let (velocity, angular_velocity) = view.link_twist(base);
        let n = view.model().n_links();
        let inv = [view.link_pose(0).1.inverse(), view.link_pose(n - 1).1.inverse()];
        let rig = &mut self.robots[r];
        let p = &rig.params;
        let truth = Truth { position, orientation, velocity, angular_velocity };
        let fresh = rig.mocap.update(step, t, &truth, p);
        let mut imu = rig.imu.sample(&truth, rig.model.params().gravity, p);
        let mut ft = [Wrench::default(); 2];
        for k in 0..2 {
            let truth = Wrench {
                force: inv[k] * rig.contacts.ee_force[k],
                torque: inv[k] * rig.contacts.ee_torque[k],
            };
            ft[k] = rig.ft[k].update(&truth, p);
        }
        let s = &mut rig.sensors;
        s.time = t;
        if rig.faults.is_empty() {
            s.mocap = rig.mocap.sample();
            s.mocap_fresh = fresh;
        } else {
            // A sensor fault changes the reading, never the state it reads.
            let delivered = rig.faults.mocap(t, p.dt, fresh, rig.mocap.sample());
            s.mocap_fresh = delivered.is_some();
            if let Some(m) = delivered {
                s.mocap = m;
            }
            for (k, w) in ft.iter_mut().enumerate() {
                *w = rig.faults.ft(t, p.dt, k, *w);
            }
            imu.gyro += rig.faults.gyro_bias(t);
        }
        s.imu = imu;
        s.joint_angle.clear();
        s.joint_rate.clear();
        let rate_resolution = if p.noise { RATE_RESOLUTION } else { 0.0 };
        for (j, &h) in rig.joints.iter().enumerate() {
            let (q, qd) = joint_angle_rate(&self.physics, &rig.links, j, h);
            rig.joint_truth[j] = (q, qd);
            s.joint_angle.push(encoder(q, p.encoder_resolution) + rig.faults.encoder_bias(t, j));
            s.joint_rate.push(encoder(qd, rate_resolution));
        }
        s.ft = ft;
    }
}

/// Angle and rate of joint `i` (handle `j`) between links `i` and `i + 1`.
fn joint_angle_rate(
    world: &PhysicsWorld,
    links: &[RigidBodyHandle],
    i: usize,
    j: ImpulseJointHandle,
) -> (f64, f64) {
    let joint = world.impulse_joints.get(j).expect("joint handles are never removed");
    let b1 = &world.bodies[links[i]];
    let b2 = &world.bodies[links[i + 1]];
    let q = joint.data.as_revolute().expect("revolute").angle(b1.rotation(), b2.rotation());
    let qd = (b2.angvel() - b1.angvel()).dot(*b1.rotation() * Vector::Z);
    (q, qd)
}
