//! Sensor models: motion capture, IMU, joint encoders and the two FT sensors.
//!
//! Every random source draws from its own ChaCha8 stream seeded from `SimParams::seed` and a
//! fixed stream number, so runs are bit-identical for a seed and switching one sensor's noise
//! does not change another's.

use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use hydrus_core::control::{ImuSample, MocapSample, Wrench};

use crate::params::SimParams;

/// A seeded Gaussian noise source.
#[derive(Debug, Clone)]
pub struct Noise {
    rng: ChaCha8Rng,
    enabled: bool,
}

impl Noise {
    /// Stream `stream` of seed `seed`; `enabled = false` returns zeros (and draws nothing).
    pub fn new(seed: u64, stream: u64, enabled: bool) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self { rng, enabled }
    }

    /// One N(0, σ²) draw.
    pub fn scalar(&mut self, sigma: f64) -> f64 {
        if !self.enabled || sigma == 0.0 {
            return 0.0;
        }
        let z: f64 = StandardNormal.sample(&mut self.rng);
        sigma * z
    }

    /// Three independent N(0, σ²) draws.
    pub fn vector(&mut self, sigma: f64) -> Vector3<f64> {
        Vector3::new(self.scalar(sigma), self.scalar(sigma), self.scalar(sigma))
    }
}

/// Ground-truth inputs of the sensor models at one tick.
#[derive(Debug, Clone, Copy)]
pub struct Truth {
    /// Baselink frame origin, world, m.
    pub position: Vector3<f64>,
    /// Baselink orientation.
    pub orientation: UnitQuaternion<f64>,
    /// Baselink origin velocity, world, m/s.
    pub velocity: Vector3<f64>,
    /// Angular velocity, world, rad/s.
    pub angular_velocity: Vector3<f64>,
}

/// Motion capture at a fixed rate with zero-order hold.
#[derive(Debug, Clone)]
pub struct Mocap {
    period_steps: u64,
    noise: Noise,
    sample: MocapSample,
}

impl Mocap {
    /// A motion-capture system for `p`.
    pub fn new(p: &SimParams) -> Self {
        let period_steps = ((1.0 / p.mocap_rate) / p.dt).round().max(1.0) as u64;
        Self { period_steps, noise: Noise::new(p.seed, 1, p.noise), sample: MocapSample::default() }
    }

    /// Samples at step `k` if due; returns whether a new sample arrived.
    pub fn update(&mut self, k: u64, t: f64, truth: &Truth, p: &SimParams) -> bool {
        if !k.is_multiple_of(self.period_steps) {
            return false;
        }
        let rot_noise = UnitQuaternion::from_scaled_axis(self.noise.vector(p.mocap_attitude_noise));
        let orientation = truth.orientation * rot_noise;
        self.sample = MocapSample {
            position: truth.position + self.noise.vector(p.mocap_position_noise),
            orientation,
            velocity: truth.velocity + self.noise.vector(p.mocap_velocity_noise),
            angular_velocity: truth.orientation.inverse() * truth.angular_velocity
                + self.noise.vector(p.mocap_angular_velocity_noise),
            stamp: t,
        };
        true
    }

    /// The held sample.
    pub fn sample(&self) -> MocapSample {
        self.sample
    }
}

/// IMU at every step: gyro and accelerometer (specific force) in the baselink frame.
#[derive(Debug, Clone)]
pub struct Imu {
    noise: Noise,
    last_velocity: Option<Vector3<f64>>,
}

impl Imu {
    /// An IMU for `p`.
    pub fn new(p: &SimParams) -> Self {
        Self { noise: Noise::new(p.seed, 2, p.noise), last_velocity: None }
    }

    /// The sample at this step (acceleration by finite difference of the velocity).
    pub fn sample(&mut self, truth: &Truth, gravity: f64, p: &SimParams) -> ImuSample {
        let accel_w = match self.last_velocity {
            Some(v0) => (truth.velocity - v0) / p.dt,
            None => Vector3::zeros(),
        };
        self.last_velocity = Some(truth.velocity);
        let inv = truth.orientation.inverse();
        ImuSample {
            gyro: inv * truth.angular_velocity + self.noise.vector(p.gyro_noise),
            accel: inv * (accel_w + Vector3::new(0.0, 0.0, gravity))
                + self.noise.vector(p.accel_noise),
        }
    }
}

/// Quantises an angle to the encoder resolution (0: no quantisation).
pub fn encoder(angle: f64, resolution: f64) -> f64 {
    if resolution > 0.0 { (angle / resolution).round() * resolution } else { angle }
}

/// Joint velocity resolution of the servo's rate register (0.229 rpm), rad/s.
pub const RATE_RESOLUTION: f64 = 0.229 * std::f64::consts::TAU / 60.0;

/// An FT sensor: additive noise then a first-order low-pass.
#[derive(Debug, Clone)]
pub struct ForceTorque {
    noise: Noise,
    state: Option<Wrench>,
    /// Low-pass blend factor per step (from `dt` and the time constant).
    alpha: f64,
}

impl ForceTorque {
    /// FT sensor number `index` (0 head, 1 tail).
    pub fn new(p: &SimParams, index: u64) -> Self {
        let alpha =
            if p.ft_time_constant > 0.0 { 1.0 - (-p.dt / p.ft_time_constant).exp() } else { 1.0 };
        Self { noise: Noise::new(p.seed, 3 + index, p.noise), state: None, alpha }
    }

    /// Filters the true contact wrench (sensor frame) and returns the reading (`p` must be the
    /// parameters the sensor was made with).
    pub fn update(&mut self, truth: &Wrench, p: &SimParams) -> Wrench {
        let raw = Wrench {
            force: truth.force + self.noise.vector(p.ft_force_noise),
            torque: truth.torque + self.noise.vector(p.ft_torque_noise),
        };
        let alpha = self.alpha;
        let y = match self.state {
            None => raw,
            Some(s) => Wrench {
                force: s.force + (raw.force - s.force) * alpha,
                torque: s.torque + (raw.torque - s.torque) * alpha,
            },
        };
        self.state = Some(y);
        y
    }
}
