//! The mission's parameters: phase timing, the admittance and impedance gains, the abort limits
//! and the online estimation's settings, with their ranges.

use serde::{Deserialize, Serialize};

use crate::control::interaction::{AdmittanceFrame, AdmittanceParams, ImpedanceParams};
use crate::control::pivot_estimator::PivotEstimatorParams;
use crate::error::{HydrusError, Result};
use crate::params::Params;

/// Mission parameters (angles in degrees where the name says so).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MissionParams {
    /// Time on the ground building the squeeze with the rotors idle, s.
    pub ground_time: f64,
    /// Box angle reached by the take-off, degrees.
    pub takeoff_angle_deg: f64,
    /// Take-off duration, s.
    pub takeoff_time: f64,
    /// Minimum hover time before pivoting, s.
    pub hover_time: f64,
    /// Contact-force change below which the hover counts as settled (over 0.5 s), N.
    pub settle_force: f64,
    /// Rate of the commanded box angle during the pivot, degrees/s.
    pub pivot_rate_deg: f64,
    /// Largest lead of the commanded over the estimated box angle, degrees.
    pub lookahead_deg: f64,
    /// Estimated box angle at which the box is released, degrees.
    pub end_angle_deg: f64,
    /// Time to open the grip, s.
    pub release_time: f64,
    /// Increase of the sphere separation when opening the grip, m.
    pub release_opening: f64,
    /// Retreat displacement after the release, world, m.
    pub retreat: [f64; 3],
    /// Retreat duration, s.
    pub retreat_time: f64,
    /// Hover time after the retreat before the mission is done, s.
    pub final_hover_time: f64,
    /// Timeout of each phase, s (abort when exceeded).
    pub phase_timeout: f64,
    /// Abort above this tilt, degrees.
    pub abort_tilt_deg: f64,
    /// Grasp counts as lost when an FT force falls below this fraction of the commanded squeeze…
    pub grasp_lost_fraction: f64,
    /// …for this long, s.
    pub grasp_lost_time: f64,
    /// Abort when a rotor stays at its thrust limit this long, s.
    pub saturation_time: f64,
    /// Use the admittance during the pivot (off: position control only; the paper's ablation).
    pub admittance: bool,
    /// Keep the admittance on during take-off and hover too. The paper takes off open-loop;
    /// in simulation the position loop then drags the box along the ground (the pivot edge slid
    /// 0.5 m in a run without it), so by default the robot is compliant from the take-off.
    pub compliant_takeoff: bool,
    /// Admittance gains during the pivot.
    pub admittance_params: AdmittanceParams,
    /// Joint-impedance stiffness and damping (diagonal), N·m/rad and N·m·s/rad.
    pub impedance_gains: [f64; 2],
    /// The flight controller's integrators start once the CoG is this far above its height on
    /// the ground, m: after lift-off, so they do not wind up against the ground.
    pub integration_margin: f64,
    /// The frame the admittance runs in: `world_xz` (the paper's x and z, gains
    /// `admittance_params.stiffness`/`damping`) or `pivot_polar` (radial and tangential about
    /// the pivot, gains `polar_stiffness`/`polar_damping`).
    pub admittance_frame: AdmittanceFrame,
    /// Spring K of the polar admittance (radial, tangential), N/m.
    pub polar_stiffness: [f64; 2],
    /// Damping D of the polar admittance (radial, tangential), N·s/m.
    pub polar_damping: [f64; 2],
    /// Estimate the pivot and the box's moment online and re-plan on the estimate.
    pub estimation: bool,
    /// Settings of the pivot estimator.
    pub estimator: PivotEstimatorParams,
    /// Re-plan when the estimated pivot edge or grasp radius has moved this far from the
    /// geometry of the current plan, m.
    pub replan_distance: f64,
    /// Re-plan when the estimated gravity moment differs from the current plan's by this
    /// fraction, 1.
    pub replan_moment_fraction: f64,
    /// Hold the grasp stiffly across the pivot plane once a lateral load on it is found (the
    /// lateral hold, docs/physics.md §15); off: the planar mission's gains throughout.
    pub lateral_hold: bool,
    /// A rotor lost (or a robot that cannot hold its altitude) with the box standing at θ̂ of
    /// at least this lets go of the box at once and lands alone, deg: the run back would take
    /// longer than the robot can carry it (docs/physics.md §15); 90 never lets go.
    pub shed_angle_deg: f64,
}

impl Default for MissionParams {
    fn default() -> Self {
        Self {
            ground_time: 0.5,
            takeoff_angle_deg: 8.0,
            takeoff_time: 3.0,
            hover_time: 1.5,
            settle_force: 1.5,
            pivot_rate_deg: 5.0,
            lookahead_deg: 4.0,
            end_angle_deg: 89.0,
            release_time: 1.5,
            release_opening: 0.08,
            retreat: [0.5, 0.0, 0.3],
            retreat_time: 3.0,
            final_hover_time: 1.0,
            phase_timeout: 40.0,
            abort_tilt_deg: 30.0,
            grasp_lost_fraction: 0.3,
            grasp_lost_time: 0.2,
            saturation_time: 0.5,
            admittance: true,
            compliant_takeoff: true,
            // The planned wrench is already cancelled by the contact-wrench compensation; a
            // measured-force feed-forward would also "cancel" the planned force before the
            // contact carries it (at take-off) and tilt the robot through the lever arm.
            // Softer springs than the position loop and joint impedance put together leave the
            // admittance room to settle the radial (internal) force: with K = (40, 60) N/m
            // the 7–9 mm offset between the CoG estimate and the planned path cost 0.9 N of
            // force error at the start and the end of the pivot, with (20, 30) N/m 0.6 N.
            admittance_params: AdmittanceParams {
                axes: [true, true],
                stiffness: [20.0, 30.0],
                damping: [15.0, 20.0],
                force_feedforward: false,
                force_deadband: 0.2,
                ..AdmittanceParams::default()
            },
            impedance_gains: [20.0, 3.0],
            integration_margin: 0.03,
            // Measured over the robustness cases (docs/physics.md §8.7): with the estimation
            // the paper's x–z admittance tracks within 0.65 N in every case but the push, the
            // polar frame reaches 0.8 N with an exact model. The estimation is what matters.
            admittance_frame: AdmittanceFrame::WorldXz,
            polar_stiffness: [0.0, 30.0],
            polar_damping: [15.0, 20.0],
            estimation: true,
            estimator: PivotEstimatorParams::default(),
            replan_distance: 0.003,
            replan_moment_fraction: 0.03,
            lateral_hold: true,
            shed_angle_deg: 50.0,
        }
    }
}

impl MissionParams {
    /// Impedance parameters for `n_joints`.
    pub fn impedance(&self, n_joints: usize) -> ImpedanceParams {
        ImpedanceParams::diagonal(n_joints, self.impedance_gains[0], self.impedance_gains[1])
    }

    /// The admittance the interaction controller runs: `admittance_params` in the frame
    /// `admittance_frame`, with the polar gains in the polar frame.
    pub fn interaction_admittance(&self) -> AdmittanceParams {
        match self.admittance_frame {
            AdmittanceFrame::WorldXz => self.admittance_params.clone(),
            AdmittanceFrame::PivotPolar => AdmittanceParams {
                frame: AdmittanceFrame::PivotPolar,
                stiffness: self.polar_stiffness,
                damping: self.polar_damping,
                ..self.admittance_params.clone()
            },
        }
    }
}

impl Params for MissionParams {
    const NAME: &'static str = "MissionParams";

    /// The ranges (each field's bounds, hence finite and of the right sign), the estimator's,
    /// then what spans two fields: the end angle above the take-off angle.
    fn validate(&self) -> Result<()> {
        self.check_ranges()?;
        self.estimator.validate()?;
        if !(self.end_angle_deg > self.takeoff_angle_deg && self.end_angle_deg <= 90.0) {
            return Err(HydrusError::invalid(
                "end_angle_deg",
                self.end_angle_deg,
                "must be in (takeoff_angle_deg, 90]",
            ));
        }
        Ok(())
    }
}
