//! The free-grid evaluator against the model, row by row.
use super::*;
use crate::params::RobotParams;

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

fn check_against_model(params: RobotParams, rows: usize, span: f64, collisions: bool) {
    let model = RobotModel::new(params).unwrap();
    let nj = model.n_links() - 1;
    let mut seed = 7u64;
    let mut q: Vec<f64> = (0..rows * nj).map(|_| (2.0 * lcg(&mut seed) - 1.0) * span).collect();
    // A singular row (straight line) and rows exactly at the joint limits.
    q[..nj].fill(0.0);
    q[nj..2 * nj].fill(std::f64::consts::FRAC_PI_2);
    let n = model.n_links();
    let mut g = GridEvaluation::default();
    model.evaluate_grid_into(&q, &mut g, true).unwrap();
    // The unfused kernel (CPUs without FMA) agrees with the fused one to rounding.
    let mut plain = g.clone();
    let out = GridOutput {
        hover_thrust: &mut plain.hover_thrust,
        thrust_variance: &mut plain.thrust_variance,
        authority: &mut plain.authority,
        reason: &mut plain.reason,
        feasible: &mut plain.feasible,
        joint_torque: &mut plain.joint_torque,
    };
    grid_with(&model, &q, out, false).unwrap();
    assert_eq!(plain.reason, g.reason);
    // Without the joint statics: the same hover quantities, no torques.
    let mut lean = GridEvaluation::default();
    model.evaluate_grid_into(&q, &mut lean, false).unwrap();
    assert!(lean.joint_torque.is_empty());
    assert_eq!(lean.hover_thrust, g.hover_thrust);
    assert_eq!(lean.authority, g.authority);
    assert_eq!(lean.reason, g.reason);
    for (a, b) in plain.hover_thrust.iter().zip(&g.hover_thrust) {
        assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{a} vs {b}");
    }
    for (a, b) in plain.authority.iter().zip(&g.authority) {
        assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{a} vs {b}");
    }
    let mut kinds = [0usize; 5];
    for r in 0..rows {
        let c = model.at(&q[r * nj..(r + 1) * nj], Vector3::zeros(), Vector3::zeros()).unwrap();
        let code = reason_code(c.infeasibility.as_ref());
        assert_eq!(g.reason[r], code, "row {r}: {:?}", c.infeasibility);
        assert_eq!(g.feasible[r], code == 0, "row {r}");
        kinds[code as usize] += 1;
        for i in 0..n {
            let (a, b) = (g.hover_thrust[r * n + i], c.hover_thrust[i]);
            assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "row {r} thrust {a} vs {b}");
        }
        let v = c.thrust_variance;
        assert!((g.thrust_variance[r] - v).abs() <= 1e-9 * (1.0 + v), "row {r}");
        for k in 0..3 {
            let (a, b) = (g.authority[r * 3 + k], c.authority[k]);
            assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "row {r} authority {a} vs {b}");
        }
        for j in 0..nj {
            let (a, b) = (g.joint_torque[r * nj + j], c.joint_torque[j]);
            assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "row {r} torque {a} vs {b}");
        }
    }
    assert!(kinds[0] > 0 && kinds[1] > 0 && kinds[3] > 0, "{kinds:?}");
    assert_eq!(kinds[2] > 0, collisions, "{kinds:?}");
}

#[test]
fn quad_kernel_agrees_with_the_model() {
    check_against_model(RobotParams::default(), 20_003, 2.0, true);
}

#[test]
fn quad_kernel_without_end_effectors_agrees_with_the_model() {
    check_against_model(RobotParams::hydrus(4, false).unwrap(), 5_001, 1.8, false);
}

#[test]
fn generic_path_agrees_with_the_model() {
    check_against_model(RobotParams::hydrus(6, true).unwrap(), 503, 1.8, true);
}

#[test]
fn bad_batches_name_the_field() {
    let model = RobotModel::new(RobotParams::default()).unwrap();
    let e = model.evaluate_grid(&[1.0; 7]).unwrap_err().to_string();
    assert!(e.contains("q_batch"), "{e}");
    let mut q = vec![1.0; 3 * 10_000];
    q[3 * 9_000 + 1] = f64::NAN;
    let e = model.evaluate_grid(&q).unwrap_err().to_string();
    assert!(e.contains("q_batch[9000, 1]"), "{e}");
}
