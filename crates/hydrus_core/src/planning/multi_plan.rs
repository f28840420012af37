//! The sequential force QP of [`super::force_plan`] generalised to k grasp contacts on the box
//! (several robots, or one robot's grasp pairs), with a ground pivot, a pivot held by another
//! grasp ("pivoting in the air"), or no pivot at all.
//!
//! Geometry as in the single plan: the box turns about its box-frame origin, a point with box
//! coordinates (a, b) is at `x = a cosθ − b sinθ, z = a sinθ + b cosθ`, and `a × b = a_x b_z −
//! a_z b_x`. At every θ_k the QP in the grasp forces f_1 … f_k (each the force one grasp applies
//! to the box, N), the pivot force f_p and the friction residual ε is
//!
//! ```text
//! min  −V_ε ε + Σ_i (f_iᵀ W_R f_i + δf_iᵀ W_δ δf_i) + w_s Σ_{i∈S} |r̄ (u_i − ū)|²
//!      δf_i = f_i − f_i,prev,  u_i = (f_i − c_i) / r_i,  ū = mean_{i∈S} u_i,  r̄ = mean_{i∈S} r_i
//! s.t. Σ_i f_i + f_p = (0, m g)                                   force balance
//!      Σ_i p_i × f_i + p_p × f_p = p_g × (0, m g)                 moment balance
//!      ground pivot:  −f_p,x + μ f_p,z ≥ ε,  f_p,x + μ f_p,z ≥ ε,  f_p,z ≥ N_min
//!      grasp pivot:   f_p ∈ its force limit;  |f_p| ≤ 2 μ_ee N_max − ε (if N_max is given)
//!      every grasp i: f_i ∈ its force limit;  |f_i| ≤ 2 μ_ee N_max,i − ε (if given)
//!      ε ≥ ε_min
//! ```
//!
//! - **Force limit** of a contact: a disc `|f − c| ≤ r` (N). For a robot of weight m_r g whose
//!   rotors give at most T in any direction, c = (0, −m_r g) and r = T: the thrust the robot
//!   needs is `f + m_r g ẑ`. The disc enters as its inscribed regular polygon (`polygon_sides`
//!   half-planes, each `n_j · (f − c) ≤ r cos(π/M)`), so every planned force is inside the disc.
//! - **Load-sharing term:** u_i is grasp i's utilisation of its envelope (dimensionless, |u_i| =
//!   1 on the envelope's edge); the term penalises the spread of the utilisations over the set S
//!   of grasps that have a limit, so no robot is driven to its limit while another has reserve.
//!   It is a PSD quadratic (the centring projector Π = I − 11ᵀ/|S| in the scaled forces), zero
//!   for a single grasp. r̄ (u_i − ū) is the spread in newtons of the mean envelope, so w_s is in
//!   1/N like W_R and W_δ. Its default, 100/N, is ten times W_δ, so the spread is driven out
//!   even against the first step's pull towards f_prev = 0 (Alg. 1's start): the robots share in
//!   proportion to their envelopes, and the paper's terms act within that split. For equal
//!   robots at equal points the paper's terms already split evenly and the term is idle.
//! - **Friction at the grasps:** as in the paper, the grasp force is carried by the end
//!   effectors' friction and the squeeze is chosen after the solve, `N_i = |f_i| / (2 μ_ee) ·
//!   safety`; a contact with a squeeze limit N_max adds the friction disc (polygon) with the
//!   margin ε. With no row bounding ε from above, ε is held at ε_min.
//!
//! How it is solved, as in the single plan: the pivot force is substituted from the force
//! balance (with no pivot, the force balance stays as two equality rows), leaving the 2k grasp
//! forces and ε as variables. One Clarabel problem is built per plan and updated in place each
//! step (the moment row's coefficients and right-hand side, the linear cost); a loose
//! interior-point solve is polished on its active set by the exact KKT solve, with the tight
//! solve as fallback. With one grasp on the ground and no limits the matrices, the solver and
//! the polish are those of [`super::force_plan::plan_pivot`], so the plan is the same to the bit.

use clarabel::solver::SolverStatus;
use nalgebra::Dyn;

use super::force_plan::{
    MU_IMPLIES_NORMAL, PlanOptions, PlanSolver, PlannerWeights, StepAt, WarmStart, add, exact_step,
};
use super::qp::{IncrementalQp, QpSpec};
use crate::error::{HydrusError, Result, check_finite, check_non_negative, check_positive};
use crate::params::BoxParams;

/// A contact's force envelope: the disc `|f − center| ≤ radius` of forces on the box, N.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceLimit {
    /// Disc centre (x, z), N; `(0, −m_r g)` for a robot of weight m_r g.
    pub center: [f64; 2],
    /// Disc radius, N (> 0): the largest total rotor thrust the robot can give.
    pub radius: f64,
}

impl ForceLimit {
    /// The envelope of a robot of weight `robot_weight` (N) whose rotors give at most
    /// `max_thrust` (N) in total, in any direction.
    pub fn thrust(robot_weight: f64, max_thrust: f64) -> Self {
        Self { center: [0.0, -robot_weight], radius: max_thrust }
    }
}

/// One grasp on the box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspContact {
    /// Grasp point in box coordinates (along the box axis, across its thickness), m.
    pub point: [f64; 2],
    /// The grasping robot's force envelope; `None`: unlimited (as the single plan).
    pub limit: Option<ForceLimit>,
    /// Largest squeeze per end effector, N; `None`: the squeeze follows the force unbounded.
    pub squeeze_max: Option<f64>,
}

impl GraspContact {
    /// An unlimited grasp at `point` (box coordinates, m).
    pub fn at(point: [f64; 2]) -> Self {
        Self { point, limit: None, squeeze_max: None }
    }
}

/// What the box pivots on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PivotContact {
    /// The ground, at the box-frame origin (the box's edge), with the options' μ and N_min.
    Ground,
    /// Another grasp holding the box (pivoting in the air): its end-effector friction and its
    /// force limit take the place of the ground's cone.
    Grasp(GraspContact),
    /// No pivot: the grasps alone hold the box.
    None,
}

/// Inputs of [`plan_pivot_multi`] besides the box and the contacts.
#[derive(Debug, Clone, PartialEq)]
pub struct MultiPlanOptions {
    /// The single plan's options: μ, μ_ee, step, weights (applied per grasp), warm start,
    /// squeeze safety, margins, gravity and solver. `grasp_from_end` is not used (each contact
    /// has its point) but must be valid.
    pub base: PlanOptions,
    /// Weight of the load-sharing term w_s, 1/N (≥ 0, default 100).
    pub share_weight: f64,
    /// Sides of the polygons that stand for the discs (≥ 4, default 16).
    pub polygon_sides: usize,
    /// Largest tilt from vertical of each limited grasp's thrust `f_i − c_i`, rad (in (0, π/2));
    /// `None`: the disc alone. A multirotor whose rotors all point along its body z pushes
    /// sideways only by tilting: `|F_x| ≤ tan(α) F_z` (two rows per grasp).
    pub tilt_limit: Option<f64>,
}

impl MultiPlanOptions {
    /// Defaults around `base`.
    pub fn new(base: PlanOptions) -> Self {
        Self { base, share_weight: 100.0, polygon_sides: 16, tilt_limit: None }
    }
}

/// The k-contact plan: one entry per angle step, θ ascending from 0 to 90°.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MultiPlan {
    /// Box angle θ_k, rad.
    pub angle: Vec<f64>,
    /// Force of each grasp on the box, `[step][contact]` = (x, z), N.
    pub grasp_force: Vec<Vec<[f64; 2]>>,
    /// Pivot force on the box (x, z), N; zero with no pivot.
    pub pivot_force: Vec<[f64; 2]>,
    /// Friction residual ε, N.
    pub friction_residual: Vec<f64>,
    /// Grasp points in the world x–z plane, `[step][contact]`, m.
    pub grasp_point: Vec<Vec<[f64; 2]>>,
    /// Pivot point in the world x–z plane, m.
    pub pivot_point: Vec<[f64; 2]>,
    /// Box centre of mass in the world x–z plane, m.
    pub box_com: Vec<[f64; 2]>,
    /// Squeeze each end effector of each grasp needs, `|f_i| / (2 μ_ee) · safety`, N.
    pub squeeze_force: Vec<Vec<f64>>,
    /// Squeeze at a grasp pivot, N (zero for the ground or no pivot).
    pub pivot_squeeze: Vec<f64>,
    /// Utilisation `|f_i − c_i| / r_i` of each grasp's envelope (0 without a limit).
    pub utilisation: Vec<Vec<f64>>,
    /// Interior-point iterations per step (0 for the closed form).
    pub iterations: Vec<u32>,
    /// Solver status per step.
    pub status: Vec<String>,
    /// Solver time per step, s.
    pub solve_time: Vec<f64>,
}

/// What a constraint row stands for (named in infeasibility errors).
#[derive(Debug, Clone, PartialEq)]
enum Row {
    Moment,
    Balance,
    GroundCone,
    MinMargin,
    GroundNormal,
    GraspLimit(usize),
    GraspTilt(usize),
    GraspFriction(usize),
    PivotLimit,
    PivotFriction,
    MarginCap,
}

impl Row {
    fn name(&self) -> String {
        match self {
            Row::Moment => "the moment balance".into(),
            Row::Balance => "the force balance".into(),
            Row::GroundCone => "the ground friction cone".into(),
            Row::MinMargin => "the friction margin ε ≥ ε_min".into(),
            Row::GroundNormal => "the ground normal force ≥ N_min".into(),
            Row::GraspLimit(i) => format!("grasp {i}'s force limit"),
            Row::GraspTilt(i) => format!("grasp {i}'s tilt limit"),
            Row::GraspFriction(i) => format!("grasp {i}'s end-effector friction"),
            Row::PivotLimit => "the pivot grasp's force limit".into(),
            Row::PivotFriction => "the pivot grasp's end-effector friction".into(),
            Row::MarginCap => "ε = ε_min (nothing else bounds ε)".into(),
        }
    }
}

/// The k-contact QP on the one engine: its rows' names (for an infeasible step's message), the
/// constant linear cost of the load-sharing term and the number of variables.
struct MultiQp {
    qp: IncrementalQp<Dyn>,
    /// Linear cost of the load-sharing term (constant), added to the δ term's.
    q_share: Vec<f64>,
    rows: Vec<Row>,
    nv: usize,
}

/// Unit normals of the inscribed regular polygon and its inradius factor cos(π/M).
fn polygon(m: usize) -> (Vec<[f64; 2]>, f64) {
    let n = (0..m)
        .map(|j| {
            let a = 2.0 * std::f64::consts::PI * j as f64 / m as f64;
            [a.cos(), a.sin()]
        })
        .collect();
    (n, (std::f64::consts::PI / m as f64).cos())
}

/// `point` (x, z) turned by `theta` (rad) about the origin.
pub(crate) fn rot(point: [f64; 2], theta: f64) -> [f64; 2] {
    let (s, c) = theta.sin_cos();
    [point[0] * c - point[1] * s, point[0] * s + point[1] * c]
}

impl MultiQp {
    /// Builds the QP with the δ weight `w_delta` and the moment row of θ = 0.
    fn new(
        contacts: &[GraspContact],
        pivot: &PivotContact,
        opts: &MultiPlanOptions,
        w_delta: &[[f64; 2]; 2],
        mg: f64,
    ) -> Result<Self> {
        let nv = 2 * contacts.len() + 1;
        let e = nv - 1;
        let (p_dense, q_share) = Self::cost(contacts, opts, w_delta);
        let (rows, a_dense, b, n_eq) = Self::constraints(contacts, pivot, opts, mg);
        let nc = rows.len();
        let spec = QpSpec {
            nv,
            p: p_dense.concat(),
            a: a_dense.concat(),
            b,
            n_eq,
            // The whole force block of P and the moment row's force entries stay in the
            // pattern (for k = 1 exactly the single plan's).
            moment_cols: e,
            scale: mg.max(1.0),
        };
        let qp = IncrementalQp::new(spec, Dyn(nv + nc))
            .map_err(|e| HydrusError::Numerical(format!("building the k-contact QP: {e}")))?;
        Ok(Self { qp, q_share, rows, nv })
    }

    /// The quadratic cost: P = 2 (W_R + W_δ) on every grasp's force plus the load-sharing
    /// term's quadratic part, and the sharing term's constant linear cost.
    fn cost(
        contacts: &[GraspContact],
        opts: &MultiPlanOptions,
        w_delta: &[[f64; 2]; 2],
    ) -> (Vec<Vec<f64>>, Vec<f64>) {
        let o = &opts.base;
        let k = contacts.len();
        let nv = 2 * k + 1;
        let h = add(&o.weights.w_r, w_delta);
        let h01 = (h[0][1] + h[1][0]) / 2.0;
        let mut p_dense = vec![vec![0.0; nv]; nv];
        for i in 0..k {
            p_dense[2 * i][2 * i] = 2.0 * h[0][0];
            p_dense[2 * i][2 * i + 1] = 2.0 * h01;
            p_dense[2 * i + 1][2 * i] = 2.0 * h01;
            p_dense[2 * i + 1][2 * i + 1] = 2.0 * h[1][1];
        }
        // Load sharing: w_s r̄² |Π (D f − c')|², D = diag(1 / r_i), c'_i = c_i / r_i, over S.
        let shared: Vec<(usize, ForceLimit)> =
            contacts.iter().enumerate().filter_map(|(i, c)| c.limit.map(|l| (i, l))).collect();
        let mut q_share = vec![0.0; nv];
        if shared.len() >= 2 && opts.share_weight > 0.0 {
            let ns = shared.len() as f64;
            let r_mean = shared.iter().map(|(_, l)| l.radius).sum::<f64>() / ns;
            let ws = opts.share_weight * r_mean * r_mean;
            for (a, (i, li)) in shared.iter().enumerate() {
                for (bb, (j, lj)) in shared.iter().enumerate() {
                    let pi = if a == bb { 1.0 - 1.0 / ns } else { -1.0 / ns };
                    let coef = 2.0 * ws * pi / (li.radius * lj.radius);
                    for d in 0..2 {
                        p_dense[2 * i + d][2 * j + d] += coef;
                        q_share[2 * i + d] -= coef * lj.center[d];
                    }
                }
            }
        }
        (p_dense, q_share)
    }

    /// The constraint rows (their names, A, b) with the number of equalities first: the moment
    /// (θ = 0 coefficients; rewritten each step), the force balance without a pivot, then the
    /// pivot's and every grasp's inequalities.
    fn constraints(
        contacts: &[GraspContact],
        pivot: &PivotContact,
        opts: &MultiPlanOptions,
        mg: f64,
    ) -> (Vec<Row>, Vec<Vec<f64>>, Vec<f64>, usize) {
        let o = &opts.base;
        let k = contacts.len();
        let nv = 2 * k + 1;
        let e = nv - 1;
        let mut rows = Vec::new();
        let mut a_dense: Vec<Vec<f64>> = Vec::new();
        let mut b = Vec::new();
        let mut push = |rows: &mut Vec<Row>, r: Row, a: Vec<f64>, bi: f64| {
            rows.push(r);
            a_dense.push(a);
            b.push(bi);
        };
        // Equalities. Moment (θ = 0 coefficients; rewritten each step).
        let pp0 = match pivot {
            PivotContact::Grasp(g) => g.point,
            _ => [0.0, 0.0],
        };
        let mut m = vec![0.0; nv];
        for (i, c) in contacts.iter().enumerate() {
            let r = [c.point[0] - pp0[0], c.point[1] - pp0[1]];
            m[2 * i] = -r[1];
            m[2 * i + 1] = r[0];
        }
        push(&mut rows, Row::Moment, m, 0.0);
        if matches!(pivot, PivotContact::None) {
            for d in 0..2 {
                let mut a = vec![0.0; nv];
                for i in 0..k {
                    a[2 * i + d] = 1.0;
                }
                push(&mut rows, Row::Balance, a, if d == 1 { mg } else { 0.0 });
            }
        }
        let n_eq = rows.len();
        // Σ-row helper: coefficients `c` on every grasp's (x, z), `ce` on ε.
        let sum_row = |cx: f64, cz: f64, ce: f64| {
            let mut a = vec![0.0; nv];
            for i in 0..k {
                a[2 * i] = cx;
                a[2 * i + 1] = cz;
            }
            a[e] = ce;
            a
        };
        let (normals, inr) = polygon(opts.polygon_sides);
        let mu = o.mu;
        let mut eps_bounded = false;
        if matches!(pivot, PivotContact::Ground) {
            // f_p = (0, m g) − Σ f_i, as the single plan (rows 1–4).
            push(&mut rows, Row::GroundCone, sum_row(-1.0, mu, 1.0), mu * mg);
            push(&mut rows, Row::GroundCone, sum_row(1.0, mu, 1.0), mu * mg);
            eps_bounded = true;
        }
        let mut a = vec![0.0; nv];
        a[e] = -1.0;
        push(&mut rows, Row::MinMargin, a, -o.min_margin);
        if matches!(pivot, PivotContact::Ground) {
            let normal_binds = mu < MU_IMPLIES_NORMAL || o.min_normal * mu > o.min_margin;
            let cz = if normal_binds { 1.0 } else { 0.0 };
            let bn = if normal_binds { mg - o.min_normal } else { 1.0 };
            push(&mut rows, Row::GroundNormal, sum_row(0.0, cz, 0.0), bn);
        }
        for (i, c) in contacts.iter().enumerate() {
            if let Some(l) = c.limit {
                for n in &normals {
                    let mut a = vec![0.0; nv];
                    a[2 * i] = n[0];
                    a[2 * i + 1] = n[1];
                    let bi = l.radius * inr + n[0] * l.center[0] + n[1] * l.center[1];
                    push(&mut rows, Row::GraspLimit(i), a, bi);
                }
                if let Some(alpha) = opts.tilt_limit {
                    // ±(f_x − c_x) − tan α (f_z − c_z) ≤ 0.
                    let t = alpha.tan();
                    for sx in [1.0, -1.0] {
                        let mut a = vec![0.0; nv];
                        a[2 * i] = sx;
                        a[2 * i + 1] = -t;
                        push(&mut rows, Row::GraspTilt(i), a, sx * l.center[0] - t * l.center[1]);
                    }
                }
            }
            if let Some(nmax) = c.squeeze_max {
                for n in &normals {
                    let mut a = vec![0.0; nv];
                    a[2 * i] = n[0];
                    a[2 * i + 1] = n[1];
                    a[e] = 1.0;
                    push(&mut rows, Row::GraspFriction(i), a, 2.0 * o.mu_ee * nmax * inr);
                }
                eps_bounded = true;
            }
        }
        if let PivotContact::Grasp(g) = pivot {
            // n · f_p = n · ((0, m g) − Σ f_i).
            if let Some(l) = g.limit {
                for n in &normals {
                    let bi = l.radius * inr + n[0] * l.center[0] + n[1] * l.center[1] - n[1] * mg;
                    push(&mut rows, Row::PivotLimit, sum_row(-n[0], -n[1], 0.0), bi);
                }
            }
            if let Some(nmax) = g.squeeze_max {
                for n in &normals {
                    let bi = 2.0 * o.mu_ee * nmax * inr - n[1] * mg;
                    push(&mut rows, Row::PivotFriction, sum_row(-n[0], -n[1], 1.0), bi);
                }
                eps_bounded = true;
            }
        }
        if !eps_bounded {
            let mut a = vec![0.0; nv];
            a[e] = 1.0;
            push(&mut rows, Row::MarginCap, a, o.min_margin);
        }
        (rows, a_dense, b, n_eq)
    }

    /// Solves at the world grasp points `p` (relative to the pivot `p_p`), CoM `p_g`, with
    /// reference forces `prev`.
    #[allow(clippy::too_many_arguments)]
    fn solve(
        &mut self,
        p: &[[f64; 2]],
        p_p: [f64; 2],
        p_g: [f64; 2],
        prev: &[[f64; 2]],
        w_delta: &[[f64; 2]; 2],
        v_eps: f64,
        mg: f64,
    ) -> std::result::Result<(), String> {
        let e = self.nv - 1;
        let mut moment = vec![0.0; e];
        for (i, pi) in p.iter().enumerate() {
            let r = [pi[0] - p_p[0], pi[1] - p_p[1]];
            moment[2 * i] = -r[1];
            moment[2 * i + 1] = r[0];
        }
        self.qp.set_moment_row(&moment, (p_g[0] - p_p[0]) * mg);
        let shares = self.q_share.iter().any(|&v| v != 0.0);
        let q = &mut self.qp.q;
        for (i, f) in prev.iter().enumerate() {
            q[2 * i] = -2.0 * (w_delta[0][0] * f[0] + w_delta[0][1] * f[1]);
            q[2 * i + 1] = -2.0 * (w_delta[1][0] * f[0] + w_delta[1][1] * f[1]);
            if shares {
                q[2 * i] += self.q_share[2 * i];
                q[2 * i + 1] += self.q_share[2 * i + 1];
            }
        }
        q[e] = -v_eps;
        self.qp.solve()
    }

    /// The constraints an infeasible step's certificate involves (rows with a dual weight above
    /// 1e-6 of the largest), deduplicated, by name.
    fn binding_names(&self) -> String {
        let z = &self.qp.solution().z;
        let zmax = z.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut names: Vec<String> = Vec::new();
        for (i, r) in self.rows.iter().enumerate() {
            if zmax > 0.0 && z[i].abs() > 1e-6 * zmax && !matches!(r, Row::Moment | Row::Balance) {
                let n = r.name();
                if !names.contains(&n) {
                    names.push(n);
                }
            }
        }
        if names.is_empty() { "the constraints together".into() } else { names.join(", ") }
    }
}

pub(crate) fn validate(
    b: &BoxParams,
    contacts: &[GraspContact],
    pivot: &PivotContact,
    opts: &MultiPlanOptions,
) -> Result<()> {
    opts.base.validate(b)?;
    if contacts.is_empty() {
        return Err(HydrusError::invalid("contacts", "[]", "needs at least one grasp"));
    }
    check_non_negative("share_weight", opts.share_weight)?;
    if opts.polygon_sides < 4 {
        return Err(HydrusError::invalid("polygon_sides", opts.polygon_sides, "must be >= 4"));
    }
    if let Some(a) = opts.tilt_limit
        && !(a > 0.0 && a < std::f64::consts::FRAC_PI_2)
    {
        return Err(HydrusError::invalid("tilt_limit", a, "must be in (0, pi/2) rad"));
    }
    let check = |name: String, c: &GraspContact| -> Result<()> {
        check_finite(&format!("{name}.point[0]"), c.point[0])?;
        check_finite(&format!("{name}.point[1]"), c.point[1])?;
        if let Some(l) = c.limit {
            check_finite(&format!("{name}.limit.center[0]"), l.center[0])?;
            check_finite(&format!("{name}.limit.center[1]"), l.center[1])?;
            check_positive(&format!("{name}.limit.radius"), l.radius)?;
        }
        if let Some(n) = c.squeeze_max {
            check_positive(&format!("{name}.squeeze_max"), n)?;
        }
        Ok(())
    };
    for (i, c) in contacts.iter().enumerate() {
        check(format!("contacts[{i}]"), c)?;
    }
    if let PivotContact::Grasp(g) = pivot {
        check("pivot".into(), g)?;
    }
    if opts.base.solver == PlanSolver::Exact && !exact_applies(contacts, pivot) {
        return Err(HydrusError::invalid(
            "solver",
            "exact",
            "the closed form covers one unlimited grasp on the ground; use clarabel",
        ));
    }
    Ok(())
}

fn exact_applies(contacts: &[GraspContact], pivot: &PivotContact) -> bool {
    matches!(pivot, PivotContact::Ground)
        && contacts.len() == 1
        && contacts[0].limit.is_none()
        && contacts[0].squeeze_max.is_none()
}

/// Runs Alg. 1 with the k-contact QP: box `b`, grasps `contacts`, pivot `pivot`; nothing
/// partial is returned on failure.
///
/// Errors: [`HydrusError::InvalidParams`] for bad inputs (naming the field);
/// [`HydrusError::Infeasible`] naming θ and the constraints that conflict (e.g. "grasp 0's
/// force limit" for a box too heavy for the robots).
pub fn plan_pivot_multi(
    b: &BoxParams,
    contacts: &[GraspContact],
    pivot: &PivotContact,
    opts: &MultiPlanOptions,
) -> Result<MultiPlan> {
    validate(b, contacts, pivot, opts)?;
    let o = &opts.base;
    let n = o.n_steps()?;
    let angles: Vec<f64> =
        (0..n).map(|step| (step as f64 * o.step_deg).min(90.0).to_radians()).collect();
    plan_span(b, contacts, pivot, [0.0, 0.0], &angles, opts, None)
}

/// Alg. 1 with the k-contact QP over the box angles `angles` (rad, ascending), the box turning
/// about its point `ground_point` (box coordinates, m) where it rests on the ground (for
/// [`PivotContact::Ground`]; a grasp pivot has its own point). `start`: the forces the first
/// step's δ term pulls towards (N, one per grasp); `None` starts as the options' warm start
/// says. The inputs must have been validated.
pub(crate) fn plan_span(
    b: &BoxParams,
    contacts: &[GraspContact],
    pivot: &PivotContact,
    ground_point: [f64; 2],
    angles: &[f64],
    opts: &MultiPlanOptions,
    start: Option<&[[f64; 2]]>,
) -> Result<MultiPlan> {
    let o = &opts.base;
    let mg = b.mass * o.gravity;
    let w = &o.weights;
    let k = contacts.len();
    let zero = [[0.0; 2]; 2];
    let com = [b.length / 2.0, b.height / 2.0];
    let exact = o.solver == PlanSolver::Exact;
    let mut qp = if exact {
        None
    } else {
        Some(Box::new(MultiQp::new(contacts, pivot, opts, &w.w_delta, mg)?))
    };
    let pivot_box = match pivot {
        PivotContact::Grasp(g) => g.point,
        PivotContact::Ground => ground_point,
        PivotContact::None => [0.0, 0.0],
    };
    let mut prev = vec![[0.0; 2]; k];
    let theta0 = angles.first().copied().unwrap_or(0.0);
    if let Some(f) = start {
        prev.copy_from_slice(f);
    } else if o.warm_start == WarmStart::Solve {
        let p: Vec<[f64; 2]> = contacts.iter().map(|c| rot(c.point, theta0)).collect();
        let single = PlannerWeights { w_delta: zero, ..w.clone() };
        prev = if exact {
            let at = StepAt { p_r: p[0], p_g: rot(com, theta0), prev: prev[0], mg };
            let st = exact_step(at, &single, o)
                .ok_or_else(|| infeasible(theta0, "the ground friction cone and margins".into()))?;
            vec![st.f_r]
        } else {
            let mut first = MultiQp::new(contacts, pivot, opts, &zero, mg)?;
            let (pp, pg) = (rot(pivot_box, theta0), rot(com, theta0));
            step_qp(&mut first, &p, pp, pg, &prev, &single, mg, theta0)?;
            (0..k).map(|i| [first.qp.x()[2 * i], first.qp.x()[2 * i + 1]]).collect()
        };
    }
    let mut plan = MultiPlan::default();
    for &theta in angles {
        let p: Vec<[f64; 2]> = contacts.iter().map(|c| rot(c.point, theta)).collect();
        let p_g = rot(com, theta);
        let p_p = rot(pivot_box, theta);
        let (f, eps, iterations, status, solve_time) = match qp.as_mut() {
            None => {
                let at = StepAt { p_r: p[0], p_g, prev: prev[0], mg };
                let st = exact_step(at, w, o).ok_or_else(|| {
                    infeasible(theta, "the ground friction cone and margins".into())
                })?;
                (vec![st.f_r], st.eps, st.iterations, st.status, st.solve_time)
            }
            Some(qp) => {
                step_qp(qp, &p, p_p, p_g, &prev, w, mg, theta)?;
                let (x, sol) = (qp.qp.x(), qp.qp.solution());
                let f: Vec<[f64; 2]> = (0..k).map(|i| [x[2 * i], x[2 * i + 1]]).collect();
                let status = if qp.qp.recovered() {
                    "Polished".to_string()
                } else {
                    format!("{:?}", sol.status)
                };
                (f, x[2 * k], sol.iterations, status, sol.solve_time)
            }
        };
        let total = f.iter().fold([0.0, 0.0], |s, v| [s[0] + v[0], s[1] + v[1]]);
        let f_p = match pivot {
            PivotContact::None => [0.0, 0.0],
            _ => [-total[0], mg - total[1]],
        };
        if matches!(pivot, PivotContact::Ground) && f_p[1] < o.min_normal - 1e-9 * mg.max(1.0) {
            return Err(infeasible(theta, "the ground normal force ≥ N_min".into()));
        }
        plan.angle.push(theta);
        plan.pivot_force.push(f_p);
        plan.friction_residual.push(eps);
        plan.squeeze_force.push(
            f.iter().map(|v| v[0].hypot(v[1]) / (2.0 * o.mu_ee) * o.squeeze_safety).collect(),
        );
        plan.pivot_squeeze.push(match pivot {
            PivotContact::Grasp(_) => f_p[0].hypot(f_p[1]) / (2.0 * o.mu_ee) * o.squeeze_safety,
            _ => 0.0,
        });
        plan.utilisation.push(
            contacts
                .iter()
                .zip(&f)
                .map(|(c, v)| {
                    c.limit
                        .map_or(0.0, |l| (v[0] - l.center[0]).hypot(v[1] - l.center[1]) / l.radius)
                })
                .collect(),
        );
        plan.grasp_point.push(p);
        plan.pivot_point.push(p_p);
        plan.box_com.push(p_g);
        plan.iterations.push(iterations);
        plan.status.push(status);
        plan.solve_time.push(solve_time);
        prev.clone_from(&f);
        plan.grasp_force.push(f);
    }
    Ok(plan)
}

#[allow(clippy::too_many_arguments)]
fn step_qp(
    qp: &mut MultiQp,
    p: &[[f64; 2]],
    p_p: [f64; 2],
    p_g: [f64; 2],
    prev: &[[f64; 2]],
    w: &PlannerWeights,
    mg: f64,
    theta: f64,
) -> Result<()> {
    qp.solve(p, p_p, p_g, prev, &w.w_delta, w.v_eps, mg).map_err(HydrusError::Numerical)?;
    if qp.qp.recovered() {
        return Ok(());
    }
    match qp.qp.solution().status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(()),
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Err(infeasible(theta, qp.binding_names()))
        }
        status => Err(HydrusError::Infeasible(format!(
            "no k-contact force plan at θ = {:.2}°: solver status {status:?}",
            theta.to_degrees()
        ))),
    }
}

fn infeasible(theta: f64, what: String) -> HydrusError {
    HydrusError::Infeasible(format!(
        "no k-contact force plan at θ = {:.2}°: the box's force and moment balance cannot hold \
         within {what}",
        theta.to_degrees()
    ))
}
