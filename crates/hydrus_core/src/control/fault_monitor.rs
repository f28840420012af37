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
//!   about a fixed edge.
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
//! Each detection is logged once per episode of the fault (kind and time).

use nalgebra::Vector3;

use crate::control::{MocapSample, Sensors, Wrench};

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

/// Time constant of the force residual's low-pass, s.
pub const RESIDUAL_FILTER: f64 = 1.0;

/// Horizontal force residual beyond which an FT sensor is taken to be biased, N (a healthy
/// robot's stays within 0.02 N; a 0.2 N bias reads 0.2 N).
pub const FT_BIAS_GATE: f64 = 0.12;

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
    /// `weak_rotor`, `ft_dropout`, `ft_saturation` or `gyro_bias`.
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
    /// Per rotor, the low-passed share of its command it does not give, 1 (see
    /// [`FaultMonitor::observe_thrust_shares`]), and when they were last observed, s.
    shares: (Vec<f64>, Option<f64>),
    /// The shares low-passed with [`LOSS_FILTER`], 1.
    fast_shares: Vec<f64>,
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
    /// When each kind was last detected, s (for the episodes).
    last_seen: [Option<f64>; 10],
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

/// The detection kinds, by index.
const KINDS: [&str; 10] = [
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
        let dt = self.servo_time.map_or(0.0, |t0| (t - t0).max(0.0));
        self.servo_time = Some(t);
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
        let dt = w.last.map_or(0.0, |t0| (t - t0).max(0.0));
        let ForceWatch { filtered, since, armed_since, .. } = w;
        w.last = Some(t);
        if !armed {
            // The filters start afresh when the watch is armed: nothing of the ground phase.
            *w = ForceWatch { last: Some(t), ..ForceWatch::default() };
            self.shares.0.clear();
            return;
        }
        let f = match filtered {
            Some(f) => {
                *f += (r - *f) * follow(dt, RESIDUAL_FILTER);
                *f
            }
            None => *filtered.insert(r),
        };
        let fast = match &mut w.fast {
            Some(f) => {
                *f += (r - *f) * follow(dt, LOSS_FILTER);
                *f
            }
            None => *w.fast.insert(r),
        };
        if t - *armed_since.get_or_insert(t) < RESIDUAL_SETTLE {
            return;
        }
        // A lost rotor's deficit is a step that stays: the slow residual follows it past the
        // weak rotor's gate, where a transient (a delayed command's swing) averages out.
        // And it is along the thrust: a push on the robot (or what it makes the accelerometer
        // read as the robot swings) is across it.
        let stays = f.z < -WEAK_ROTOR_GATE;
        let along = fast.xy().norm() < -fast.z / 2.0;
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
        let dt = last.map_or(0.0, |t0| (t - t0).max(0.0));
        *last = Some(t);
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
        }
        // Once found, the estimate follows the filter (it has not settled at the finding): the
        // fast one while it reads a loss, the slow one for what a rotor has left (the fast
        // shares are not steady enough for that).
        if let Some(w) = self.weak.as_mut() {
            let fast = 1.0 - self.fast_shares[w.rotor];
            let slow = 1.0 - self.shares.0[w.rotor];
            w.efficiency = if w.fast && fast < LOST_BELOW { fast } else { slow };
        }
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
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// A gyro biased by `bias` (rad/s, body) from `start` s, the motion capture's rate noisy,
    /// over 6 s at 1 kHz: the detections and the last cleaned gyro reading (true rate 0).
    fn gyro_watch(bias: Vector3<f64>, start: f64) -> (Vec<Detection>, Vector3<f64>) {
        let (mut m, mut clean) = (FaultMonitor::default(), Sensors::default());
        for k in 0..6000 {
            let t = k as f64 * 1e-3;
            let mut s = sensors(t, 0.0, k % 10 == 0, (k - k % 10) as f64 * 1e-3);
            s.imu.gyro = if t >= start { bias } else { Vector3::zeros() };
            // A deterministic stand-in for the 5 mrad/s noise of the motion capture's rate.
            s.mocap.angular_velocity = Vector3::new(0.005, -0.005, 0.005) * (k as f64).sin();
            m.filter(&s, &mut clean);
        }
        (m.detections().to_vec(), clean.imu.gyro)
    }

    #[test]
    fn a_biased_gyro_is_found_and_its_bias_taken_off() {
        let (none, g) = gyro_watch(Vector3::zeros(), 0.0);
        assert!(none.is_empty() && g == Vector3::zeros(), "{none:?}");
        let bias = Vector3::new(0.0, 0.005, 0.0);
        let (found, g) = gyro_watch(bias, 3.0);
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(found[0].kind, "gyro_bias");
        // The filter from 3 s reaches the gate at 3 + ln(5 / 2) s, then held 0.5 s.
        let at = 3.0 + (0.005f64 / (0.005 - GYRO_BIAS_GATE)).ln() * RESIDUAL_FILTER + 0.5;
        assert!((found[0].time - at).abs() < 0.05, "{} vs {at}", found[0].time);
        assert!(g.norm() < 0.1 * bias.norm(), "cleaned gyro {g:?}");
    }

    fn sensors(t: f64, x: f64, fresh: bool, stamp: f64) -> Sensors {
        let mut s = Sensors { time: t, mocap_fresh: fresh, ..Sensors::default() };
        s.mocap.position = Vector3::new(x, 0.0, 1.0);
        s.mocap.velocity = Vector3::new(1.0, 0.0, 0.0);
        s.mocap.stamp = stamp;
        s
    }

    #[test]
    fn a_healthy_stream_passes_unchanged() {
        let mut m = FaultMonitor::default();
        for k in 0..200 {
            let t = k as f64 * 0.001;
            let stamp = (t / 0.01).floor() * 0.01;
            let s = sensors(t, stamp, k % 10 == 0, stamp);
            let mut clean = Sensors::default();
            m.filter(&s, &mut clean);
            assert_eq!(clean, s);
        }
        assert!(m.detections().is_empty());
    }

    /// The cleaned copy of `s`.
    fn run(m: &mut FaultMonitor, s: &Sensors) -> Sensors {
        let mut clean = Sensors::default();
        m.filter(s, &mut clean);
        clean
    }

    #[test]
    fn a_dropout_is_predicted_through_and_detected_once() {
        let mut m = FaultMonitor::default();
        run(&mut m, &sensors(0.0, 0.0, true, 0.0));
        let clean = run(&mut m, &sensors(0.1, 0.0, false, 0.0)).mocap.position.x;
        assert!((clean - 0.1).abs() < 1e-12, "{clean}");
        run(&mut m, &sensors(0.2, 0.0, false, 0.0));
        assert_eq!(m.detections().len(), 1);
        assert_eq!(m.detections()[0].kind, "mocap_stale");
    }

    #[test]
    fn an_outlier_is_rejected_and_a_spike_dropped_but_a_step_taken() {
        let mut m = FaultMonitor::default();
        run(&mut m, &sensors(0.0, 0.0, true, 0.0));
        let out = run(&mut m, &sensors(0.01, 0.5, true, 0.01)).mocap.position.x;
        assert!(out.abs() < 0.02, "{out}");
        assert_eq!(m.detections()[0].kind, "mocap_outlier");
        let mut f = FaultMonitor::default();
        let ft = |t: f64, fx: f64| {
            let mut s = sensors(t, 0.0, false, t);
            s.ft[0].force = Vector3::new(fx, 0.0, 0.0);
            s
        };
        run(&mut f, &ft(0.0, 1.0));
        assert_eq!(run(&mut f, &ft(0.001, 6.5)).ft[0].force.x, 1.0); // held back
        assert_eq!(run(&mut f, &ft(0.002, 1.0)).ft[0].force.x, 1.0); // it was a spike
        assert_eq!(f.detections().len(), 1);
        run(&mut f, &ft(0.003, 7.0)); // held back
        assert_eq!(run(&mut f, &ft(0.004, 7.1)).ft[0].force.x, 7.1); // it stayed: a step
        assert_eq!(f.detections().len(), 1);
    }

    /// The servo watch at 100 Hz over `secs` s of residuals `r(t)`, armed from `armed_from`:
    /// the detection times.
    fn watch(secs: f64, armed_from: f64, r: impl Fn(f64) -> [f64; 3]) -> Vec<f64> {
        let mut m = FaultMonitor::default();
        for k in 0..(secs * 100.0) as usize {
            let t = k as f64 * 0.01;
            m.observe_servos(t, &r(t), t >= armed_from);
        }
        m.detections().iter().map(|d| d.time).collect()
    }

    #[test]
    fn a_stalled_servo_is_a_step_of_its_residual_that_holds() {
        // A healthy residual: offsets and a slow drift of 0.1 N m/s, noise of 0.2 N m.
        let healthy = |t: f64| {
            let n = 0.2 * ((t * 977.0).sin() * 43758.5).fract();
            [1.0 + 0.1 * t + n, -0.9 - n, -2.2 + 0.05 * t]
        };
        assert!(watch(20.0, 1.0, healthy).is_empty());
        // Joint 1 steps by 4 N m at 7 s: detected once it has held 0.1 s.
        let stall = |t: f64| {
            let mut r = healthy(t);
            r[1] -= if t >= 7.0 { 4.0 } else { 0.0 };
            r
        };
        let at = watch(20.0, 1.0, stall);
        assert_eq!(at.len(), 1, "{at:?}");
        assert!((7.1..7.12).contains(&at[0]), "{at:?}");
        // A blip shorter than the hold is not, nor a step while unarmed.
        let blip = |t: f64| {
            let mut r = healthy(t);
            r[0] += if (7.0..7.05).contains(&t) { 5.0 } else { 0.0 };
            r
        };
        assert!(watch(20.0, 1.0, blip).is_empty());
        assert!(watch(20.0, 30.0, stall).is_empty());
    }

    /// The force residual `r(t)` at 100 Hz for `secs` s, armed from 1 s on: the detections.
    fn residual_watch(secs: f64, r: impl Fn(f64) -> Vector3<f64>) -> Vec<(&'static str, f64)> {
        let mut m = FaultMonitor::default();
        for k in 0..(secs * 100.0) as usize {
            let t = k as f64 * 0.01;
            m.observe_force_residual(t, r(t), t >= 1.0);
        }
        m.detections().iter().map(|d| (d.kind, d.time)).collect()
    }

    #[test]
    fn a_force_residual_tells_a_biased_sensor_from_a_weak_rotor() {
        // Newton's law holds up to noise of 0.4 N per sample: nothing.
        let noise = |t: f64| 0.4 * (((t * 911.0).sin() * 43758.5).fract().abs() - 0.5) * 3.4;
        let healthy = |t: f64| Vector3::new(noise(t), noise(t + 0.3), noise(t + 0.7));
        assert!(residual_watch(20.0, healthy).is_empty());
        // A 0.3 N horizontal residual from 8 s (a biased sensor): found once filtered and held.
        let bias = |t: f64| healthy(t) + Vector3::new(if t >= 8.0 { -0.3 } else { 0.0 }, 0.0, 0.0);
        let found = residual_watch(20.0, bias);
        assert_eq!(found.len(), 1, "{found:?}");
        assert!(found[0].0 == "ft_bias" && (8.5..10.0).contains(&found[0].1), "{found:?}");
        // A 1 N deficit from 8 s (a rotor at 85 %): a weak rotor, not a bias.
        let weak = |t: f64| healthy(t) - Vector3::z() * if t >= 8.0 { 1.0 } else { 0.0 };
        let found = residual_watch(20.0, weak);
        assert!(found.len() == 1 && found[0].0 == "weak_rotor", "{found:?}");
        // A residual before the watch is armed (the legs on the ground until 1 s) counts for
        // nothing.
        let ground = |t: f64| healthy(t) + Vector3::new(if t < 1.0 { 5.0 } else { 0.0 }, 0.0, 0.0);
        assert!(residual_watch(20.0, ground).is_empty());
    }

    #[test]
    fn a_held_ft_reading_is_a_dropout_and_a_held_peak_a_saturation() {
        let reading = |k: usize, peak: Option<f64>| {
            let x = (k as f64 * 0.37).sin();
            let mut w = Wrench {
                force: Vector3::new(1.0 + 0.1 * x, -0.5 * x, 2.0 + x),
                torque: Vector3::new(0.01 * x, 0.0, 0.02),
            };
            if let Some(p) = peak {
                w.force.z = p;
            }
            w
        };
        let watch = |f: &dyn Fn(usize) -> [Wrench; 2], armed: bool| {
            let mut m = FaultMonitor::default();
            for k in 0..100 {
                m.observe_ft_readings(k as f64 * 0.01, &f(k), armed);
            }
            m.detections().iter().map(|d| d.kind).collect::<Vec<_>>()
        };
        assert!(watch(&|k| [reading(k, None), reading(k + 7, None)], true).is_empty());
        let held = |k: usize| [reading(k.min(50), None), reading(k + 7, None)];
        assert_eq!(watch(&held, true), vec!["ft_dropout"]);
        assert!(watch(&held, false).is_empty());
        let clipped = |k: usize| [reading(k, (k >= 50).then_some(-5.0)), reading(k + 7, None)];
        assert_eq!(watch(&clipped, true), vec!["ft_saturation"]);
    }
}
