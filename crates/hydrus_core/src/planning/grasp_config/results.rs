//! What the optimizer answers: every candidate with each term and the reason it fails, the
//! best one, and the reference scales of the score.

use std::fmt;

use super::geometry::BoxStrip;
use super::options::{GraspLoad, GraspMethod};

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

/// What [`super::grasp_outcome`] found.
#[derive(Debug, Clone, PartialEq)]
pub enum GraspOutcome {
    /// At least one feasible candidate: the result of [`super::optimize_grasp`].
    Found(Box<GraspResult>),
    /// None is feasible: every candidate with its reason, and the message of the error
    /// [`super::optimize_grasp`] returns (the count per reason).
    NoneFeasible {
        /// Every candidate evaluated.
        candidates: Box<GraspCandidates>,
        /// The infeasibility message.
        message: String,
    },
}
