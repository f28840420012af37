//! The grasp configuration optimizer of the paper's Sec. IV: eq. (3)–(6) on a joint grid.
//!
//! **Candidates.** Joint vectors on a grid (resolution `resolution_deg`) that satisfy the contact
//! constraint D = 0 exactly: the two sphere centres are `w + 2r` apart (w the box width, r the
//! sphere radius), so that with the line between them perpendicular to the box axis and the box
//! centred between them both spheres touch the side faces at the grasp point. The robot's yaw
//! is free, so it is chosen to make the sphere line perpendicular to the box axis (as
//! [`grasp_placement`] does): the separation is then the only contact
//! constraint, and the sphere midpoint is the grasp point. One joint is *dependent* and solved
//! for, the others are gridded:
//!
//! - symmetric (S = 0, default): mirror-equal joints `q_i = q_{n−1−i}` (q = (a, b, a) for the
//!   quad); the first ⌈(n−1)/2⌉ − 1 independent joints are gridded over the joint limits, the
//!   innermost one is dependent;
//! - asymmetric (`symmetric = false`, paper Fig. 4c): every joint but the middle one
//!   (index ⌊(n−1)/2⌋) is gridded, the middle one is dependent.
//!
//! When the dependent joint occurs once (always in the asymmetric search; for even n in the
//! symmetric one) it turns the tail half of the chain
//! rigidly about itself, so D is `|P − R(q) T|` and the (up to two) roots are closed form
//! ([`solve_single_joint`]); for a mirrored pair (odd n, symmetric) the roots are bracketed on
//! a 0.25° sub-grid and bisected to 1e-13 rad. The dependent joint is searched over the whole
//! turn (−π, π]; roots outside the joint limits are kept as `joint limit` candidates, so the
//! landscape shows where the limits cut the family. Grid points without any root are reported
//! once as `no contact solution`.
//!
//! **Geometry.** A candidate must respect the joint limits, the model's self-collision check
//! (rotor guards, end effectors against other guards) and must not touch the box: in the grasp
//! frame (see [`BoxStrip`]: x' along the box axis towards the robot, y' along the sphere line)
//! no link beam (segment of radius `beam_radius`), rotor guard (circle of `rotor_guard_radius`)
//! or arm (segment from the link end to the sphere centre, radius `beam_radius`) may come
//! closer than its radius to the strip the box sweeps over θ ∈ [0°, 90°]. The box lies on the
//! side of the sphere line away from the robot's CoG (x'_CoG > 0: the robot body cannot be
//! over the box); a CoG on the sphere line (|x'| < 1e-9 m) counts as a box collision.
//!
//! **Loads.** For a force-plan step with total grasp force `f_R = (f_x, f_z)` on the box (world
//! x–z, x along the box axis = x') and squeeze N per sphere, the box pushes on each sphere with
//! `−f_R/2` plus N outwards along the sphere line. These act at the sphere centres (the
//! convention of [`RobotModel::joint_torques`]; the net wrench is the same for the contact
//! points, which lie symmetrically about the grasp point). Their sum and moment about the CoG,
//! rotated into frame C, are the external wrench of the hover thrust (3); the joint torques are
//! the joint rows of (5) ([`RobotModel::joint_torques_into`]). By default only the plan's worst
//! step (largest |f_R|) is used; with every step the candidate must be feasible at all of them
//! and its score is the worst (largest) over the steps.
//!
//! **Feasibility** (first reason, in this order): joint limit, self-collision, box collision,
//! singular allocation, thrust out of `[thrust_min + margin, thrust_max − margin]`, joint torque
//! above the effort limit (and `no contact solution` for grid points without a root).
//!
//! **Cost.** Each candidate is two or more [`RobotModel::evaluate_into`] calls, run in parallel
//! (rayon `map_init`, one reused configuration per worker); a candidate stops at the first load
//! step it fails (the step reported). For the quad the default symmetric search (722
//! candidates) takes a few ms, the asymmetric one (~2.5·10⁵) under a second.
//!
//! **Methods** ([`GraspMethod`]). The full grid grows as (180°/resolution)^d with d free
//! parameters (d = 1 for the symmetric quad, 2 for the hexa, 3 for the octa), so beyond d = 1 (and
//! n > 4) the default is the scalable search of [`search`]: the same candidates and score on a
//! coarse sub-grid of the same lattice (every 5°, coarser while it has more than
//! [`search::COARSE_POINTS`] points), then a pattern search from the best few coarse points with
//! the step halved down to the lattice resolution. Every candidate it evaluates is one the grid
//! would evaluate (a lattice point with D = 0 solved exactly), so its answer is a grid candidate;
//! it is the grid's optimum whenever the optimum's basin holds a seed. Before anything runs the
//! cost is estimated (points × the measured time per point on a sample) and a search that would
//! take longer than `max_seconds` (60 s) is refused with the estimate in the error.
//!
//! **Score** (smaller is better), each term dimensionless:
//!
//! ```text
//! J = λ_var var(F_T)/s_var − λ_mt mt_n(q) + λ_sum τᵀτ/s_sum + λ_τ var(τ)/s_τ
//! s_var = ((thrust_max − thrust_min)/2)²   variance of thrusts split between both limits
//! s_sum = (n − 1) · effort²               every joint at its effort limit
//! s_τ   = effort²                         largest variance of torques within ±effort
//! mt_n  = mean (or min) over the axes k of mt_k(q) / mt_k(q_ref), q_ref = 2π/n per joint
//!         (clamped to the limits; π/2 for the quad) unloaded; axes whose reference is 0 are
//!         left out (yaw comes only from drag moments, ~10× smaller than roll and pitch).
//! ```

mod geometry;
mod placement;
pub mod search;

pub use geometry::{
    BoxStrip, box_footprint, box_strip, dependent_arms, point_segment_distance, roots_bisect,
    separation, solve_single_joint, sphere_centres,
};
pub use placement::{BodySide, grasp_placement, grasp_pose_at, grasp_yaw};

use nalgebra::{Vector2, Vector3};
use rayon::prelude::*;

use crate::progress::Progress;
use smallvec::SmallVec;
use std::fmt;

use crate::error::{HydrusError, Result, check_finite, check_non_negative, check_positive};
use crate::model::{Configuration, Infeasibility, JointStatics, RobotModel, rot_z};
use crate::params::{BoxParams, Params};
use crate::planning::PivotPlan;
use std::time::Instant;

/// Weights λ of the score J (dimensionless, ≥ 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspWeights {
    /// λ_var on the normalised thrust variance (default 1).
    pub thrust_var: f64,
    /// λ_mt on the normalised control authority (a reward; default 1).
    pub authority: f64,
    /// λ_sum on the normalised squared joint torques τᵀτ (default 1).
    pub torque_sum: f64,
    /// λ_τ on the normalised variance of the joint torques (default 1).
    pub torque_var: f64,
}

impl Default for GraspWeights {
    fn default() -> Self {
        Self { thrust_var: 1.0, authority: 1.0, torque_sum: 1.0, torque_var: 1.0 }
    }
}

/// How the three normalised authority axes are combined into mt_n(q).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AuthorityCombine {
    /// Mean of the normalised axes (default).
    Mean,
    /// The weakest normalised axis.
    Min,
}

/// How [`optimize_grasp`] searches the candidate family.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraspMethod {
    /// The full grid for n ≤ 4 or at most one free parameter, else the scalable search.
    Auto,
    /// Every point of the grid (exhaustive).
    Grid,
    /// Coarse sub-grid, then pattern search down to the resolution ([`search`]).
    Search,
}

impl GraspMethod {
    /// The method actually used for `n_links` links and `free` gridded parameters.
    pub fn resolve(self, n_links: usize, free: usize) -> Self {
        match self {
            Self::Auto if n_links <= 4 || free <= 1 => Self::Grid,
            Self::Auto => Self::Search,
            other => other,
        }
    }

    /// `auto`, `grid` or `search`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Grid => "grid",
            Self::Search => "search",
        }
    }
}

/// What the grasp must do with the box, which sets the region the robot must keep clear of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraspTask {
    /// Turn it about the pivot edge from 0° to 90°: the strip it sweeps ([`box_strip`]).
    Pivot,
    /// Lift it lying flat: its footprint at θ = 0 ([`box_footprint`]).
    Lift,
}

/// Options of [`optimize_grasp`].
#[derive(Debug, Clone, PartialEq)]
pub struct GraspOptions {
    /// Mirror-equal joints (S = 0) when `true` (default); the asymmetric search otherwise.
    pub symmetric: bool,
    /// Grid resolution of the free joints, degrees (> 0; default 0.5).
    pub resolution_deg: f64,
    /// Score weights.
    pub weights: GraspWeights,
    /// Thrust margin: every rotor within `[thrust_min + m, thrust_max − m]`, N (default 1).
    pub thrust_margin: f64,
    /// Half-width of link beams and arms for the box check, m (default 0.02).
    pub beam_radius: f64,
    /// How the authority axes are combined (default mean).
    pub authority_combine: AuthorityCombine,
    /// Reference configuration of the authority scales (default 2π/n per joint, clamped to
    /// the joint limits), rad.
    pub reference_q: Option<Vec<f64>>,
    /// How the family is searched (default [`GraspMethod::Auto`]).
    pub method: GraspMethod,
    /// What the grasp does with the box (default [`GraspTask::Pivot`]).
    pub task: GraspTask,
    /// Largest estimated run time accepted, s (> 0; default 60): a longer search is refused
    /// before it runs.
    pub max_seconds: f64,
}

impl Default for GraspOptions {
    fn default() -> Self {
        Self {
            symmetric: true,
            resolution_deg: 0.5,
            weights: GraspWeights::default(),
            thrust_margin: 1.0,
            beam_radius: 0.02,
            authority_combine: AuthorityCombine::Mean,
            reference_q: None,
            method: GraspMethod::Auto,
            task: GraspTask::Pivot,
            max_seconds: 60.0,
        }
    }
}

/// Largest number of grid points of the free joints (the asymmetric search of a robot with many
/// joints grows as (range / resolution)^(n − 2)).
pub const MAX_GRID_POINTS: usize = 20_000_000;

/// One load case: a step of the force plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspLoad {
    /// Box angle θ of the step, rad.
    pub angle: f64,
    /// Total force f_R of both end effectors on the box (world x along the box axis, z), N.
    pub grasp_force: [f64; 2],
    /// Squeeze force per end effector, N.
    pub squeeze_force: f64,
}

impl GraspLoad {
    /// The plan's worst step (largest |f_R|; the first of equal ones): [`GraspLoad::worst_of`]
    /// over [`GraspLoad::every_step`].
    pub fn worst(plan: &PivotPlan) -> Result<Self> {
        Self::worst_of(&Self::every_step(plan))
    }

    /// The worst of `loads`, the one with the largest |f_R| (N; the first of equal ones), e.g.
    /// the worst step of a plan given as its list of steps.
    ///
    /// Errors: [`HydrusError::InvalidParams`] naming `plan` when `loads` is empty.
    pub fn worst_of(loads: &[GraspLoad]) -> Result<Self> {
        let k = (0..loads.len())
            .max_by(|&i, &j| {
                let n = |k: usize| loads[k].grasp_force[0].hypot(loads[k].grasp_force[1]);
                n(i).total_cmp(&n(j)).then(j.cmp(&i))
            })
            .ok_or_else(|| HydrusError::invalid("plan", "0 steps", "the plan is empty"))?;
        Ok(loads[k])
    }

    /// Every step of the plan.
    pub fn every_step(plan: &PivotPlan) -> Vec<Self> {
        (0..plan.grasp_force.len()).map(|k| Self::step(plan, k)).collect()
    }

    fn step(plan: &PivotPlan, k: usize) -> Self {
        Self {
            angle: plan.angle.get(k).copied().unwrap_or(f64::NAN),
            grasp_force: plan.grasp_force[k],
            squeeze_force: plan.squeeze_force[k],
        }
    }
}

/// Why a candidate is infeasible (the first reason, in this order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum GraspReason {
    /// No root of D = 0 at this grid point (the dependent joint is NaN).
    NoContactSolution,
    /// A joint outside its limits.
    JointLimit,
    /// The model's self-collision check.
    SelfCollision,
    /// A link, arm or rotor guard touches the strip the box sweeps, or the CoG is over it.
    BoxCollision,
    /// Q not invertible.
    SingularAllocation,
    /// A hover thrust outside the limits shrunk by the margin.
    ThrustOutOfLimits,
    /// A joint torque above the effort limit.
    TorqueLimit,
}

impl GraspReason {
    /// Every reason, in check order.
    pub const ALL: [Self; 7] = [
        Self::NoContactSolution,
        Self::JointLimit,
        Self::SelfCollision,
        Self::BoxCollision,
        Self::SingularAllocation,
        Self::ThrustOutOfLimits,
        Self::TorqueLimit,
    ];

    /// The category as text: `no contact solution`, `joint limit`, `self-collision`,
    /// `box collision`, `singular allocation`, `thrust out of limits`, `torque limit`.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::NoContactSolution => "no contact solution",
            Self::JointLimit => "joint limit",
            Self::SelfCollision => "self-collision",
            Self::BoxCollision => "box collision",
            Self::SingularAllocation => "singular allocation",
            Self::ThrustOutOfLimits => "thrust out of limits",
            Self::TorqueLimit => "torque limit",
        }
    }
}

impl fmt::Display for GraspReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.kind())
    }
}

/// The reference scales dividing the score terms (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceScales {
    /// s_var, N².
    pub thrust_var: f64,
    /// mt_k(q_ref) per axis (roll, pitch, yaw), N·m; 0 for an axis left out.
    pub authority: [f64; 3],
    /// s_sum, N²·m².
    pub torque_sum: f64,
    /// s_τ, N²·m².
    pub torque_var: f64,
    /// The reference configuration q_ref, rad.
    pub reference_q: Vec<f64>,
}

/// Every candidate, row by row (struct of arrays). Rows without a contact solution carry NaN in
/// the dependent joint and in every value.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GraspCandidates {
    /// Number of joints n − 1.
    pub n_joints: usize,
    /// Joint vectors, rad, K × (n − 1).
    pub q: Vec<f64>,
    /// Flat index of the candidate's point on the free-joint grid (row-major over
    /// [`GraspResult::grid_values`]).
    pub grid_point: Vec<usize>,
    /// Contact residual |D| = |sphere distance − (w + 2r)|, m.
    pub separation_error: Vec<f64>,
    /// The score J (smaller is better); NaN where a term is undefined.
    pub score: Vec<f64>,
    /// The four dimensionless, unweighted terms `[var(F)/s_var, mt_n, τᵀτ/s_sum, var(τ)/s_τ]`.
    pub terms: Vec<[f64; 4]>,
    /// Thrust variance var(F_T), N².
    pub thrust_variance: Vec<f64>,
    /// Control authority mt(q) under the load (roll, pitch, yaw), N·m; 0 when infeasible.
    pub authority: Vec<[f64; 3]>,
    /// τᵀτ, N²·m².
    pub torque_sum: Vec<f64>,
    /// var(τ), N²·m².
    pub torque_variance: Vec<f64>,
    /// Hover thrust under the load (eq. 3), N, K × n.
    pub hover_thrust: Vec<f64>,
    /// Joint torques under the load (eq. 5), N·m, K × (n − 1).
    pub joint_torque: Vec<f64>,
    /// x' of the robot's CoG (distance beyond the grasp point along the box axis), m.
    pub cog_offset: Vec<f64>,
    /// Index into the loads of the step the values are for (the worst or first failing one).
    pub load_index: Vec<usize>,
    /// `None` for a feasible candidate, else the first reason.
    pub reason: Vec<Option<GraspReason>>,
}

impl GraspCandidates {
    /// Number of candidates K.
    pub fn len(&self) -> usize {
        self.score.len()
    }

    /// `true` without candidates.
    pub fn is_empty(&self) -> bool {
        self.score.is_empty()
    }

    /// Joint vector of candidate `k`, rad.
    pub fn q_of(&self, k: usize) -> &[f64] {
        &self.q[k * self.n_joints..(k + 1) * self.n_joints]
    }

    /// Number of candidates per reason (feasible ones under `None`).
    pub fn counts(&self) -> Vec<(Option<GraspReason>, usize)> {
        let mut c: Vec<(Option<GraspReason>, usize)> = std::iter::once(None)
            .chain(GraspReason::ALL.iter().map(|r| Some(*r)))
            .map(|r| (r, self.reason.iter().filter(|x| **x == r).count()))
            .collect();
        c.retain(|(_, n)| *n > 0);
        c
    }
}

/// The optimizer's answer: the best candidate and every candidate with each term.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspResult {
    /// Row of the best (lowest-score feasible) candidate.
    pub best: usize,
    /// Every candidate.
    pub candidates: GraspCandidates,
    /// The reference scales used.
    pub scales: ReferenceScales,
    /// The strip the box sweeps (`None`: the link plane never cuts the box).
    pub strip: Option<BoxStrip>,
    /// Joint indices (0-based) gridded, one per free grid axis.
    pub free_joints: Vec<usize>,
    /// Joint indices (0-based) set by the contact constraint.
    pub dependent_joints: Vec<usize>,
    /// Grid values of each free axis, rad.
    pub grid_values: Vec<Vec<f64>>,
    /// The required sphere-centre distance w + 2r, m.
    pub target_separation: f64,
    /// The loads the candidates were scored with.
    pub loads: Vec<GraspLoad>,
    /// The method used ([`GraspMethod::Grid`] or [`GraspMethod::Search`]).
    pub method: GraspMethod,
}

impl GraspResult {
    /// The best joint vector, rad.
    pub fn q_best(&self) -> &[f64] {
        self.candidates.q_of(self.best)
    }

    /// The best score.
    pub fn score_best(&self) -> f64 {
        self.candidates.score[self.best]
    }
}

/// Which joints are gridded and how a grid point maps to a joint vector.
struct Layout {
    nj: usize,
    symmetric: bool,
    /// Independent parameters gridded (for symmetric: mirror-pair indices i < ⌈nj/2⌉).
    free: Vec<usize>,
    /// The dependent parameter.
    dep: usize,
}

impl Layout {
    fn new(nj: usize, symmetric: bool) -> Self {
        if symmetric {
            let m = nj.div_ceil(2);
            Self { nj, symmetric, free: (0..m - 1).collect(), dep: m - 1 }
        } else {
            let dep = nj / 2;
            Self { nj, symmetric, free: (0..nj).filter(|&j| j != dep).collect(), dep }
        }
    }

    /// Joints taking parameter `i`.
    fn joints_of(&self, i: usize) -> SmallVec<[usize; 2]> {
        let mut v = SmallVec::new();
        v.push(i);
        if self.symmetric && self.nj - 1 - i != i {
            v.push(self.nj - 1 - i);
        }
        v
    }

    fn dependent_joints(&self) -> Vec<usize> {
        self.joints_of(self.dep).to_vec()
    }

    /// Writes the free values into `q` (the dependent joints untouched).
    fn fill(&self, values: &[f64], q: &mut [f64]) {
        for (k, &i) in self.free.iter().enumerate() {
            for j in self.joints_of(i) {
                q[j] = values[k];
            }
        }
    }

    fn set_dep(&self, v: f64, q: &mut [f64]) {
        for j in self.joints_of(self.dep) {
            q[j] = v;
        }
    }
}

/// Grid values over `[lo, hi]` at `step` (both ends included when the step divides the range).
fn grid_axis(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let k = ((hi - lo) / step + 1e-9).floor() as usize;
    (0..=k).map(|i| (lo + i as f64 * step).min(hi)).collect()
}

/// Candidate joint vectors at one grid point; also the largest separation seen there.
fn contact_solutions(
    model: &RobotModel,
    layout: &Layout,
    values: &[f64],
    target: f64,
) -> (SmallVec<[f64; 16]>, usize, f64) {
    let nj = layout.nj;
    let mut q: SmallVec<[f64; 8]> = SmallVec::from_elem(0.0, nj);
    layout.fill(values, &mut q);
    let mut roots = [0.0f64; 8];
    let deps = layout.joints_of(layout.dep);
    let (count, reach) = if deps.len() == 1 {
        let mut two = [0.0; 2];
        let c = solve_single_joint(model, &q, layout.dep, target, &mut two);
        roots[..2].copy_from_slice(&two);
        (c, max_separation_single(model, &q, layout.dep))
    } else {
        let mut qq = q.clone();
        let f = |v: f64| {
            let mut qv = qq.clone();
            layout.set_dep(v, &mut qv);
            separation(model, &qv) - target
        };
        let c = roots_bisect(&f, -std::f64::consts::PI, std::f64::consts::PI, 1440, &mut roots);
        let reach = (0..=1440)
            .map(|k| {
                layout.set_dep(
                    -std::f64::consts::PI + k as f64 * std::f64::consts::TAU / 1440.0,
                    &mut qq,
                );
                separation(model, &qq)
            })
            .fold(0.0, f64::max);
        (c, reach)
    };
    let mut out = SmallVec::new();
    for &r in &roots[..count] {
        layout.set_dep(r, &mut q);
        out.extend_from_slice(&q);
    }
    (out, count, reach)
}

/// Largest sphere distance over the dependent joint: |P| + |T| (see [`dependent_arms`]).
fn max_separation_single(model: &RobotModel, q: &[f64], dep: usize) -> f64 {
    dependent_arms(model, q, dep).map_or(0.0, |(p, t)| p.norm() + t.norm())
}

/// Per-worker scratch (one reused configuration and statics result).
#[derive(Default)]
struct Scratch {
    cfg: Configuration,
    statics: Option<JointStatics>,
}

/// One evaluated candidate (row of [`GraspCandidates`]).
#[derive(Debug, Clone)]
struct Row {
    score: f64,
    terms: [f64; 4],
    var: f64,
    authority: [f64; 3],
    tsum: f64,
    tvar: f64,
    thrust: SmallVec<[f64; 8]>,
    torque: SmallVec<[f64; 8]>,
    cog_offset: f64,
    load: usize,
    reason: Option<GraspReason>,
}

impl Row {
    fn empty(n: usize, reason: Option<GraspReason>) -> Self {
        Self {
            score: f64::NAN,
            terms: [f64::NAN; 4],
            var: f64::NAN,
            authority: [f64::NAN; 3],
            tsum: f64::NAN,
            tvar: f64::NAN,
            thrust: SmallVec::from_elem(f64::NAN, n),
            torque: SmallVec::from_elem(f64::NAN, n - 1),
            cog_offset: f64::NAN,
            load: 0,
            reason,
        }
    }
}

/// Everything a candidate evaluation needs.
struct Ctx<'a> {
    model: &'a RobotModel,
    strip: Option<BoxStrip>,
    loads: &'a [GraspLoad],
    scales: &'a ReferenceScales,
    opts: &'a GraspOptions,
}

fn variance(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n
}

impl Ctx<'_> {
    /// The grasp frame of an evaluated configuration: sphere midpoint m, unit e (x', away from
    /// the box) and u (y', tail → head), and x' of the CoG.
    fn frame(&self, c: &Configuration) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>, f64) {
        let pos = c.ee_positions.expect("checked: the robot has end effectors");
        let (h, t) = (pos[0].xy(), pos[1].xy());
        let m = (h + t) / 2.0;
        let u = (h - t).normalize();
        let mut e = Vector2::new(-u.y, u.x);
        let mut xc = (c.cog.xy() - m).dot(&e);
        if xc < 0.0 {
            e = -e;
            xc = -xc;
        }
        (m, e, u, xc)
    }

    /// Whether a link, arm or guard touches the box strip (or the CoG sits over the grasp line).
    fn box_collision(
        &self,
        c: &Configuration,
        m: Vector2<f64>,
        e: Vector2<f64>,
        u: Vector2<f64>,
        xc: f64,
    ) -> bool {
        let Some(strip) = self.strip else { return false };
        if xc < 1e-9 {
            return true;
        }
        let p = self.model.params();
        let to = |v: Vector2<f64>| Vector2::new((v - m).dot(&e), (v - m).dot(&u));
        let n = c.n_links();
        let r = self.opts.beam_radius;
        let end = |i: usize| {
            c.link_origins[i].xy()
                + Vector2::new(c.link_yaws[i].cos(), c.link_yaws[i].sin()) * p.link_length
        };
        for i in 0..n {
            if strip.segment_distance(to(c.link_origins[i].xy()), to(end(i))) < r {
                return true;
            }
            if strip.point_distance(to(c.rotor_positions_root[i].xy())) < p.rotor_guard_radius {
                return true;
            }
        }
        let pos = c.ee_positions.expect("checked");
        strip.segment_distance(to(c.link_origins[0].xy()), to(pos[0].xy())) < r
            || strip.segment_distance(to(end(n - 1)), to(pos[1].xy())) < r
    }

    fn evaluate(&self, q: &[f64], s: &mut Scratch) -> Result<Row> {
        let model = self.model;
        let p = model.params();
        let n = model.n_links();
        let zero = Vector3::zeros();
        model.evaluate_into(q, zero, zero, &mut s.cfg)?;
        let (m, e, u, xc) = self.frame(&s.cfg);
        let geometric = match s.cfg.infeasibility {
            Some(Infeasibility::JointLimit { .. }) => Some(GraspReason::JointLimit),
            Some(Infeasibility::SelfCollision { .. }) => Some(GraspReason::SelfCollision),
            _ => self.box_collision(&s.cfg, m, e, u, xc).then_some(GraspReason::BoxCollision),
        };
        let pos = s.cfg.ee_positions.expect("checked");
        let (lo, hi) =
            (p.thrust_min + self.opts.thrust_margin, p.thrust_max - self.opts.thrust_margin);
        let w = &self.opts.weights;
        let mut reported: Option<Row> = None;
        for (k, load) in self.loads.iter().enumerate() {
            let [fx, fz] = load.grasp_force;
            let e3 = Vector3::new(e.x, e.y, 0.0);
            let u3 = Vector3::new(u.x, u.y, 0.0);
            let base = e3 * (-fx / 2.0) + Vector3::new(0.0, 0.0, -fz / 2.0);
            let forces = [base + u3 * load.squeeze_force, base - u3 * load.squeeze_force];
            let f_root = forces[0] + forces[1];
            let cog = s.cfg.cog;
            let tau_root = (pos[0] - cog).cross(&forces[0]) + (pos[1] - cog).cross(&forces[1]);
            let rc = rot_z(s.cfg.cog_yaw);
            model.evaluate_into(
                q,
                rc.transpose() * f_root,
                rc.transpose() * tau_root,
                &mut s.cfg,
            )?;
            let c = &s.cfg;
            let mut reason = geometric;
            if reason.is_none() {
                reason = match c.infeasibility {
                    Some(Infeasibility::SingularAllocation) => {
                        Some(GraspReason::SingularAllocation)
                    }
                    Some(Infeasibility::ThrustOutOfLimits { .. }) => {
                        Some(GraspReason::ThrustOutOfLimits)
                    }
                    _ if c.hover_thrust.iter().any(|f| *f < lo || *f > hi) => {
                        Some(GraspReason::ThrustOutOfLimits)
                    }
                    _ => None,
                };
            }
            let statics = s.statics.get_or_insert_with(|| JointStatics {
                torque: Vec::with_capacity(n),
                hover_thrust: Vec::with_capacity(n),
                tilt_force: Vector3::zeros(),
            });
            let singular = matches!(c.infeasibility, Some(Infeasibility::SingularAllocation));
            let torque_ok = !singular && model.joint_torques_into(c, &forces, statics).is_ok();
            let mut row = Row::empty(n, reason);
            row.cog_offset = xc;
            row.load = k;
            row.thrust = SmallVec::from_slice(&c.hover_thrust);
            row.var = c.thrust_variance;
            row.authority = c.authority;
            if torque_ok {
                row.torque = SmallVec::from_slice(&statics.torque);
                row.tsum = statics.torque.iter().map(|t| t * t).sum();
                row.tvar = variance(&statics.torque);
                if row.reason.is_none() && statics.torque.iter().any(|t| t.abs() > p.joint_effort) {
                    row.reason = Some(GraspReason::TorqueLimit);
                }
            } else if row.reason.is_none() {
                row.reason = Some(GraspReason::SingularAllocation);
            }
            let sc = self.scales;
            let ratios = (0..3)
                .filter(|&a| sc.authority[a] > 0.0)
                .map(|a| row.authority[a] / sc.authority[a]);
            let mt = match self.opts.authority_combine {
                AuthorityCombine::Mean => {
                    let (sum, cnt) = ratios.fold((0.0, 0usize), |(s, c), r| (s + r, c + 1));
                    sum / cnt as f64
                }
                AuthorityCombine::Min => ratios.fold(f64::INFINITY, f64::min),
            };
            row.terms =
                [row.var / sc.thrust_var, mt, row.tsum / sc.torque_sum, row.tvar / sc.torque_var];
            row.score = w.thrust_var * row.terms[0] - w.authority * row.terms[1]
                + w.torque_sum * row.terms[2]
                + w.torque_var * row.terms[3];
            // Report the first failing step, else the worst-scoring one.
            reported = Some(match reported {
                None => row,
                Some(prev) if prev.reason.is_some() => prev,
                Some(_) if row.reason.is_some() => row,
                Some(prev) if prev.score >= row.score || row.score.is_nan() => prev,
                Some(_) => row,
            });
            if geometric.is_some() || reported.as_ref().is_some_and(|r| r.reason.is_some()) {
                // Every step fails for the same geometric reason, or this step failed: it is
                // the one reported whatever the later steps give.
                break;
            }
        }
        Ok(reported.expect("at least one load"))
    }
}

/// The reference scales for `model` (see the module docs).
pub fn reference_scales(
    model: &RobotModel,
    reference_q: Option<&[f64]>,
) -> Result<ReferenceScales> {
    let p = model.params();
    let n = model.n_links();
    let nj = n - 1;
    let q_ref: Vec<f64> = match reference_q {
        Some(q) => q.to_vec(),
        None => p.default_shape(),
    };
    let c = model.at(&q_ref, Vector3::zeros(), Vector3::zeros()).map_err(|e| match e {
        HydrusError::InvalidParams { value, reason, .. } => {
            HydrusError::InvalidParams { field: "reference_q".into(), value, reason }
        }
        other => other,
    })?;
    if let Some(r) = &c.infeasibility {
        return Err(HydrusError::invalid(
            "reference_q",
            format!("{q_ref:?}"),
            format!("the reference configuration cannot hover ({r}); pass a feasible one"),
        ));
    }
    let authority = c.authority.map(|a| if a > 1e-9 { a } else { 0.0 });
    if authority.iter().all(|a| *a == 0.0) {
        return Err(HydrusError::invalid(
            "reference_q",
            format!("{q_ref:?}"),
            "has no control authority",
        ));
    }
    Ok(ReferenceScales {
        thrust_var: ((p.thrust_max - p.thrust_min) / 2.0).powi(2),
        authority,
        torque_sum: nj as f64 * p.joint_effort.powi(2),
        torque_var: p.joint_effort.powi(2),
        reference_q: q_ref,
    })
}

fn validate(
    model: &RobotModel,
    b: &BoxParams,
    loads: &[GraspLoad],
    opts: &GraspOptions,
) -> Result<()> {
    b.validate()?;
    let p = model.params();
    if p.end_effector.is_none() {
        return Err(HydrusError::invalid(
            "robot.end_effector",
            "None",
            "grasping needs end effectors",
        ));
    }
    check_positive("resolution_deg", opts.resolution_deg)?;
    let w = &opts.weights;
    for (name, v) in [
        ("weights.thrust_var", w.thrust_var),
        ("weights.authority", w.authority),
        ("weights.torque_sum", w.torque_sum),
        ("weights.torque_var", w.torque_var),
    ] {
        check_non_negative(name, v)?;
    }
    check_non_negative("thrust_margin", opts.thrust_margin)?;
    if 2.0 * opts.thrust_margin >= p.thrust_max - p.thrust_min {
        return Err(HydrusError::invalid(
            "thrust_margin",
            opts.thrust_margin,
            format!(
                "must be < (thrust_max - thrust_min) / 2 = {}",
                (p.thrust_max - p.thrust_min) / 2.0
            ),
        ));
    }
    check_non_negative("beam_radius", opts.beam_radius)?;
    check_positive("max_seconds", opts.max_seconds)?;
    if let Some(q) = &opts.reference_q {
        model.check_q(q).map_err(|_| {
            HydrusError::invalid(
                "reference_q",
                format!("{q:?}"),
                format!("expected {} finite joint angles", model.n_links() - 1),
            )
        })?;
    }
    if loads.is_empty() {
        return Err(HydrusError::invalid("plan", "0 steps", "need at least one load step"));
    }
    for (k, l) in loads.iter().enumerate() {
        check_finite(&format!("plan.grasp_force[{k}][0]"), l.grasp_force[0])?;
        check_finite(&format!("plan.grasp_force[{k}][1]"), l.grasp_force[1])?;
        check_non_negative(&format!("plan.squeeze_force[{k}]"), l.squeeze_force)?;
    }
    Ok(())
}

/// Finds the best grasp configuration for box `b` under `loads` (see the module docs).
///
/// Errors: [`HydrusError::InvalidParams`] naming the field for bad inputs (NaN or negative
/// weights, `resolution_deg ≤ 0`, no end effectors, an empty plan, too fine a grid);
/// [`HydrusError::Infeasible`] when no candidate is feasible, with the count per reason, or when
/// no configuration reaches the box width.
pub fn optimize_grasp(
    model: &RobotModel,
    b: &BoxParams,
    loads: &[GraspLoad],
    opts: &GraspOptions,
) -> Result<GraspResult> {
    optimize_grasp_with(model, b, loads, opts, &Progress::new())
}

/// [`optimize_grasp`] reporting its progress (grid points evaluated) to `progress` and
/// stopping with [`HydrusError::Interrupted`] once it is cancelled.
pub fn optimize_grasp_with(
    model: &RobotModel,
    b: &BoxParams,
    loads: &[GraspLoad],
    opts: &GraspOptions,
    progress: &Progress,
) -> Result<GraspResult> {
    match grasp_outcome(model, b, loads, opts, progress)? {
        GraspOutcome::Found(r) => Ok(*r),
        GraspOutcome::NoneFeasible { message, .. } => Err(HydrusError::Infeasible(message)),
    }
}

/// What [`grasp_outcome`] found.
#[derive(Debug, Clone, PartialEq)]
pub enum GraspOutcome {
    /// At least one feasible candidate: the result of [`optimize_grasp`].
    Found(Box<GraspResult>),
    /// None is feasible: every candidate with its reason, and the message of the error
    /// [`optimize_grasp`] returns (the count per reason).
    NoneFeasible {
        /// Every candidate evaluated.
        candidates: Box<GraspCandidates>,
        /// The infeasibility message.
        message: String,
    },
}

/// [`optimize_grasp_with`], but a search without a feasible candidate returns its candidates
/// (to see which constraint binds) instead of an error.
pub fn grasp_outcome(
    model: &RobotModel,
    b: &BoxParams,
    loads: &[GraspLoad],
    opts: &GraspOptions,
    progress: &Progress,
) -> Result<GraspOutcome> {
    validate(model, b, loads, opts)?;
    let p = model.params();
    let ee = p.end_effector.as_ref().expect("validated");
    let n = model.n_links();
    let nj = n - 1;
    let strip = match opts.task {
        GraspTask::Pivot => box_strip(b, -ee.height)?,
        GraspTask::Lift => box_footprint(b, -ee.height)?,
    };
    let scales = reference_scales(model, opts.reference_q.as_deref())?;
    let target = b.width + 2.0 * ee.sphere_radius;

    // The free-joint grid (the lattice of the search).
    let layout = Layout::new(nj, opts.symmetric);
    let axis = grid_axis(p.joint_min, p.joint_max, opts.resolution_deg.to_radians());
    let grid_values: Vec<Vec<f64>> = layout.free.iter().map(|_| axis.clone()).collect();
    let method = opts.method.resolve(n, layout.free.len());
    let points = grid_values.iter().try_fold(1usize, |acc, v| acc.checked_mul(v.len()));
    let points = match points {
        Some(k) if k <= MAX_GRID_POINTS || method == GraspMethod::Search => k,
        _ => {
            return Err(HydrusError::invalid(
                "resolution_deg",
                opts.resolution_deg,
                format!(
                    "gives {}^{} grid points over {} free joints (limit {MAX_GRID_POINTS}); use a coarser grid or method \"search\"",
                    axis.len(),
                    layout.free.len(),
                    layout.free.len()
                ),
            ));
        }
    };
    let ctx = Ctx { model, strip, loads, scales: &scales, opts };
    let space = Space { layout: &layout, grid_values: &grid_values, target, ctx: &ctx };
    let evals = match method {
        GraspMethod::Search => search::search(&space, progress)?,
        _ => {
            let all: Vec<usize> = (0..points).collect();
            let sample = space.sample(&all);
            let t0 = Instant::now();
            let first = space.evaluate(&sample, progress)?;
            let per_point = t0.elapsed().as_secs_f64() / sample.len().max(1) as f64;
            space.refuse_beyond(points, per_point, "grid")?;
            let mut done: std::collections::HashMap<usize, PointEval> =
                first.into_iter().map(|e| (e.point, e)).collect();
            let rest: Vec<usize> = all.into_iter().filter(|k| !done.contains_key(k)).collect();
            for e in space.evaluate(&rest, progress)? {
                done.insert(e.point, e);
            }
            let mut v: Vec<PointEval> = done.into_values().collect();
            v.sort_by_key(|e| e.point);
            v
        }
    };
    if evals.iter().all(|e| !e.has_root) {
        let reach = evals.iter().map(|e| e.reach).fold(0.0, f64::max);
        return Err(HydrusError::Infeasible(format!(
            "no configuration reaches the box width: the spheres must be w + 2r = {target:.4} m apart, \
             the largest sphere distance on the grid is {reach:.4} m"
        )));
    }

    // Flatten into candidate rows (grid points in increasing order, roots in root order).
    let mut c = GraspCandidates { n_joints: nj, ..Default::default() };
    for e in evals {
        for (i, row) in e.rows.into_iter().enumerate() {
            let q = &e.q[i * nj..(i + 1) * nj];
            c.separation_error.push(if e.has_root {
                (separation(model, q) - target).abs()
            } else {
                f64::NAN
            });
            c.q.extend_from_slice(q);
            c.grid_point.push(e.point);
            c.score.push(row.score);
            c.terms.push(row.terms);
            c.thrust_variance.push(row.var);
            c.authority.push(row.authority);
            c.torque_sum.push(row.tsum);
            c.torque_variance.push(row.tvar);
            c.hover_thrust.extend_from_slice(&row.thrust);
            c.joint_torque.extend_from_slice(&row.torque);
            c.cog_offset.push(row.cog_offset);
            c.load_index.push(row.load);
            c.reason.push(row.reason);
        }
    }

    let best = (0..c.len())
        .filter(|&k| c.reason[k].is_none())
        .min_by(|&i, &j| c.score[i].total_cmp(&c.score[j]).then(i.cmp(&j)));
    let Some(best) = best else {
        let counts: Vec<String> = c
            .counts()
            .into_iter()
            .filter_map(|(r, k)| r.map(|r| (r, k)))
            .map(|(r, k)| format!("{k} {r}"))
            .collect();
        let message = format!(
            "no feasible grasp configuration for the box ({} kg, {} m wide) among {} candidates: {}",
            b.mass,
            b.width,
            c.len(),
            counts.join(", ")
        );
        return Ok(GraspOutcome::NoneFeasible { candidates: Box::new(c), message });
    };
    Ok(GraspOutcome::Found(Box::new(GraspResult {
        best,
        candidates: c,
        scales,
        strip,
        free_joints: layout.free.clone(),
        dependent_joints: layout.dependent_joints(),
        grid_values,
        target_separation: target,
        loads: loads.to_vec(),
        method,
    })))
}

/// The one candidate `q` under `loads` with the checks and score of [`optimize_grasp`] (a
/// one-row [`GraspCandidates`]; `grid_point` 0). `q` need not satisfy D = 0: its residual is
/// reported in `separation_error`.
///
/// Errors: [`HydrusError::InvalidParams`] for the inputs [`optimize_grasp`] refuses or a `q` of
/// the wrong length or not finite.
pub fn evaluate_grasp(
    model: &RobotModel,
    b: &BoxParams,
    q: &[f64],
    loads: &[GraspLoad],
    opts: &GraspOptions,
) -> Result<GraspCandidates> {
    validate(model, b, loads, opts)?;
    model.check_q(q)?;
    let ee = model.params().end_effector.as_ref().expect("validated");
    let strip = match opts.task {
        GraspTask::Pivot => box_strip(b, -ee.height)?,
        GraspTask::Lift => box_footprint(b, -ee.height)?,
    };
    let scales = reference_scales(model, opts.reference_q.as_deref())?;
    let ctx = Ctx { model, strip, loads, scales: &scales, opts };
    let row = ctx.evaluate(q, &mut Scratch::default())?;
    let target = b.width + 2.0 * ee.sphere_radius;
    Ok(GraspCandidates {
        n_joints: q.len(),
        q: q.to_vec(),
        grid_point: vec![0],
        separation_error: vec![(separation(model, q) - target).abs()],
        score: vec![row.score],
        terms: vec![row.terms],
        thrust_variance: vec![row.var],
        authority: vec![row.authority],
        torque_sum: vec![row.tsum],
        torque_variance: vec![row.tvar],
        hover_thrust: row.thrust.to_vec(),
        joint_torque: row.torque.to_vec(),
        cog_offset: vec![row.cog_offset],
        load_index: vec![row.load],
        reason: vec![row.reason],
    })
}

/// One grid point evaluated: its candidates (one per root of D = 0, or one `no contact
/// solution` row with NaN in the dependent joint).
#[derive(Debug, Clone)]
struct PointEval {
    /// Flat index on the free-joint grid.
    point: usize,
    /// Joint vectors, one per row, rad.
    q: SmallVec<[f64; 16]>,
    /// Whether D = 0 has a root here.
    has_root: bool,
    /// Largest sphere distance seen at this point, m.
    reach: f64,
    rows: SmallVec<[Row; 2]>,
}

impl PointEval {
    /// The best feasible score at this point (+∞ without a feasible row).
    fn best_score(&self) -> f64 {
        self.rows
            .iter()
            .filter(|r| r.reason.is_none())
            .map(|r| r.score)
            .fold(f64::INFINITY, f64::min)
    }
}

/// The grid and everything needed to evaluate its points.
struct Space<'a> {
    layout: &'a Layout,
    grid_values: &'a [Vec<f64>],
    target: f64,
    ctx: &'a Ctx<'a>,
}

impl Space<'_> {
    /// Free-parameter values of flat grid point `k` (row-major over `grid_values`).
    fn values_of(&self, k: usize, out: &mut SmallVec<[f64; 8]>) {
        out.clear();
        let mut rest = k;
        let mut tmp: SmallVec<[f64; 8]> = SmallVec::new();
        for v in self.grid_values.iter().rev() {
            tmp.push(v[rest % v.len()]);
            rest /= v.len();
        }
        out.extend(tmp.into_iter().rev());
    }

    /// Evaluates `points` in parallel (results in the same order), one progress unit each.
    fn evaluate(&self, points: &[usize], progress: &Progress) -> Result<Vec<PointEval>> {
        let nj = self.layout.nj;
        let n = nj + 1;
        progress.expect(points.len() as u64);
        points
            .par_iter()
            .map_init(Scratch::default, |s, &k| {
                progress.check()?;
                let mut vals = SmallVec::new();
                self.values_of(k, &mut vals);
                let model = self.ctx.model;
                let (qs, count, reach) = contact_solutions(model, self.layout, &vals, self.target);
                let e = if count == 0 {
                    let mut q: SmallVec<[f64; 16]> = SmallVec::from_elem(0.0, nj);
                    self.layout.fill(&vals, &mut q);
                    self.layout.set_dep(f64::NAN, &mut q);
                    let row = Row::empty(n, Some(GraspReason::NoContactSolution));
                    PointEval {
                        point: k,
                        q,
                        has_root: false,
                        reach,
                        rows: smallvec::smallvec![row],
                    }
                } else {
                    let rows = qs
                        .chunks(nj)
                        .map(|q| self.ctx.evaluate(q, s))
                        .collect::<Result<SmallVec<[Row; 2]>>>()?;
                    PointEval { point: k, q: qs, has_root: true, reach, rows }
                };
                progress.advance(1);
                Ok(e)
            })
            .collect()
    }

    /// Up to [`COST_SAMPLE`] points spread evenly over `points` (all of them if fewer).
    fn sample(&self, points: &[usize]) -> Vec<usize> {
        let m = points.len().min(COST_SAMPLE);
        let mut v: Vec<usize> = (0..m).map(|i| points[i * points.len() / m]).collect();
        v.dedup();
        v
    }

    /// Refuses a search of `points` grid points at `per_point` s each (wall time, all threads)
    /// when its estimate exceeds `max_seconds`.
    fn refuse_beyond(&self, points: usize, per_point: f64, what: &str) -> Result<()> {
        let estimate = points as f64 * per_point;
        let opts = self.ctx.opts;
        if estimate > opts.max_seconds {
            return Err(HydrusError::invalid(
                "resolution_deg",
                opts.resolution_deg,
                format!(
                    "the {what} search would take about {estimate:.0} s ({points} grid points at \
                     {:.3} ms each on {} threads, measured on a sample; {} load steps each), over \
                     max_seconds = {} s: use method \"search\", a coarser resolution_deg, \
                     load_case \"worst\" (fewer load steps) or a larger max_seconds",
                    per_point * 1e3,
                    rayon::current_num_threads(),
                    self.ctx.loads.len(),
                    opts.max_seconds
                ),
            ));
        }
        Ok(())
    }
}

/// Points timed before a search runs, to estimate its cost.
const COST_SAMPLE: usize = 24;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::RobotParams;
    use crate::planning::{PlanOptions, plan_pivot};

    #[test]
    fn worst_load_is_the_largest_grasp_force_first_of_equal_ones() {
        let load = |angle: f64, fx: f64, fz: f64| GraspLoad {
            angle,
            grasp_force: [fx, fz],
            squeeze_force: 1.0,
        };
        // |f_R| = 5, 6, 6, 2: the second load is the first of the two largest.
        let loads =
            [load(0.0, 3.0, 4.0), load(0.1, 0.0, -6.0), load(0.2, 6.0, 0.0), load(0.3, 2.0, 0.0)];
        assert_eq!(GraspLoad::worst_of(&loads).unwrap(), loads[1]);
        assert_eq!(GraspLoad::worst_of(&loads[2..]).unwrap(), loads[2]);
        let e = GraspLoad::worst_of(&[]).unwrap_err().to_string();
        assert!(e.contains("`plan`"), "{e}");
        // The plan's worst step is the worst of its steps, and no step has a larger |f_R|.
        let b = BoxParams::paper();
        let plan = plan_pivot(&b, &PlanOptions::new(&RobotParams::default(), &b).unwrap()).unwrap();
        let steps = GraspLoad::every_step(&plan);
        let worst = GraspLoad::worst(&plan).unwrap();
        assert_eq!(worst, GraspLoad::worst_of(&steps).unwrap());
        let norm = |l: &GraspLoad| l.grasp_force[0].hypot(l.grasp_force[1]);
        assert!(steps.iter().all(|l| norm(l) <= norm(&worst)));
        assert!(steps.iter().any(|l| norm(l) < norm(&worst)));
    }

    fn paper() -> (RobotModel, BoxParams, Vec<GraspLoad>) {
        let model = RobotModel::new(RobotParams::default()).unwrap();
        let b = BoxParams::paper();
        let plan = plan_pivot(&b, &PlanOptions::new(&RobotParams::default(), &b).unwrap()).unwrap();
        (model, b, vec![GraspLoad::worst(&plan).unwrap()])
    }

    #[test]
    fn best_symmetric_grasp_touches_both_faces_within_every_limit() {
        let (model, b, loads) = paper();
        let r = optimize_grasp(&model, &b, &loads, &GraspOptions::default()).unwrap();
        let q = r.q_best();
        assert_eq!(q.len(), 3);
        assert_eq!(q[0], q[2], "S = 0");
        let c = &r.candidates;
        assert!(c.separation_error[r.best] <= 1e-6);
        let target = b.width + 2.0 * 0.03;
        assert!((separation(&model, q) - target).abs() <= 1e-9);
        let p = model.params();
        let k = r.best;
        for f in &c.hover_thrust[k * 4..k * 4 + 4] {
            assert!(*f >= p.thrust_min + 1.0 && *f <= p.thrust_max - 1.0, "{f}");
        }
        for t in &c.joint_torque[k * 3..k * 3 + 3] {
            assert!(t.abs() <= p.joint_effort);
        }
        let at = model.at(q, Vector3::zeros(), Vector3::zeros()).unwrap();
        assert!(at.is_feasible(), "{:?}", at.infeasibility);
        // Every candidate with a root satisfies D = 0.
        for k in 0..c.len() {
            if c.reason[k] != Some(GraspReason::NoContactSolution) {
                assert!(c.separation_error[k] <= 1e-9, "{k}: {}", c.separation_error[k]);
            }
        }
    }

    #[test]
    fn asymmetric_search_contains_the_symmetric_family() {
        let (model, b, loads) = paper();
        let opts = GraspOptions { resolution_deg: 2.0, ..Default::default() };
        let sym = optimize_grasp(&model, &b, &loads, &opts).unwrap();
        let asym =
            optimize_grasp(&model, &b, &loads, &GraspOptions { symmetric: false, ..opts }).unwrap();
        assert!(asym.score_best() <= sym.score_best() + 1e-12);
        assert_eq!(asym.free_joints, vec![0, 2]);
        assert_eq!(asym.dependent_joints, vec![1]);
        // The symmetric best appears among the asymmetric candidates with the same score.
        let qs = sym.q_best();
        let found = (0..asym.candidates.len()).any(|k| {
            let q = asym.candidates.q_of(k);
            (0..3).all(|j| (q[j] - qs[j]).abs() < 1e-9)
                && (asym.candidates.score[k] - sym.score_best()).abs() < 1e-9
        });
        assert!(found);
    }

    #[test]
    fn heavy_box_and_wide_box_are_infeasible() {
        let (model, _, _) = paper();
        let heavy = BoxParams { mass: 4.0, ..BoxParams::paper() };
        let plan = plan_pivot(&heavy, &PlanOptions::new(&RobotParams::default(), &heavy).unwrap())
            .unwrap();
        let loads = vec![GraspLoad::worst(&plan).unwrap()];
        let e = optimize_grasp(&model, &heavy, &loads, &GraspOptions::default()).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, HydrusError::Infeasible(_)));
        assert!(msg.contains("thrust out of limits") || msg.contains("torque limit"), "{msg}");
        let wide = BoxParams { width: 3.0, ..BoxParams::paper() };
        let e = optimize_grasp(&model, &wide, &loads, &GraspOptions::default()).unwrap_err();
        assert!(e.to_string().contains("no configuration reaches the box width"), "{e}");
    }

    #[test]
    fn bad_options_name_the_field() {
        let (model, b, loads) = paper();
        for (opts, field) in [
            (GraspOptions { resolution_deg: 0.0, ..Default::default() }, "resolution_deg"),
            (GraspOptions { resolution_deg: f64::NAN, ..Default::default() }, "resolution_deg"),
            (
                GraspOptions {
                    weights: GraspWeights { torque_sum: f64::NAN, ..Default::default() },
                    ..Default::default()
                },
                "weights.torque_sum",
            ),
            (GraspOptions { thrust_margin: 10.0, ..Default::default() }, "thrust_margin"),
            (
                GraspOptions { resolution_deg: 0.01, symmetric: false, ..Default::default() },
                "resolution_deg",
            ),
        ] {
            let e = optimize_grasp(&model, &b, &loads, &opts).unwrap_err().to_string();
            assert!(e.contains(field), "{field}: {e}");
        }
        let e = optimize_grasp(&model, &b, &[], &GraspOptions::default()).unwrap_err().to_string();
        assert!(e.contains("plan"), "{e}");
    }
}
