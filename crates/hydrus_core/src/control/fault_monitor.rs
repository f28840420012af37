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
//! Each detection is logged once per episode of the fault (kind and time).

use crate::control::{MocapSample, Sensors, Wrench};

/// The age beyond which a motion-capture sample counts as stale, s (2.5 periods at 100 Hz).
pub const STALE_AGE: f64 = 0.025;

/// Distance of a new motion-capture sample from the prediction beyond which it is an outlier,
/// m (30 times the system's 1 mm noise).
pub const OUTLIER_GATE: f64 = 0.03;

/// One-tick jump of an FT force reading beyond which it may be a spike, N (the sensor's own
/// 5 ms low-pass lets a real contact change by at most a fifth of itself per tick).
pub const SPIKE_GATE: f64 = 4.0;

/// How long without a detection ends an episode of a fault, s.
const EPISODE_GAP: f64 = 0.5;

/// One detection: what and when.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// `mocap_stale`, `mocap_outlier`, `ft_spike` or `edge_slide`.
    pub kind: &'static str,
    /// When, s.
    pub time: f64,
}

/// The monitor (see the module docs).
#[derive(Debug, Clone, Default)]
pub struct FaultMonitor {
    /// The last accepted motion-capture sample.
    accepted: Option<MocapSample>,
    /// Per FT sensor: the last accepted reading and a reading held back as a possible spike.
    ft: [(Option<Wrench>, Option<Wrench>); 2],
    /// When each kind was last detected, s (for the episodes).
    last_seen: [Option<f64>; 4],
    /// The detections, in time order.
    detections: Vec<Detection>,
}

const KINDS: [&str; 4] = ["mocap_stale", "mocap_outlier", "ft_spike", "edge_slide"];

impl FaultMonitor {
    /// The detections so far, in time order (one per episode of each kind).
    pub fn detections(&self) -> &[Detection] {
        &self.detections
    }

    /// Logs a sliding pivot edge at `t` (the mission's estimator sees it, not the sensors).
    pub fn detect_edge_slide(&mut self, t: f64) {
        self.detect(3, t);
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
                    self.detect(1, t);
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
            self.detect(0, t);
            m.position += m.velocity * age;
        }
        clean.mocap = m;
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
                        self.detect(2, t); // back at once: the held one was a spike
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
}
