//! Simulation parameters: time step, contact model, actuators, aerodynamics, sensors, noise.

use serde::{Deserialize, Serialize};

use hydrus_core::error::{HydrusError, Result};
use hydrus_core::params::Params;

/// Everything about the simulated world that is not the robot or the box.
///
/// Defaults: 1 kHz physics, the lab's simulated sensor noise (docs/physics.md §7), a
/// 20 ms rotor lag, downwash and ground effect on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimParams {
    /// Physics time step, s.
    pub dt: f64,
    /// Seed of every random source (sensor noise); the same seed gives bit-identical runs.
    pub seed: u64,
    /// Rapier solver iterations (substeps) per step. One is the default: on the pivot scene a
    /// second substep costs 18 % more time per step and changes no physics check; it brings the
    /// largest joint-anchor separation of the impulse-jointed chain from 21 µm to 7 µm.
    pub solver_iterations: usize,
    /// Natural frequency of the contact softness, Hz (stiffer than rapier's 30 Hz default so
    /// the grasp penetrates ~0.1 mm at 20 N).
    pub contact_frequency: f64,
    /// Damping ratio of the contact softness.
    pub contact_damping_ratio: f64,
    /// Friction of robot parts other than the spheres (legs, links, guards).
    pub robot_friction: f64,
    /// First-order rotor thrust time constant, s.
    pub rotor_time_constant: f64,
    /// Joint servo position gain of the built-in PD, N·m/rad.
    pub servo_kp: f64,
    /// Joint servo damping of the built-in PD, N·m·s/rad.
    pub servo_kd: f64,
    /// Scale of the rotor downwash on the box (0 disables it; 1 is the documented jet model).
    pub downwash_gain: f64,
    /// Spreading rate of the rotor jet's Gaussian width, m/m (round turbulent jet ≈ 0.1).
    pub jet_spread: f64,
    /// Drag coefficient of the box faces in the jet.
    pub box_drag_coefficient: f64,
    /// Air density, kg/m³.
    pub air_density: f64,
    /// Rate at which the downwash load is re-evaluated (held in between), Hz.
    pub aero_rate: f64,
    /// Cheeseman–Bennett ground effect on the rotor thrust.
    pub ground_effect: bool,
    /// Heights below `ground_effect_min_height · rotor_radius` are clipped (model validity).
    pub ground_effect_min_height: f64,
    /// Sensor noise on/off (false: ideal, noise-free sensors; the filters still run).
    pub noise: bool,
    /// Motion-capture rate, Hz.
    pub mocap_rate: f64,
    /// Motion-capture position noise σ, m.
    pub mocap_position_noise: f64,
    /// Motion-capture attitude noise σ, rad.
    pub mocap_attitude_noise: f64,
    /// Motion-capture velocity noise σ, m/s.
    pub mocap_velocity_noise: f64,
    /// Motion-capture angular-velocity noise σ, rad/s.
    pub mocap_angular_velocity_noise: f64,
    /// Gyro noise σ, rad/s.
    pub gyro_noise: f64,
    /// Accelerometer noise σ, m/s².
    pub accel_noise: f64,
    /// Joint encoder resolution, rad per count (Dynamixel: 2π/8192).
    pub encoder_resolution: f64,
    /// FT sensor force noise σ, N.
    pub ft_force_noise: f64,
    /// FT sensor torque noise σ, N·m.
    pub ft_torque_noise: f64,
    /// FT sensor first-order low-pass time constant, s (0: no filter).
    pub ft_time_constant: f64,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            dt: 0.001,
            seed: 0,
            solver_iterations: 1,
            contact_frequency: 200.0,
            contact_damping_ratio: 1.0,
            robot_friction: 0.5,
            rotor_time_constant: 0.02,
            servo_kp: 40.0,
            servo_kd: 5.0,
            downwash_gain: 1.0,
            jet_spread: 0.1,
            box_drag_coefficient: 1.05,
            air_density: 1.225,
            aero_rate: 200.0,
            ground_effect: true,
            ground_effect_min_height: 0.5,
            noise: true,
            mocap_rate: 100.0,
            mocap_position_noise: 0.001,
            mocap_attitude_noise: 0.001,
            mocap_velocity_noise: 0.005,
            mocap_angular_velocity_noise: 0.005,
            gyro_noise: 2e-4,
            accel_noise: 1.7e-2,
            encoder_resolution: std::f64::consts::TAU / 8192.0,
            ft_force_noise: 0.05,
            ft_torque_noise: 0.002,
            ft_time_constant: 0.005,
        }
    }
}

impl Params for SimParams {
    const NAME: &'static str = "SimParams";

    /// The ranges (each field's bounds, hence finite and of the right sign), then the solver
    /// iterations, which the ranges cannot hold (an integer).
    fn validate(&self) -> Result<()> {
        self.check_ranges()?;
        if self.solver_iterations == 0 || self.solver_iterations > 64 {
            return Err(HydrusError::invalid(
                "solver_iterations",
                self.solver_iterations,
                "must be in 1..=64",
            ));
        }
        Ok(())
    }
}
