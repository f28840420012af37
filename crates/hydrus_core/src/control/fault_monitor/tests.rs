//! The fault monitor's detections and ride-through, on synthetic signals.

use super::*;
use actuation::Feed;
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

#[test]
fn a_lateral_load_is_found_once_the_carry_has_settled() {
    // The lateral force over 3 s at 1 kHz (carried from 0 s on): the detection times.
    let watch = |f: &dyn Fn(f64) -> f64, carried: &dyn Fn(f64) -> bool| {
        let mut m = FaultMonitor::default();
        let mut on = Vec::new();
        for k in 0..3000 {
            let t = k as f64 * 1e-3;
            if m.observe_lateral_force(t, f(t), carried(t)) && on.is_empty() {
                on.push(t);
            }
        }
        (on, m.detections().len())
    };
    let always = |_: f64| true;
    // Healthy: 0.05 N of noise never fires, nor the lift-off's transient before the settle.
    assert_eq!(watch(&|t| 0.05 * (t * 377.0).sin(), &always), (vec![], 0));
    assert_eq!(watch(&|t| if t < 0.9 { 1.3 } else { 0.0 }, &always), (vec![], 0));
    // A 0.5 N load from 2 s is found after the hold, either sign.
    for sign in [1.0, -1.0] {
        let (on, n) = watch(&|t| if t >= 2.0 { sign * 0.5 } else { 0.0 }, &always);
        assert_eq!(n, 1);
        assert!((on[0] - 2.0 - LATERAL_HOLD).abs() < 1.5e-3, "{on:?}");
    }
    // Not carried, nothing: the settle starts again when the carry does.
    let (on, _) = watch(&|_| 0.5, &|t| t >= 1.5);
    assert!((on[0] - 1.5 - LATERAL_SETTLE - LATERAL_HOLD).abs() < 1.5e-3, "{on:?}");
    assert_eq!(watch(&|_| 0.5, &|_| false), (vec![], 0));
}

#[test]
fn a_lateral_drift_is_a_filtered_error_across_held_beyond_its_gate() {
    // The CoG's error across over 4 s at 1 kHz, carried from 0 s on: the first detection time.
    let watch = |e: &dyn Fn(f64) -> f64, carried: &dyn Fn(f64) -> bool| {
        let mut m = FaultMonitor::default();
        for k in 0..4000 {
            let t = k as f64 * 1e-3;
            m.observe_drift(t, e(t), carried(t));
        }
        m.detections().iter().find(|d| d.kind == "lateral_drift").map(|d| d.time)
    };
    let always = |_: f64| true;
    // A healthy carry's 6.5 mm (its largest over 20 seeds), oscillating or steady, never fires;
    // nor a 2 cm error over before the settle, nor a 5 cm outlier of 50 ms.
    assert_eq!(watch(&|t| 0.0065 * (t * 3.0).sin(), &always), None);
    assert_eq!(watch(&|_| 0.0065, &always), None);
    assert_eq!(watch(&|t| if t < 0.9 { 0.02 } else { 0.0 }, &always), None);
    assert_eq!(watch(&|t| if (2.0..2.05).contains(&t) { 0.05 } else { 0.0 }, &always), None);
    // A 2 cm step from 2 s: the filtered error passes the gate at τ ln 2 (half of the step),
    // then the hold; either sign.
    let expected = 2.0 + DRIFT_FILTER * 2f64.ln() + DRIFT_HOLD;
    for sign in [1.0, -1.0] {
        let at = watch(&|t| if t >= 2.0 { sign * 0.02 } else { 0.0 }, &always).expect("found");
        assert!((at - expected).abs() < 3e-3, "{at} against {expected}");
    }
    // Not carried, nothing; a non-finite error disarms the watch like a release.
    assert_eq!(watch(&|_| 0.02, &|_| false), None);
    assert_eq!(watch(&|t| if t < 3.0 { f64::NAN } else { 0.02 }, &always), None);
}

#[test]
fn an_external_force_is_the_free_flights_unexplained_horizontal_force_held_beyond_its_gate() {
    // The residual without the FT forces at the watch's 10 ms over 6 s: the first detection.
    let watch = |r: &dyn Fn(f64) -> Vector3<f64>, armed: &dyn Fn(f64) -> bool| {
        let mut m = FaultMonitor::default();
        for k in 0..600 {
            let t = k as f64 * 0.01;
            m.observe_free_force(t, r(t), armed(t));
        }
        m.detections().iter().find(|d| d.kind == "external_force").map(|d| d.time)
    };
    let always = |_: f64| true;
    // A healthy free flight's 0.032 N (its largest over ten seeds), steady or swinging, never
    // fires; nor a vertical deficit of 1 N (a weak rotor's), nor a 0.3 N push unarmed.
    assert_eq!(watch(&|_| Vector3::new(0.032, 0.0, 0.0), &always), None);
    assert_eq!(watch(&|t| Vector3::new(0.0, 0.03 * (t * 5.0).sin(), 0.0), &always), None);
    assert_eq!(watch(&|_| Vector3::new(0.0, 0.0, -1.0), &always), None);
    assert_eq!(watch(&|_| Vector3::new(0.0, 0.3, 0.0), &|_| false), None);
    // A 0.3 N push across from 3 s: the first-order filter passes the gate at τ ln(F / (F − G)),
    // then the hold.
    let (f, g) = (0.3, EXTERNAL_FORCE_GATE);
    let expected = 3.0 + RESIDUAL_FILTER * (f / (f - g)).ln() + RESIDUAL_HOLD;
    let at = watch(&|t| Vector3::new(0.0, if t >= 3.0 { f } else { 0.0 }, 0.0), &always);
    let at = at.expect("found");
    assert!((at - expected).abs() < 0.02, "{at} against {expected}");
    // Pushed from the start, it waits for the settle; disarmed (the grip closes again) at
    // 1.5 s and armed again at 2 s, its filter and settle start afresh.
    let push = |_: f64| Vector3::new(f, 0.0, 0.0);
    let at = watch(&push, &always).expect("found");
    assert!((at - RESIDUAL_SETTLE - RESIDUAL_HOLD).abs() < 0.015, "{at}");
    let gap = |t: f64| !(1.5..2.0).contains(&t);
    let at = watch(&push, &gap).expect("found");
    assert!((at - 2.0 - RESIDUAL_SETTLE - RESIDUAL_HOLD).abs() < 0.015, "{at}");
    // A non-finite residual disarms it like a closed grip.
    assert_eq!(watch(&|t| if t < 5.0 { Vector3::x() * f64::NAN } else { push(t) }, &always), None);
}

#[test]
fn a_biased_encoder_is_a_step_its_rate_does_not_explain() {
    // Two joints over 3 s at 1 kHz, read by a 13-bit encoder: one swings (1 rad/s peaks, a
    // rate that jumps by 4 rad/s at 1 s as at an impact), the other holds. A `bias` steps on
    // joint `j` from 1.5 s to 2.5 s. Returns the detections and the largest error of the
    // cleaned angles against the unbiased readings, rad.
    let count = std::f64::consts::TAU / 8192.0;
    let run = |bias: f64, j: usize| {
        let (mut m, mut clean) = (FaultMonitor::default(), Sensors::default());
        let mut worst: f64 = 0.0;
        for k in 0..3000 {
            let t = k as f64 * 1e-3;
            let (q, rate) = if t < 1.0 {
                ((t * 6.0).sin() / 6.0, (t * 6.0).cos())
            } else {
                let q1 = (6.0_f64).sin() / 6.0;
                (q1 - 3.0 * (t - 1.0), -3.0)
            };
            let truth = [(q / count).round() * count, 0.3];
            let mut s = sensors(t, 0.0, k % 10 == 0, (k - k % 10) as f64 * 1e-3);
            s.joint_angle = truth.to_vec();
            s.joint_rate = vec![rate, 0.0];
            if (1.5..2.5).contains(&t) {
                s.joint_angle[j] += bias;
            }
            m.filter(&s, &mut clean);
            for (a, b) in clean.joint_angle.iter().zip(truth) {
                worst = worst.max((a - b).abs());
            }
        }
        (m.detections().iter().map(|d| (d.kind, d.time)).collect::<Vec<_>>(), worst)
    };
    // Healthy: quantisation, a swing and a jump of the rate never fire.
    assert_eq!(run(0.0, 0), (vec![], 0.0));
    for (bias, j) in [(0.005, 0), (-0.03, 1)] {
        let (found, worst) = run(bias, j);
        // Found on the tick of each step (on and off), and taken off within a count.
        let times: Vec<f64> = found.iter().map(|d| d.1).collect();
        assert!(found.iter().all(|d| d.0 == "encoder_bias"), "{found:?}");
        assert_eq!(times.len(), 2, "{found:?}");
        assert!((times[0] - 1.5).abs() < 1.5e-3 && (times[1] - 2.5).abs() < 1.5e-3, "{times:?}");
        assert!(worst <= count + 1e-12, "{worst} rad for a bias of {bias} rad");
    }
    // A bias under the gate is not a step.
    assert!(run(0.5 * ENCODER_GATE, 1).0.is_empty());
}

#[test]
fn a_delayed_actuation_is_the_delay_that_explains_the_acceleration() {
    // A thrust command that varies like a controller's (a few incommensurate tones), through
    // the motors' 20 ms lag and `delay` ticks late, makes the vertical acceleration (1/M, plus
    // a deterministic stand-in for the accelerometer's noise); 12 s at 1 kHz, armed from 1 s.
    // Returns when the watch first found a delayed actuation, s.
    let run = |delay: usize, armed_from: f64| {
        let (mut m, lag) = (FaultMonitor::default(), 0.02);
        m.set_rotor_time_constant(lag);
        let (mut given, mut past) = (20.0, vec![20.0; 64]);
        let mut found = None;
        for k in 0..12_000 {
            let t = k as f64 * 1e-3;
            let told =
                20.0 + 0.3 * (t * 37.0).sin() + 0.2 * (t * 91.0).sin() + 0.1 * (t * 211.0).sin();
            past.rotate_right(1);
            past[0] = told;
            given += (past[delay] - given) * (1e-3 / (lag + 1e-3));
            let accel = given / 4.0 - 9.81 + 0.02 * (k as f64 * 1.7).sin();
            let feed = if t >= armed_from { Feed::On } else { Feed::Off };
            m.observe_actuation(t, told, accel, &Vector3::zeros(), feed, true);
            if found.is_none() && m.detections().iter().any(|d| d.kind == "actuation_delay") {
                found = Some(t);
            }
        }
        found
    };
    assert_eq!(run(0, 1.0), None, "no delay");
    assert_eq!(run(4, 1.0), None, "4 ms is under the gate");
    assert_eq!(run(20, 20.0), None, "never armed");
    // 10 and 30 ms: found once the sums have settled and the gate has held.
    for delay in [10, 30] {
        let t = run(delay, 1.0).expect("found");
        assert!((1.0 + actuation::SETTLE..12.0).contains(&t), "{delay} ms found at {t} s");
    }
}

#[test]
fn the_grip_opening_pauses_the_actuation_watch_and_the_free_flight_goes_on_from_its_sums() {
    // The signals of the test above: the acceleration follows the lagged command `delay` ticks
    // late; within `odd` (s) the command's tones are five times larger (a controller answering
    // a load that leaves the grip) and the acceleration follows them `late_in` ticks late. Fed
    // On but for `paused` (s), Paused there. Returns when the watch first found a delay, s.
    let run = |delay: usize, odd: (f64, f64), late_in: usize, paused: (f64, f64)| {
        let (mut m, lag) = (FaultMonitor::default(), 0.02);
        m.set_rotor_time_constant(lag);
        let (mut given, mut past) = (20.0, vec![20.0; 64]);
        for k in 0..12_000 {
            let t = k as f64 * 1e-3;
            let in_odd = (odd.0..odd.1).contains(&t);
            let a = if in_odd { 5.0 } else { 1.0 };
            let tones = 0.3 * (t * 37.0).sin() + 0.2 * (t * 91.0).sin() + 0.1 * (t * 211.0).sin();
            let told = 20.0 + a * tones;
            past.rotate_right(1);
            past[0] = told;
            let d = if in_odd { late_in } else { delay };
            given += (past[d] - given) * (1e-3 / (lag + 1e-3));
            let accel = given / 4.0 - 9.81 + 0.02 * (k as f64 * 1.7).sin();
            let feed = if t < 1.0 {
                Feed::Off
            } else if (paused.0..paused.1).contains(&t) {
                Feed::Paused
            } else {
                Feed::On
            };
            m.observe_actuation(t, told, accel, &Vector3::zeros(), feed, true);
            if let Some(d) = m.detections().iter().find(|d| d.kind == "actuation_delay") {
                return Some(d.time);
            }
        }
        None
    };
    let never = (0.0, 0.0);
    // A healthy robot whose acceleration answers 30 ms late for 1.5 s from 6 s: found when
    // watched, not when paused there, and the healthy flight after the pause does not find it
    // either.
    let release = (6.0, 7.5);
    let t = run(0, release, 30, never).expect("watched through, the odd stretch is a delay");
    assert!(release.0 < t && t < release.1 + 1.0, "found at {t} s");
    assert_eq!(run(0, release, 30, release), None, "paused over it");
    // A 10 ms delay watched from 1 s and paused from 3.5 s, before the sums settle, to 5 s:
    // the watch goes on from its sums, judging at once (a fresh one would judge from 8 s), and
    // finds the delay as soon as it does unpaused less the paused time at most.
    let paused = (3.5, 5.0);
    let fed = run(10, never, 0, never).expect("found unpaused");
    let t = run(10, never, 0, paused).expect("found after the pause");
    assert!(paused.1 < t && t < paused.1 + actuation::SETTLE, "found at {t} s");
    assert!(t <= fed + (paused.1 - paused.0) + 0.1, "found at {t} s, {fed} s unpaused");
}

#[test]
fn a_growing_oscillation_is_found_when_it_outgrows_the_slow_power() {
    // Body rates of a 10 Hz yaw oscillation whose amplitude grows as e^(λ t) from 1 mrad/s at
    // 2 s, on a deterministic stand-in for the gyro's noise; armed from 0. With both powers
    // following p ∝ e^(2λt), the fast one is p / (1 + 2λ FAST) and the slow one
    // p / (1 + 2λ SLOW), so the RMS ratio settles at sqrt((1 + 2λ SLOW) / (1 + 2λ FAST)): beyond
    // the gate for λ above (R² − 1) / (2 (SLOW − R² FAST)) = 1.9 /s, never below it.
    use actuation::{OSC_AMPLITUDE, OSC_FAST, OSC_HOLD, OSC_RATIO, OSC_SLOW};
    let r2 = OSC_RATIO * OSC_RATIO;
    let critical = (r2 - 1.0) / (2.0 * (OSC_SLOW - r2 * OSC_FAST));
    assert!((critical - 1.9).abs() < 0.05, "{critical}");
    let run = |rate: f64, decaying: bool| {
        let mut m = FaultMonitor::default();
        for k in 0..10_000 {
            let t = k as f64 * 1e-3;
            let grow = if decaying {
                // A kick to 0.5 rad/s at 3 s that decays at `rate`.
                if t < 3.0 { 0.0 } else { 0.5 * (-rate * (t - 3.0)).exp() }
            } else {
                (1e-3 * (rate * (t - 2.0)).exp()).min(2.0) * f64::from(u8::from(t >= 2.0))
            };
            let noise = 2e-3 * (k as f64 * 1.7).sin();
            let rates =
                Vector3::new(noise, -noise, grow * (t * 20.0 * std::f64::consts::PI).sin() + noise);
            m.observe_actuation(t, 20.0, 0.0, &rates, Feed::On, true);
            if let Some(d) = m.detections().iter().find(|d| d.kind == "actuation_delay") {
                return Some(d.time);
            }
        }
        None
    };
    assert_eq!(run(1.5, false), None, "growing slower than the gate");
    for rate in [4.0, 7.0] {
        let t = run(rate, false).expect("found");
        // Found once the amplitude is beyond the gate (its RMS is amplitude / √2; the fast
        // power lags it by about 1 / (2λ + 1 / FAST)) and both gates have held.
        let reached = 2.0 + (OSC_AMPLITUDE * 2f64.sqrt() / 1e-3).ln() / rate;
        assert!(
            (reached + OSC_HOLD - 0.05..reached + OSC_HOLD + 0.3).contains(&t),
            "λ = {rate}: {t} s"
        );
    }
    assert_eq!(run(7.0, true), None, "a decaying kick");
}

#[test]
fn a_lost_rotor_is_judged_by_its_lowest_share_while_the_others_saturate() {
    // Rotor 2 of four gives nothing from 8 s: a 16 N deficit, found by the fast residual. Its
    // missing share reads the loss (1.0) at once; 0.1 s later the others saturate and the robot
    // leaves the equilibrium the shares are taken at, and the share sinks to `after` before
    // the estimate is judged (LOSS_SETTLE after the finding). Returns the estimate then.
    let judged = |after: f64, lost: f64| {
        let mut m = FaultMonitor::default();
        let mut found = None;
        for k in 0..1000 {
            let t = k as f64 * 0.01;
            let deficit = if t >= 8.0 { 16.0 * lost } else { 0.0 };
            m.observe_force_residual(t, -Vector3::z() * deficit, t >= 1.0);
            let share = if t < 8.0 {
                0.0
            } else if t < 8.25 {
                lost
            } else {
                after
            };
            m.observe_thrust_shares(t, &[0.0, 0.0, share, 0.0]);
            if let Some(w) = m.weak_rotor() {
                found.get_or_insert(w.time);
                if t - w.time >= LOSS_SETTLE + 0.1 {
                    assert!(w.fast && w.rotor == 2, "{w:?}");
                    return (w.efficiency, w.time);
                }
            }
        }
        panic!("not found: {found:?}")
    };
    // Found within the fast gates (0.1 s held, the filter's 50 ms reaching 3 of 16 N).
    let (k, t) = judged(0.5, 1.0);
    assert!((8.1..8.2).contains(&t), "found at {t} s");
    // The latest share would read 0.5 left: the lowest since the finding says lost.
    assert!(k < LOST_BELOW, "judged {k}");
    // A rotor that keeps 60 % (its share 0.4 throughout) is not lost, and is estimated so.
    let (k, _) = judged(0.4, 0.4);
    assert!(k >= LOST_BELOW, "judged {k}");
}
