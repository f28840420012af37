//! Invalid inputs and unsolvable problems must return errors, never a matrix.

use crate::care_common::Lcg;
use crate::care_common::hydrus_lqi;
use hydrus_core::control::care::{CareError, solve_care};
use nalgebra::DMatrix;

fn dm(r: usize, c: usize, v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(r, c, v)
}

#[test]
fn uncontrollable_unstable_mode_is_not_stabilizable() {
    // A = diag(1, −1), B = [0; 1]: the mode at +1 cannot be influenced.
    let a = dm(2, 2, &[1.0, 0.0, 0.0, -1.0]);
    let b = dm(2, 1, &[0.0, 1.0]);
    let q = DMatrix::identity(2, 2);
    let r = DMatrix::identity(1, 1);
    assert_eq!(solve_care(&a, &b, &q, &r, None).unwrap_err(), CareError::NotStabilizable);
    // Also with a (necessarily non-stabilising) warm start.
    let k = dm(1, 2, &[0.0, 1.0]);
    assert_eq!(solve_care(&a, &b, &q, &r, Some(&k)).unwrap_err(), CareError::NotStabilizable);
}

#[test]
fn uncontrollable_modes_on_the_imaginary_axis_are_not_stabilizable() {
    let q = DMatrix::identity(3, 3);
    let r = DMatrix::identity(1, 1);
    // Uncontrollable eigenvalue 0.
    let a = dm(3, 3, &[0.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0, -2.0]);
    let b = dm(3, 1, &[0.0, 0.0, 1.0]);
    assert_eq!(solve_care(&a, &b, &q, &r, None).unwrap_err(), CareError::NotStabilizable);
    // Uncontrollable oscillator ±2i.
    let a = dm(3, 3, &[0.0, 2.0, 0.0, -2.0, 0.0, 0.0, 0.0, 0.0, -1.0]);
    let b = dm(3, 1, &[0.0, 0.0, 1.0]);
    assert_eq!(solve_care(&a, &b, &q, &r, None).unwrap_err(), CareError::NotStabilizable);
}

#[test]
fn random_non_stabilizable_systems_are_rejected() {
    // A = T [[A11, A12], [0, A22]] T⁻¹, B = T [B1; 0] with A22 unstable.
    let mut rng = Lcg(7);
    for trial in 0..40 {
        let n1 = 1 + trial % 6;
        let n2 = 1 + trial % 3;
        let n = n1 + n2;
        let m = 1 + trial % 2;
        let mut blk = rng.matrix(n, n);
        for i in n1..n {
            for j in 0..n1 {
                blk[(i, j)] = 0.0;
            }
        }
        // Make A22 unstable: shift its diagonal so that its trace is > 0 and
        // add a margin to the eigenvalues.
        let a22 = blk.view((n1, n1), (n2, n2)).clone_owned();
        let alpha = a22.complex_eigenvalues().iter().map(|c| c.re).fold(f64::INFINITY, f64::min);
        for i in n1..n {
            blk[(i, i)] += 0.2 - alpha.min(0.0) + 0.1 * (trial % 4) as f64;
        }
        let mut b1 = rng.matrix(n, m);
        for i in n1..n {
            for j in 0..m {
                b1[(i, j)] = 0.0;
            }
        }
        let t = rng.matrix(n, n) + DMatrix::identity(n, n) * 2.0;
        let tinv = t.clone().try_inverse().unwrap();
        let a = &t * blk * &tinv;
        let b = &t * b1;
        let c = rng.matrix(n, n);
        let q = c.transpose() * c + DMatrix::identity(n, n) * 0.01;
        let r = DMatrix::identity(m, m);
        let err = solve_care(&a, &b, &q, &r, None).unwrap_err();
        assert_eq!(err, CareError::NotStabilizable, "trial {trial}");
    }
}

#[test]
fn undetectable_imaginary_axis_mode_has_no_stabilizing_solution() {
    // (A, B) controllable, but Q = 0 leaves the oscillator at ±i unobservable:
    // the Hamiltonian has eigenvalues on the imaginary axis.
    let a = dm(2, 2, &[0.0, 1.0, -1.0, 0.0]);
    let b = dm(2, 1, &[0.0, 1.0]);
    let q = DMatrix::zeros(2, 2);
    let r = DMatrix::identity(1, 1);
    let err = solve_care(&a, &b, &q, &r, None).unwrap_err();
    assert!(
        matches!(err, CareError::NoStabilizingSolution | CareError::NoConvergence { .. }),
        "{err:?}"
    );
}

#[test]
fn r_must_be_symmetric_positive_definite() {
    let (a, b, q, _) = hydrus_lqi();
    let mut r = DMatrix::identity(4, 4);
    r[(2, 2)] = -1.0;
    assert_eq!(solve_care(&a, &b, &q, &r, None).unwrap_err(), CareError::NotPositiveDefinite("R"));
    let r0 = DMatrix::zeros(4, 4);
    assert_eq!(solve_care(&a, &b, &q, &r0, None).unwrap_err(), CareError::NotPositiveDefinite("R"));
    // Singular PSD R.
    let mut rs = DMatrix::identity(4, 4);
    rs[(3, 3)] = 0.0;
    assert_eq!(solve_care(&a, &b, &q, &rs, None).unwrap_err(), CareError::NotPositiveDefinite("R"));
    let mut ra = DMatrix::identity(4, 4);
    ra[(0, 1)] = 0.5;
    assert_eq!(solve_care(&a, &b, &q, &ra, None).unwrap_err(), CareError::NotSymmetric("R"));
}

#[test]
fn q_must_be_symmetric_positive_semidefinite() {
    let (a, b, _, r) = hydrus_lqi();
    let mut q = DMatrix::identity(12, 12);
    q[(5, 5)] = -1e-3;
    assert_eq!(
        solve_care(&a, &b, &q, &r, None).unwrap_err(),
        CareError::NotPositiveSemidefinite("Q")
    );
    let mut qa = DMatrix::identity(12, 12);
    qa[(3, 4)] = 0.1;
    assert_eq!(solve_care(&a, &b, &qa, &r, None).unwrap_err(), CareError::NotSymmetric("Q"));
}

#[test]
fn dimension_mismatches_are_reported() {
    let (a, b, q, r) = hydrus_lqi();
    let bad = |what: &'static str, expected, found| CareError::DimensionMismatch {
        what,
        expected,
        found,
    };
    let a_rect = DMatrix::zeros(12, 11);
    assert_eq!(solve_care(&a_rect, &b, &q, &r, None).unwrap_err(), bad("A", (12, 12), (12, 11)));
    let b_bad = DMatrix::zeros(11, 4);
    assert_eq!(solve_care(&a, &b_bad, &q, &r, None).unwrap_err(), bad("B", (12, 4), (11, 4)));
    let q_bad = DMatrix::identity(11, 11);
    assert_eq!(solve_care(&a, &b, &q_bad, &r, None).unwrap_err(), bad("Q", (12, 12), (11, 11)));
    let r_bad = DMatrix::identity(3, 3);
    assert_eq!(solve_care(&a, &b, &q, &r_bad, None).unwrap_err(), bad("R", (4, 4), (3, 3)));
    let k_bad = DMatrix::zeros(12, 4);
    assert_eq!(
        solve_care(&a, &b, &q, &r, Some(&k_bad)).unwrap_err(),
        bad("warm_start", (4, 12), (12, 4))
    );
    let e = DMatrix::<f64>::zeros(0, 0);
    assert_eq!(
        solve_care(&e, &DMatrix::zeros(0, 1), &e, &DMatrix::identity(1, 1), None).unwrap_err(),
        CareError::EmptySystem
    );
    assert_eq!(
        solve_care(&a, &DMatrix::zeros(12, 0), &q, &DMatrix::zeros(0, 0), None).unwrap_err(),
        CareError::EmptySystem
    );
}

#[test]
fn non_finite_inputs_are_rejected() {
    let (a, b, q, r) = hydrus_lqi();
    let k = solve_care(&a, &b, &q, &r, None).unwrap().k;
    for bad_value in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut a2 = a.clone();
        a2[(3, 7)] = bad_value;
        assert_eq!(solve_care(&a2, &b, &q, &r, None).unwrap_err(), CareError::NonFinite("A"));
        let mut b2 = b.clone();
        b2[(1, 2)] = bad_value;
        assert_eq!(solve_care(&a, &b2, &q, &r, None).unwrap_err(), CareError::NonFinite("B"));
        let mut q2 = q.clone();
        q2[(0, 0)] = bad_value;
        assert_eq!(solve_care(&a, &b, &q2, &r, None).unwrap_err(), CareError::NonFinite("Q"));
        let mut r2 = r.clone();
        r2[(1, 1)] = bad_value;
        assert_eq!(solve_care(&a, &b, &q, &r2, None).unwrap_err(), CareError::NonFinite("R"));
        let mut k2 = k.clone();
        k2[(0, 5)] = bad_value;
        assert_eq!(
            solve_care(&a, &b, &q, &r, Some(&k2)).unwrap_err(),
            CareError::NonFinite("warm_start")
        );
    }
}

#[test]
fn errors_implement_display_and_error() {
    let errors = [
        CareError::DimensionMismatch { what: "A", expected: (2, 2), found: (2, 3) },
        CareError::EmptySystem,
        CareError::NonFinite("Q"),
        CareError::NotSymmetric("R"),
        CareError::NotPositiveDefinite("R"),
        CareError::NotPositiveSemidefinite("Q"),
        CareError::NotStabilizable,
        CareError::NoStabilizingSolution,
        CareError::IllConditioned,
        CareError::NoConvergence {
            method: hydrus_core::control::care::Method::SignFunction,
            iterations: 3,
            residual: 1e-3,
        },
    ];
    let mut texts = std::collections::HashSet::new();
    for e in errors {
        let boxed: Box<dyn std::error::Error> = Box::new(e.clone());
        let text = boxed.to_string();
        assert!(text.len() > 10, "{e:?} -> {text}");
        assert!(texts.insert(text), "messages must be distinct");
    }
    let msg =
        CareError::DimensionMismatch { what: "B", expected: (12, 4), found: (11, 4) }.to_string();
    assert!(msg.contains('B') && msg.contains("12x4") && msg.contains("11x4"), "{msg}");
}
