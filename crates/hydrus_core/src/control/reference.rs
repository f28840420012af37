//! Time-indexed references for the flight controller: set points and the planned contact
//! wrench, as keyframes.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use smallvec::SmallVec;

use crate::error::{HydrusError, Result};

/// The smooth step `3x² − 2x³` of `x` clamped to [0, 1] (zero slope at both ends): the profile
/// of the mission's ramps and the approach path's segments.
pub fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// One keyframe. Position, yaw and joint targets interpolate linearly between keyframes; the
/// planned end-effector forces hold their value from one keyframe to the next (a contact appears
/// or disappears at an instant).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Keyframe {
    /// Time, s.
    pub time: f64,
    /// CoG position target, world, m.
    pub position: [f64; 3],
    /// Yaw target of the CoG frame, rad.
    pub yaw: f64,
    /// Joint angle targets, rad (n − 1).
    pub joints: Vec<f64>,
    /// Planned external forces on the head and tail end effectors, world, N (for the
    /// contact-wrench compensation; zero when there is no contact).
    #[serde(default)]
    pub ee_force: [[f64; 3]; 2],
    /// Commanded squeeze of each end effector on a held object, N (joint impedance; held
    /// from this keyframe to the next).
    #[serde(default)]
    pub squeeze: f64,
}

/// A validated sequence of keyframes with increasing times.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Reference {
    keys: Vec<Keyframe>,
}

/// Joint angles of a set point, rad: held inline (a set point is made and copied every control
/// tick without touching the heap) for up to 8 joints, on the heap beyond.
pub type Joints = SmallVec<[f64; 8]>;

/// The reference at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Setpoint {
    /// CoG position target, world, m.
    pub position: Vector3<f64>,
    /// CoG velocity target (the slope between keyframes), world, m/s.
    pub velocity: Vector3<f64>,
    /// Yaw target, rad.
    pub yaw: f64,
    /// Joint targets, rad.
    pub joints: Joints,
    /// Planned end-effector forces, world, N.
    pub ee_force: [Vector3<f64>; 2],
    /// Commanded squeeze per end effector, N.
    pub squeeze: f64,
}

impl Reference {
    /// Validates times (strictly increasing, finite), values (finite) and joint counts (n − 1).
    pub fn new(keys: Vec<Keyframe>, n_joints: usize) -> Result<Self> {
        if keys.is_empty() {
            return Err(HydrusError::invalid("reference", "[]", "needs at least one keyframe"));
        }
        for (i, k) in keys.iter().enumerate() {
            let f = |name: &str| format!("reference[{i}].{name}");
            if !k.time.is_finite() || (i > 0 && k.time <= keys[i - 1].time) {
                return Err(HydrusError::invalid(
                    f("time"),
                    k.time,
                    "times must be finite and strictly increasing",
                ));
            }
            if k.joints.len() != n_joints {
                return Err(HydrusError::invalid(
                    f("joints"),
                    format!("{} values", k.joints.len()),
                    format!("expected {n_joints}"),
                ));
            }
            let values = k
                .position
                .iter()
                .chain(std::iter::once(&k.yaw))
                .chain(&k.joints)
                .chain(k.ee_force.iter().flatten());
            if let Some(v) = values.into_iter().find(|v| !v.is_finite()) {
                return Err(HydrusError::invalid(f("values"), v, "must be finite"));
            }
        }
        Ok(Self { keys })
    }

    /// A constant reference.
    pub fn hold(position: [f64; 3], yaw: f64, joints: Vec<f64>) -> Self {
        Self {
            keys: vec![Keyframe {
                time: 0.0,
                position,
                yaw,
                joints,
                ee_force: [[0.0; 3]; 2],
                squeeze: 0.0,
            }],
        }
    }

    /// The keyframes.
    pub fn keys(&self) -> &[Keyframe] {
        &self.keys
    }

    /// The set point at time `t` (clamped to the first and last keyframes).
    pub fn at(&self, t: f64) -> Setpoint {
        let keys = &self.keys;
        let i = keys.partition_point(|k| k.time <= t);
        let held = &keys[i.saturating_sub(1)];
        let ee_force = [Vector3::from(held.ee_force[0]), Vector3::from(held.ee_force[1])];
        if i == 0 || i == keys.len() {
            let k = if i == 0 { &keys[0] } else { held };
            // Before the first keyframe `held` is the first one, after the last the last one.
            return Setpoint {
                position: Vector3::from(k.position),
                velocity: Vector3::zeros(),
                yaw: k.yaw,
                joints: Joints::from_slice(&k.joints),
                ee_force,
                squeeze: held.squeeze,
            };
        }
        let (a, b) = (&keys[i - 1], &keys[i]);
        let span = b.time - a.time;
        let s = (t - a.time) / span;
        let pa = Vector3::from(a.position);
        let pb = Vector3::from(b.position);
        Setpoint {
            position: pa + (pb - pa) * s,
            velocity: (pb - pa) / span,
            yaw: a.yaw + (b.yaw - a.yaw) * s,
            joints: a.joints.iter().zip(&b.joints).map(|(x, y)| x + (y - x) * s).collect(),
            ee_force,
            squeeze: held.squeeze,
        }
    }
}
