//! The abort monitor: the conditions under which the mission gives up (the tilt, a robot that
//! cannot hold its altitude, a rotor held at its limit, a lost grasp, a phase that takes too
//! long), checked in that order at every update of the phases that carry the box.

use super::params::MissionParams;
use super::phases::Phase;

/// Why the mission aborted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AbortReason {
    /// An FT sensor lost its contact force.
    GraspLost = 1,
    /// Tilt above the limit.
    Tilt = 2,
    /// A rotor stayed saturated.
    ThrustSaturation = 3,
    /// A phase took too long.
    Timeout = 4,
    /// The grasp from flight closed to its limit without both spheres touching the box.
    NoContact = 5,
    /// The grasp from flight did not verify in its attempts.
    GraspNotVerified = 6,
    /// A rotor at its limit while the robot sank below its set point: it cannot hold its
    /// altitude (the mission lands, [`super::Phase::EmergencyLanding`]).
    Sinking = 7,
    /// The fault monitor found a rotor that gives (next to) nothing.
    RotorLost = 8,
}

impl AbortReason {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::GraspLost => "grasp lost",
            Self::Tilt => "tilt too large",
            Self::ThrustSaturation => "thrust saturating",
            Self::Timeout => "phase timeout",
            Self::NoContact => "no contact",
            Self::GraspNotVerified => "grasp not verified",
            Self::Sinking => "cannot hold altitude",
            Self::RotorLost => "rotor lost",
        }
    }
}

/// A thrust command within this of `thrust_max` counts as saturated, N.
const SATURATION_TOLERANCE: f64 = 1e-9;

/// What the monitor reads at one update.
pub(super) struct AbortInputs<'a> {
    /// Time, s.
    pub(super) t: f64,
    /// The phase the update is in.
    pub(super) phase: Phase,
    /// Time the phase began, s.
    pub(super) phase_start: f64,
    /// The estimated tilt (roll and pitch combined), deg.
    pub(super) tilt_deg: f64,
    /// This tick's thrust commands, N.
    pub(super) thrust: &'a [f64],
    /// The rotors' upper thrust limit, N.
    pub(super) thrust_max: f64,
    /// The FT sensors' force magnitudes, N.
    pub(super) ft_force: [f64; 2],
    /// The plan's squeeze per end effector at θ̂, N.
    pub(super) squeeze: f64,
    /// How far the CoG estimate is below the set point, m (negative above it).
    pub(super) sink: f64,
    /// The CoG estimate's vertical velocity, m/s (up positive).
    pub(super) climb: f64,
}

/// The CoG this far below its set point with a rotor at its limit and sinking…, m.
pub const SINK_DEPTH: f64 = 0.1;
/// …faster than this, m/s…
pub const SINK_SPEED: f64 = 0.05;
/// …for this long is a robot that cannot hold its altitude, s.
pub const SINK_TIME: f64 = 0.5;

/// How long each condition has held.
#[derive(Debug, Clone, Default)]
pub(super) struct AbortMonitor {
    /// Since when each FT sensor has read less than its share of the squeeze, s.
    lost_since: [Option<f64>; 2],
    /// Since when a rotor has been at its limit, s.
    saturated_since: Option<f64>,
    /// Since when the robot has sunk at its limit, s.
    sinking_since: Option<f64>,
}

impl AbortMonitor {
    /// Whether the robot cannot hold its altitude: a rotor at its limit in the air while the
    /// CoG estimate has stayed more than [`SINK_DEPTH`] below its set point, sinking faster
    /// than [`SINK_SPEED`], for [`SINK_TIME`].
    pub(super) fn sinking(&mut self, x: &AbortInputs<'_>) -> bool {
        let saturated = x.thrust.iter().any(|f| *f >= x.thrust_max - SATURATION_TOLERANCE);
        let airborne = !matches!(x.phase, Phase::Ground | Phase::Close | Phase::Verify);
        if saturated && airborne && x.sink > SINK_DEPTH && x.climb < -SINK_SPEED {
            let since = *self.sinking_since.get_or_insert(x.t);
            x.t - since >= SINK_TIME
        } else {
            self.sinking_since = None;
            false
        }
    }

    /// The first condition that holds at this update, if any (the timers of the later ones
    /// are then not updated).
    pub(super) fn check(&mut self, p: &MissionParams, x: &AbortInputs<'_>) -> Option<AbortReason> {
        let t = x.t;
        if x.tilt_deg > p.abort_tilt_deg {
            return Some(AbortReason::Tilt);
        }
        let saturated = x.thrust.iter().any(|f| *f >= x.thrust_max - SATURATION_TOLERANCE);
        let airborne = !matches!(x.phase, Phase::Ground | Phase::Close | Phase::Verify);
        if self.sinking(x) {
            return Some(AbortReason::Sinking);
        }
        if saturated && airborne {
            let since = *self.saturated_since.get_or_insert(t);
            if t - since > p.saturation_time {
                return Some(AbortReason::ThrustSaturation);
            }
        } else {
            self.saturated_since = None;
        }
        if x.phase.carries_box() {
            for (k, force) in x.ft_force.iter().enumerate() {
                if *force < p.grasp_lost_fraction * x.squeeze {
                    let since = *self.lost_since[k].get_or_insert(t);
                    if t - since > p.grasp_lost_time {
                        return Some(AbortReason::GraspLost);
                    }
                } else {
                    self.lost_since[k] = None;
                }
            }
        }
        if t - x.phase_start > p.phase_timeout && !matches!(x.phase, Phase::Done | Phase::Aborted) {
            return Some(AbortReason::Timeout);
        }
        None
    }
}
