//! The online pivot estimator on synthetic data: noisy arcs with a known centre and radius,
//! degenerate input (no motion, a straight line, NaN) and the moment fit on an exact moment law.

use hydrus_core::control::pivot_estimator::{PivotEstimator, PivotEstimatorParams};

/// A seeded standard-normal stream (xorshift64* and Box–Muller), independent of any crate.
struct Normal(u64);

impl Normal {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn sample(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

const CENTRE: [f64; 2] = [0.42, 0.07];
const RADIUS: f64 = 1.01;

/// An estimator whose prior is 3 cm off in the centre (x and z) and in the radius, each with a
/// prior standard deviation of 5 cm, and otherwise the default settings but `noise` and
/// `spacing`.
fn estimator_with(noise: f64, spacing: f64) -> PivotEstimator {
    let prior = [CENTRE[0] + 0.03, CENTRE[1] - 0.03];
    let p = PivotEstimatorParams {
        noise,
        spacing,
        prior_sigma: [0.05; 3],
        ..PivotEstimatorParams::default()
    };
    PivotEstimator::new(&p, prior, RADIUS + 0.03, [1.0, 0.1], 9.81).unwrap()
}

/// The estimator with the default settings and the same prior.
fn estimator() -> PivotEstimator {
    let p = PivotEstimatorParams::default();
    estimator_with(p.noise, p.spacing)
}

/// Feeds the arc from `start` over `span` (degrees) at 1 kHz and 5°/s with noise `sigma` m.
fn feed_arc(e: &mut PivotEstimator, start_deg: f64, span_deg: f64, sigma: f64, seed: u64) {
    let mut n = Normal(seed);
    let steps = (span_deg / 5.0 * 1000.0) as usize;
    for k in 0..=steps {
        let phi = (start_deg + span_deg * k as f64 / steps as f64).to_radians();
        let g = [
            CENTRE[0] + RADIUS * phi.cos() + sigma * n.sample(),
            CENTRE[1] + RADIUS * phi.sin() + sigma * n.sample(),
        ];
        e.observe_grasp(g);
    }
}

/// Feeds `span_deg` of arc from `start_deg` with noise `sigma` and returns the worst centre and
/// radius errors over 5 seeds and 2 starting angles, asserting the estimate is usable.
fn worst_error(sigma: f64, spacing: f64, span_deg: f64) -> (f64, f64) {
    let mut worst = (0.0f64, 0.0f64);
    for seed in 1..=5u64 {
        for start in [5.0, 40.0] {
            let mut e = estimator_with(sigma.max(1e-4), spacing);
            feed_arc(&mut e, start, span_deg, sigma, seed);
            let est = e.estimate();
            assert!(est.usable, "seed {seed}, start {start}: {est:?}");
            let dc = (est.pivot[0] - CENTRE[0]).hypot(est.pivot[1] - CENTRE[1]);
            let dr = (est.radius - RADIUS).abs();
            assert!((est.arc_deg - span_deg).abs() < 1.0, "{est:?}");
            // The residual is the sample noise seen along the radius, ~σ.
            assert!(est.residual > 0.5 * sigma && est.residual < 1.5 * sigma, "{est:?}");
            // The reported uncertainty covers the error.
            assert!(dc < 4.0 * est.sigma * 2f64.sqrt() && dr < 4.0 * est.sigma, "{est:?}");
            worst = (worst.0.max(dc), worst.1.max(dr));
        }
    }
    worst
}

#[test]
fn twenty_degrees_of_noisy_arc_give_the_centre_and_radius_to_2_mm() {
    // White noise of 0.1 mm per axis at 1 kHz, every sample used: 4000 samples over 20°, a
    // prior 3 cm off. (On a 20° arc the centre and the radius are poorly separated: even the
    // exact batch fit of 4000 samples with 0.3 mm noise is off by up to 2.2 mm.)
    let (dc, dr) = worst_error(0.0001, 1e-6, 20.0);
    assert!(dc < 0.002 && dr < 0.002, "{dc} m, {dr} m");
}

#[test]
fn at_the_motion_capture_noise_the_reported_sigma_covers_the_error() {
    // 1 mm noise (the motion capture's) with the default 1 mm spacing, over 60°: the error
    // (bounded by 4 σ in `worst_error`) is a few millimetres, as the statistics allow.
    let (dc, dr) = worst_error(0.001, PivotEstimatorParams::default().spacing, 60.0);
    assert!(dc < 0.005 && dr < 0.005, "{dc} m, {dr} m");
}

#[test]
fn a_box_whose_moment_is_within_the_ft_noise_keeps_the_prior() {
    // The 60° arc that makes the fit usable above; the believed moment term m a decides: m g a
    // against min_moment_snr × moment_noise (3 × 0.3 N m = 0.9 N m, m a = 0.0917 kg m), just
    // below and just above.
    let p = PivotEstimatorParams { prior_sigma: [0.05; 3], ..PivotEstimatorParams::default() };
    let threshold = p.min_moment_snr * p.moment_noise / 9.81;
    let prior = [CENTRE[0] + 0.03, CENTRE[1] - 0.03];
    for (ma, conditioned) in [(0.999 * threshold, false), (1.001 * threshold, true)] {
        let mut e = PivotEstimator::new(&p, prior, RADIUS + 0.03, [ma, 0.0], 9.81).unwrap();
        feed_arc(&mut e, 5.0, 60.0, 0.001, 4);
        let est = e.estimate();
        assert_eq!(e.conditioned(), conditioned, "m a = {ma}");
        assert_eq!(est.usable, conditioned, "m a = {ma}: {est:?}");
        if !conditioned {
            assert_eq!((est.pivot, est.radius), (prior, RADIUS + 0.03));
            // The fit itself ran (and found the circle): only its use is refused.
            let (c, r) = e.arc().estimate();
            assert!((c[0] - CENTRE[0]).hypot(c[1] - CENTRE[1]) < 0.01 && (r - RADIUS).abs() < 0.01);
        }
    }
    // 0 switches the rule off: even a weightless belief uses the fit.
    let off = PivotEstimatorParams { min_moment_snr: 0.0, ..p.clone() };
    let mut e = PivotEstimator::new(&off, prior, RADIUS + 0.03, [0.0, 0.0], 9.81).unwrap();
    feed_arc(&mut e, 5.0, 60.0, 0.001, 4);
    assert!(e.estimate().usable);
    let bad = PivotEstimatorParams { min_moment_snr: -1.0, ..p };
    let err = PivotEstimator::new(&bad, prior, 1.0, [1.0, 0.0], 9.81).unwrap_err().to_string();
    assert!(err.contains("estimator.min_moment_snr"), "{err}");
}

#[test]
fn a_short_arc_keeps_the_prior() {
    let mut e = estimator();
    feed_arc(&mut e, 5.0, 2.0, 0.001, 3);
    let est = e.estimate();
    assert!(!est.usable);
    assert_eq!(est.pivot, [CENTRE[0] + 0.03, CENTRE[1] - 0.03]);
    assert_eq!(est.radius, RADIUS + 0.03);
}

#[test]
fn degenerate_input_keeps_the_prior_and_gives_no_nan() {
    let prior = ([CENTRE[0] + 0.03, CENTRE[1] - 0.03], RADIUS + 0.03);
    // No motion: one point over and over.
    let mut still = estimator();
    let mut n = Normal(7);
    for _ in 0..20_000 {
        still.observe_grasp([1.4 + 1e-4 * n.sample(), 0.3 + 1e-4 * n.sample()]);
    }
    // A straight line 0.4 m long (as long as a 23° arc).
    let mut line = estimator();
    for k in 0..=4000 {
        let s = k as f64 / 4000.0;
        line.observe_grasp([1.45 - 0.1 * s, 0.10 + 0.39 * s]);
    }
    // NaN and infinite samples, and NaN forces.
    let mut nan = estimator();
    for k in 0..1000 {
        let v = if k % 2 == 0 { f64::NAN } else { f64::INFINITY };
        nan.observe_grasp([v, 0.2]);
        nan.observe_force([v, 0.2], [1.0, v], 0.3, k as f64);
        nan.observe_force([1.0, 0.2], [1.0, 2.0], f64::NAN, k as f64 + 0.5);
    }
    for (name, e) in [("still", &still), ("line", &line), ("nan", &nan)] {
        let est = e.estimate();
        assert!(!est.usable, "{name}: {est:?}");
        assert_eq!((est.pivot, est.radius), prior, "{name}");
        let all = [est.arc_deg, est.residual, est.sigma, est.moment];
        assert!(all.iter().all(|v| v.is_finite()), "{name}: {est:?}");
        let (c, r) = e.arc().estimate();
        assert!(c.iter().all(|v| v.is_finite()) && r.is_finite(), "{name}");
    }
    assert_eq!(nan.arc().samples(), 0);
    assert_eq!(nan.moment().samples(), 0);
    assert!(still.arc().samples() <= 1);
}

#[test]
fn the_moment_fit_recovers_the_box_moment_from_the_grasp_force() {
    // A box with its centre of gravity at (a, b) = (0.54, 0.06) m and mass 1.8 kg, held at the
    // grasp point by exactly the tangential force that balances it, plus a radial squeeze.
    let (a, b, m, g) = (0.54, 0.06, 1.8, 9.81);
    let mut e = PivotEstimator::new(
        &PivotEstimatorParams::default(),
        [0.0, 0.0],
        RADIUS,
        [1.2 * m * a, m * b],
        g,
    )
    .unwrap();
    let mut n = Normal(11);
    let phi0 = 0.06f64;
    for k in 0..=16_000 {
        let theta = (8.0 + 80.0 * k as f64 / 16_000.0).to_radians();
        let (s, c) = (theta + phi0).sin_cos();
        let r = [RADIUS * c, RADIUS * s];
        let moment = m * g * (a * theta.cos() - b * theta.sin());
        // f = (moment / R) along the tangent (−sin, cos) plus 3 N radially, with noise.
        let ft = moment / RADIUS;
        let f = [-ft * s + 3.0 * c + 0.05 * n.sample(), ft * c + 3.0 * s + 0.05 * n.sample()];
        e.observe_force(r, f, theta, k as f64 * 0.001);
    }
    let est = e.moment().estimate();
    assert!((est[0] - m * a).abs() < 0.01 * m * a, "{est:?}");
    assert!((est[1] - m * b).abs() < 0.01, "{est:?}");
    assert!((e.estimate().moment - m * g * a).abs() < 0.01 * m * g * a);
}
