//! Sensors stage: samples motion capture, IMU, joint encoders and the FT sensors (the models
//! of `crate::sensors`) from the world's state after a step.

use rapier3d_f64::prelude::*;

use hydrus_core::control::{Sensors, Wrench};

use super::SimWorld;
use crate::sensors::{RATE_RESOLUTION, Truth, encoder};

impl SimWorld {
    /// Sensors stage: samples every sensor from the current state and refreshes the joints'
    /// ground truth (angle, rate).
    pub(super) fn read_sensors(&mut self) {
        let p = &self.params;
        let base = self.model.params().baselink - 1;
        let (position, orientation) = self.link_pose(base);
        let (velocity, angular_velocity) = self.link_twist(base);
        let truth = Truth { position, orientation, velocity, angular_velocity };
        let t = self.time();
        let fresh = self.mocap.update(self.step, t, &truth, p);
        let imu = self.imu.sample(&truth, self.model.params().gravity, p);
        let n = self.links.len();
        let mut ft = [Wrench::default(); 2];
        for k in 0..2 {
            let link = if k == 0 { 0 } else { n - 1 };
            let inv = self.link_pose(link).1.inverse();
            let truth = Wrench {
                force: inv * self.contacts.ee_force[k],
                torque: inv * self.contacts.ee_torque[k],
            };
            ft[k] = self.ft[k].update(&truth, p);
        }
        let s = &mut self.sensors;
        s.time = t;
        s.mocap = self.mocap.sample();
        s.mocap_fresh = fresh;
        s.imu = imu;
        s.joint_angle.clear();
        s.joint_rate.clear();
        let rate_resolution = if p.noise { RATE_RESOLUTION } else { 0.0 };
        for (j, &h) in self.joints.iter().enumerate() {
            let (q, qd) = joint_angle_rate(&self.world, &self.links, j, h);
            self.joint_truth[j] = (q, qd);
            s.joint_angle.push(encoder(q, p.encoder_resolution));
            s.joint_rate.push(encoder(qd, rate_resolution));
        }
        s.ft = ft;
    }

    /// Sensor readings after the last step.
    pub fn sensors(&self) -> &Sensors {
        &self.sensors
    }
}

/// Angle and rate of joint `i` (handle `j`) between links `i` and `i + 1`.
pub(super) fn joint_angle_rate(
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
