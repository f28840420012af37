//! The mission's responses to a rotor that gives less than it is told (docs/physics.md §15).
//!
//! - **Degrade**: once the fault monitor has isolated a weak rotor (and, found by the fast
//!   residual, its estimate has settled, [`LOSS_SETTLE`]), while what that rotor has left
//!   still gives the thrust the equilibrium asks of it (with [`DEGRADE_MARGIN`]), the flight
//!   controller is told its estimated efficiency (its limits shrink, its command grows to give
//!   its share; [`FlightController::set_rotor_efficiency`]) and the pivot slows to that
//!   fraction of its rate. The efficiency follows the estimate as it settles.
//! - **A lost rotor**: found by the fast residual and estimated below
//!   [`DEGRADE_MIN_EFFICIENCY`], the rotor is taken as lost (a slow finding that low is not
//!   degraded around; once degraded, its efficiency stays at or above that floor): the flight controller re-allocates without it where the others can hover, and the
//!   mission aborts ([`AbortReason::RotorLost`]: the set-down with the box up); once the
//!   mission is over the robot lands rather than hover on what is left.
//! - **Emergency landing**: a robot that cannot hold its altitude ([`AbortReason::Sinking`])
//!   comes down. With the box in the grip the grip stays closed and the set point runs the
//!   plan back as the set-down does (the box comes down along its arc with the robot), then
//!   sinks at [`LANDING_SPEED`]; without it, the set point sinks from where the landing began.
//!   A box standing at `shed_angle_deg` or beyond is let go at the landing's start (its edge
//!   rests on the ground; the run back would outlast what the rotors left can carry), and a
//!   rotor lost there lands at once instead of setting the box down first.
//!   A robot falling faster than that gets every newton its rotors have left after the
//!   attitude (the flight controller's saturation policy). At the touch-down (the rule of the
//!   grasp from flight's descent: the estimate held [`TOUCH_ERROR`] above the sinking set
//!   point, nearly still, for [`TOUCH_WINDOW`], and in a mission that started on the ground
//!   within [`STANDING_TOLERANCE`] of its standing height; or [`BLOCKED_LAG`] above the sinking
//!   set point, still or rocking but no longer coming down faster than [`BLOCKED_SPEED`]) the
//!   rotors idle and the grip opens ([`Phase::Aborted`]).
//!
//! [`FlightController::set_rotor_efficiency`]: crate::control::flight::FlightController::set_rotor_efficiency

use nalgebra::Vector3;

use super::MissionController;
use super::abort::AbortReason;
use super::phases::Phase;
use super::profile::Start;
use crate::control::fault_monitor::{LOSS_SETTLE, LOST_BELOW};
use crate::control::reference::Setpoint;

/// Speed at which an emergency landing's height set point sinks, m/s.
pub const LANDING_SPEED: f64 = 0.3;
/// Height of the CoG estimate above the sinking set point that counts as held up, m…
pub const TOUCH_ERROR: f64 = 0.012;
/// …while its vertical speed stays below this, m/s…
pub const TOUCH_SPEED: f64 = 0.03;
/// …for this long: the touch-down, s.
pub const TOUCH_WINDOW: f64 = 0.15;
/// In a mission that starts on the ground, a touch-down counts only this close above the
/// CoG height standing on the legs, m.
pub const STANDING_TOLERANCE: f64 = 0.05;
/// A robot this far above its sinking set point stands on something (the ground, the box)
/// whether or not it is still, m (the set point is 0.67 s of sinking below it).
pub const BLOCKED_LAG: f64 = 0.2;
/// …and not coming down faster than this, m/s (a robot on three rotors lags its set point by
/// that much while it still descends: idled then, 9 cm above the box it fell onto the box at
/// 1.0 m/s).
pub const BLOCKED_SPEED: f64 = 0.1;
/// The lowest efficiency a degraded rotor is believed to have (below, found fast, it is lost),
/// 1.
pub const DEGRADE_MIN_EFFICIENCY: f64 = LOST_BELOW;
/// A weak rotor is degraded around only while the equilibrium asks at most this fraction less
/// than its efficiency times the thrust limit, 1.
pub const DEGRADE_MARGIN: f64 = 0.1;

/// The rotor-fault responses' state.
#[derive(Debug, Clone)]
pub(super) struct RotorResponse {
    /// The weak rotor degraded around: the rotor (0-based), its believed efficiency (the
    /// latest; 0: lost) and when the response began, s.
    pub(super) degraded: Option<(usize, f64, f64)>,
    /// The pivot's rate as a fraction of `pivot_rate_deg` (1 unless degraded).
    pub(super) rate_scale: f64,
    /// The emergency landing, once begun.
    pub(super) landing: Option<Landing>,
    /// Landed after an emergency landing: the rotors idle.
    pub(super) landed: bool,
    /// The CoG height standing on the legs (a mission that starts on the ground), m.
    pub(super) ground_z: Option<f64>,
}

impl Default for RotorResponse {
    fn default() -> Self {
        Self { degraded: None, rate_scale: 1.0, landing: None, landed: false, ground_z: None }
    }
}

/// An emergency landing under way.
#[derive(Debug, Clone)]
pub(super) struct Landing {
    /// The CoG estimate when it began, world, m.
    start: Vector3<f64>,
    /// The joint targets it holds, rad: the grasp with the box in the grip, else the open
    /// shape.
    joints: Vec<f64>,
    /// The box is in the grip.
    pub(super) holding: bool,
    /// Since when the robot has been held up, s.
    touch_since: Option<f64>,
    /// With the box in the grip: when the run back brought it down, s.
    down_at: Option<f64>,
}

impl MissionController {
    /// Degrades around the isolated weak rotor, if any, given the thrust each rotor must give
    /// for the equilibrium at the measured forces (`f_eq`, N; the module docs say when). A
    /// rotor estimated below [`DEGRADE_MIN_EFFICIENCY`] is taken as lost: the flight
    /// controller re-allocates without it and the mission aborts ([`AbortReason::RotorLost`]).
    pub(super) fn degrade(&mut self, t: f64, f_eq: &[f64]) {
        if self.lost() {
            return; // nothing more to follow
        }
        let Some(w) = self.faults.weak_rotor() else { return };
        if w.fast && t - w.time < LOSS_SETTLE {
            return; // the fast estimate has not settled yet
        }
        let low = w.efficiency < DEGRADE_MIN_EFFICIENCY;
        if low && w.fast {
            // Re-allocated where the others can hover; else flown as it was (a controller
            // that asks the impossible of the others is worse).
            let flight = self.inter.flight_mut();
            if flight.set_rotor_efficiency(w.rotor, 0.0).is_err() {
                let _ = flight.set_rotor_efficiency(w.rotor, 1.0);
            }
            self.response.degraded = Some((w.rotor, 0.0, t));
            self.response.rate_scale = 1.0;
            if self.phase.carries_box() && self.sheds() {
                // Too far up to be run back on what is left: let go and land alone.
                self.abort = Some(AbortReason::RotorLost);
                self.begin_landing(t);
            } else if !self.phase.is_over() {
                self.abort_with(AbortReason::RotorLost, t);
            }
            return;
        }
        let k = w.efficiency.clamp(DEGRADE_MIN_EFFICIENCY, 1.0);
        if self.response.degraded.is_none() {
            // Only a step found by the fast residual is a loss; a slow estimate that sinks
            // this low (a swinging command read as a deficit) is not trusted with one.
            let fmax = self.inter.flight().model().params().thrust_max;
            let holds = f_eq.get(w.rotor).is_some_and(|f| *f <= k * fmax * (1.0 - DEGRADE_MARGIN));
            if low || !holds {
                return;
            }
        }
        if self.inter.flight_mut().set_rotor_efficiency(w.rotor, k).is_ok() {
            self.response.degraded.get_or_insert((w.rotor, k, t)).1 = k;
            self.response.rate_scale = k;
        }
    }

    /// Whether a rotor was taken as lost.
    pub(super) fn lost(&self) -> bool {
        self.response.degraded.is_some_and(|(_, k, _)| k == 0.0)
    }

    /// After the mission is over with a rotor lost, the robot lands (where it is, the grip
    /// open) rather than hover on what is left.
    pub(super) fn land_if_lost(&mut self, t: f64) {
        let over = matches!(self.phase, Phase::Aborted | Phase::Done);
        if self.lost() && over && self.response.landing.is_none() {
            self.begin_landing(t);
        }
    }

    /// The weak rotor degraded around: rotor (0-based), its believed efficiency (the latest;
    /// 0: taken as lost) and when the response began, s.
    pub fn degraded(&self) -> Option<(usize, f64, f64)> {
        self.response.degraded
    }

    /// Begins the emergency landing at `t` from the phase the mission is in.
    pub(super) fn begin_landing(&mut self, t: f64) {
        let carrying = self.phase.carries_box() || self.phase == Phase::SetDown;
        let holding = carrying && !self.sheds();
        if holding && self.phase != Phase::SetDown {
            self.prepare_set_down();
        }
        self.response.landing = Some(Landing {
            start: self.inter.flight().estimate().cog,
            joints: if holding { self.q_grasp.clone() } else { self.q_open.clone() },
            holding,
            touch_since: None,
            down_at: None,
        });
        self.enter(Phase::EmergencyLanding, t);
    }

    /// Whether an emergency lets go of the box at once: θ̂ at or beyond `shed_angle_deg`
    /// (the box's edge is on the ground; it topples from there, as it would with the robot).
    /// Not in a tumble, whose set-downs stand the box on its end face or lay it over.
    fn sheds(&self) -> bool {
        self.tumble.is_none() && self.theta_est >= self.params.shed_angle_deg.to_radians()
    }

    /// Whether the monitor should watch for a robot that cannot hold its altitude in a phase
    /// where no other abort is checked (not while it lands or has landed).
    pub(super) fn watches_sinking(&self) -> bool {
        self.phase != Phase::EmergencyLanding && !self.response.landed
    }

    /// Emergency landing: see the module docs.
    pub(super) fn emergency_landing(&mut self, t: f64, dt: f64) -> Setpoint {
        let est = *self.inter.flight().estimate();
        let Some(landing) = self.response.landing.as_ref() else {
            return self.aborted(t); // unreachable: the phase begins with its landing
        };
        let (start, holding, joints) = (landing.start, landing.holding, landing.joints.clone());
        let sink = Vector3::new(0.0, 0.0, -LANDING_SPEED);
        let (mut position, mut v, sinking_from) = if holding {
            // The box comes down along the plan first, then the robot sinks from there.
            let (position, v, next) = self.run_back(dt);
            let landing = self.response.landing.as_mut().expect("checked above");
            if next == self.set_down_angle {
                landing.down_at.get_or_insert(t);
            }
            (position, v, landing.down_at)
        } else {
            (start, Vector3::zeros(), Some(self.phase_start))
        };
        if let Some(t0) = sinking_from {
            position.z -= LANDING_SPEED * (t - t0);
            v = Vector3::new(v.x, v.y, 0.0) + sink;
        }
        // Held up above the sinking set point, nearly still, where the legs stand (when known).
        let low = self.response.ground_z.is_none_or(|z| est.cog.z < z + STANDING_TOLERANCE);
        let held = sinking_from.is_some()
            && low
            && est.cog.z - position.z > TOUCH_ERROR
            && est.cog_velocity.z.abs() < TOUCH_SPEED;
        // Or the set point has sunk so far below it that it stands on something.
        let blocked = sinking_from.is_some()
            && est.cog.z - position.z > BLOCKED_LAG
            && est.cog_velocity.z.abs() < BLOCKED_SPEED;
        let landing = self.response.landing.as_mut().expect("checked above");
        let since = if held { *landing.touch_since.get_or_insert(t) } else { t };
        if !held {
            landing.touch_since = None;
        }
        let sp = if holding {
            let (f_r, _, squeeze) = self.table.at(self.theta_est.clamp(0.0, self.angle_max()));
            self.setpoint(position, v, &joints, Some(f_r), squeeze)
        } else {
            self.setpoint(position, v, &joints, None, 0.0)
        };
        if (held && t - since >= TOUCH_WINDOW) || blocked {
            self.response.landed = true;
            self.hold = Some(est.cog);
            self.abort.get_or_insert(AbortReason::Sinking);
            self.enter(Phase::Aborted, t);
        }
        sp
    }

    /// Notes the CoG height standing on the legs at the first update of a mission that starts
    /// on the ground.
    pub(super) fn note_ground(&mut self) {
        if self.response.ground_z.is_none() && self.profile.start == Start::Ground {
            self.response.ground_z = Some(self.inter.flight().estimate().cog.z);
        }
    }
}
