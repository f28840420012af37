//! The LQI design of the real HYDRUS (docs/physics.md §8.1, the 4-axis variant).
//!
//! States (12): `x = [z, ż, φ, φ̇, θ, θ̇, ψ, ψ̇, ∫z, ∫φ, ∫θ, ∫ψ]` where `z, φ, θ, ψ` are the errors
//! `measured − target` of the CoG height and the CoG-frame roll, pitch, yaw, and the integrator
//! states follow `ẋ_I,k = −x_k` (they integrate `target − measured`, as the lab's code does).
//! Inputs: the n rotor thrusts (deviations from the feed-forward). Each axis is a double
//! integrator, `A(2k, 2k+1) = 1`, with input rows `B(1, ·) = Q_thrust / M` and
//! `B(2k+1, ·) = (I⁻¹ Q_τ)_k` from the allocation and the inertia at the current shape.
//! Weights `Q = diag(z_p, z_d, rp_p, rp_d, rp_p, rp_d, y_p, y_d, z_i, rp_i, rp_i, y_i)`,
//! `R = r I`. The gains `K = R⁻¹ Bᵀ P` come from the Riccati solver in [`crate::control::care`],
//! warm-started from the previous gains. With three rotors yaw is uncontrollable and the
//! 3-axis variant (z, roll, pitch; 9 states) is used, as the lab's controller does.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::control::care::{CareError, CareOptions, solve_care_with_options};
use crate::error::{HydrusError, Result, check_positive};
use crate::model::Configuration;

/// LQI weights `(p, d, i)` per axis and the input weight.
///
/// Defaults: the lab's 4-axis LQI weights (`config/quad/old_model_*/FlightControl.yaml`), which
/// the lab writes in p/i/d order: roll/pitch 400/10/40, yaw 100/0.5/50, z 10/10/20 — here
/// reordered to `(p, d, i)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LqiWeights {
    /// Altitude weights (p, d, i).
    pub z: [f64; 3],
    /// Roll and pitch weights (p, d, i).
    pub roll_pitch: [f64; 3],
    /// Yaw weights (p, d, i).
    pub yaw: [f64; 3],
    /// Input weight r (R = r I).
    pub r: f64,
}

impl Default for LqiWeights {
    fn default() -> Self {
        Self {
            z: [10.0, 20.0, 10.0],
            roll_pitch: [400.0, 40.0, 10.0],
            yaw: [100.0, 50.0, 0.5],
            r: 1.0,
        }
    }
}

impl LqiWeights {
    /// Checks that every weight is finite and positive.
    pub fn validate(&self) -> Result<()> {
        for (name, w) in
            [("lqi.z", &self.z), ("lqi.roll_pitch", &self.roll_pitch), ("lqi.yaw", &self.yaw)]
        {
            for (k, v) in w.iter().enumerate() {
                check_positive(&format!("{name}[{k}]"), *v)?;
            }
        }
        check_positive("lqi.r", self.r)
    }
}

/// Number of controlled axes for `n` rotors (4, or 3 without yaw).
pub fn axes(n_rotors: usize) -> usize {
    if n_rotors >= 4 { 4 } else { 3 }
}

/// The matrices `(A, B, Q, R)` of an LQ design problem.
pub type LqProblem = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

/// The LQI design problem `(A, B, Q, R)` at configuration `c`.
pub fn lqi_system(c: &Configuration, w: &LqiWeights) -> Result<LqProblem> {
    let n = c.allocation.len();
    let ax = axes(n);
    let ns = 3 * ax;
    let inv =
        c.inertia.try_inverse().ok_or_else(|| HydrusError::Numerical("singular inertia".into()))?;
    let mut a = DMatrix::zeros(ns, ns);
    let mut b = DMatrix::zeros(ns, n);
    for k in 0..ax {
        a[(2 * k, 2 * k + 1)] = 1.0;
        a[(2 * ax + k, 2 * k)] = -1.0;
    }
    for (j, col) in c.allocation.iter().enumerate() {
        b[(1, j)] = col[3] / c.total_mass;
        let tau = nalgebra::Vector3::new(col[0], col[1], col[2]);
        let alpha = inv * tau;
        for k in 1..ax {
            b[(2 * k + 1, j)] = alpha[k - 1];
        }
    }
    let mut diag = Vec::with_capacity(ns);
    let per_axis = [w.z, w.roll_pitch, w.roll_pitch, w.yaw];
    for pa in per_axis.iter().take(ax) {
        diag.push(pa[0]);
        diag.push(pa[1]);
    }
    for pa in per_axis.iter().take(ax) {
        diag.push(pa[2]);
    }
    let q = DMatrix::from_diagonal(&DVector::from_vec(diag));
    let r = DMatrix::identity(n, n) * w.r;
    Ok((a, b, q, r))
}

/// Gains of one design.
#[derive(Debug, Clone, PartialEq)]
pub struct LqiGains {
    /// Feedback gain K (n × 3·axes), `u = −K x`.
    pub k: DMatrix<f64>,
    /// Riccati solution P.
    pub p: DMatrix<f64>,
    /// Relative Riccati residual.
    pub residual: f64,
    /// Largest real part of the closed-loop eigenvalues, 1/s (< 0).
    pub abscissa: f64,
    /// Joint angles the gains were designed at, rad.
    pub q: Vec<f64>,
    /// Number of controlled axes (4 or 3).
    pub axes: usize,
}

impl LqiGains {
    /// Proportional gain of rotor `i` on axis `k`, N per unit error `e = target − measured`.
    ///
    /// The design state is `x = measured − target = −e` and `u = −K x`, so the error gain is
    /// `+K(i, 2k)`.
    pub fn kp(&self, i: usize, k: usize) -> f64 {
        self.k[(i, 2 * k)]
    }
    /// Derivative gain of rotor `i` on axis `k` (on `ė = −ẋ`).
    pub fn kd(&self, i: usize, k: usize) -> f64 {
        self.k[(i, 2 * k + 1)]
    }
    /// Integral gain of rotor `i` on axis `k`, on `∫e` (the design's integrator state, since
    /// `ẋ_I = −x = e`).
    pub fn ki(&self, i: usize, k: usize) -> f64 {
        -self.k[(i, 2 * self.axes + k)]
    }
}

/// Designs LQI gains, warm-starting each design from the previous gains.
#[derive(Debug, Clone)]
pub struct LqiDesigner {
    weights: LqiWeights,
    last: Option<DMatrix<f64>>,
}

impl LqiDesigner {
    /// A designer with the given weights.
    pub fn new(weights: LqiWeights) -> Result<Self> {
        weights.validate()?;
        Ok(Self { weights, last: None })
    }

    /// The weights.
    pub fn weights(&self) -> &LqiWeights {
        &self.weights
    }

    /// Gains at configuration `c`; an error (never garbage) when the system is not stabilisable,
    /// e.g. a singular allocation.
    pub fn design(&mut self, c: &Configuration) -> Result<LqiGains> {
        let (a, b, q, r) = lqi_system(c, &self.weights)?;
        let warm = self.last.as_ref().filter(|k| k.shape() == (b.ncols(), a.nrows()));
        let opts = CareOptions { closed_loop_eigenvalues: false, ..CareOptions::default() };
        let sol =
            solve_care_with_options(&a, &b, &q, &r, warm, &opts).map_err(|e| care_error(e, c))?;
        let closed = &a - &b * &sol.k;
        let abscissa = crate::linalg::spectral_abscissa(&closed).unwrap_or(f64::NAN);
        self.last = Some(sol.k.clone());
        Ok(LqiGains {
            k: sol.k,
            p: sol.p,
            residual: sol.residual,
            abscissa,
            q: c.q.clone(),
            axes: axes(b.ncols()),
        })
    }
}

fn care_error(e: CareError, c: &Configuration) -> HydrusError {
    match e {
        CareError::NotStabilizable | CareError::NoStabilizingSolution => HydrusError::Infeasible(
            format!("the attitude/altitude dynamics at q = {:?} are not stabilisable ({e})", c.q),
        ),
        other => HydrusError::Numerical(format!("LQI design at q = {:?}: {other}", c.q)),
    }
}
