//! The actuation-delay watch (docs/physics.md §15): how late the robot's vertical acceleration
//! follows what its rotors were told.
//!
//! Every tick the sum of the thrust commands (times the believed efficiencies) is passed
//! through the rotors' own first-order lag (the time constant the robot knows its motors by)
//! and high-passed ([`HIGH_PASS`]), as is the accelerometer's world-vertical specific force.
//! Their correlation at each delay of [`DELAYS`] ticks is low-passed over [`WINDOW`]; a healthy
//! robot's is largest at no delay. A command latency delays every rotor (the correlation peaks
//! at the latency), a slow motor one rotor's share (it peaks later, weaker). The delay with the
//! largest correlation, at least [`DELAY_GATE`] and beating no delay by [`GAIN_GATE`], held
//! [`HOLD`], is a delayed actuation. Armed [`SETTLE`] into the hover (the take-off's lift-off
//! correlates at 26 ms whatever the actuators do) while the box is carried, and on into the
//! free flight after its release ([`Feed`]: a slow motor from late in the pivot needs more of
//! the window than the pivot has left), paused while the grip opens.
//!
//! A delay that takes the attitude loop's phase margin makes the loop oscillate with a growing
//! amplitude before the correlation's window has turned (a 30 ms command latency late in the
//! pivot shakes the robot in yaw at about 10 Hz, doubling every 0.1 s, and its grasp slips
//! within a second, while the vertical correlation still peaks at no delay). So the body
//! rates are watched too ([`OscillationWatch`]): high-passed ([`RATE_HIGH_PASS`]), their power
//! over [`OSC_FAST`] against the one over [`OSC_SLOW`]; an amplitude growing that fast keeps
//! the fast RMS beyond [`OSC_RATIO`] times the slow one, and beyond [`OSC_AMPLITUDE`], for
//! [`OSC_HOLD`]. A transient (a contact, a gust) decays and does not hold both.

use nalgebra::Vector3;

use super::follow;

/// The delays tried, in ticks (0, 2, …, 50 at 1 kHz).
pub const DELAYS: usize = 26;
/// The step between two delays tried, ticks.
const DELAY_STEP: usize = 2;
/// Time constant of the high-pass on both signals, s.
pub const HIGH_PASS: f64 = 0.025;
/// Time constant of the correlation sums' low-pass, s.
pub const WINDOW: f64 = 3.0;
/// The smallest delay that counts, s.
pub const DELAY_GATE: f64 = 0.006;
/// How much the correlation at the best delay must beat the one at no delay, 1.
pub const GAIN_GATE: f64 = 0.02;
/// How long the best delay must stay beyond the gates, s.
pub const HOLD: f64 = 1.0;
/// A gain this large is held only [`STRONG_HOLD`], 1.
pub const STRONG_GAIN: f64 = 0.1;
/// How long a strong gain must hold, s.
pub const STRONG_HOLD: f64 = 0.2;
/// How long the watch has been armed before it judges (the sums fill), s.
pub const SETTLE: f64 = 3.0;

/// A watch's times: when it was last fed, since when it is armed and since when its gates have
/// held, s.
#[derive(Debug, Clone, Copy, Default)]
struct Clock {
    last: Option<f64>,
    armed: Option<f64>,
    since: Option<f64>,
}

impl Clock {
    /// Notes a feed at `t`; returns the time since the last one (0 at the first), s.
    fn tick(&mut self, t: f64) -> f64 {
        super::elapsed(&mut self.last, t)
    }

    /// A clock that keeps only the last feed (disarmed).
    fn disarmed(self) -> Self {
        Self { last: self.last, ..Self::default() }
    }

    /// Arms the clock at `t` if it is not; returns whether it has just been armed.
    fn arm(&mut self, t: f64) -> bool {
        let fresh = self.armed.is_none();
        self.armed.get_or_insert(t);
        fresh
    }

    /// How long it has been armed at `t`, s.
    fn armed_for(&self, t: f64) -> f64 {
        t - self.armed.unwrap_or(t)
    }

    /// Whether the gates, `open` at `t`, have held for `hold` s.
    fn held(&mut self, t: f64, open: bool, hold: f64) -> bool {
        super::held(&mut self.since, open, t, hold)
    }
}

/// How a tick feeds the actuation watch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feed {
    /// Not watched: the watch starts afresh when next fed.
    Off,
    /// Watched: the correlation sums grow (while the box is carried past the take-off, and in
    /// the free flight after its release).
    On,
    /// The grip opening: the sums are kept but neither fed nor judged (the load leaving the
    /// grip moves the acceleration, not the thrust: a healthy release read as a delay); the
    /// next watched tick goes on from them.
    Paused,
}

/// The watch's state.
#[derive(Debug, Clone, Default)]
pub(super) struct ActuationWatch {
    /// The lagged command, its and the acceleration's slow means (the high-pass).
    lagged: f64,
    mean_x: f64,
    mean_y: f64,
    /// The high-passed commands of the last ticks, newest at `head`.
    ring: Vec<f64>,
    head: usize,
    /// The low-passed products at each delay, and the two signals' low-passed squares.
    xy: [f64; DELAYS],
    xx: f64,
    yy: f64,
    /// Whether the last tick paused the watch.
    paused: bool,
    clock: Clock,
}

impl ActuationWatch {
    /// Feeds the commanded thrust `told` (N, summed over the rotors, times their believed
    /// efficiencies) and the world-vertical specific force `accel` (m/s²) at `t`, with the
    /// motors' time constant `lag` (s), as `feed` says; returns whether a delayed actuation is
    /// found (its gates held).
    pub(super) fn observe(&mut self, t: f64, told: f64, accel: f64, lag: f64, feed: Feed) -> bool {
        let dt = self.clock.tick(t);
        if feed == Feed::Paused && self.clock.armed.is_some() {
            self.paused = true;
            return self.clock.held(t, false, HOLD);
        }
        if !(feed == Feed::On && told.is_finite() && accel.is_finite()) {
            *self = Self { clock: self.clock.disarmed(), ..Self::default() };
            return false;
        }
        if self.clock.arm(t) || std::mem::take(&mut self.paused) {
            // Start from the signals themselves: nothing of the transient before.
            (self.lagged, self.mean_x, self.mean_y) = (told, told, accel);
            self.ring = vec![0.0; (DELAYS - 1) * DELAY_STEP + 1];
        }
        self.lagged += (told - self.lagged) * (dt / (lag + dt)).min(1.0);
        let w = follow(dt, HIGH_PASS);
        self.mean_x += (self.lagged - self.mean_x) * w;
        self.mean_y += (accel - self.mean_y) * w;
        let (x, y) = (self.lagged - self.mean_x, accel - self.mean_y);
        let n = self.ring.len();
        self.head = (self.head + 1) % n;
        self.ring[self.head] = x;
        let w = follow(dt, WINDOW);
        for (k, s) in self.xy.iter_mut().enumerate() {
            let past = self.ring[(self.head + n - k * DELAY_STEP) % n];
            *s += (past * y - *s) * w;
        }
        self.xx += (x * x - self.xx) * w;
        self.yy += (y * y - self.yy) * w;
        let norm = (self.xx * self.yy).sqrt();
        if self.clock.armed_for(t) < SETTLE || norm <= 0.0 {
            return self.clock.held(t, false, HOLD);
        }
        let (best, peak) = self
            .xy
            .iter()
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |b, (k, s)| if *s > b.1 { (k, *s) } else { b });
        let delay = (best * DELAY_STEP) as f64 * dt.max(1e-6);
        let gain = (peak - self.xy[0]) / norm;
        // A delay that stands out this much (a latency that shakes the robot) is taken sooner.
        let hold = if gain >= STRONG_GAIN { STRONG_HOLD } else { HOLD };
        self.clock.held(t, delay >= DELAY_GATE && gain >= GAIN_GATE, hold)
    }
}

/// Time constant of the high-pass on the body rates, s.
pub const RATE_HIGH_PASS: f64 = 0.05;
/// Time constant of the rates' fast power, s.
pub const OSC_FAST: f64 = 0.1;
/// Time constant of the rates' slow power, s.
pub const OSC_SLOW: f64 = 3.0;
/// How much the fast RMS must exceed the slow one, 1.
pub const OSC_RATIO: f64 = 3.0;
/// The smallest fast RMS that counts, rad/s (healthy and other faults' carries stay below 0.21
/// at their peaks but never hold the ratio with it).
pub const OSC_AMPLITUDE: f64 = 0.03;
/// How long both gates must hold, s.
pub const OSC_HOLD: f64 = 0.3;
/// How long the oscillation watch has been armed before it judges (the slow power fills), s.
pub const OSC_SETTLE: f64 = 1.0;

/// The oscillation watch's state: a growing oscillation of the body rates.
#[derive(Debug, Clone, Default)]
pub(super) struct OscillationWatch {
    /// The rates' slow mean (the high-pass), rad/s, and their fast and slow power, rad²/s².
    mean: Vector3<f64>,
    fast: f64,
    slow: f64,
    clock: Clock,
}

impl OscillationWatch {
    /// Feeds the gyro's body rates `rates` (rad/s) at `t`, armed or not; returns whether a
    /// growing oscillation is found (both gates held [`OSC_HOLD`]).
    pub(super) fn observe(&mut self, t: f64, rates: &Vector3<f64>, armed: bool) -> bool {
        let dt = self.clock.tick(t);
        if !(armed && rates.iter().all(|w| w.is_finite())) {
            *self = Self { clock: self.clock.disarmed(), ..Self::default() };
            return false;
        }
        if self.clock.arm(t) {
            self.mean = *rates;
        }
        self.mean += (rates - self.mean) * follow(dt, RATE_HIGH_PASS);
        let power = (rates - self.mean).norm_squared();
        self.fast += (power - self.fast) * follow(dt, OSC_FAST);
        self.slow += (power - self.slow) * follow(dt, OSC_SLOW);
        let settled = self.clock.armed_for(t) >= OSC_SETTLE;
        let growing = self.fast > OSC_RATIO * OSC_RATIO * self.slow
            && self.fast > OSC_AMPLITUDE * OSC_AMPLITUDE;
        self.clock.held(t, settled && growing, OSC_HOLD)
    }
}
