//! The tumble planner's settings and their ranges.

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::params::Params;

/// Settings of [`plan_tumble`](super::plan_tumble) (docs/physics.md §16).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TumbleParams {
    /// Largest tilt of the robot's thrust from vertical the plan may ask for, deg: a multirotor
    /// whose rotors all point along its body z pushes sideways only by tilting (the mission
    /// aborts at `abort_tilt_deg`, 30° by default).
    pub tilt_limit_deg: f64,
    /// Total rotor thrust the plan keeps in reserve below `n · thrust_max`, N.
    pub thrust_margin: f64,
    /// Each rotor's reserve inside `[thrust_min, thrust_max]` at every step of the plan, N.
    pub rotor_margin: f64,
    /// Clearance the robot's parts (beams, guards, feet) keep from the box and its feet from the
    /// ground while it lowers the box, m: the grasp opens at the last angle that keeps it.
    pub release_margin: f64,
    /// Largest angular speed of a released box at touch-down the plan accepts, rad/s (the free
    /// fall about the pivot edge from the release angle).
    pub max_drop_rate: f64,
    /// Step of the clearance samples over the lowering, deg.
    pub clearance_step_deg: f64,
    /// Factor on the plan's W_δ over the over phase (1: the up phase's). The lowering's gravity
    /// moment grows along a lever arm that points up and back, so the δ term's lag drags the
    /// force sideways, towards the ground cone's edge: with W_δ = 10 I the ground force of the
    /// paper box reaches 0.41 of its normal at 161° (the cone is 0.5), with 0.1 of it 0.08.
    pub over_smoothing: f64,
    /// How long the mission holds the box standing on its end face at 90° while the planned
    /// force changes from the hold-back on e₀ to the push on e₁, s. The robot pushes sideways
    /// by tilting, and its attitude follows a change of force about 0.5 s late: over 1 s the
    /// 2.1 N step of the paper box left the force up to 1 N behind its plan; over 3 s a box
    /// that lands on its face and rebounds still went beyond 1 N at 1.4 kg in 1 of 12 seeds,
    /// over 5 s in none of 24 (measured in docs/physics.md §16).
    pub switch_time: f64,
    /// How far short of 90° the seat begins, deg: θ_cmd holds at 90°, the polar admittance's
    /// tangential spring is off (the plan's set point at 90° lies a centimetre or so off the
    /// face, and the spring would press the box by that) and the planned force leads e₀'s
    /// hold-back towards e₁'s by `seat_lead` of the step, so the box settles onto its end face
    /// at the admittance's speed (`seat_lead` × the step / D) instead of the pivot's.
    pub seat_from_deg: f64,
    /// Fraction of the step from e₀'s branch to e₁'s at 90° by which the seat's force leads the
    /// hold-back.
    pub seat_lead: f64,
    /// Over how long the seat's lead comes in and the tangential spring goes out, s: stopped at
    /// once, the robot's momentum along the arc (7 cm/s in the pivot) pressed the box by 1 N.
    pub seat_ramp_time: f64,
    /// The box stands on its end face (the switch's dwell begins) once θ̂ is within this of 90°,
    /// deg. 0 by default: in a first tumble θ̂ reads about 0.1° high, and at 0.1° the blend
    /// began with the box still 0.15° short of its face.
    pub seat_tolerance_deg: f64,
    /// Or once θ̂'s mean over `seat_stall_time` differs from its mean over the time before by
    /// at most this, deg: the lead turns a leaning box at about 0.3°/s, so a θ̂ that stands
    /// still stands on the face (a θ̂ biased by a pivot edge believed off may never come within
    /// `seat_tolerance_deg`: after a grasp from flight 0.5–0.95° short before the seat's
    /// re-anchoring took the bias out; the test stays for an arc fit too poor to use).
    pub seat_stall_deg: f64,
    /// The averaging time of the stall test, s.
    pub seat_stall_time: f64,
    /// The stall test counts only within this of 90°, deg: where the seat begins the robot
    /// stops the pivot's motion, and the box may stand still leaning for a few seconds
    /// (measured at 88.4–88.5°, 1.4 kg) before the lead moves it.
    pub seat_stall_from_deg: f64,
    /// Rate of θ_cmd past the switch (the push and the lowering), deg/s (the pivot's
    /// `pivot_rate_deg` before it).
    pub over_rate_deg: f64,
    /// Half-width of the band about 90° over which the grasp takes `lift_share` of the box's
    /// weight, deg (0: off, the default). At 90° the box's support changes edge and the grasp
    /// force steps by `H / (L − d) · (m g − f_z)` in x (2.1 N for the paper box); carrying
    /// `lift_share` of the weight there shrinks the step to that fraction of the rest (0.84 N at
    /// 0.6), at the cost of thrust near the rotors' limits (measured in docs/physics.md §16).
    pub lift_band_deg: f64,
    /// Fraction of the box's weight the grasp carries at 90° within `lift_band_deg`.
    pub lift_share: f64,
    /// Least squeeze per end effector, N: where the planned force passes near zero (the CoG
    /// over an edge) the plan's `|f_R| / (2 μ_ee) · safety` would leave the box to the
    /// friction of a light touch (the paper box slipped out of a 1 N squeeze at 110°).
    pub min_squeeze: f64,
}

impl Default for TumbleParams {
    fn default() -> Self {
        Self {
            tilt_limit_deg: 20.0,
            thrust_margin: 4.0,
            rotor_margin: 0.5,
            release_margin: 0.02,
            max_drop_rate: 4.0,
            clearance_step_deg: 0.25,
            over_smoothing: 0.1,
            switch_time: 5.0,
            seat_from_deg: 5.0,
            seat_lead: 0.1,
            seat_ramp_time: 1.0,
            seat_tolerance_deg: 0.0,
            seat_stall_deg: 0.1,
            seat_stall_time: 1.0,
            seat_stall_from_deg: 1.5,
            over_rate_deg: 5.0,
            min_squeeze: 3.0,
            lift_band_deg: 0.0,
            lift_share: 0.5,
        }
    }
}

impl Params for TumbleParams {
    const NAME: &'static str = "TumbleParams";

    fn validate(&self) -> Result<()> {
        self.check_ranges()
    }
}
