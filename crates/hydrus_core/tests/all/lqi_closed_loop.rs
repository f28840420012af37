//! The LQI of the real HYDRUS: strictly stable closed loop at every feasible shape of a grid,
//! an error (not garbage) where the allocation is singular.

use hydrus_core::control::lqi::{LqiDesigner, LqiWeights, lqi_system};
use hydrus_core::{RobotModel, RobotParams};
use nalgebra::Vector3;

#[test]
fn closed_loop_is_strictly_stable_on_a_grid_of_feasible_shapes() {
    let model = RobotModel::new(RobotParams::default()).unwrap();
    let mut designer = LqiDesigner::new(LqiWeights::default()).unwrap();
    let grid: Vec<f64> = (-6..=6).map(|k| k as f64 * 0.25).collect();
    let (mut feasible, mut worst) = (0, f64::NEG_INFINITY);
    for &a in &grid {
        for &b in &grid {
            for &c in &grid {
                let cfg = model.at(&[a, b, c], Vector3::zeros(), Vector3::zeros()).unwrap();
                if !cfg.is_feasible() {
                    continue;
                }
                feasible += 1;
                let g = designer.design(&cfg).unwrap();
                assert!(g.residual <= 1e-9, "residual {} at {:?}", g.residual, cfg.q);
                assert!(g.abscissa < 0.0, "unstable at {:?}: {}", cfg.q, g.abscissa);
                // Independent check of the closed loop from the design matrices.
                let (am, bm, _, _) = lqi_system(&cfg, &LqiWeights::default()).unwrap();
                let eig = (&am - &bm * &g.k).complex_eigenvalues();
                let re = eig.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
                assert!(re < 0.0);
                worst = worst.max(re);
            }
        }
    }
    eprintln!("{feasible} feasible shapes; slowest closed-loop pole at Re = {worst:.4} 1/s");
    assert!(feasible > 100);
}

#[test]
fn singular_shape_is_an_error_not_garbage() {
    let model = RobotModel::new(RobotParams::default()).unwrap();
    let mut designer = LqiDesigner::new(LqiWeights::default()).unwrap();
    let cfg = model.at(&[0.0; 3], Vector3::zeros(), Vector3::zeros()).unwrap();
    let e = designer.design(&cfg).unwrap_err().to_string();
    assert!(e.contains("stabilisable") || e.contains("LQI"), "{e}");
}
