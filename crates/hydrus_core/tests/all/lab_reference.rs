//! The default robot, end effectors removed, reproduces the lab's numbers (docs/physics.md §2.3,
//! docs/physics.md §2.1, §2.3) at the three reference configurations.
//!
//! Tolerances: the reference tables print 4–5 significant digits, so masses and inertias are
//! compared to half a unit of the last printed digit (plus the rounding of the lumped table);
//! hover thrust within 0.05 N as the foundation issue asks, and tighter (1e-3 N) where the table
//! prints four decimals.

use approx::assert_abs_diff_eq;
use hydrus_core::{RobotModel, RobotParams};
use nalgebra::Vector3;
use std::f64::consts::FRAC_PI_2;

fn bare() -> RobotModel {
    RobotModel::new(RobotParams::hydrus(4, false).unwrap()).unwrap()
}

struct Reference {
    q: [f64; 3],
    cog_root: [f64; 3],
    inertia: [[f64; 3]; 3],
    rotors: [[f64; 3]; 4],
    thrust: [f64; 4],
}

fn references() -> Vec<Reference> {
    vec![
        Reference {
            q: [FRAC_PI_2; 3],
            cog_root: [0.2948, 0.29837, -0.0057567],
            inertia: [
                [0.23033, 0.00794, -0.00660],
                [0.00794, 0.23588, 0.00581],
                [-0.00660, 0.00581, 0.44866],
            ],
            rotors: [
                [-0.29837, -0.00520, 0.01876],
                [0.00163, -0.30520, 0.01876],
                [0.30163, -0.00520, 0.01876],
                [0.00163, 0.29480, 0.01876],
            ],
            thrust: [9.2307, 8.8147, 9.0322, 9.4482],
        },
        Reference {
            q: [0.785, 1.571, 0.785],
            cog_root: [0.54932, 0.42678, -0.0057567],
            inertia: [
                [0.40041, -0.07126, -0.00808],
                [-0.07126, 0.40712, 0.00717],
                [-0.00808, 0.00717, 0.78997],
            ],
            rotors: [
                [-0.47802, -0.12568, 0.01876],
                [0.03419, -0.33772, 0.01876],
                [0.33413, -0.03772, 0.01876],
                [0.12198, 0.47445, 0.01876],
            ],
            thrust: [9.3039, 8.8129, 8.9590, 9.4500],
        },
        Reference {
            q: [1.2, 0.6, 1.2],
            cog_root: [0.52873, 0.58328, -0.0057567],
            inertia: [
                [0.25060, -0.19884, -0.00333],
                [-0.19884, 0.84309, 0.00784],
                [-0.00333, 0.00784, 1.07614],
            ],
            rotors: [
                [-0.62652, 0.00183, 0.01876],
                [-0.21781, -0.27778, 0.01876],
                [0.32979, -0.10839, 0.01876],
                [0.50923, 0.35316, 0.01876],
            ],
            thrust: [9.3894, 8.7254, 8.8735, 9.5375],
        },
    ]
}

#[test]
fn total_mass_is_the_sum_of_the_urdf_inertials() {
    let c = bare().at(&[FRAC_PI_2; 3], Vector3::zeros(), Vector3::zeros()).unwrap();
    assert_abs_diff_eq!(c.total_mass, 3.7246, epsilon = 5e-5);
}

#[test]
fn mass_properties_rotor_positions_and_hover_thrust_match_the_lab() {
    let m = bare();
    for r in references() {
        let c = m.at(&r.q, Vector3::zeros(), Vector3::zeros()).unwrap();
        for k in 0..3 {
            assert_abs_diff_eq!(c.cog[k], r.cog_root[k], epsilon = 6e-5);
            for l in 0..3 {
                assert_abs_diff_eq!(c.inertia[(k, l)], r.inertia[k][l], epsilon = 6e-5);
            }
        }
        for i in 0..4 {
            for k in 0..3 {
                assert_abs_diff_eq!(c.rotor_positions[i][k], r.rotors[i][k], epsilon = 6e-5);
            }
            assert_abs_diff_eq!(c.hover_thrust[i], r.thrust[i], epsilon = 1e-3);
        }
        // 1.571 rad is 2e-4 rad beyond the URDF's π/2 limit, within the encoder tolerance.
        assert!(c.is_feasible(), "q = {:?}: {:?}", r.q, c.infeasibility);
    }
}

#[test]
fn fc_metrics_match_the_lab_definitions() {
    let m = bare();
    let c = m.at(&[FRAC_PI_2; 3], Vector3::zeros(), Vector3::zeros()).unwrap();
    assert_abs_diff_eq!(c.fc_t_min, 0.6699, epsilon = 5e-4);
    assert_abs_diff_eq!(c.fc_rp_min, 5.8945, epsilon = 5e-4);
    // docs/physics.md §2.3: at q = (π/4)×3, fc_rp_min = 7.26 and fc_t_min = 0.48.
    let c = m.at(&[std::f64::consts::FRAC_PI_4; 3], Vector3::zeros(), Vector3::zeros()).unwrap();
    assert_abs_diff_eq!(c.fc_rp_min, 7.26, epsilon = 5e-3);
    assert_abs_diff_eq!(c.fc_t_min, 0.48, epsilon = 5e-3);
}

#[test]
fn hover_joint_statics_match_the_lab() {
    // docs/physics.md §2.3: at q = π/2 only the drag moments act: τ ≈ [0.159, 0.007, 0.163].
    let c = bare().at(&[FRAC_PI_2; 3], Vector3::zeros(), Vector3::zeros()).unwrap();
    for (t, r) in c.joint_torque.iter().zip([0.159, 0.007, 0.163]) {
        assert_abs_diff_eq!(*t, r, epsilon = 5e-4);
    }
}

#[test]
fn straight_line_is_singular_and_matches_the_lab_pseudo_inverse() {
    // docs/physics.md §2.3, side note: at q = 0 the repo's pinv gives [9.0731, 9.0731, 9.1898, 9.1898].
    let c = bare().at(&[0.0; 3], Vector3::zeros(), Vector3::zeros()).unwrap();
    assert_eq!(c.infeasibility.as_ref().map(|r| r.kind()), Some("singular allocation"));
    assert!(c.hover_thrust.iter().all(|f| f.is_finite()));
    assert_eq!(c.authority, [0.0; 3]);
    for (f, r) in c.hover_thrust.iter().zip([9.0731, 9.0731, 9.1898, 9.1898]) {
        assert_abs_diff_eq!(*f, r, epsilon = 1e-3);
    }
    assert_abs_diff_eq!(c.fc_rp_min, 0.0, epsilon = 1e-9);
}
