//! The grasp from flight's settings and the box end it takes (docs/physics.md §14).

use serde::{Deserialize, Serialize};

use crate::error::{HydrusError, Result};
use crate::params::Params;

/// The most attempts at a grasp [`ApproachParams::max_attempts`] allows.
pub const MAX_ATTEMPTS: u32 = 20;

/// Which end of the box the robot grasps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BoxEnd {
    /// The end on the box's +x axis (the end the paper's mission grasps: it pivots about the
    /// bottom edge of the other end).
    Far,
    /// The end on the box's −x axis.
    Near,
}

impl BoxEnd {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Far => "far",
            Self::Near => "near",
        }
    }

    /// The end of `name` (`far`, `near`).
    pub fn parse(name: &str) -> Result<Self> {
        match name {
            "far" => Ok(Self::Far),
            "near" => Ok(Self::Near),
            other => Err(HydrusError::invalid("end", other, "expected 'far' or 'near'")),
        }
    }
}

/// Settings of the grasp from flight: the approach path and the closing and verification.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ApproachParams {
    /// Gap between each sphere and its box face in the open shape, m.
    pub opening: f64,
    /// Smallest distance any part but the spheres keeps from the box along the path, m.
    pub margin: f64,
    /// Height of the robot's lowest point above the box top while it reshapes and transits, m.
    pub transit_height: f64,
    /// Peak speed of the rise and the transit, m/s.
    pub speed: f64,
    /// Peak speed of the descent, m/s.
    pub descent_speed: f64,
    /// Yaw rate of the reshaping, at most, rad/s.
    pub yaw_rate: f64,
    /// Tilt the path's accelerations may need, at most, rad.
    pub tilt_limit: f64,
    /// Radius of the link beams and arms for the clearance, m.
    pub beam_radius: f64,
    /// How far below the standing height the descent's reference ends, m (the legs press on
    /// the ground; the touch-down is detected before).
    pub push_depth: f64,
    /// The descent begins once the CoG estimate has stayed this close to the landing spot
    /// horizontally, m (at the transit height); below it, a drift beyond `margin` fails the
    /// attempt.
    pub descent_tolerance: f64,
    /// A touch-down this far above the standing height is on something else (the box): the
    /// attempt is repeated, m.
    pub standing_tolerance: f64,
    /// Touch-down: the CoG estimate this far above the descending reference, m ...
    pub touch_error: f64,
    /// ... with a vertical speed below this, m/s ...
    pub touch_speed: f64,
    /// ... for this long, s.
    pub touch_window: f64,
    /// Time the thrust takes to go from hover to `closing_lift` after the touch-down, and from
    /// it to idle once both spheres touch, s.
    pub thrust_ramp: f64,
    /// Fraction of the hover thrust the rotors keep while the joints close (the legs then
    /// slide as the shape changes instead of dragging the closing off the grasp), 1.
    pub closing_lift: f64,
    /// Contact: an FT force magnitude above this, N.
    pub contact_force: f64,
    /// Time the closing takes from the open shape to the closed limit, s.
    pub close_time: f64,
    /// Time the squeeze takes to rise to the plan's value once both spheres touch, s.
    pub squeeze_time: f64,
    /// Time the squeeze must hold for the grasp to verify, s.
    pub verify_time: f64,
    /// Largest relative error of each measured squeeze against the plan's at the verification.
    pub squeeze_tolerance: f64,
    /// Largest drift of either sphere during the verification, m.
    pub slip_limit: f64,
    /// Largest angle by which a measured contact force may leave the friction cone about its
    /// face normal (half-angle atan μ_ee), deg.
    pub normal_limit_deg: f64,
    /// Attempts at closing the grasp before the mission aborts.
    pub max_attempts: u32,
    /// Height above the standing CoG a retry lifts to before it descends again, m.
    pub retry_lift: f64,
    /// The flight controller's x/y PID gains while flying the approach (`[k_p, k_i, k_d]`,
    /// 1/s², 1/s³, 1/s); the mission's own (the contact gains) return at the touch-down.
    pub xy_pid: [f64; 3],
}

impl Default for ApproachParams {
    fn default() -> Self {
        Self {
            opening: 0.04,
            margin: 0.03,
            transit_height: 0.15,
            speed: 0.4,
            descent_speed: 0.15,
            yaw_rate: 0.6,
            tilt_limit: 0.12,
            beam_radius: 0.02,
            push_depth: 0.08,
            descent_tolerance: 0.006,
            standing_tolerance: 0.03,
            touch_error: 0.012,
            touch_speed: 0.03,
            touch_window: 0.15,
            thrust_ramp: 0.4,
            closing_lift: 0.85,
            contact_force: 0.4,
            close_time: 3.0,
            squeeze_time: 0.8,
            verify_time: 1.0,
            squeeze_tolerance: 0.1,
            slip_limit: 0.005,
            normal_limit_deg: 3.0,
            max_attempts: 3,
            retry_lift: 0.12,
            xy_pid: [3.0, 1.0, 3.5],
        }
    }
}

impl Params for ApproachParams {
    const NAME: &'static str = "ApproachParams";

    fn validate(&self) -> Result<()> {
        self.check_ranges()?;
        if !(1..=MAX_ATTEMPTS).contains(&self.max_attempts) {
            return Err(HydrusError::invalid(
                "max_attempts",
                self.max_attempts,
                format!("must be in 1..={MAX_ATTEMPTS}"),
            ));
        }
        Ok(())
    }
}
