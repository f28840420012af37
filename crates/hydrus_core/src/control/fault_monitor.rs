//! Fault detection on the robot's own signals and the ride-through responses
//! (docs/physics.md §15): the monitor sits between the sensors and the controllers and hands
//! them a cleaned copy of each tick's readings.
//!
//! - **Stale motion capture** (a dropout, or a latency): the sample's age `t − stamp` beyond
//!   [`STALE_AGE`] (2.5 periods of the 100 Hz system). Ride-through: the position is predicted
//!   forward by the sample's velocity over its age (a healthy sample is never that old, so
//!   healthy runs are untouched).
//! - **Motion-capture outliers**: a new sample farther than [`OUTLIER_GATE`] from the last
//!   accepted one moved on by its velocity is rejected (the last accepted one is kept).
//! - **FT spikes**: a reading that jumps more than [`SPIKE_GATE`] from the last accepted one in
//!   one tick is held back for a tick; if the next reading is back, it was a spike and is
//!   dropped, if it stays, it was a step and is taken.
//!
//! - **A sliding pivot edge** (`edge_slide`, logged by the mission from its pivot estimator,
//!   [`crate::control::pivot_estimator::ArcFit::sliding`]): the grasp point leaves the circle
//!   about a fixed edge, or the fitted edge leaves the floor.
//!
//! - **A stalled servo** (`servo_stall`, from the mission's servo residuals,
//!   [`crate::control::interaction::InteractionController::servo_residual`]): a joint's
//!   residual leaves its slow baseline (a running mean over [`STALL_BASELINE`]) by more than
//!   [`STALL_GATE`] for [`STALL_HOLD`], while the robot carries the box.
//!
//! - **A biased FT sensor** (`ft_bias`, also its drift) and **a weak rotor** (`weak_rotor`),
//!   from the mission's force residual: the robot's mass times the accelerometer's specific
//!   force, minus the commanded thrust along the rotor axis (with the ground effect), minus the
//!   FT forces, world, N — zero by Newton's law for a healthy robot, up to 0.04 N. Low-passed
//!   over [`RESIDUAL_FILTER`]: a horizontal residual above [`FT_BIAS_GATE`], or a vertical one
//!   below −[`WEAK_ROTOR_GATE`], held [`RESIDUAL_HOLD`], while the box is carried.
//!   A biased FT sensor reads a force that is not there (the residual is minus the bias); a
//!   weak rotor gives less than it is told (the residual is its deficit, downwards).
//!
//! - **A frozen FT reading** (`ft_dropout`) and **a clipped one** (`ft_saturation`): a live
//!   sensor's reading never repeats to the bit (noise, and the forces of a flying robot,
//!   change it every tick); one that holds every component for [`FROZEN_SAMPLES`] samples of
//!   the watch (10 ms apart) has dropped out, one that holds a force component at the same
//!   magnitude (a limit, either sign) that long saturates. While the box is carried.
//!
//! - **A biased gyro** (`gyro_bias`): on every fresh motion-capture sample that is not stale,
//!   the gyro's rate minus the motion capture's (both in the body frame) is low-passed over
//!   [`RESIDUAL_FILTER`]; zero for a healthy robot up to the noise (5 mrad/s per sample, 0.5
//!   averaged), a biased gyro reads its bias. Above [`GYRO_BIAS_GATE`], held
//!   [`RESIDUAL_HOLD`], from [`RESIDUAL_SETTLE`] on. Ride-through: from then on the filtered
//!   difference is taken off the gyro.
//!
//! - **A lateral load on the grasp** (`lateral_load`, a push across the pivot plane, a side
//!   gust), from the mission's low-passed FT force (world): its y component beyond
//!   [`LATERAL_GATE`] for [`LATERAL_HOLD`] while the box is carried, from [`LATERAL_SETTLE`]
//!   into the carry on (healthy, it stays within 0.05 N once the lift-off's transient is
//!   over), and not once an FT bias has been found. The mission's response is the lateral
//!   hold (docs/physics.md §15).
//!
//! - **A biased encoder** (`encoder_bias`): a joint's reading moves in one tick by more than
//!   its rate reading allows (the change against the rates at both ends of the tick, which
//!   bound a monotonic rate between them), beyond [`ENCODER_GATE`] (2.6 counts of the 13-bit
//!   encoder, whose quantisation moves a reading by at most one); the rate is the servo's own
//!   reading, which a bias in the angle does not change. Ride-through: the steps found are
//!   taken off the reading from then on (a bias that ends steps back and is taken off again).
//!
//! - **A delayed actuation** (`actuation_delay`: a command latency, a slow motor): the vertical
//!   acceleration follows the thrust commands later than the motors' own lag, or the body
//!   rates oscillate with a growing amplitude, a loop whose delay has taken its phase margin
//!   ([`actuation`]).
//!
//! - **A lateral drift** (`lateral_drift`: a force across the pivot plane on the robot that the
//!   FT sensors do not carry, such as wind on the links): the CoG's position error across
//!   (estimate minus set point, world y), low-passed over [`DRIFT_FILTER`], beyond
//!   [`DRIFT_GATE`] for [`DRIFT_HOLD`] while the box is carried, from [`LATERAL_SETTLE`] into
//!   the carry on (healthy, within 5.0–6.5 mm). Reported only.
//!
//! - **An external force in free flight** (`external_force`: wind on the links once the grip
//!   has let go): the force residual without the FT forces (the mass times the
//!   accelerometer's specific force, minus the thrust along the rotor axis), low-passed over
//!   [`RESIDUAL_FILTER`], its horizontal part beyond [`EXTERNAL_FORCE_GATE`] for
//!   [`RESIDUAL_HOLD`], from [`RESIDUAL_SETTLE`] into the free flight on. An FT bias does not
//!   enter it (nothing is held). Reported only.
//!
//! Each detection is logged once per episode of the fault (kind and time).

use nalgebra::Vector3;

use crate::control::{MocapSample, Sensors, Wrench};

pub mod actuation;

/// The age beyond which a motion-capture sample counts as stale, s (2.5 periods at 100 Hz).
pub const STALE_AGE: f64 = 0.025;

/// Distance of a new motion-capture sample from the prediction beyond which it is an outlier,
/// m (30 times the system's 1 mm noise).
pub const OUTLIER_GATE: f64 = 0.03;

/// One-tick jump of an FT force reading beyond which it may be a spike, N (the sensor's own
/// 5 ms low-pass lets a real contact change by at most a fifth of itself per tick).
pub const SPIKE_GATE: f64 = 4.0;

/// Change of a joint's servo residual from its baseline beyond which its servo is taken to have
/// stalled, N·m (a healthy joint's residual moves by under 0.5 N·m over the pivot; a stall of
/// the middle joint moves it by 4 N·m).
pub const STALL_GATE: f64 = 2.0;

/// How long the change must hold, s.
pub const STALL_HOLD: f64 = 0.1;

/// Time constant of a joint's residual baseline, s.
pub const STALL_BASELINE: f64 = 5.0;

/// A lateral FT force beyond this is a lateral load on the grasp, N (4× the healthy 0.05 N).
pub const LATERAL_GATE: f64 = 0.2;
/// …held this long, s.
pub const LATERAL_HOLD: f64 = 0.02;
/// The lateral watch is armed this long into the carry (the lift-off's transient reaches
/// 1.3 N across), s.
pub const LATERAL_SETTLE: f64 = 1.0;

/// Time constant of the low-pass on the CoG's position error across the pivot plane, s.
pub const DRIFT_FILTER: f64 = 0.2;
/// A low-passed position error across beyond this is a drift (an unexplained force pushes the
/// robot sideways), m: healthy carries stay within 5.0–6.5 mm (20 seeds, unfiltered).
pub const DRIFT_GATE: f64 = 0.01;
/// …held this long, s.
pub const DRIFT_HOLD: f64 = 0.5;

/// A joint reading that moves this much more in one tick than its rate reading allows has
/// stepped, rad (2.6 counts of a 13-bit encoder).
pub const ENCODER_GATE: f64 = 0.002;
/// Ticks further apart than this are not compared (the watch starts again), s.
const ENCODER_MAX_DT: f64 = 0.005;

/// Time constant of the force residual's low-pass, s.
pub const RESIDUAL_FILTER: f64 = 1.0;

/// Horizontal force residual beyond which an FT sensor is taken to be biased, N (a healthy
/// robot's stays within 0.02 N; a 0.2 N bias reads 0.2 N).
pub const FT_BIAS_GATE: f64 = 0.12;

/// Horizontal force on the free-flying robot beyond which something pushes it (wind), N: the
/// low-passed residual of the healthy pivot's retreat and hover stays within 0.032 N (seeds
/// 0–9), and none of the faults campaign's 432 runs of the other kinds holds 0.05 N for
/// [`RESIDUAL_HOLD`]; a wind of 1 m/s across with gusts of σ = 1 m/s reads 0.08–0.30 N, with
/// σ = 0.5 m/s 0.11–0.18 N.
pub const EXTERNAL_FORCE_GATE: f64 = 0.06;

/// Deficit of the vertical force residual beyond which a rotor is taken to be weak, N (one
/// rotor at 90 % leaves 0.6–0.7 N).
pub const WEAK_ROTOR_GATE: f64 = 0.4;

/// How long a residual must stay beyond its gate, s.
pub const RESIDUAL_HOLD: f64 = 0.5;

/// Time constant of the fast low-pass of the force residual and the thrust shares that finds
/// a lost rotor, s.
pub const LOSS_FILTER: f64 = 0.05;

/// Deficit of the fast vertical residual beyond which (with the slow one beyond
/// [`WEAK_ROTOR_GATE`], and the fast horizontal one under half of it) a rotor is taken to be
/// lost (or nearly), N (the least a rotor of the default quad gives in the pivot is about
/// 6 N)…
pub const LOSS_GATE: f64 = 3.0;

/// …held this long, s.
pub const LOSS_HOLD: f64 = 0.1;

/// How long the residual must have been armed before it is judged (two filter time
/// constants: its first sample, with which the filter starts, has faded), s.
pub const RESIDUAL_SETTLE: f64 = 2.0;

/// Consecutive samples of the watch (10 ms apart) over which a reading that does not change
/// is frozen (30 ms).
pub const FROZEN_SAMPLES: usize = 3;

/// Gyro rate beyond the motion capture's above which the gyro is taken to be biased, rad/s (a
/// healthy one's filtered difference stays within 0.5 mrad/s, six times under it).
pub const GYRO_BIAS_GATE: f64 = 0.003;

/// The most a motion-capture sample's gap to the last one weighs in the gyro watch's filter, s
/// (two periods of the 100 Hz system).
const GYRO_SAMPLE_MAX: f64 = 0.02;

/// How long without a detection ends an episode of a fault, s.
const EPISODE_GAP: f64 = 0.5;

/// One detection: what and when.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// `mocap_stale`, `mocap_outlier`, `ft_spike`, `edge_slide`, `servo_stall`, `ft_bias`,
    /// `weak_rotor`, `ft_dropout`, `ft_saturation`, `gyro_bias`, `lateral_load`,
    /// `encoder_bias`, `actuation_delay`, `lateral_drift` or `external_force`.
    pub kind: &'static str,
    /// When, s.
    pub time: f64,
}

/// Whether a condition `off` at `t` has held for `hold` s, with `since` when it began (`None`
/// while it does not hold).
fn held(since: &mut Option<f64>, off: bool, t: f64, hold: f64) -> bool {
    if !off {
        *since = None;
        return false;
    }
    t - *since.get_or_insert(t) >= hold
}

/// The time since a watch was `last` fed (0 the first time), s; notes `t` as the last feed.
fn elapsed(last: &mut Option<f64>, t: f64) -> f64 {
    let dt = last.map_or(0.0, |t0| (t - t0).max(0.0));
    *last = Some(t);
    dt
}

/// The weight of a new sample in a first-order low-pass of time constant `tau` after `dt`, 1.
fn follow(dt: f64, tau: f64) -> f64 {
    (dt / tau).min(1.0)
}

/// What the force residual's watch keeps between observations.
#[derive(Debug, Clone, Default)]
struct ForceWatch {
    /// The low-passed residual, world, N.
    filtered: Option<Vector3<f64>>,
    /// The residual low-passed with [`LOSS_FILTER`], world, N.
    fast: Option<Vector3<f64>>,
    /// Since when each part is off its gate (horizontal, vertical, vertical fast), s.
    since: [Option<f64>; 3],
    /// When it was last observed, s.
    last: Option<f64>,
    /// Since when the watch is armed, s.
    armed_since: Option<f64>,
}

impl ForceWatch {
    /// The watch disarmed at `t`: only the last feed kept, its filters start afresh when it is
    /// armed again.
    fn disarmed(t: f64) -> Self {
        Self { last: Some(t), ..Self::default() }
    }

    /// Whether it has been armed for [`RESIDUAL_SETTLE`] at `t` (armed now if it was not).
    fn settled(&mut self, t: f64) -> bool {
        t - *self.armed_since.get_or_insert(t) >= RESIDUAL_SETTLE
    }
}

/// `r` low-passed into `state` with the new sample's weight `w` (the first sample starts the
/// filter); returns the filtered value.
fn low_pass(state: &mut Option<Vector3<f64>>, r: Vector3<f64>, w: f64) -> Vector3<f64> {
    match state {
        Some(f) => {
            *f += (r - *f) * w;
            *f
        }
        None => *state.insert(r),
    }
}

/// A weak rotor found by the force residual, isolated by the thrust shares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeakRotor {
    /// The rotor (0-based).
    pub rotor: usize,
    /// Its estimated efficiency: the thrust it gives per thrust it is told, 1 (the latest
    /// estimate, while the box is carried).
    pub efficiency: f64,
    /// When it was found, s.
    pub time: f64,
    /// Found by the fast residual (a rotor lost or nearly): its estimate follows the fast
    /// shares while they read a loss (below [`LOST_BELOW`]), settled [`LOSS_SETTLE`] after the
    /// finding.
    pub fast: bool,
}

/// A rotor found by the fast residual whose fast estimate is below this efficiency is lost
/// (next to nothing left); above, its estimate is the slow one, 1.
pub const LOST_BELOW: f64 = 0.3;

/// How long after a fast finding its efficiency estimate has settled (three [`LOSS_FILTER`]
/// time constants), s.
pub const LOSS_SETTLE: f64 = 3.0 * LOSS_FILTER;

/// The monitor (see the module docs).
#[derive(Debug, Clone, Default)]
pub struct FaultMonitor {
    /// The last accepted motion-capture sample.
    accepted: Option<MocapSample>,
    /// Per FT sensor: the last accepted reading and a reading held back as a possible spike.
    ft: [(Option<Wrench>, Option<Wrench>); 2],
    /// Per joint: the servo residual's baseline and since when it has been off it, s.
    servos: Vec<(f64, Option<f64>)>,
    /// When the servo residuals were last observed, s.
    servo_time: Option<f64>,
    /// The force residual's watch.
    force: ForceWatch,
    /// The free flight's force watch (its filter, its horizontal part's hold, its arming).
    free: ForceWatch,
    /// Per rotor, the low-passed share of its command it does not give, 1 (see
    /// [`FaultMonitor::observe_thrust_shares`]), and when they were last observed, s.
    shares: (Vec<f64>, Option<f64>),
    /// The shares low-passed with [`LOSS_FILTER`], 1.
    fast_shares: Vec<f64>,
    /// The lowest fast estimate of the weak rotor from its finding until it is judged, 1.
    lowest_fast: f64,
    /// The weak rotor was found by the fast residual (a lost rotor): its efficiency follows
    /// the fast shares.
    lost: bool,
    /// The weak rotor, once found.
    weak: Option<WeakRotor>,
    /// Per FT sensor: the last reading the watch saw, and for how many samples in a row the
    /// whole reading and its largest force component's magnitude have held.
    frozen: [(Option<Wrench>, usize, usize); 2],
    /// The gyro watch: the low-passed gyro-minus-motion-capture rate (body, rad/s), when it
    /// was last fed and first fed, s, and since when it has been beyond its gate, s.
    gyro: (Option<Vector3<f64>>, Option<f64>, Option<f64>, Option<f64>),
    /// The lateral watch: since when the carry has been armed and since when the lateral force
    /// has been beyond its gate, s, and the force's sign at the last observation.
    lateral: (Option<f64>, Option<f64>, f64),
    /// The drift watch: since when armed (the carry, [`LATERAL_SETTLE`]), the low-passed error
    /// across, m, when last fed and since when beyond its gate, s.
    drift: (Option<f64>, f64, Option<f64>, Option<f64>),
    /// The encoder watch: per joint the last reading and rate (rad, rad/s) and the steps found
    /// (rad, taken off the reading), and when it last looked, s.
    encoders: (Vec<(f64, f64, f64)>, Option<f64>),
    /// The actuation-delay watch, and the motors' time constant it assumes, s.
    actuation: (actuation::ActuationWatch, f64),
    /// The body rates' oscillation watch (a delay that shakes the robot).
    oscillation: actuation::OscillationWatch,
    /// When each kind was last detected, s (for the episodes).
    last_seen: [Option<f64>; 15],
    /// The detections, in time order.
    detections: Vec<Detection>,
}

/// Index of `mocap_stale` in [`KINDS`].
const MOCAP_STALE: usize = 0;
/// Index of `mocap_outlier` in [`KINDS`].
const MOCAP_OUTLIER: usize = 1;
/// Index of `ft_spike` in [`KINDS`].
const FT_SPIKE: usize = 2;
/// Index of `edge_slide` in [`KINDS`].
const EDGE_SLIDE: usize = 3;
/// Index of `servo_stall` in [`KINDS`].
const SERVO_STALL: usize = 4;
/// Index of `ft_bias` in [`KINDS`].
const FT_BIAS: usize = 5;
/// Index of `weak_rotor` in [`KINDS`].
const WEAK_ROTOR: usize = 6;
/// Index of `ft_dropout` in [`KINDS`].
const FT_DROPOUT: usize = 7;
/// Index of `ft_saturation` in [`KINDS`].
const FT_SATURATION: usize = 8;
/// Index of `gyro_bias` in [`KINDS`].
const GYRO_BIAS: usize = 9;

/// Index of `lateral_load` in [`KINDS`].
const LATERAL_LOAD: usize = 10;

/// Index of `encoder_bias` in [`KINDS`].
const ENCODER_BIAS: usize = 11;

/// Index of `actuation_delay` in [`KINDS`].
const ACTUATION_DELAY: usize = 12;

/// Index of `lateral_drift` in [`KINDS`].
const LATERAL_DRIFT: usize = 13;

/// Index of `external_force` in [`KINDS`].
const EXTERNAL_FORCE: usize = 14;

/// The detection kinds, by index.
const KINDS: [&str; 15] = [
    "mocap_stale",
    "mocap_outlier",
    "ft_spike",
    "edge_slide",
    "servo_stall",
    "ft_bias",
    "weak_rotor",
    "ft_dropout",
    "ft_saturation",
    "gyro_bias",
    "lateral_load",
    "encoder_bias",
    "actuation_delay",
    "lateral_drift",
    "external_force",
];

impl FaultMonitor {
    /// The detections so far, in time order (one per episode of each kind).
    pub fn detections(&self) -> &[Detection] {
        &self.detections
    }

    /// Feeds the servo residuals (N·m, one per joint) at `t`: with `armed` (the robot carries
    /// the box and has settled) a joint whose residual leaves its baseline by [`STALL_GATE`]
    /// for [`STALL_HOLD`] is a stalled servo; unarmed, the baselines follow the residuals.
    pub fn observe_servos(&mut self, t: f64, residual: &[f64], armed: bool) {
        let dt = elapsed(&mut self.servo_time, t);
        if self.servos.len() != residual.len() || !armed {
            self.servos = residual.iter().map(|r| (*r, None)).collect();
            return;
        }
        let w = follow(dt, STALL_BASELINE);
        let mut stalled = false;
        for ((base, since), r) in self.servos.iter_mut().zip(residual) {
            stalled |= held(since, (r - *base).abs() > STALL_GATE, t, STALL_HOLD);
            *base += w * (r - *base);
        }
        if stalled {
            self.detect(SERVO_STALL, t);
        }
    }

    /// Feeds the force residual `r` (world, N; see the module docs) at `t`: armed (the box
    /// carried, the robot settled) for [`RESIDUAL_SETTLE`], a horizontal low-passed residual
    /// beyond [`FT_BIAS_GATE`] is a biased FT sensor and a vertical one below
    /// −[`WEAK_ROTOR_GATE`] a weak rotor, each once held [`RESIDUAL_HOLD`]; before, only the
    /// filter follows.
    pub fn observe_force_residual(&mut self, t: f64, r: Vector3<f64>, armed: bool) {
        let w = &mut self.force;
        let dt = elapsed(&mut w.last, t);
        if !armed {
            // The filters start afresh when the watch is armed: nothing of the ground phase.
            *w = ForceWatch::disarmed(t);
            self.shares.0.clear();
            return;
        }
        let f = low_pass(&mut w.filtered, r, follow(dt, RESIDUAL_FILTER));
        let fast = low_pass(&mut w.fast, r, follow(dt, LOSS_FILTER));
        if !w.settled(t) {
            return;
        }
        // A lost rotor's deficit is a step that stays: the slow residual follows it past the
        // weak rotor's gate, where a transient (a delayed command's swing) averages out.
        // And it is along the thrust: a push on the robot (or what it makes the accelerometer
        // read as the robot swings) is across it.
        let stays = f.z < -WEAK_ROTOR_GATE;
        let along = fast.xy().norm() < -fast.z / 2.0;
        let since = &mut w.since;
        let lost = held(&mut since[2], fast.z < -LOSS_GATE && stays && along, t, LOSS_HOLD);
        let biased = held(&mut since[0], f.xy().norm() > FT_BIAS_GATE, t, RESIDUAL_HOLD);
        let weak = held(&mut since[1], f.z < -WEAK_ROTOR_GATE, t, RESIDUAL_HOLD);
        if lost && self.weak.is_none() {
            self.lost = true;
            self.detect(WEAK_ROTOR, t);
        }
        if biased {
            self.detect(FT_BIAS, t);
        }
        if weak {
            self.detect(WEAK_ROTOR, t);
        }
    }

    /// Feeds each rotor's missing share at `t`: `1 − f_eq / (g f_cmd)`, the thrust the
    /// equilibrium at the measured forces asks of it (`f_eq`) against what it is told times the
    /// ground effect (`g f_cmd`). The shares of a weak rotor's command that the others make up
    /// are zero in steady hover for a square allocation (n = 4), so once the force residual
    /// finds a weak rotor, the one with the largest low-passed share is it, and one minus
    /// that share its efficiency. Low-passed like the force residual, and like it started
    /// afresh when the watch is armed (only then are the shares worth their statics solve).
    pub fn observe_thrust_shares(&mut self, t: f64, shares: &[f64]) {
        let (filtered, last) = &mut self.shares;
        let dt = elapsed(last, t);
        let fast = &mut self.fast_shares;
        if filtered.len() != shares.len() || self.force.filtered.is_none() {
            filtered.clear();
            filtered.extend_from_slice(shares);
            fast.clear();
            fast.extend_from_slice(shares);
            return;
        }
        let (w, w_fast) = (follow(dt, RESIDUAL_FILTER), follow(dt, LOSS_FILTER));
        for ((s, f), x) in filtered.iter_mut().zip(fast.iter_mut()).zip(shares) {
            *s += w * (x - *s);
            *f += w_fast * (x - *f);
        }
        // A rotor found lost by the fast residual is judged by the fast shares.
        let judged = if self.lost { &self.fast_shares } else { &self.shares.0 };
        let found = self.last_seen[WEAK_ROTOR].is_some_and(|t0| t0 == t) && self.weak.is_none();
        if found
            && let Some((rotor, share)) =
                judged.iter().copied().enumerate().max_by(|a, b| a.1.total_cmp(&b.1))
        {
            self.weak =
                Some(WeakRotor { rotor, efficiency: 1.0 - share, time: t, fast: self.lost });
            self.lowest_fast = 1.0 - self.fast_shares[rotor];
        }
        // Once found, the estimate follows the filter (it has not settled at the finding): the
        // fast one while it reads a loss, the slow one for what a rotor has left (the fast
        // shares are not steady enough for that).
        if let Some(w) = self.weak.as_mut() {
            let fast = 1.0 - self.fast_shares[w.rotor];
            let slow = 1.0 - self.shares.0[w.rotor];
            // Until it is judged, the lowest fast estimate since the finding: a lost rotor's
            // share reads its loss at once, and then less as the others saturate and the
            // robot leaves the equilibrium the shares are taken at.
            if w.fast && t - w.time <= LOSS_SETTLE {
                self.lowest_fast = self.lowest_fast.min(fast);
            }
            let fast = fast.min(self.lowest_fast);
            w.efficiency = if w.fast && fast < LOST_BELOW { fast } else { slow };
        }
    }

    /// Whether a stalled servo has been found.
    pub fn servo_stalled(&self) -> bool {
        self.last_seen[SERVO_STALL].is_some()
    }

    /// Whether the force residual has found a biased FT sensor.
    pub fn ft_biased(&self) -> bool {
        self.last_seen[FT_BIAS].is_some()
    }

    /// The gyro watch (see the module docs): fed on fresh samples that are not stale (`live`);
    /// once it has found a bias, takes it off `clean`'s gyro.
    fn watch_gyro(&mut self, s: &Sensors, clean: &mut Sensors, live: bool) {
        let t = s.time;
        let (filtered, last, first, since) = &mut self.gyro;
        if s.mocap_fresh && live && clean.mocap_fresh {
            let d = s.imu.gyro - s.mocap.angular_velocity;
            // Each sample weighs as one of the 100 Hz stream: one after a gap no more.
            let dt = last.map_or(0.0, |t0| (t - t0).clamp(0.0, GYRO_SAMPLE_MAX));
            *last = Some(t);
            let f = match filtered {
                Some(f) => {
                    *f += (d - *f) * follow(dt, RESIDUAL_FILTER);
                    *f
                }
                None => *filtered.insert(d),
            };
            let settled = t - *first.get_or_insert(t) >= RESIDUAL_SETTLE;
            if settled && held(since, f.norm() > GYRO_BIAS_GATE, t, RESIDUAL_HOLD) {
                self.detect(GYRO_BIAS, t);
            }
        }
        if let (Some(f), Some(_)) = (self.gyro.0, self.last_seen[GYRO_BIAS]) {
            clean.imu.gyro -= f;
        }
    }

    /// The weak rotor the watch found, if any.
    pub fn weak_rotor(&self) -> Option<WeakRotor> {
        self.weak
    }

    /// Feeds the raw FT readings `ft` (before the monitor's filter) at `t`, at the watch's
    /// rate: armed, a reading that repeats to the bit for [`FROZEN_SAMPLES`] samples is a
    /// dropout, one whose force components keep the same largest magnitude that long a
    /// saturation (see the module docs).
    pub fn observe_ft_readings(&mut self, t: f64, ft: &[Wrench; 2], armed: bool) {
        let mut found = [false; 2];
        for (k, r) in ft.iter().enumerate() {
            let (last, whole, peak) = &mut self.frozen[k];
            let clipped = |w: &Wrench| w.force.amax();
            match last {
                Some(l) if armed && l == r => *whole += 1,
                _ => *whole = 0,
            }
            match last {
                Some(l) if armed && *whole == 0 && clipped(l) == clipped(r) => *peak += 1,
                _ => *peak = 0,
            }
            *last = Some(*r);
            found[0] |= *whole + 1 >= FROZEN_SAMPLES;
            found[1] |= *peak + 1 >= FROZEN_SAMPLES;
        }
        if found[0] {
            self.detect(FT_DROPOUT, t);
        }
        if found[1] {
            self.detect(FT_SATURATION, t);
        }
    }

    /// The encoder watch (see the module docs): takes the steps found so far off `clean`'s
    /// joint angles.
    fn watch_encoders(&mut self, s: &Sensors, clean: &mut Sensors) {
        let (joints, last) = &mut self.encoders;
        let dt = last.map_or(f64::INFINITY, |t0| s.time - t0);
        *last = Some(s.time);
        let (q, rate) = (&s.joint_angle, &s.joint_rate);
        if joints.len() != q.len() || rate.len() != q.len() {
            *joints = q.iter().zip(rate).map(|(a, r)| (*a, *r, 0.0)).collect();
            return;
        }
        let compare = dt > 0.0 && dt <= ENCODER_MAX_DT;
        let mut stepped = false;
        for (j, (q0, r0, offset)) in joints.iter_mut().enumerate() {
            let (lo, hi) = (r0.min(rate[j]) * dt, r0.max(rate[j]) * dt);
            let moved = q[j] - *q0;
            let jump = if moved > hi { moved - hi } else { (moved - lo).min(0.0) };
            if compare && jump.abs() > ENCODER_GATE {
                *offset += jump;
                stepped = true;
            }
            (*q0, *r0) = (q[j], rate[j]);
            if *offset != 0.0 {
                clean.joint_angle[j] = q[j] - *offset;
            }
        }
        if stepped {
            self.detect(ENCODER_BIAS, s.time);
        }
    }

    /// The motors' first-order time constant the actuation watch assumes, s (0 by default).
    pub fn set_rotor_time_constant(&mut self, tau: f64) {
        self.actuation.1 = tau.max(0.0);
    }

    /// Feeds the actuation watch ([`actuation`]) this tick's thrust commands summed times the
    /// believed efficiencies `told` (N), the world-vertical specific force `accel` (m/s²) and
    /// the gyro's body rates `rates` (rad/s) at `t`, as `feed` says (on while the box is
    /// carried past the take-off and in the free flight after its release, paused while the
    /// grip opens); not once a servo stall is found (a joint that holds its angle changes how
    /// the robot and box answer the thrust: every stall run of the faults campaign read as
    /// delayed 1 s after its stall). The rates are watched only while `carried`, and not once
    /// a weak rotor is found.
    pub fn observe_actuation(
        &mut self,
        t: f64,
        told: f64,
        accel: f64,
        rates: &Vector3<f64>,
        feed: actuation::Feed,
        carried: bool,
    ) {
        let stalled = self.servo_stalled();
        let feed = if stalled { actuation::Feed::Off } else { feed };
        let (watch, lag) = &mut self.actuation;
        let late = watch.observe(t, told, accel, *lag, feed);
        // A weak rotor's loss shakes the robot too (a lost one's step in torque fired the
        // oscillation watch, with a 0.2 s hold, in 16 of the 36 complete losses).
        let shaking = carried && !stalled && self.last_seen[WEAK_ROTOR].is_none();
        if self.oscillation.observe(t, rates, shaking) || late {
            self.detect(ACTUATION_DELAY, t);
        }
    }

    /// Feeds the force on the robot that its thrust does not explain `r` (world, N: the
    /// force residual without the FT forces) at `t`: armed (the robot flies free, nothing in
    /// the grip) for [`RESIDUAL_SETTLE`], its low-passed horizontal part beyond
    /// [`EXTERNAL_FORCE_GATE`] for [`RESIDUAL_HOLD`] is an external force (logged).
    pub fn observe_free_force(&mut self, t: f64, r: Vector3<f64>, armed: bool) {
        let w = &mut self.free;
        let dt = elapsed(&mut w.last, t);
        if !(armed && r.iter().all(|x| x.is_finite())) {
            *w = ForceWatch::disarmed(t);
            return;
        }
        let f = low_pass(&mut w.filtered, r, follow(dt, RESIDUAL_FILTER));
        let off = w.settled(t) && f.xy().norm() > EXTERNAL_FORCE_GATE;
        if held(&mut w.since[0], off, t, RESIDUAL_HOLD) {
            self.detect(EXTERNAL_FORCE, t);
        }
    }

    /// Feeds the CoG's position error across the pivot plane `e_y` (estimate minus set point,
    /// world y, m) at `t`: with `carried` for [`LATERAL_SETTLE`], low-passed with
    /// [`DRIFT_FILTER`] and beyond [`DRIFT_GATE`] for [`DRIFT_HOLD`], it is a lateral drift
    /// (logged: a force across the robot that the FT sensors do not carry, such as wind on the
    /// links).
    pub fn observe_drift(&mut self, t: f64, e_y: f64, carried: bool) {
        let (armed, filtered, last, since) = &mut self.drift;
        let dt = elapsed(last, t);
        if !(carried && e_y.is_finite()) {
            (*armed, *filtered, *since) = (None, 0.0, None);
            return;
        }
        let settled = t - *armed.get_or_insert(t) >= LATERAL_SETTLE;
        *filtered += (e_y - *filtered) * follow(dt, DRIFT_FILTER);
        if held(since, settled && filtered.abs() > DRIFT_GATE, t, DRIFT_HOLD) {
            self.detect(LATERAL_DRIFT, t);
        }
    }

    /// Feeds the low-passed FT force across the pivot plane `f_y` (world y, N) at `t`: with
    /// `carried` (the box in the grip) for [`LATERAL_SETTLE`], beyond [`LATERAL_GATE`] for
    /// [`LATERAL_HOLD`] it is a lateral load (logged; never once the FT sensors are found
    /// biased); returns whether it is one now.
    pub fn observe_lateral_force(&mut self, t: f64, f_y: f64, carried: bool) -> bool {
        let biased = self.ft_biased();
        let (armed, since, last_sign) = &mut self.lateral;
        if !carried {
            *armed = None;
            *since = None;
            return false;
        }
        let settled = t - *armed.get_or_insert(t) >= LATERAL_SETTLE;
        // Not on a sensor found biased: what it reads across is not to be trusted.
        let off = settled && !biased && f_y.abs() > LATERAL_GATE;
        // One sign throughout the hold: a load, not a swing.
        let sign = f_y.signum();
        if since.is_some() && sign != *last_sign {
            *since = None;
        }
        *last_sign = sign;
        let found = held(since, off, t, LATERAL_HOLD);
        if found {
            self.detect(LATERAL_LOAD, t);
        }
        found
    }

    /// Logs a sliding pivot edge at `t` (the mission's estimator sees it, not the sensors).
    pub fn detect_edge_slide(&mut self, t: f64) {
        self.detect(EDGE_SLIDE, t);
    }

    fn detect(&mut self, k: usize, t: f64) {
        if self.last_seen[k].is_none_or(|t0| t - t0 > EPISODE_GAP) {
            self.detections.push(Detection { kind: KINDS[k], time: t });
        }
        self.last_seen[k] = Some(t);
    }

    /// Writes this tick's readings `s` with the ride-through applied into `clean` (a copy of
    /// `s` when nothing is detected; its buffers are reused).
    pub fn filter(&mut self, s: &Sensors, clean: &mut Sensors) {
        let t = s.time;
        // Field by field: the joint vectors' buffers are reused (no allocation per tick).
        clean.time = s.time;
        clean.mocap = s.mocap;
        clean.mocap_fresh = s.mocap_fresh;
        clean.imu = s.imu;
        clean.joint_angle.clone_from(&s.joint_angle);
        clean.joint_rate.clone_from(&s.joint_rate);
        clean.ft = s.ft;
        // Motion capture: the outlier gate on new samples, then the stale prediction.
        let mut m = s.mocap;
        if s.mocap_fresh {
            if let Some(a) = self.accepted {
                let predicted = a.position + a.velocity * (m.stamp - a.stamp);
                if (m.position - predicted).norm() > OUTLIER_GATE {
                    self.detect(MOCAP_OUTLIER, t);
                    m = a;
                    clean.mocap_fresh = false;
                }
            }
            if clean.mocap_fresh {
                self.accepted = Some(m);
            }
        } else if let Some(a) = self.accepted {
            m = a;
        }
        let age = t - m.stamp;
        if age > STALE_AGE {
            self.detect(MOCAP_STALE, t);
            m.position += m.velocity * age;
        }
        clean.mocap = m;
        self.watch_gyro(s, clean, age <= STALE_AGE);
        self.watch_encoders(s, clean);
        // FT spikes.
        for k in 0..2 {
            let r = s.ft[k];
            let (accepted, held) = self.ft[k];
            let jump = |a: &Wrench| (r.force - a.force).norm() > SPIKE_GATE;
            let out = match (accepted, held) {
                (Some(a), None) if jump(&a) => {
                    self.ft[k].1 = Some(r);
                    a
                }
                (Some(a), Some(h)) => {
                    self.ft[k].1 = None;
                    if jump(&a) && (r.force - h.force).norm() <= SPIKE_GATE {
                        r // a step: it stayed
                    } else if jump(&a) {
                        self.ft[k].1 = Some(r);
                        a
                    } else {
                        self.detect(FT_SPIKE, t); // back at once: the held one was a spike
                        r
                    }
                }
                _ => r,
            };
            if self.ft[k].1.is_none() {
                self.ft[k].0 = Some(out);
            }
            clean.ft[k] = out;
        }
    }
}

#[cfg(test)]
mod tests;
