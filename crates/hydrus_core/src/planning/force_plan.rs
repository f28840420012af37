//! The sequential grasp-force QP of the paper's Sec. V: equations (7)–(11) and Alg. 1.
//!
//! The quasi-static 2-D pivot problem in the x–z plane (docs/architecture.md §3): the box lies along +x with
//! its pivot edge at the origin; at box angle θ a point with box coordinates (a, b) is at
//! `x = a cosθ − b sinθ, z = a sinθ + b cosθ`. At every θ_k (0 … 90°, fixed step) the QP
//!
//! ```text
//! min  −V_ε ε + f_Rᵀ W_R f_R + δf_Rᵀ W_δ δf_R,   δf_R = f_R − f_R,prev
//! s.t. f_R + f_e = (0, m g)                                  (7)
//!      p_R × f_R + p_e × f_e = p_g × (0, m g),  p_e = 0      (8)
//!      −f_e,x + μ f_e,z ≥ ε,  f_e,x + μ f_e,z ≥ ε            (9)–(10)
//!      ε ≥ ε_min (≥ 0)
//!      f_e,z ≥ N_min (≥ 0)
//! ```
//!
//! is solved with Clarabel, sequentially: the optimum at θ_k is `f_R,prev` at θ_{k+1}. Here f_R is
//! the total force the two end effectors apply to the box, f_e the ground's force on it, ε the
//! friction residual, and `a × b = a_x b_z − a_z b_x`. The last row keeps the ground unilateral:
//! it can push on the box, never pull. With μ > 0 the cone rows already imply `f_e,z ≥ ε / μ ≥
//! 0`; with μ = 0 they do not, and without the row a frictionless plan would have the ground pull
//! the box down.
//!
//! How it is solved: the force balance (7) is substituted (`f_e = (0, m g) − f_R`), leaving three
//! variables (f_R, ε), the moment row as the one equality and three inequalities. The solver and
//! its matrices are built once; each step only rewrites the moment row of A, its right-hand side
//! and the linear cost. Clarabel runs to a loose tolerance (1e-4) that identifies the active
//! inequalities; an active-set polish then solves that equality-constrained QP's KKT system
//! exactly and accepts it only when every KKT condition holds (primal feasibility, non-negative
//! multipliers), so the returned optimum is exact to rounding. A step no active set settles is
//! solved again by a second Clarabel instance at 1e-12.

use clarabel::solver::SolverStatus;
use nalgebra::Const;

use super::qp::{IncrementalQp, QpSpec};

use crate::error::{HydrusError, Result, check_finite, check_non_negative, check_positive};
use crate::params::{BoxParams, Params, RobotParams};

/// Weights of the QP (11). Costs are in newtons: `W_R`, `W_δ` in 1/N, `V_ε` dimensionless.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerWeights {
    /// Reward on the friction residual ε (default 1.0).
    pub v_eps: f64,
    /// Penalty matrix on the grasp force, symmetric PSD, 1/N (default 0.1 I).
    pub w_r: [[f64; 2]; 2],
    /// Penalty matrix on the change of grasp force between steps, symmetric PSD, 1/N (default 10 I).
    pub w_delta: [[f64; 2]; 2],
}

impl Default for PlannerWeights {
    fn default() -> Self {
        Self { v_eps: 1.0, w_r: [[0.1, 0.0], [0.0, 0.1]], w_delta: [[10.0, 0.0], [0.0, 10.0]] }
    }
}

/// How the first step's `f_R,prev` is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WarmStart {
    /// `f_R,prev = 0`, as Alg. 1 writes.
    Zero,
    /// The single-step optimum at θ_0 (the QP without the δ term).
    Solve,
}

/// Which solver runs each step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanSolver {
    /// The interior-point solver Clarabel (the reference), followed by an active-set polish
    /// that makes its solution exact (see the module docs).
    Clarabel,
    /// The exact solution of the same QP: with (7) and (8) the feasible forces form a line
    /// `f_R = f_0 + t d`; the cost is a convex quadratic in t plus `V_ε |f_R,x(t)|`, minimised
    /// in closed form on each side of the kink and clipped to the interval where `ε ≥ ε_min`.
    Exact,
}

/// Inputs of [`plan_pivot`] besides the box.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanOptions {
    /// Box–ground friction coefficient μ (≥ 0).
    pub mu: f64,
    /// End-effector–box friction coefficient μ_ee for the squeeze force (> 0).
    pub mu_ee: f64,
    /// Angle step, degrees; must divide 90.
    pub step_deg: f64,
    /// Grasp point's distance from the far end along the box axis, m (at mid-thickness).
    pub grasp_from_end: f64,
    /// QP weights.
    pub weights: PlannerWeights,
    /// First-step reference force.
    pub warm_start: WarmStart,
    /// Safety factor on the squeeze force `N = |f_R| / (2 μ_ee) · factor` (≥ 1, default 1.5).
    pub squeeze_safety: f64,
    /// Smallest acceptable friction residual ε_min, N (default 0).
    pub min_margin: f64,
    /// Smallest acceptable ground normal force N_min on the box, N (default 0: the ground
    /// pushes, never pulls).
    pub min_normal: f64,
    /// Gravitational acceleration, m/s².
    pub gravity: f64,
    /// The per-step solver.
    pub solver: PlanSolver,
}

impl PlanOptions {
    /// The defaults for `robot` grasping `b`: the box's μ and grasp point, the robot's
    /// end-effector friction μ_ee and gravity (the values the simulator uses, so planner and
    /// world cannot disagree), 1° steps, default weights.
    ///
    /// Errors when the robot has no end effectors (the squeeze needs their friction).
    pub fn new(robot: &RobotParams, b: &BoxParams) -> Result<Self> {
        let Some(ee) = &robot.end_effector else {
            return Err(HydrusError::invalid(
                "robot.end_effector",
                "None",
                "the force plan needs the end effectors' friction for the squeeze",
            ));
        };
        Ok(Self {
            mu: b.mu,
            mu_ee: ee.friction,
            step_deg: 1.0,
            grasp_from_end: b.grasp_from_end,
            weights: PlannerWeights::default(),
            warm_start: WarmStart::Zero,
            squeeze_safety: 1.5,
            min_margin: 0.0,
            min_normal: 0.0,
            gravity: robot.gravity,
            solver: PlanSolver::Clarabel,
        })
    }

    /// Number of steps `90 / step_deg + 1`; errors if the step does not divide 90°.
    pub fn n_steps(&self) -> Result<usize> {
        check_positive("step_deg", self.step_deg)?;
        let k = 90.0 / self.step_deg;
        if (k - k.round()).abs() > 1e-9 * k.max(1.0) || k.round() < 1.0 {
            return Err(HydrusError::invalid("step_deg", self.step_deg, "must divide 90 degrees"));
        }
        Ok(k.round() as usize + 1)
    }

    pub(crate) fn validate(&self, b: &BoxParams) -> Result<()> {
        b.validate()?;
        check_non_negative("mu", self.mu)?;
        if let Some(r) = BoxParams::range_of("mu")
            && self.mu > r.hi
        {
            return Err(HydrusError::invalid(
                "mu",
                self.mu,
                format!("must be in [{}, {}]", r.lo, r.hi),
            ));
        }
        check_positive("mu_ee", self.mu_ee)?;
        self.n_steps()?;
        check_finite("grasp_from_end", self.grasp_from_end)?;
        if self.grasp_from_end <= 0.0 || self.grasp_from_end >= b.length {
            return Err(HydrusError::invalid(
                "grasp_from_end",
                self.grasp_from_end,
                format!("must lie inside (0, box length = {})", b.length),
            ));
        }
        check_non_negative("weights.v_eps", self.weights.v_eps)?;
        check_psd("weights.w_r", &self.weights.w_r)?;
        check_psd("weights.w_delta", &self.weights.w_delta)?;
        let h = add(&self.weights.w_r, &self.weights.w_delta);
        if !(h[0][0] > 0.0 && h[0][0] * h[1][1] - h[0][1] * h[1][0] > 0.0) {
            return Err(HydrusError::invalid(
                "weights",
                format!("w_r + w_delta = {h:?}"),
                "must be positive definite (otherwise the friction reward is unbounded)",
            ));
        }
        if !(self.squeeze_safety >= 1.0 && self.squeeze_safety.is_finite()) {
            return Err(HydrusError::invalid(
                "squeeze_safety",
                self.squeeze_safety,
                "must be >= 1",
            ));
        }
        check_non_negative("min_margin", self.min_margin)?;
        check_non_negative("min_normal", self.min_normal)?;
        check_positive("gravity", self.gravity)?;
        Ok(())
    }
}

pub(crate) fn add(a: &[[f64; 2]; 2], b: &[[f64; 2]; 2]) -> [[f64; 2]; 2] {
    [[a[0][0] + b[0][0], a[0][1] + b[0][1]], [a[1][0] + b[1][0], a[1][1] + b[1][1]]]
}

fn check_psd(field: &str, w: &[[f64; 2]; 2]) -> Result<()> {
    for (i, row) in w.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            check_finite(&format!("{field}[{i}][{j}]"), *v)?;
        }
    }
    let sym = (w[0][1] - w[1][0]).abs() <= 1e-12 * (w[0][1].abs() + w[1][0].abs()).max(1.0);
    let det = w[0][0] * w[1][1] - w[0][1] * w[1][0];
    if !sym || w[0][0] < 0.0 || w[1][1] < 0.0 || det < -1e-12 {
        return Err(HydrusError::invalid(
            field,
            format!("{w:?}"),
            "must be symmetric positive semidefinite",
        ));
    }
    Ok(())
}

/// The statuses a plan step can have: the interior-point solver's `Solved` / `AlmostSolved`, a
/// stalled solve finished by the active-set polish (`Polished`), or the closed form (`Exact`).
pub const PLAN_STATUSES: [&str; 4] = ["Solved", "AlmostSolved", "Polished", "Exact"];

/// The sequential plan: one entry per angle step, θ ascending from 0 to 90°.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PivotPlan {
    /// Box angle θ_k, rad.
    pub angle: Vec<f64>,
    /// Total grasp force on the box f_R = (x, z), N.
    pub grasp_force: Vec<[f64; 2]>,
    /// Ground force on the box f_e = (x, z), N.
    pub ground_force: Vec<[f64; 2]>,
    /// Friction residual ε, N.
    pub friction_residual: Vec<f64>,
    /// Both cone margins `(−f_e,x + μ f_e,z, f_e,x + μ f_e,z)`, N.
    pub cone_margin: Vec<[f64; 2]>,
    /// Grasp point p_R(θ) in the world x–z plane, m.
    pub grasp_point: Vec<[f64; 2]>,
    /// Box centre of mass p_g(θ) in the world x–z plane, m.
    pub box_com: Vec<[f64; 2]>,
    /// Squeeze force each end effector needs, `|f_R| / (2 μ_ee) · safety`, N.
    pub squeeze_force: Vec<f64>,
    /// Interior-point iterations per step.
    pub iterations: Vec<u32>,
    /// How each step was solved, one of [`PLAN_STATUSES`].
    pub status: Vec<String>,
    /// Solver time per step, s.
    pub solve_time: Vec<f64>,
}

/// Box points at angle θ: (grasp point, CoM), world x–z, m.
pub fn box_points(b: &BoxParams, grasp_from_end: f64, theta: f64) -> ([f64; 2], [f64; 2]) {
    let (s, c) = theta.sin_cos();
    let at = |a: f64, bb: f64| [a * c - bb * s, a * s + bb * c];
    (at(b.length - grasp_from_end, b.height / 2.0), at(b.length / 2.0, b.height / 2.0))
}

/// Variable order of the solved QP: x = [f_R,x, f_R,z, ε]. The force balance (7) is
/// substituted, `f_e = (0, m g) − f_R`, so the QP has three variables, the moment row (8) as its
/// only equality and four inequalities: the two cone rows (9)–(10), `ε ≥ ε_min` and
/// `f_e,z ≥ N_min`.
const NV: usize = 3;
/// Constraint rows: 0 moment (zero cone), 1–2 cone, 3 `ε ≥ ε_min`, 4 `f_e,z ≥ N_min`
/// (non-negative cone).
const NC: usize = 5;

/// The single plan's QP on the one engine, its KKT system fixed-size.
type Qp = IncrementalQp<Const<{ NV + NC }>>;

/// Below this μ the normal row is in the QP even without a demanded normal force (see
/// [`single_qp`]).
pub(crate) const MU_IMPLIES_NORMAL: f64 = 0.05;

/// Builds the QP with the δ term weighted by `w_delta` (zero for the single-step optimum), with
/// the moment row of the first step (grasp point `p_r0`): Clarabel equilibrates the data once,
/// at construction, so the structural entries must carry representative values.
fn single_qp(
    mu: f64,
    w_r: &[[f64; 2]; 2],
    w_delta: &[[f64; 2]; 2],
    min_margin: f64,
    min_normal: f64,
    mg: f64,
    p_r0: [f64; 2],
) -> Result<Qp> {
    // With μ > 0 the cone rows imply f_e,z ≥ ε / μ ≥ ε_min / μ: the normal row can only bind
    // when N_min > ε_min / μ, or when μ is so small that the cone rows' tolerance (1e-9 of the
    // box weight) divided by μ is no bound at all. Otherwise it is left empty (0 ≤ 1), which
    // keeps the interior-point iterates those of the three-row problem; every step is checked
    // against N_min after the solve all the same.
    let normal_binds = mu < MU_IMPLIES_NORMAL || min_normal * mu > min_margin;
    let h = add(w_r, w_delta);
    let h01 = (h[0][1] + h[1][0]) / 2.0;
    // P = 2 (W_R + W_δ) on (f_R,x, f_R,z).
    let p = vec![2.0 * h[0][0], 2.0 * h01, 0.0, 2.0 * h01, 2.0 * h[1][1], 0.0, 0.0, 0.0, 0.0];
    // Clarabel's form A x + s = b, s ∈ K, with f_e = (−f_R,x, m g − f_R,z):
    //   (8)   −p_R,z f_R,x + p_R,x f_R,z        = p_g,x m g
    //   (9)   −f_e,x + μ f_e,z − ε ≥ 0   ⇔  −f_R,x + μ f_R,z + ε ≤ μ m g
    //   (10)   f_e,x + μ f_e,z − ε ≥ 0   ⇔   f_R,x + μ f_R,z + ε ≤ μ m g
    //   ε ≥ ε_min                        ⇔  −ε ≤ −ε_min
    //   f_e,z ≥ N_min                    ⇔  f_R,z ≤ m g − N_min
    #[rustfmt::skip]
    let a = vec![
        -p_r0[1], p_r0[0], 0.0,
        -1.0, mu, 1.0,
        1.0, mu, 1.0,
        0.0, 0.0, -1.0,
        0.0, if normal_binds { 1.0 } else { 0.0 }, 0.0,
    ];
    let b =
        vec![0.0, mu * mg, mu * mg, -min_margin, if normal_binds { mg - min_normal } else { 1.0 }];
    let spec = QpSpec { nv: NV, p, a, b, n_eq: 1, moment_cols: 2, scale: mg.max(1.0) };
    Qp::new(spec, Const).map_err(|e| HydrusError::Numerical(format!("building the force QP: {e}")))
}

/// Solves `qp` at grasp point `p_r`, CoM `p_g` with reference force `prev`.
fn solve_single(
    qp: &mut Qp,
    p_r: [f64; 2],
    p_g: [f64; 2],
    prev: [f64; 2],
    w_delta: &[[f64; 2]; 2],
    v_eps: f64,
    mg: f64,
) -> std::result::Result<(), String> {
    // Moment row: p_R,x f_R,z − p_R,z f_R,x = p_g,x m g.
    qp.set_moment_row(&[-p_r[1], p_r[0]], p_g[0] * mg);
    // Linear cost: −2 W_δ f_prev on f_R, −V_ε on ε.
    qp.q[0] = -2.0 * (w_delta[0][0] * prev[0] + w_delta[0][1] * prev[1]);
    qp.q[1] = -2.0 * (w_delta[1][0] * prev[0] + w_delta[1][1] * prev[1]);
    qp.q[2] = -v_eps;
    qp.solve()
}

/// Runs Alg. 1 for box `b` with options `opts`; nothing partial is returned on failure.
///
/// Errors: [`HydrusError::InvalidParams`] for bad inputs (naming the field);
/// [`HydrusError::Infeasible`] naming θ and the solver's status when a step has no solution
/// (e.g. μ too small for the requested `min_margin`).
pub fn plan_pivot(b: &BoxParams, opts: &PlanOptions) -> Result<PivotPlan> {
    opts.validate(b)?;
    let n = opts.n_steps()?;
    let mg = b.mass * opts.gravity;
    let w = &opts.weights;
    let zero = [[0.0; 2]; 2];
    let (p_r0, p_g0) = box_points(b, opts.grasp_from_end, 0.0);
    let stepper_for = |w_delta: &[[f64; 2]; 2]| -> Result<Stepper> {
        Ok(match opts.solver {
            PlanSolver::Clarabel => Stepper::Clarabel(Box::new(single_qp(
                opts.mu,
                &w.w_r,
                w_delta,
                opts.min_margin,
                opts.min_normal,
                mg,
                p_r0,
            )?)),
            PlanSolver::Exact => Stepper::Exact,
        })
    };
    let mut stepper = stepper_for(&w.w_delta)?;
    let mut prev = [0.0, 0.0];
    if opts.warm_start == WarmStart::Solve {
        let mut first = stepper_for(&zero)?;
        let single = PlannerWeights { w_delta: zero, ..w.clone() };
        let at = StepAt { p_r: p_r0, p_g: p_g0, prev, mg };
        prev = first.step(at, &single, opts, 0.0)?.f_r;
    }
    let mut plan = PivotPlan::default();
    for k in 0..n {
        let theta = (k as f64 * opts.step_deg).min(90.0).to_radians();
        let (p_r, p_g) = box_points(b, opts.grasp_from_end, theta);
        let st = stepper.step(StepAt { p_r, p_g, prev, mg }, w, opts, theta)?;
        let (f_r, f_e) = (st.f_r, st.f_e);
        // The ground only pushes, whatever the solver's tolerances let through.
        if f_e[1] < opts.min_normal - 1e-9 * mg.max(1.0) {
            return Err(margin_infeasible(theta, opts));
        }
        prev = f_r;
        plan.angle.push(theta);
        plan.grasp_force.push(f_r);
        plan.ground_force.push(f_e);
        plan.friction_residual.push(st.eps);
        plan.cone_margin.push([-f_e[0] + opts.mu * f_e[1], f_e[0] + opts.mu * f_e[1]]);
        plan.grasp_point.push(p_r);
        plan.box_com.push(p_g);
        plan.squeeze_force.push(f_r[0].hypot(f_r[1]) / (2.0 * opts.mu_ee) * opts.squeeze_safety);
        plan.iterations.push(st.iterations);
        plan.status.push(st.status);
        plan.solve_time.push(st.solve_time);
    }
    Ok(plan)
}

/// One solved step.
pub(crate) struct StepResult {
    pub(crate) f_r: [f64; 2],
    pub(crate) f_e: [f64; 2],
    pub(crate) eps: f64,
    pub(crate) iterations: u32,
    pub(crate) status: String,
    pub(crate) solve_time: f64,
}

enum Stepper {
    Clarabel(Box<Qp>),
    Exact,
}

/// What one step of the sequential plan solves at: the grasp point `p_r` and the box's CoM
/// `p_g` relative to the pivot (m), the previous step's grasp force `prev` (N) and the box's
/// weight `mg` (N).
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepAt {
    pub(crate) p_r: [f64; 2],
    pub(crate) p_g: [f64; 2],
    pub(crate) prev: [f64; 2],
    pub(crate) mg: f64,
}

impl Stepper {
    /// The step at box angle `theta` (rad, for the messages).
    fn step(
        &mut self,
        at: StepAt,
        w: &PlannerWeights,
        opts: &PlanOptions,
        theta: f64,
    ) -> Result<StepResult> {
        let StepAt { p_r, p_g, prev, mg } = at;
        match self {
            Stepper::Clarabel(qp) => {
                solve_single(qp, p_r, p_g, prev, &w.w_delta, w.v_eps, mg)
                    .map_err(HydrusError::Numerical)?;
                if !qp.recovered() {
                    check_status(qp.solution(), theta, opts)?;
                }
                let sol = qp.solution();
                let x = qp.x();
                Ok(StepResult {
                    f_r: [x[0], x[1]],
                    f_e: [-x[0], mg - x[1]],
                    eps: x[2],
                    iterations: sol.iterations,
                    status: if qp.recovered() {
                        "Polished".to_string()
                    } else {
                        format!("{:?}", sol.status)
                    },
                    solve_time: sol.solve_time,
                })
            }
            Stepper::Exact => exact_step(at, w, opts).ok_or_else(|| margin_infeasible(theta, opts)),
        }
    }
}

/// Closed-form solution of one step (see [`PlanSolver::Exact`]); `None` if `ε ≥ ε_min` and
/// `f_e,z ≥ N_min` cannot both hold at this angle.
pub(crate) fn exact_step(at: StepAt, w: &PlannerWeights, opts: &PlanOptions) -> Option<StepResult> {
    let StepAt { p_r, p_g, prev, mg } = at;
    let mu = opts.mu;
    // (8): a · f = c with a = (−p_R,z, p_R,x); particular solution f0 and direction d ⟂ a.
    let a = [-p_r[1], p_r[0]];
    let a2 = a[0] * a[0] + a[1] * a[1];
    let c = p_g[0] * mg;
    let f0 = [c * a[0] / a2, c * a[1] / a2];
    let norm = a2.sqrt();
    let d = [p_r[0] / norm, p_r[1] / norm];
    let h = add(&w.w_r, &w.w_delta);
    let quad = |m: &[[f64; 2]; 2], u: [f64; 2], v: [f64; 2]| {
        u[0] * (m[0][0] * v[0] + m[0][1] * v[1]) + u[1] * (m[1][0] * v[0] + m[1][1] * v[1])
    };
    // J(t) = α t² + β t + V (μ f_z(t) + |f_x(t)|) + const, with f(t) = f0 + t d.
    let alpha = quad(&h, d, d);
    let wd_prev = [
        w.w_delta[0][0] * prev[0] + w.w_delta[0][1] * prev[1],
        w.w_delta[1][0] * prev[0] + w.w_delta[1][1] * prev[1],
    ];
    let beta = quad(&h, d, f0) + quad(&h, f0, d) - 2.0 * (wd_prev[0] * d[0] + wd_prev[1] * d[1])
        + w.v_eps * mu * d[1];
    let stationary = |sign: f64| -(beta + w.v_eps * sign * d[0]) / (2.0 * alpha);
    let fx = |t: f64| f0[0] + t * d[0];
    let t_star = if d[0].abs() < 1e-15 {
        stationary(fx(0.0).signum())
    } else {
        let kink = -f0[0] / d[0];
        // On the side where f_x > 0 the slope of V|f_x| is +V d_x, else −V d_x.
        let side_pos = if d[0] > 0.0 { 1.0 } else { -1.0 };
        let t_up = stationary(side_pos);
        let t_down = stationary(-side_pos);
        if t_up > kink {
            t_up
        } else if t_down < kink {
            t_down
        } else {
            kink
        }
    };
    // ε(t) = μ (m g − f_z(t)) − |f_x(t)| is concave: {ε ≥ ε_min} is an interval [lo, hi].
    let eps_of = |t: f64| mu * (mg - (f0[1] + t * d[1])) - fx(t).abs();
    let (lo, hi) = feasible_interval(d, f0, mu, mg, opts.min_margin, opts.min_normal)?;
    let t = t_star.clamp(lo, hi);
    let f_r = [f0[0] + t * d[0], f0[1] + t * d[1]];
    Some(StepResult {
        f_r,
        f_e: [-f_r[0], mg - f_r[1]],
        eps: eps_of(t),
        iterations: 0,
        status: "Exact".to_string(),
        solve_time: 0.0,
    })
}

/// The interval of t where `μ (m g − f_z) − |f_x| ≥ e` and `m g − f_z ≥ n` for the line
/// f = f0 + t d.
fn feasible_interval(
    d: [f64; 2],
    f0: [f64; 2],
    mu: f64,
    mg: f64,
    e: f64,
    n: f64,
) -> Option<(f64, f64)> {
    // ε(t) = min(g1(t), g2(t)) with g1 = μ(mg − f_z) − f_x, g2 = μ(mg − f_z) + f_x (affine);
    // the ground normal m g − f_z(t) is affine too. Each row reads c0 + c1 t ≥ bound.
    let g = |sx: f64| (mu * (mg - f0[1]) - sx * f0[0], -mu * d[1] - sx * d[0], e);
    let normal = (mg - f0[1], -d[1], n);
    let mut lo = f64::NEG_INFINITY;
    let mut hi = f64::INFINITY;
    for (c0, c1, bound) in [g(1.0), g(-1.0), normal] {
        if c1.abs() < 1e-15 {
            if c0 < bound {
                return None;
            }
        } else if c1 > 0.0 {
            lo = lo.max((bound - c0) / c1);
        } else {
            hi = hi.min((bound - c0) / c1);
        }
    }
    if lo > hi + 1e-12 {
        return None;
    }
    Some((lo, hi.max(lo)))
}

fn margin_infeasible(theta: f64, opts: &PlanOptions) -> HydrusError {
    HydrusError::Infeasible(format!(
        "no force plan at θ = {:.2}°: no grasp force keeps the ground contact inside the \
         friction cone (μ = {}) with margin ε ≥ {} N and a ground normal force ≥ {} N (the \
         ground can only push)",
        theta.to_degrees(),
        opts.mu,
        opts.min_margin,
        opts.min_normal
    ))
}

fn check_status(
    s: &clarabel::solver::DefaultSolution<f64>,
    theta: f64,
    opts: &PlanOptions,
) -> Result<()> {
    match s.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(()),
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Err(margin_infeasible(theta, opts))
        }
        status => Err(HydrusError::Infeasible(format!(
            "no force plan at θ = {:.2}°: solver status {status:?}",
            theta.to_degrees()
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn cross(a: [f64; 2], f: [f64; 2]) -> f64 {
        a[0] * f[1] - a[1] * f[0]
    }

    #[test]
    fn every_step_satisfies_equilibrium_and_the_cone() {
        let b = BoxParams::paper();
        let opts = PlanOptions::new(&RobotParams::default(), &b).unwrap();
        let plan = plan_pivot(&b, &opts).unwrap();
        assert_eq!(plan.angle.len(), 91);
        let mg = b.mass * crate::params::GRAVITY;
        for k in 0..plan.angle.len() {
            let (fr, fe) = (plan.grasp_force[k], plan.ground_force[k]);
            assert_abs_diff_eq!(fr[0] + fe[0], 0.0, epsilon = 1e-9);
            assert_abs_diff_eq!(fr[1] + fe[1], mg, epsilon = 1e-9);
            let m = cross(plan.grasp_point[k], fr) - cross(plan.box_com[k], [0.0, mg]);
            assert_abs_diff_eq!(m, 0.0, epsilon = 1e-9);
            let eps = plan.friction_residual[k];
            assert!(eps >= -1e-9);
            assert!(plan.cone_margin[k][0] >= eps - 1e-9 && plan.cone_margin[k][1] >= eps - 1e-9);
        }
    }

    #[test]
    fn exact_solver_agrees_with_clarabel() {
        for (mu, v, wd, warm, margin) in [
            (0.5, 1.0, 10.0, WarmStart::Zero, 0.0),
            (0.3, 2.0, 1.0, WarmStart::Solve, 0.0),
            (0.8, 0.5, 50.0, WarmStart::Zero, 0.5),
            (0.5, 1.0, 0.0, WarmStart::Zero, 1.0),
        ] {
            let b = BoxParams { mu, ..BoxParams::paper() };
            let base = PlanOptions {
                warm_start: warm,
                min_margin: margin,
                weights: PlannerWeights {
                    v_eps: v,
                    w_delta: [[wd, 0.2 * wd], [0.2 * wd, 1.5 * wd]],
                    ..Default::default()
                },
                ..PlanOptions::new(&RobotParams::default(), &b).unwrap()
            };
            let a = plan_pivot(&b, &base).unwrap();
            let e =
                plan_pivot(&b, &PlanOptions { solver: PlanSolver::Exact, ..base.clone() }).unwrap();
            for k in 0..a.angle.len() {
                for i in 0..2 {
                    assert_abs_diff_eq!(a.grasp_force[k][i], e.grasp_force[k][i], epsilon = 1e-6);
                    assert_abs_diff_eq!(a.ground_force[k][i], e.ground_force[k][i], epsilon = 1e-6);
                }
                assert_abs_diff_eq!(a.friction_residual[k], e.friction_residual[k], epsilon = 1e-6);
            }
        }
    }

    /// The polish settles every step of these plans from the loose interior-point solution
    /// (no tight fallback), and the result is the exact optimum: it agrees with the closed form
    /// to 1e-9 N where the tight interior-point solve reached 1e-8 N.
    #[test]
    fn polish_settles_every_step_exactly() {
        for (mu, v, wd, margin, step) in [
            (0.5, 1.0, 10.0, 0.0, 1.0),
            (0.3, 2.0, 1.0, 0.0, 0.5),
            (0.8, 0.5, 50.0, 0.5, 2.0),
            (0.5, 1.0, 0.0, 1.0, 1.0),
            (1.2, 1.0, 10.0, 0.0, 0.25),
        ] {
            let b = BoxParams { mu, ..BoxParams::paper() };
            let weights = PlannerWeights {
                v_eps: v,
                w_delta: [[wd, 0.2 * wd], [0.2 * wd, 1.5 * wd]],
                ..Default::default()
            };
            let opts = PlanOptions {
                min_margin: margin,
                step_deg: step,
                weights,
                ..PlanOptions::new(&RobotParams::default(), &b).unwrap()
            };
            let mg = b.mass * opts.gravity;
            let w = &opts.weights;
            let (p_r0, _) = box_points(&b, opts.grasp_from_end, 0.0);
            let mut qp = single_qp(mu, &w.w_r, &w.w_delta, margin, 0.0, mg, p_r0).unwrap();
            let exact =
                plan_pivot(&b, &PlanOptions { solver: PlanSolver::Exact, ..opts.clone() }).unwrap();
            let mut prev = [0.0; 2];
            for k in 0..exact.angle.len() {
                let (p_r, p_g) = box_points(&b, opts.grasp_from_end, exact.angle[k]);
                solve_single(&mut qp, p_r, p_g, prev, &w.w_delta, w.v_eps, mg).unwrap();
                assert!(!qp.tight_used(), "μ {mu}: step {k} needed the tight solve");
                for i in 0..2 {
                    assert_abs_diff_eq!(qp.x()[i], exact.grasp_force[k][i], epsilon = 1e-9);
                }
                assert_abs_diff_eq!(qp.x()[2], exact.friction_residual[k], epsilon = 1e-9);
                // The fallback (tight interior point, no polish) lands on the same optimum.
                let polished = qp.x().to_vec();
                qp.solve_tight().unwrap();
                for i in 0..NV {
                    assert_abs_diff_eq!(qp.x()[i], polished[i], epsilon = 1e-7);
                }
                prev = exact.grasp_force[k];
            }
        }
    }

    /// Without the change penalty (W_δ = 0) the loose solve of this plan stops at its
    /// iteration limit at 56.5° (the optimum a degenerate vertex); the polish settles the step
    /// ("Polished") and every step agrees with the closed form. Before the planners shared one
    /// engine the single plan refused it ("solver status MaxIterations").
    #[test]
    fn a_stalled_loose_solve_is_settled_by_the_polish() {
        let b = BoxParams { mu: 0.8, length: 0.5, height: 0.4, ..BoxParams::paper() };
        let opts = PlanOptions {
            step_deg: 0.5,
            weights: PlannerWeights { w_delta: [[0.0; 2]; 2], ..Default::default() },
            ..PlanOptions::new(&RobotParams::default(), &b).unwrap()
        };
        let plan = plan_pivot(&b, &opts).unwrap();
        let exact = plan_pivot(&b, &PlanOptions { solver: PlanSolver::Exact, ..opts }).unwrap();
        let polished = plan.status.iter().filter(|s| *s == "Polished").count();
        assert!(polished >= 1, "no stalled step: {:?}", &plan.status[110..116]);
        for k in 0..plan.angle.len() {
            for i in 0..2 {
                assert_abs_diff_eq!(
                    plan.grasp_force[k][i],
                    exact.grasp_force[k][i],
                    epsilon = 1e-9
                );
            }
        }
    }

    #[test]
    fn impossible_margin_names_the_angle() {
        let b = BoxParams { mu: 0.05, ..BoxParams::paper() };
        let opts = PlanOptions {
            min_margin: 3.0,
            ..PlanOptions::new(&RobotParams::default(), &b).unwrap()
        };
        let e = plan_pivot(&b, &opts).unwrap_err().to_string();
        assert!(e.contains("θ = 0.00°"), "{e}");
        let exact = PlanOptions { solver: PlanSolver::Exact, ..opts };
        assert_eq!(plan_pivot(&b, &exact).unwrap_err().to_string(), e);
    }

    /// Regression: at μ = 0 the plan used to come back "Solved" with the ground pulling the box
    /// down (−177 N at 83°). The ground only pushes: a frictionless pivot is refused at the first
    /// angle where the moment balance would need a pull, by both solvers alike, and every step
    /// before it (and every step of any plan) has a non-negative normal force.
    #[test]
    fn frictionless_ground_never_pulls() {
        let b = BoxParams { mu: 0.0, ..BoxParams::paper() };
        let opts = PlanOptions::new(&RobotParams::default(), &b).unwrap();
        let e = plan_pivot(&b, &opts).unwrap_err();
        assert!(matches!(e, HydrusError::Infeasible(_)), "{e}");
        let exact = PlanOptions { solver: PlanSolver::Exact, ..opts.clone() };
        assert_eq!(plan_pivot(&b, &exact).unwrap_err(), e);
        // Where it fails: with no friction f_R,x = 0, so (8) gives f_R,z = m g p_g,x / p_R,x and
        // the ground normal m g − f_R,z turns negative once p_g,x / p_R,x > 1.
        let first_pull = (0..=90)
            .map(|d| f64::from(d).to_radians())
            .find(|&th| {
                let (p_r, p_g) = box_points(&b, b.grasp_from_end, th);
                p_g[0] / p_r[0] > 1.0 || p_r[0] <= 0.0
            })
            .unwrap();
        assert!(e.to_string().contains(&format!("θ = {:.2}°", first_pull.to_degrees())), "{e}");
        // A demanded normal force: both solvers agree, and a plan that exists keeps it on
        // every step. Some demand in the sweep must bind (a step sits on it) and succeed.
        let b = BoxParams { mu: 0.5, ..BoxParams::paper() };
        let mut bound = false;
        for min_normal in [1.0, 5.1, 5.3, 5.5, 5.7, 5.9, 6.5] {
            let clarabel = PlanOptions {
                min_normal,
                ..PlanOptions::new(&RobotParams::default(), &b).unwrap()
            };
            let exact = PlanOptions { solver: PlanSolver::Exact, ..clarabel.clone() };
            match (plan_pivot(&b, &clarabel), plan_pivot(&b, &exact)) {
                (Ok(p), Ok(q)) => {
                    for k in 0..p.angle.len() {
                        assert!(p.ground_force[k][1] >= min_normal - 1e-9);
                        assert_abs_diff_eq!(
                            p.ground_force[k][1],
                            q.ground_force[k][1],
                            epsilon = 1e-8
                        );
                    }
                    bound |= p.ground_force.iter().any(|f| (f[1] - min_normal).abs() < 1e-8);
                }
                (Err(e), Err(f)) => assert_eq!(e, f),
                (p, q) => panic!("N_min {min_normal}: {:?} vs {:?}", p.err(), q.err()),
            }
        }
        assert!(bound, "no demand in the sweep bound a step");
    }

    #[test]
    fn step_must_divide_ninety() {
        let b = BoxParams::paper();
        let opts =
            PlanOptions { step_deg: 7.0, ..PlanOptions::new(&RobotParams::default(), &b).unwrap() };
        assert!(plan_pivot(&b, &opts).unwrap_err().to_string().contains("step_deg"));
        let opts =
            PlanOptions { step_deg: 2.5, ..PlanOptions::new(&RobotParams::default(), &b).unwrap() };
        assert_eq!(plan_pivot(&b, &opts).unwrap().angle.len(), 37);
    }
}
