//! Analytic solutions, invariances and randomized stress tests (every `Ok`
//! is re-verified independently; random generic systems must all succeed).

use crate::care_common::*;
use hydrus_core::control::care::{CareError, Method, care_residual, solve_care, solve_lyapunov};
use hydrus_core::linalg::spectral_abscissa;
use nalgebra::DMatrix;

fn verify(
    name: &str,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> hydrus_core::control::care::CareSolution {
    let sol = solve_care(a, b, q, r, None).unwrap_or_else(|e| panic!("{name}: {e}"));
    let sys = System {
        a: a.clone(),
        b: b.clone(),
        q: q.clone(),
        r: r.clone(),
        p_ref: sol.p.clone(),
        k_ref: sol.k.clone(),
    };
    let res = rel_residual(&sys, &sol.p);
    assert!(res <= 1e-9, "{name}: residual {res:e}");
    assert!(closed_loop_abscissa(a, b, &sol.k) < 0.0, "{name}: not Hurwitz");
    if sol.p.norm() > 0.0 {
        assert!(min_sym_eig(&sol.p) >= -1e-10 * sol.p.norm(), "{name}: P not PSD");
    }
    sol
}

#[test]
fn scalar_closed_form() {
    // p = r (a + √(a² + b² q / r)) / b²,  k = b p / r.
    for &(a, b, q, r) in &[
        (1.0f64, 1.0f64, 1.0f64, 1.0f64),
        (-2.0, 0.5, 3.0, 0.1),
        (5.0, 2.0, 0.0, 1.0),
        (-1.0, 1.0, 0.0, 1.0),
        (1e-3, 1e3, 1e-2, 1e2),
    ] {
        let p_exact = r * (a + (a * a + b * b * q / r).sqrt()) / (b * b);
        let s = verify(
            "scalar",
            &DMatrix::from_element(1, 1, a),
            &DMatrix::from_element(1, 1, b),
            &DMatrix::from_element(1, 1, q),
            &DMatrix::from_element(1, 1, r),
        );
        let err = (s.p[(0, 0)] - p_exact).abs() / p_exact.abs().max(1e-300);
        assert!(
            err <= 1e-13 || (p_exact == 0.0 && s.p[(0, 0)].abs() < 1e-15),
            "a={a}: {} vs {p_exact}",
            s.p[(0, 0)]
        );
        assert!((s.k[(0, 0)] - b * s.p[(0, 0)] / r).abs() <= 1e-13 * s.k[(0, 0)].abs().max(1.0));
    }
}

#[test]
fn double_integrator_closed_form() {
    // P = [[√3, 1], [1, √3]], K = [1, √3].
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    let s = verify("double integrator", &a, &b, &DMatrix::identity(2, 2), &DMatrix::identity(1, 1));
    let s3 = 3f64.sqrt();
    let p_exact = DMatrix::from_row_slice(2, 2, &[s3, 1.0, 1.0, s3]);
    let k_exact = DMatrix::from_row_slice(1, 2, &[1.0, s3]);
    assert!(rel_err(&s.p, &p_exact) <= 1e-14, "{}", s.p);
    assert!(rel_err(&s.k, &k_exact) <= 1e-14);
}

#[test]
fn zero_q_with_hurwitz_a_gives_zero_gain() {
    let a = DMatrix::from_row_slice(3, 3, &[-1.0, 2.0, 0.0, 0.0, -3.0, 1.0, 0.0, 0.0, -0.5]);
    let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
    let s = solve_care(&a, &b, &DMatrix::zeros(3, 3), &DMatrix::identity(2, 2), None).unwrap();
    assert_eq!(s.p.norm(), 0.0);
    assert_eq!(s.k.norm(), 0.0);
}

#[test]
fn zero_q_mirrors_unstable_poles() {
    // Minimum-energy stabilisation: unstable eigenvalues are reflected.
    let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -2.0]);
    let b = DMatrix::from_row_slice(2, 1, &[1.0, 1.0]);
    let s = verify("zero Q", &a, &b, &DMatrix::zeros(2, 2), &DMatrix::identity(1, 1));
    let mut eig: Vec<f64> = (&a - &b * &s.k).complex_eigenvalues().iter().map(|c| c.re).collect();
    eig.sort_by(|x, y| x.partial_cmp(y).unwrap());
    assert!((eig[0] + 2.0).abs() < 1e-12 && (eig[1] + 1.0).abs() < 1e-12, "{eig:?}");
}

#[test]
fn stabilizable_but_uncontrollable_systems_are_solved() {
    // Uncontrollable part is stable: a stabilising solution exists (Bass'
    // method would fail here, the sign-function path must not).
    let mut rng = Lcg(99);
    for trial in 0..30 {
        let (n1, n2, m) = (2 + trial % 5, 1 + trial % 3, 1 + trial % 2);
        let n = n1 + n2;
        let mut blk = rng.matrix(n, n);
        for i in n1..n {
            for j in 0..n1 {
                blk[(i, j)] = 0.0;
            }
        }
        let a22 = blk.view((n1, n1), (n2, n2)).clone_owned();
        let alpha =
            a22.complex_eigenvalues().iter().map(|c| c.re).fold(f64::NEG_INFINITY, f64::max);
        for i in n1..n {
            blk[(i, i)] -= alpha + 0.3;
        }
        let mut b1 = rng.matrix(n, m);
        for i in n1..n {
            for j in 0..m {
                b1[(i, j)] = 0.0;
            }
        }
        let t = rng.matrix(n, n) + DMatrix::identity(n, n) * 2.0;
        let a = &t * blk * t.clone().try_inverse().unwrap();
        let b = &t * b1;
        let c = rng.matrix(n, n);
        let q = c.transpose() * c + DMatrix::identity(n, n) * 0.01;
        verify(&format!("uncontrollable-stable {trial}"), &a, &b, &q, &DMatrix::identity(m, m));
    }
}

#[test]
fn weight_scaling_invariance() {
    // (A, B, αQ, αR) has solution αP and the same gain.
    let mut rng = Lcg(5);
    for alpha in [1e-6, 1e-2, 1e3, 1e8] {
        let n = 6;
        let a = rng.matrix(n, n);
        let b = rng.matrix(n, 2);
        let c = rng.matrix(n, n);
        let q = c.transpose() * &c + DMatrix::identity(n, n) * 0.1;
        let r = DMatrix::from_row_slice(2, 2, &[2.0, 0.3, 0.3, 1.0]);
        let s1 = verify("base", &a, &b, &q, &r);
        let s2 = verify("scaled", &a, &b, &(&q * alpha), &(&r * alpha));
        assert!(rel_err(&s2.p, &(&s1.p * alpha)) <= 1e-10, "alpha={alpha}");
        assert!(rel_err(&s2.k, &s1.k) <= 1e-10, "alpha={alpha}");
    }
}

#[test]
fn badly_scaled_time_and_weights() {
    // Fast dynamics (1e3 1/s), tiny Q, large R.
    let mut rng = Lcg(12);
    let n = 8;
    let a = rng.matrix(n, n) * 1e3;
    let b = rng.matrix(n, 3) * 10.0;
    let c = rng.matrix(n, n);
    let q = (c.transpose() * c + DMatrix::identity(n, n)) * 1e-6;
    let r = DMatrix::identity(3, 3) * 1e4;
    verify("badly scaled", &a, &b, &q, &r);
}

/// Random system generator for the stress tests: `A` has spectral radius
/// ≈ 1.5 shifted by `shift`, `Q` singular for every third trial.
fn random_system(
    rng: &mut Lcg,
    trial: usize,
    shift: f64,
    max_m: Option<usize>,
) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let n = 1 + (rng.next().abs() * 20.0) as usize % 20;
    let m = 1 + (rng.next().abs() * (n as f64 + 2.0)) as usize % max_m.unwrap_or(n + 2);
    let mut a = rng.matrix(n, n) * (1.5 / (n as f64).sqrt());
    for i in 0..n {
        a[(i, i)] += shift;
    }
    let b = rng.matrix(n, m);
    let pc = 1 + trial % n;
    let c = rng.matrix(pc, n);
    let q = if trial.is_multiple_of(3) {
        c.transpose() * &c
    } else {
        c.transpose() * &c + DMatrix::identity(n, n) * 1e-3
    };
    let d = rng.matrix(m, m);
    let r = d.transpose() * &d + DMatrix::identity(m, m) * 0.05;
    let r = (&r + r.transpose()) * 0.5;
    (a, b, q, r)
}

#[test]
fn random_stress_all_generic_systems_succeed() {
    // Up to ~half of the eigenvalues of A unstable, m up to n + 1 inputs.
    let mut rng = Lcg(2024);
    let mut by_method = std::collections::BTreeMap::new();
    for trial in 0..300 {
        let shift = 0.625 * rng.next() - 0.375;
        let (a, b, q, r) = random_system(&mut rng, trial, shift, None);
        let s =
            verify(&format!("stress {trial} (n={}, m={})", a.nrows(), b.ncols()), &a, &b, &q, &r);
        *by_method.entry(format!("{:?}", s.method)).or_insert(0) += 1;
    }
    eprintln!("stress methods: {by_method:?}");
}

#[test]
fn extremely_ill_conditioned_systems_never_return_garbage() {
    // Almost all eigenvalues unstable (Re up to ~3) and a single input:
    // ‖P‖ reaches 1e13..1e17 and SciPy fails on many of these.  Every `Ok`
    // must pass the independent checks; failures must be `IllConditioned`
    // (a stabilising solution exists in exact arithmetic).
    let mut rng = Lcg(31337);
    let (mut ok, mut ill) = (0, 0);
    for trial in 0..100 {
        let shift = 1.0 + 0.5 * rng.next();
        let (a, b, q, r) = random_system(&mut rng, trial, shift, Some(1));
        match solve_care(&a, &b, &q, &r, None) {
            Ok(sol) => {
                let sys = System {
                    a: a.clone(),
                    b: b.clone(),
                    q,
                    r,
                    p_ref: sol.p.clone(),
                    k_ref: sol.k.clone(),
                };
                assert!(rel_residual(&sys, &sol.p) <= 1e-9, "trial {trial}");
                assert!(closed_loop_abscissa(&a, &b, &sol.k) < 0.0, "trial {trial}");
                assert!(min_sym_eig(&sol.p) >= -1e-10 * sol.p.norm(), "trial {trial}");
                ok += 1;
            }
            Err(CareError::IllConditioned) => ill += 1,
            Err(e) => panic!("trial {trial} (n={}): unexpected error {e:?}", a.nrows()),
        }
    }
    eprintln!(
        "extreme single-input systems: {ok} solved and verified, {ill} reported IllConditioned"
    );
    // Both outcomes must actually be exercised by this test.
    assert!(ok >= 20 && ill >= 1, "ok {ok}, ill-conditioned {ill}");
}

#[test]
fn public_helpers_are_consistent() {
    let mut rng = Lcg(77);
    let n = 7;
    let mut f = rng.matrix(n, n);
    let alpha = spectral_abscissa(&f).unwrap();
    let alpha_ref = f.complex_eigenvalues().iter().map(|c| c.re).fold(f64::NEG_INFINITY, f64::max);
    assert!((alpha - alpha_ref).abs() < 1e-10);
    for i in 0..n {
        f[(i, i)] -= alpha + 1.0;
    }
    let g = rng.matrix(n, n);
    let c = &g * g.transpose();
    let x = solve_lyapunov(&f, &c).unwrap();
    let res = f.transpose() * &x + &x * &f + &c;
    assert!(res.norm() <= 1e-12 * c.norm());
    assert!(spectral_abscissa(&DMatrix::from_element(2, 2, f64::NAN)).is_none());
    assert!(spectral_abscissa(&DMatrix::zeros(2, 3)).is_none());
    // care_residual agrees with the solver's report.
    let a = rng.matrix(5, 5);
    let b = rng.matrix(5, 2);
    let q = DMatrix::identity(5, 5);
    let r = DMatrix::identity(2, 2);
    let s = solve_care(&a, &b, &q, &r, None).unwrap();
    let res = care_residual(&a, &b, &q, &r, &s.p).unwrap();
    assert!((res - s.residual).abs() <= 1e-15, "{res:e} vs {:e}", s.residual);
    assert!(care_residual(&a, &b, &q, &r, &DMatrix::zeros(4, 4)).is_err());
    assert_ne!(s.method, Method::NewtonKleinman);
}
