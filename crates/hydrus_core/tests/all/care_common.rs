//! Helpers shared by the CARE tests: independent checks computed with plain nalgebra (not
//! with the solver's own helpers) and a small deterministic random generator.
#![allow(dead_code)]

use nalgebra::DMatrix;

pub fn mat(rows: &[Vec<f64>], nr: usize, nc: usize) -> DMatrix<f64> {
    assert_eq!(rows.len(), nr);
    DMatrix::from_fn(nr, nc, |i, j| {
        assert_eq!(rows[i].len(), nc);
        rows[i][j]
    })
}

pub struct System {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub q: DMatrix<f64>,
    pub r: DMatrix<f64>,
    pub p_ref: DMatrix<f64>,
    pub k_ref: DMatrix<f64>,
}

pub fn rel_err(x: &DMatrix<f64>, reference: &DMatrix<f64>) -> f64 {
    (x - reference).norm() / reference.norm().max(f64::MIN_POSITIVE)
}

/// Relative residual computed independently of the solver (LU solve with R;
/// `PGP` in the factored form `(PB) R⁻¹ (PB)ᵀ`, which is the accurate
/// evaluation order when `‖PB‖ ≪ ‖P‖‖B‖`).
pub fn rel_residual(s: &System, p: &DMatrix<f64>) -> f64 {
    let pb = p * &s.b;
    let k = s.r.clone().lu().solve(&pb.transpose()).expect("R invertible");
    let atp = s.a.transpose() * p;
    let pa = p * &s.a;
    let pgp = &pb * k;
    let res = &atp + &pa - &pgp + &s.q;
    res.norm() / (atp.norm() + pa.norm() + pgp.norm() + s.q.norm()).max(f64::MIN_POSITIVE)
}

/// max Re λ(A − BK) via nalgebra's eigenvalue routine (independent check).
pub fn closed_loop_abscissa(a: &DMatrix<f64>, b: &DMatrix<f64>, k: &DMatrix<f64>) -> f64 {
    let f = a - b * k;
    f.complex_eigenvalues().iter().map(|c| c.re).fold(f64::NEG_INFINITY, f64::max)
}

/// Smallest eigenvalue of a symmetric matrix.
pub fn min_sym_eig(p: &DMatrix<f64>) -> f64 {
    let s = (p + p.transpose()) * 0.5;
    s.symmetric_eigenvalues().iter().copied().fold(f64::INFINITY, f64::min)
}

pub fn asymmetry(p: &DMatrix<f64>) -> f64 {
    (p - p.transpose()).norm() / p.norm().max(f64::MIN_POSITIVE)
}

/// Deterministic pseudo-random numbers in [−1, 1) for test matrices.
pub struct Lcg(pub u64);

impl Lcg {
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    pub fn matrix(&mut self, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| self.next())
    }
}

/// The LQI design problem of the HYDRUS quad at q = π/2 without end effectors, from the model.
pub fn hydrus_lqi() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    use hydrus_core::control::lqi::{LqiWeights, lqi_system};
    use hydrus_core::{RobotModel, RobotParams};
    let model = RobotModel::new(RobotParams::hydrus(4, false).unwrap()).unwrap();
    let c = model
        .at(
            &[std::f64::consts::FRAC_PI_2; 3],
            nalgebra::Vector3::zeros(),
            nalgebra::Vector3::zeros(),
        )
        .unwrap();
    lqi_system(&c, &LqiWeights::default()).unwrap()
}
