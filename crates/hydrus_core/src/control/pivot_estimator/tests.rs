//! Tests of the pivot estimator.

use super::*;

/// Whether the fit of [`slid_fit`] calls the edge sliding.
fn slides(slide: f64) -> bool {
    slid_fit(slide).sliding()
}

/// The fit (the mission's defaults: 2 mm sample noise, the prior's sigmas) of grasp-point
/// samples over 40° of a 1 m arc with 1 mm noise per axis (uniform, deterministic), the
/// edge moving along x by `slide` m over the first quarter of it.
fn slid_fit(slide: f64) -> ArcFit {
    let mut f = ArcFit::from_params([0.0, 0.0], 1.0, &PivotEstimatorParams::default());
    let uniform = |k: f64| ((k * 12.9898).sin() * 43758.5453).fract().abs() - 0.5;
    let e = 0.001 * 12f64.sqrt();
    for k in 0..=2000 {
        let s = k as f64 / 2000.0;
        let a = 40f64.to_radians() * s;
        let n = [uniform(2.0 * k as f64), uniform(2.0 * k as f64 + 1.0)];
        // The edge slides over the first quarter of the arc, then holds (it left the patch).
        let x0 = slide * (4.0 * s).min(1.0);
        f.update([x0 + a.cos() + e * n[0], a.sin() + e * n[1]]);
    }
    f
}

#[test]
fn a_fixed_edge_does_not_slide_and_a_sliding_one_does() {
    assert!(!slides(0.0));
    assert!(slides(0.05));
}

#[test]
fn an_edge_that_crept_early_on_the_arc_is_found_by_the_height_of_its_fit() {
    // 3 mm away from the grasp over the first 10 degrees (as on the slippery floor), then
    // held: the fit follows it sample by sample (its residual and innovations those of a
    // fixed edge), and the short arc's trade between centre and radius takes its centre
    // below the floor, off the prior's height by more than SLIDE_HEIGHT of the prior's
    // 5 mm, where a fixed edge's stays.
    let p = PivotEstimatorParams::default();
    let gate = SLIDE_HEIGHT * p.prior_sigma[1];
    let (fixed, crept) = (slid_fit(0.0), slid_fit(-0.003));
    assert!(fixed.estimate().0[1].abs() < gate / 2.0, "{:?}", fixed.estimate());
    let (c, _) = crept.estimate();
    assert!(c[1] < -gate, "centre {c:?}");
    assert!(crept.residual_rms() <= SLIDE_RESIDUAL * p.noise, "{}", crept.residual_rms());
    assert!(crept.slide_statistic().abs() <= SLIDE_GATE, "{}", crept.slide_statistic());
    assert!(crept.sliding() && !fixed.sliding());
}

#[test]
fn a_sample_on_the_prior_circle_changes_nothing() {
    let mut f = ArcFit::new([0.0, 0.0], 1.0, [0.05; 3], 0.002, 0.004, 6.0);
    f.update([1.0, 0.0]);
    let (c, r) = f.estimate();
    assert!(c[0].abs() < 1e-15 && c[1].abs() < 1e-15 && (r - 1.0).abs() < 1e-15);
}

#[test]
fn moment_fit_recovers_exact_moments() {
    let mut m = MomentFit::new([0.5, 0.1], 0.3, 0.01, 9.81);
    for k in 0..200 {
        let th = (k as f64 * 0.4).to_radians();
        m.update(th, 9.81 * (1.2 * th.cos() - 0.08 * th.sin()));
    }
    let e = m.estimate();
    assert!((e[0] - 1.2).abs() < 1e-3 && (e[1] - 0.08).abs() < 1e-3, "{e:?}");
}

/// The paper box's moment terms (m a, m b) = (1.06 kg · 0.54 m, 1.06 kg · 0.13 m), kg·m, and
/// its exact moment at θ, N·m.
const PAPER: [f64; 2] = [1.06 * 0.54, 1.06 * 0.13];
fn paper_moment(th: f64) -> f64 {
    9.81 * (PAPER[0] * th.cos() - PAPER[1] * th.sin())
}

/// θ of sample `k` of a pivot sampled every 0.05° from 6°, rad.
fn angle(k: usize) -> f64 {
    (6.0 + k as f64 * 0.05).to_radians()
}

#[test]
fn the_moment_gate_learns_a_wrong_belief_but_not_a_push() {
    // The mission's fit (noise 0.3 N·m, gate 0.2 N·m + 6 σ) believing a box 20 % lighter:
    // the gate is wide while the fit is near its prior, so the belief is corrected.
    let p = PivotEstimatorParams::default();
    let prior = [0.8 * PAPER[0], 0.8 * PAPER[1]];
    let sigma = p.moment_prior_fraction * prior[0];
    let fit = |gate: f64| {
        MomentFit::new(prior, sigma, p.moment_noise, 9.81).with_gate(gate, p.outlier_sigma)
    };
    let mut m = fit(p.moment_gate);
    for k in 0..400 {
        assert!(m.update(angle(k), paper_moment(angle(k))), "sample {k} gated");
    }
    let learnt = m.estimate()[0];
    assert!((learnt - PAPER[0]).abs() < 0.01 * PAPER[0], "m a {learnt}");
    // A push adding 0.8 N·m for 3 s (150 samples at 0.02 s): every sample gated, the
    // estimate untouched; the clean samples after it are used again.
    let before = m.estimate();
    for k in 400..550 {
        assert!(!m.update(angle(k), paper_moment(angle(k)) + 0.8));
        assert!((m.innovation() - 0.8).abs() < 0.01, "{}", m.innovation());
    }
    assert_eq!((m.gated(), m.estimate()), (150, before));
    assert!(m.update(angle(550), paper_moment(angle(550))));
    // Without the gate the same push takes m g a down by more than the 3 % that re-plans.
    let mut open = fit(f64::INFINITY);
    for k in 0..550 {
        let push = if k >= 400 { 0.8 } else { 0.0 };
        open.update(angle(k), paper_moment(angle(k)) + push);
    }
    let drop = 1.0 - open.estimate()[0] / learnt;
    assert!(drop > 0.03, "{drop}");
}

#[test]
fn the_unexplained_force_is_the_gated_moment_along_the_tangent() {
    let p = PivotEstimatorParams::default();
    let mut e = PivotEstimator::new(&p, [0.0, 0.0], 1.038, PAPER, 9.81).unwrap();
    // The grasp point at box coordinates (1.03, 0.13) and a force with the exact moment
    // about the edge (along the tangent) plus a radial squeeze that adds none.
    let sample = |e: &mut PivotEstimator, k: usize, extra: f64| {
        let th = angle(k);
        let g = [1.03 * th.cos() - 0.13 * th.sin(), 1.03 * th.sin() + 0.13 * th.cos()];
        let r2 = g[0] * g[0] + g[1] * g[1];
        let m = (paper_moment(th) + extra) / r2;
        let f = [-g[1] * m + 0.5 * g[0], g[0] * m + 0.5 * g[1]];
        e.observe_force(g, f, th, k as f64 * p.moment_interval);
        (g, f)
    };
    for k in 0..100 {
        sample(&mut e, k, 0.0);
        assert_eq!(e.unexplained_force(), [0.0; 2]);
    }
    let (g, _) = sample(&mut e, 100, 0.8);
    let u = e.unexplained_force();
    let moment = g[0] * u[1] - g[1] * u[0];
    assert!((moment - 0.8).abs() < 1e-3, "{moment}");
    assert!((g[0] * u[0] + g[1] * u[1]).abs() < 1e-12, "not tangential: {u:?}");
    sample(&mut e, 101, 0.0);
    assert_eq!(e.unexplained_force(), [0.0; 2]);
}
