//! Online estimation of the pivot (docs/physics.md §8.7): where the box's pivot edge really is,
//! how far the grasp point is from it, and the box's gravity moment, from the robot's own
//! estimates only (the CoG estimate, the attitude estimate, the joint encoders through forward
//! kinematics, the FT sensors). It runs inside the 1 kHz loop at O(1) per step.
//!
//! **Arc fit.** While the box turns about its edge, the grasp point traces a circle in the x–z
//! plane. The fit is the geometric least-squares fit of that circle with the believed geometry
//! as a prior (maximum a posteriori): the unknowns are `x = (c_x, c_z, R)` (centre and radius,
//! m), the cost `Σ (|g − c| − R)² / noise² + (x − x₀)ᵀ P₀⁻¹ (x − x₀)` with
//! `P₀ = diag(prior_sigma²)`, minimised by Gauss–Newton from the previous estimate whenever a
//! sample is kept; the covariance is the inverse of the Gauss–Newton information. The samples
//! live in a buffer of fixed size ([`ARC_CAPACITY`]): when it is full, every second sample
//! is dropped and from then on every second accepted sample is kept, so the buffer
//! always spans the whole arc seen and the work per step is bounded. (A recursive,
//! extended-Kalman form of the same fit locks in the error of its early linearisation when the
//! prior is off: on a 20° arc with 0.3 mm noise and a prior 3 cm off it missed the centre by
//! 3.8 mm, twice the batch fit's error; the linear algebraic (Kåsa) form is less efficient
//! still on short arcs.) A sample is accepted only once the grasp point has moved `spacing` m from
//! the last accepted one (closer samples are not independent: motion capture updates at
//! 100 Hz; a robot at rest adds nothing), and never when it is not finite or lies beyond
//! `outlier_sigma` standard deviations from the fit.
//!
//! On a short arc the centre and the radius are poorly separated: moving the centre along the
//! arc's bisector and changing R by as much fits nearly as well. That combination's error falls
//! as `σ / (√N Δ²)` for N samples over an arc of Δ rad, so the fit reaches millimetres only after
//! tens of degrees; the reported standard deviations say so and the prior is used until then.
//!
//! It reports how well the geometry is determined: the arc covered (the angle between the first
//! and the latest used sample seen from the estimated centre), the RMS of the fit residuals and
//! the posterior standard deviations. The estimate is **usable** once the arc covers
//! `min_arc_deg`, the largest posterior standard deviation is below `max_sigma` and the
//! estimate lies within `prior_gate` prior standard deviations of the prior (a straight line
//! or a wild fit never is); until then the prior is reported.
//!
//! **Moment fit.** The quasi-static moment balance about the pivot edge (paper eq. (8), with the
//! ground force acting at the edge) is `p_R × f_R = m g x_g(θ)` with `x_g(θ) = a cos θ − b sin θ`
//! for the centre of gravity at box coordinates (a, b). With the measured grasp force on the box
//! (minus the FT force on the robot), the arm `p_R = g − c` from the arc fit and θ̂, a recursive
//! least-squares fit of `(m a, m b)` on the regressors `(g cos θ̂, −g sin θ̂)` gives the box's
//! gravity moment; `m g a` is its value at θ = 0 (N·m).

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{HydrusError, Result, check_positive};

/// Settings of the pivot estimator (lengths in m, angles in degrees where the name says so).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PivotEstimatorParams {
    /// Prior standard deviations of the centre x, centre z and the radius, m.
    pub prior_sigma: [f64; 3],
    /// Standard deviation of one grasp-point sample about the true circle, m.
    pub noise: f64,
    /// Distance the grasp point must move from the last used sample before the next is used, m.
    pub spacing: f64,
    /// Arc the fit must have covered before its estimate is used, degrees.
    pub min_arc_deg: f64,
    /// Largest posterior standard deviation (centre or radius) of a usable estimate, m.
    pub max_sigma: f64,
    /// A usable estimate lies within this many prior standard deviations of the prior
    /// (Mahalanobis distance), 1.
    pub prior_gate: f64,
    /// Samples whose innovation exceeds this many standard deviations are ignored, 1.
    pub outlier_sigma: f64,
    /// Prior standard deviation of the moment terms (m a, m b), as a fraction of the believed
    /// m a, 1.
    pub moment_prior_fraction: f64,
    /// Standard deviation of one moment sample, N·m.
    pub moment_noise: f64,
    /// Time between two moment samples, s (decimation: the FT filter makes closer samples
    /// dependent).
    pub moment_interval: f64,
    /// A moment sample whose innovation (measured minus predicted moment) exceeds this plus
    /// `outlier_sigma` standard deviations of the prediction is ignored, N·m: a steady box's
    /// innovations stay within 0.07 N·m once the fit has settled, while an unplanned force on
    /// the box (a push along it) is no change of its weight and must not be learnt as one.
    pub moment_gate: f64,
    /// No sample is used while the FT force across the pivot plane (world y) exceeds this, N:
    /// a push across the box moves the grasp point out of the plane its arc lies in.
    pub lateral_force: f64,
    /// The estimate is used only for a box whose believed gravity moment `m g a` is at least
    /// this many times `moment_noise`, 1: a lighter box's weight is within the FT sensor's
    /// noise, its moment fit is noise and its grasp too weak to hold the point the arc fit
    /// assumes fixed on the box, so the prior stands.
    pub min_moment_snr: f64,
}

impl Default for PivotEstimatorParams {
    fn default() -> Self {
        Self {
            // The pivot edge lies on the ground the robot stood on: its height is known to the
            // legs' contact softness, its place along the box and the radius are not.
            prior_sigma: [0.05, 0.005, 0.05],
            noise: 0.002,
            spacing: 0.001,
            min_arc_deg: 4.0,
            max_sigma: 0.03,
            prior_gate: 5.0,
            outlier_sigma: 6.0,
            moment_prior_fraction: 0.5,
            moment_noise: 0.3,
            moment_interval: 0.02,
            moment_gate: 0.2,
            lateral_force: 0.2,
            min_moment_snr: 3.0,
        }
    }
}

impl PivotEstimatorParams {
    /// Checks every value (finite and positive), naming the field.
    pub fn validate(&self) -> Result<()> {
        for (k, s) in self.prior_sigma.iter().enumerate() {
            check_positive(&format!("estimator.prior_sigma[{k}]"), *s)?;
        }
        let positive = [
            ("estimator.noise", self.noise),
            ("estimator.spacing", self.spacing),
            ("estimator.max_sigma", self.max_sigma),
            ("estimator.prior_gate", self.prior_gate),
            ("estimator.outlier_sigma", self.outlier_sigma),
            ("estimator.moment_prior_fraction", self.moment_prior_fraction),
            ("estimator.moment_noise", self.moment_noise),
            ("estimator.moment_interval", self.moment_interval),
            ("estimator.moment_gate", self.moment_gate),
            ("estimator.lateral_force", self.lateral_force),
        ];
        for (f, v) in positive {
            check_positive(f, v)?;
        }
        if !(self.min_moment_snr.is_finite() && self.min_moment_snr >= 0.0) {
            return Err(HydrusError::invalid(
                "estimator.min_moment_snr",
                self.min_moment_snr,
                "must be finite and >= 0",
            ));
        }
        if !(self.min_arc_deg.is_finite() && (0.0..=180.0).contains(&self.min_arc_deg)) {
            return Err(HydrusError::invalid(
                "estimator.min_arc_deg",
                self.min_arc_deg,
                "must be in [0, 180]",
            ));
        }
        Ok(())
    }
}

/// Samples the arc fit keeps (see the module docs): the fit costs O(this) per kept sample.
pub const ARC_CAPACITY: usize = 512;

/// Gauss–Newton iterations of the arc fit per kept sample.
const GN_ITERATIONS: usize = 3;

/// Weight of the newest sample in the slide statistic's running mean (about the last twenty
/// samples count).
const SLIDE_WEIGHT: f64 = 0.05;

/// A sample's normalised innovation counts at most this much either way in the slide
/// statistic: a motion-capture outlier (and the few samples its estimate spreads over) cannot
/// raise it past the gate, a slide that keeps the grasp point off the circle can.
const SLIDE_CLIP: f64 = 4.0;

/// The slide statistic (the running mean of the recent samples' signed normalised innovations,
/// 0 for samples scattered about the fitted circle) beyond which, either way, the pivot edge is
/// taken to slide: the grasp point keeps to one side of the circle about a fixed edge.
pub const SLIDE_GATE: f64 = 2.0;

/// The fit's RMS residual, in units of the sample noise, beyond which the pivot edge is taken
/// to slide (a fixed edge leaves about 0.6 with the default 2 mm noise: 1.1–1.2 mm).
pub const SLIDE_RESIDUAL: f64 = 1.25;

/// Samples the fit must have used before it may call the edge sliding.
const SLIDE_MIN_SAMPLES: usize = 50;

/// How far the fitted centre may leave the height of its prior (the ground the robot stood on,
/// the best-known part of the prior), in prior standard deviations of that height, before the
/// edge is taken to have slid. On a short arc the centre and the radius trade: an edge that
/// creeps a few millimetres early in the pivot (a slippery floor in the hover) bends the
/// arc the fit sees, which then puts the edge 7.6–22 mm below the floor for the rest of the
/// pivot while its residual stays that of a fixed edge; a fixed edge's fit keeps within
/// 3.0 mm of it (0.6 of the default 5 mm) in healthy pivots (docs/physics.md §15).
pub const SLIDE_HEIGHT: f64 = 1.2;

/// Geometric least-squares fit of a circle in the x–z plane with a prior (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct ArcFit {
    prior: Vector3<f64>,
    prior_sigma: Vector3<f64>,
    prior_info: Matrix3<f64>,
    x: Vector3<f64>,
    p: Matrix3<f64>,
    noise: f64,
    spacing: f64,
    outlier: f64,
    /// Kept samples (x, z); allocated once.
    kept: Vec<[f64; 2]>,
    /// Every `stride`-th accepted sample is kept; doubled each time the buffer is halved.
    stride: usize,
    pending: usize,
    first: Option<Vector2<f64>>,
    last: Option<Vector2<f64>>,
    used: usize,
    residual: f64,
    /// Running mean of the clipped signed normalised innovations (see [`SLIDE_GATE`]).
    innovation: f64,
}

impl ArcFit {
    /// A fit starting at the prior centre `centre` (x, z) and `radius`, m, with prior standard
    /// deviations `sigma` (centre x, centre z, radius, m), sample noise `noise` m, sample
    /// spacing `spacing` m and outlier gate `outlier` standard deviations.
    pub fn new(
        centre: [f64; 2],
        radius: f64,
        sigma: [f64; 3],
        noise: f64,
        spacing: f64,
        outlier: f64,
    ) -> Self {
        let prior = Vector3::new(centre[0], centre[1], radius);
        let p = Matrix3::from_diagonal(&Vector3::from(sigma).map(|s| s * s));
        let prior_info = Matrix3::from_diagonal(&Vector3::from(sigma).map(|s| 1.0 / (s * s)));
        Self {
            prior,
            prior_sigma: Vector3::from(sigma),
            prior_info,
            x: prior,
            p,
            noise,
            spacing,
            outlier,
            kept: Vec::with_capacity(ARC_CAPACITY),
            stride: 1,
            pending: 0,
            first: None,
            last: None,
            used: 0,
            residual: 0.0,
            innovation: 0.0,
        }
    }

    /// A fit starting at the prior centre `centre` (x, z) and `radius`, m, with the prior's
    /// sigmas, the sample noise and spacing and the outlier gate of `p`.
    pub fn from_params(centre: [f64; 2], radius: f64, p: &PivotEstimatorParams) -> Self {
        Self::new(centre, radius, p.prior_sigma, p.noise, p.spacing, p.outlier_sigma)
    }

    /// Feeds one grasp-point sample (x, z), m. Returns whether it was accepted: not when it is
    /// not finite, closer than the spacing to the last accepted sample, or an outlier (beyond
    /// `outlier` standard deviations from the current fit once it has 10 samples).
    pub fn update(&mut self, g: [f64; 2]) -> bool {
        let g = Vector2::from(g);
        if !g.iter().all(|v| v.is_finite()) {
            return false;
        }
        if self.last.is_some_and(|l| (g - l).norm() < self.spacing) {
            return false;
        }
        let c = Vector2::new(self.x[0], self.x[1]);
        let r = (g - c).norm() - self.x[2];
        let spread = (self.noise * self.noise + self.p[(2, 2)]).sqrt();
        if self.used >= 10 {
            let z = (r / spread).clamp(-SLIDE_CLIP, SLIDE_CLIP);
            self.innovation += SLIDE_WEIGHT * (z - self.innovation);
            if r.abs() > self.outlier * spread {
                return false;
            }
        }
        self.first.get_or_insert(g);
        self.last = Some(g);
        self.used += 1;
        self.pending += 1;
        if self.pending < self.stride {
            return true;
        }
        self.pending = 0;
        if self.kept.len() == ARC_CAPACITY {
            // Halve: keep every other sample, and from now on every other accepted one.
            let n = ARC_CAPACITY / 2;
            for k in 0..n {
                self.kept[k] = self.kept[2 * k];
            }
            self.kept.truncate(n);
            self.stride *= 2;
        }
        self.kept.push([g.x, g.y]);
        self.solve();
        true
    }

    /// Gauss–Newton on the kept samples and the prior, from the current estimate: minimises
    /// `Σ (|g − c| − R)² / noise² + (x − x₀)ᵀ P₀⁻¹ (x − x₀)`; `P` is the inverse of the
    /// Gauss–Newton information at the optimum.
    fn solve(&mut self) {
        let inv_var = 1.0 / (self.noise * self.noise);
        let mut x = self.x;
        let mut info = self.prior_info;
        for _ in 0..GN_ITERATIONS {
            info = self.prior_info;
            let mut grad = self.prior_info * (x - self.prior);
            let mut sq = 0.0;
            let mut wsum = 0.0;
            for k in &self.kept {
                let d = Vector2::new(k[0] - x[0], k[1] - x[1]);
                let dist = d.norm();
                if dist < 1e-9 {
                    continue;
                }
                let j = Vector3::new(-d.x / dist, -d.y / dist, -1.0);
                let r = dist - x[2];
                info += j * j.transpose() * inv_var;
                grad += j * (r * inv_var);
                sq += r * r;
                wsum += 1.0;
            }
            let Some(inv) = info.try_inverse() else { return };
            let step = inv * grad;
            if !step.iter().all(|v| v.is_finite()) {
                return;
            }
            x -= step;
            self.residual = if wsum > 0.0 { (sq / wsum).sqrt() } else { 0.0 };
        }
        if let Some(p) = info.try_inverse().filter(|p| p.iter().all(|v| v.is_finite())) {
            self.x = x;
            self.p = (p + p.transpose()) * 0.5;
        }
    }

    /// The current fit: centre (x, z) and radius, m.
    pub fn estimate(&self) -> ([f64; 2], f64) {
        ([self.x[0], self.x[1]], self.x[2])
    }

    /// The prior: centre (x, z) and radius, m.
    pub fn prior(&self) -> ([f64; 2], f64) {
        ([self.prior[0], self.prior[1]], self.prior[2])
    }

    /// Posterior standard deviations of the centre x, centre z and the radius, m.
    pub fn sigma(&self) -> [f64; 3] {
        [self.p[(0, 0)].sqrt(), self.p[(1, 1)].sqrt(), self.p[(2, 2)].sqrt()]
    }

    /// Arc covered so far: the angle between the first and the latest accepted sample, seen
    /// from the estimated centre, degrees (0 before two samples).
    pub fn arc_deg(&self) -> f64 {
        let (Some(a), Some(b)) = (self.first, self.last) else {
            return 0.0;
        };
        let c = Vector2::new(self.x[0], self.x[1]);
        let (da, db) = (a - c, b - c);
        let ang = (da.x * db.y - da.y * db.x).atan2(da.dot(&db));
        ang.abs().to_degrees()
    }

    /// RMS of the residuals `|g − c| − R` of the kept samples at the last fit, m.
    pub fn residual_rms(&self) -> f64 {
        self.residual
    }

    /// Samples accepted so far.
    pub fn samples(&self) -> usize {
        self.used
    }

    /// The slide statistic: the running mean of the recent samples' innovations `|g − c| − R`
    /// (before they enter the fit, outliers included, each clipped) in units of their
    /// predicted spread; about 0 while the grasp point stays on a circle about a fixed edge,
    /// beyond ±[`SLIDE_GATE`] when the edge slides.
    pub fn slide_statistic(&self) -> f64 {
        self.innovation
    }

    /// Whether the pivot edge slides, once the fit has used [`SLIDE_MIN_SAMPLES`] samples:
    /// the fit's RMS residual beyond [`SLIDE_RESIDUAL`] times the sample noise (a slow slide,
    /// which the fit follows sample by sample), the slide statistic beyond [`SLIDE_GATE`]
    /// (a fast one), or the fitted centre off its prior's height by more than
    /// [`SLIDE_HEIGHT`] prior standard deviations (a creep early on the arc).
    pub fn sliding(&self) -> bool {
        let off_height = (self.x[1] - self.prior[1]).abs() > SLIDE_HEIGHT * self.prior_sigma[1];
        self.used >= SLIDE_MIN_SAMPLES
            && (self.residual > SLIDE_RESIDUAL * self.noise
                || self.innovation.abs() > SLIDE_GATE
                || off_height)
    }

    /// Whether the fit is determined well enough to replace its prior under `p`: the arc covers
    /// `min_arc_deg`, the posterior standard deviations are below `max_sigma` and the estimate
    /// lies within `prior_gate` of the prior.
    pub fn determined(&self, p: &PivotEstimatorParams) -> bool {
        self.arc_deg() >= p.min_arc_deg
            && self.sigma().iter().all(|s| *s <= p.max_sigma)
            && self.prior_distance() <= p.prior_gate
    }

    /// Distance of the estimate from the prior in prior standard deviations (the largest of
    /// the centre x, centre z and radius ratios).
    pub fn prior_distance(&self) -> f64 {
        (self.x - self.prior).component_div(&self.prior_sigma).abs().max()
    }
}

/// Recursive least-squares fit of the box's gravity moment `(m a, m b)` (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct MomentFit {
    x: Vector2<f64>,
    p: Matrix2<f64>,
    noise: f64,
    gravity: f64,
    /// The innovation gate: a floor, N·m, and standard deviations of the prediction, 1.
    gate: (f64, f64),
    innovation: f64,
    used: usize,
    gated: usize,
}

impl MomentFit {
    /// A fit starting at the prior `(m a, m b)`, kg·m, with prior standard deviation `sigma`
    /// kg·m (both terms), moment noise `noise` N·m and gravitational acceleration `gravity`.
    pub fn new(prior: [f64; 2], sigma: f64, noise: f64, gravity: f64) -> Self {
        Self {
            x: Vector2::from(prior),
            p: Matrix2::identity() * (sigma * sigma),
            noise,
            gravity,
            gate: (f64::INFINITY, 0.0),
            innovation: 0.0,
            used: 0,
            gated: 0,
        }
    }

    /// The fit with an innovation gate: a sample whose innovation exceeds `floor` N·m plus
    /// `sigmas` standard deviations of its prediction (`√(hᵀ P h)`, large while the fit is still
    /// near its prior) is ignored.
    pub fn with_gate(mut self, floor: f64, sigmas: f64) -> Self {
        self.gate = (floor, sigmas);
        self
    }

    /// Feeds the measured moment `moment` (N·m, `p_R × f_R`, `a × b = a_x b_z − a_z b_x`) at box
    /// angle `theta` rad. Returns whether it was used (finite input within the gate only).
    pub fn update(&mut self, theta: f64, moment: f64) -> bool {
        if !(theta.is_finite() && moment.is_finite()) {
            return false;
        }
        let h = Vector2::new(self.gravity * theta.cos(), -self.gravity * theta.sin());
        let predicted = (h.transpose() * self.p * h)[0];
        let innovation = moment - h.dot(&self.x);
        self.innovation = innovation;
        if innovation.abs() > self.gate.0 + self.gate.1 * predicted.sqrt() {
            self.gated += 1;
            return false;
        }
        let s = predicted + self.noise * self.noise;
        let k = self.p * h / s;
        let x = self.x + k * innovation;
        let p = (Matrix2::identity() - k * h.transpose()) * self.p;
        let p = (p + p.transpose()) * 0.5;
        if !(x.iter().all(|v| v.is_finite()) && p.iter().all(|v| v.is_finite())) {
            return false;
        }
        self.x = x;
        self.p = p;
        self.used += 1;
        true
    }

    /// The estimate `(m a, m b)`, kg·m.
    pub fn estimate(&self) -> [f64; 2] {
        [self.x[0], self.x[1]]
    }

    /// The gravity moment at θ = 0, `m g a`, N·m.
    pub fn moment_at_zero(&self) -> f64 {
        self.gravity * self.x[0]
    }

    /// Posterior standard deviations of (m a, m b), kg·m.
    pub fn sigma(&self) -> [f64; 2] {
        [self.p[(0, 0)].sqrt(), self.p[(1, 1)].sqrt()]
    }

    /// Samples used so far.
    pub fn samples(&self) -> usize {
        self.used
    }

    /// The innovation of the latest finite sample (used or gated): measured minus predicted
    /// moment, N·m.
    pub fn innovation(&self) -> f64 {
        self.innovation
    }

    /// Samples the innovation gate has ignored so far.
    pub fn gated(&self) -> usize {
        self.gated
    }
}

/// What the pivot estimator currently reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PivotEstimate {
    /// The pivot edge (x, z), world, m: the fit once usable, the prior before.
    pub pivot: [f64; 2],
    /// Distance of the grasp point from the pivot edge, m (same rule).
    pub radius: f64,
    /// Whether the fit is usable (else `pivot` and `radius` are the prior's).
    pub usable: bool,
    /// Arc covered by the fit, degrees.
    pub arc_deg: f64,
    /// RMS fit residual, m.
    pub residual: f64,
    /// Largest posterior standard deviation of the centre and radius, m.
    pub sigma: f64,
    /// The box's gravity moment at θ = 0, `m g a`, N·m.
    pub moment: f64,
}

/// The arc fit and the moment fit together, with the rule that decides when the arc fit is
/// used instead of the prior.
#[derive(Debug, Clone, PartialEq)]
pub struct PivotEstimator {
    arc: ArcFit,
    moment: MomentFit,
    params: PivotEstimatorParams,
    last_time: Option<f64>,
    /// The grasp force on the box (x, z), N, that the latest gated moment sample says the box
    /// needs beyond its weight: the gated innovation as a force along the arc's tangent.
    unexplained: [f64; 2],
    /// Whether the believed box's gravity moment stands out of the FT noise
    /// (`min_moment_snr`): else the estimate is never used.
    conditioned: bool,
}

impl PivotEstimator {
    /// An estimator whose prior is the believed pivot `pivot` (x, z) and grasp radius `radius`,
    /// m, and the believed moment terms `moment_prior` = (m a, m b), kg·m, under gravity
    /// `gravity` m/s².
    pub fn new(
        params: &PivotEstimatorParams,
        pivot: [f64; 2],
        radius: f64,
        moment_prior: [f64; 2],
        gravity: f64,
    ) -> Result<Self> {
        params.validate()?;
        let finite = pivot.iter().chain(&moment_prior).chain([&radius, &gravity]);
        if let Some(v) = finite.into_iter().find(|v| !v.is_finite()) {
            return Err(HydrusError::invalid("estimator prior", v, "must be finite"));
        }
        check_positive("estimator prior radius", radius)?;
        let p = params;
        let sigma_m = p.moment_prior_fraction * moment_prior[0].abs().max(1e-3);
        let conditioned = moment_prior[0].abs() * gravity >= p.min_moment_snr * p.moment_noise;
        Ok(Self {
            arc: ArcFit::from_params(pivot, radius, p),
            moment: MomentFit::new(moment_prior, sigma_m, p.moment_noise, gravity)
                .with_gate(p.moment_gate, p.outlier_sigma),
            params: params.clone(),
            last_time: None,
            unexplained: [0.0; 2],
            conditioned,
        })
    }

    /// Feeds a grasp-point sample (x, z), m, to the arc fit; returns whether it was used.
    pub fn observe_grasp(&mut self, g: [f64; 2]) -> bool {
        self.arc.update(g)
    }

    /// Feeds the grasp force on the box `f_box` (x, z), N, at the grasp point `g` (x, z), m,
    /// box angle `theta` rad and time `time` s to the moment fit (one sample per
    /// `moment_interval`); the arm is taken from the current pivot estimate. Returns whether it
    /// was used.
    pub fn observe_force(&mut self, g: [f64; 2], f_box: [f64; 2], theta: f64, time: f64) -> bool {
        if !(theta.is_finite() && time.is_finite() && g.iter().chain(&f_box).all(|v| v.is_finite()))
        {
            return false;
        }
        if self.last_time.is_some_and(|t| time - t < self.params.moment_interval) {
            return false;
        }
        let e = self.estimate();
        let gated_before = self.moment.gated();
        let r = [g[0] - e.pivot[0], g[1] - e.pivot[1]];
        let moment = r[0] * f_box[1] - r[1] * f_box[0];
        let used = self.moment.update(theta, moment);
        let gated = self.moment.gated() > gated_before;
        if used || gated {
            // A gated sample counts for the decimation too: the next one is `moment_interval`
            // on. What it leaves unexplained is the force along the tangent at the grasp whose
            // moment about the edge is the innovation: `r × f = m` for `f = m (−r_z, r_x) / |r|²`.
            self.last_time = Some(time);
            let r2 = r[0] * r[0] + r[1] * r[1];
            let m = if gated && r2 > 0.0 { self.moment.innovation() / r2 } else { 0.0 };
            self.unexplained = [-r[1] * m, r[0] * m];
        }
        used
    }

    /// The grasp force on the box (x, z), N, beyond what its weight needs, that the latest moment
    /// sample found when the innovation gate ignored it (a load on the box the fit does not
    /// learn, such as a push along it); zero after a sample the fit used.
    pub fn unexplained_force(&self) -> [f64; 2] {
        self.unexplained
    }

    /// The largest FT force across the pivot plane with which samples are used, N.
    pub fn lateral_force(&self) -> f64 {
        self.params.lateral_force
    }

    /// Whether the believed box's gravity moment `m g a` is at least `min_moment_snr` times
    /// the moment noise: the estimates of a lighter box are never used.
    pub fn conditioned(&self) -> bool {
        self.conditioned
    }

    /// Whether the arc fit is determined well enough to replace the prior: the box is
    /// [`Self::conditioned`], the arc covers `min_arc_deg`, the posterior standard deviations
    /// are below `max_sigma` and the estimate lies within `prior_gate` of the prior.
    pub fn usable(&self) -> bool {
        self.conditioned && self.arc.determined(&self.params)
    }

    /// The current estimate (the prior's geometry until the fit is usable).
    pub fn estimate(&self) -> PivotEstimate {
        let usable = self.usable();
        let (pivot, radius) = if usable { self.arc.estimate() } else { self.arc.prior() };
        PivotEstimate {
            pivot,
            radius,
            usable,
            arc_deg: self.arc.arc_deg(),
            residual: self.arc.residual_rms(),
            sigma: self.arc.sigma().into_iter().fold(0.0, f64::max),
            moment: self.moment.moment_at_zero(),
        }
    }

    /// The arc fit.
    pub fn arc(&self) -> &ArcFit {
        &self.arc
    }

    /// The moment fit.
    pub fn moment(&self) -> &MomentFit {
        &self.moment
    }
}

#[cfg(test)]
mod tests;
