//! What the robot can lift and what it can pivot: the statics of both tasks, their largest box
//! mass by bisection and the constraint that binds there (docs/physics.md §12).
//!
//! **Lift.** The robot holds the whole box clear of the ground in static hover. Two point
//! contacts on a line carry no moment about that line, so a lifted box balances only when the
//! line passes through (or above) its centre of mass: the lift grasp is the box's CoM, the
//! sphere midpoint at (L/2, H/2) (the pivot mission's placement with `grasp_from_end = L/2`,
//! [`lift_box`]). The box then needs `f_R = (0, m g)` from the two spheres, half each, and a
//! squeeze `N = s · m g / (2 μ_ee)` per sphere (s the squeeze safety, the pivot mission's 3) so
//! the friction cones hold with the same margin as in the pivot. The robot's links must keep
//! clear of the box's footprint ([`GraspTask::Lift`]). The grasp optimizer chooses the
//! configuration for this one load; it is feasible when every rotor thrust lies within
//! `[thrust_min + margin, thrust_max − margin]` (the optimizer's 1 N), every joint torque within
//! the effort limit, the friction cones hold and the allocation Q is well conditioned
//! (σ_min/σ_max ≥ [`CapabilityOptions::min_singular_ratio`]).
//!
//! **Pivot.** The force plan (7)–(11) over 0–90° with the mission's squeeze safety, and a grasp
//! configuration feasible at every plan step ([`GraspLoad::every_step`], the mission's rule).
//!
//! **Limits.** The largest feasible mass is bracketed by doubling from 1 kg (or halving towards
//! the smallest box mass, 0.01 kg) and bisected until the bracket is narrower than
//! `mass_tolerance` (10 g); feasibility is taken to fall with mass (every load scales with m).
//! The **binding reason** is what fails first at the infeasible end of the bracket: the limit's
//! configuration evaluated under the heavier load gives it ([`Binding`]); when the search at the
//! heavier mass has other candidates, the most frequent load-dependent reason among them is
//! used if the limit's configuration is still feasible there.

use std::fmt;

use nalgebra::{DMatrix, Vector2, Vector3};

use crate::error::{HydrusError, Result, check_positive};
use crate::model::RobotModel;
use crate::params::{BoxParams, Params};
use crate::planning::force_plan::{PlanOptions, plan_pivot};
use crate::planning::grasp_config::{
    GraspCandidates, GraspLoad, GraspOptions, GraspOutcome, GraspReason, GraspResult, GraspTask,
    evaluate_grasp, grasp_outcome,
};
use crate::progress::Progress;

/// The constraint that limits the box mass.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Binding {
    /// A rotor thrust leaves `[thrust_min + margin, thrust_max − margin]`.
    RotorThrust,
    /// A joint torque exceeds the servo effort limit.
    JointTorque,
    /// An end-effector friction cone (the squeeze cannot hold the tangential force).
    GraspFriction,
    /// The ground friction cone of the pivot: no force plan exists (independent of the mass).
    GroundFriction,
    /// The allocation is singular or badly conditioned.
    Allocation,
    /// No configuration reaches or clears the box (width, collisions), at any mass.
    Geometry,
    /// Feasible up to the largest mass searched ([`CapabilityOptions::mass_max`]).
    None,
}

impl Binding {
    /// `rotor thrust`, `joint torque`, `grasp friction`, `ground friction`, `allocation`,
    /// `geometry` or `none`.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::RotorThrust => "rotor thrust",
            Self::JointTorque => "joint torque",
            Self::GraspFriction => "grasp friction",
            Self::GroundFriction => "ground friction",
            Self::Allocation => "allocation",
            Self::Geometry => "geometry",
            Self::None => "none",
        }
    }

    fn of(r: GraspReason) -> Self {
        match r {
            GraspReason::ThrustOutOfLimits => Self::RotorThrust,
            GraspReason::TorqueLimit => Self::JointTorque,
            GraspReason::SingularAllocation => Self::Allocation,
            _ => Self::Geometry,
        }
    }
}

impl fmt::Display for Binding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.kind())
    }
}

/// Options of the lift and pivot analyses.
#[derive(Debug, Clone, PartialEq)]
pub struct CapabilityOptions {
    /// Squeeze safety s over the friction minimum (≥ 1; default 3, the pivot mission's).
    pub squeeze_safety: f64,
    /// The grasp optimizer's options (thrust margin 1 N, method, resolution); `task` is set per
    /// analysis.
    pub grasp: GraspOptions,
    /// Smallest σ_min/σ_max of the allocation Q accepted for a lift (default 1e-3).
    pub min_singular_ratio: f64,
    /// Width of the final mass bracket, kg (> 0; default 0.01).
    pub mass_tolerance: f64,
    /// Largest mass searched, kg (default 50, the box's range).
    pub mass_max: f64,
}

impl Default for CapabilityOptions {
    fn default() -> Self {
        Self {
            squeeze_safety: 3.0,
            grasp: GraspOptions::default(),
            min_singular_ratio: 1e-3,
            mass_tolerance: 0.01,
            mass_max: 50.0,
        }
    }
}

impl CapabilityOptions {
    fn validate(&self) -> Result<()> {
        if !(self.squeeze_safety >= 1.0 && self.squeeze_safety.is_finite()) {
            return Err(HydrusError::invalid(
                "squeeze_safety",
                self.squeeze_safety,
                "must be finite and >= 1",
            ));
        }
        check_positive("min_singular_ratio", self.min_singular_ratio)?;
        check_positive("mass_tolerance", self.mass_tolerance)?;
        check_positive("mass_max", self.mass_max)?;
        if self.mass_max < MASS_MIN || self.mass_max > 50.0 {
            return Err(HydrusError::invalid(
                "mass_max",
                self.mass_max,
                format!("must lie in [{MASS_MIN}, 50] kg (the box's mass range)"),
            ));
        }
        Ok(())
    }
}

/// Smallest box mass searched, kg (the box's range).
pub const MASS_MIN: f64 = 0.01;

/// The box as the lift grasps it: at its centre of mass (`grasp_from_end = L/2`).
pub fn lift_box(b: &BoxParams) -> BoxParams {
    BoxParams { grasp_from_end: b.length / 2.0, ..b.clone() }
}

/// The lift's load: `f_R = (0, m g)` and the squeeze `s m g / (2 μ_ee)` per sphere.
pub fn lift_load(model: &RobotModel, b: &BoxParams, squeeze_safety: f64) -> Result<GraspLoad> {
    let p = model.params();
    let ee = p.end_effector.as_ref().ok_or_else(|| {
        HydrusError::invalid("robot.end_effector", "None", "grasping needs end effectors")
    })?;
    let w = b.mass * p.gravity;
    Ok(GraspLoad {
        angle: 0.0,
        grasp_force: [0.0, w],
        squeeze_force: squeeze_safety * w / (2.0 * ee.friction),
    })
}

/// The statics of one lift (one candidate configuration under the lift load).
#[derive(Debug, Clone, PartialEq)]
pub struct LiftStatics {
    /// Box mass, kg.
    pub mass: f64,
    /// Joint vector, rad.
    pub q: Vec<f64>,
    /// Hover thrust carrying robot and box, N (n).
    pub hover_thrust: Vec<f64>,
    /// Joint torques (5) under the grasp forces, N·m (n − 1).
    pub joint_torque: Vec<f64>,
    /// Force of the box on the head and tail spheres, root frame, N.
    pub ee_force: [[f64; 3]; 2],
    /// Head and tail sphere centres, root frame, m.
    pub ee_position: [[f64; 3]; 2],
    /// Robot CoG, root frame, m.
    pub cog: [f64; 3],
    /// Squeeze per sphere, N.
    pub squeeze: f64,
    /// Largest |tangential| / (μ_ee · normal) over both spheres (≤ 1: the cones hold).
    pub friction_use: f64,
    /// σ_min / σ_max of the allocation Q.
    pub singular_ratio: f64,
    /// `None` when the lift is feasible, else the first constraint violated.
    pub violation: Option<Binding>,
    /// The grasp optimizer's reason for the candidate (`None`: feasible).
    pub grasp_reason: Option<GraspReason>,
}

/// One analysed mass: feasible or the reason, and the chosen configuration when feasible.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// Box mass, kg.
    pub mass: f64,
    /// `None` when feasible.
    pub violation: Option<Binding>,
    /// The configuration chosen by the grasp optimizer (feasible masses), rad.
    pub q: Option<Vec<f64>>,
    /// Candidates per load-dependent reason when none is feasible (reason, count).
    pub counts: Vec<(GraspReason, usize)>,
    /// Why, in words (the optimizer's or the planner's message; empty when feasible).
    pub message: String,
}

/// The largest feasible mass and what binds beyond it.
#[derive(Debug, Clone, PartialEq)]
pub struct Limit {
    /// Largest feasible mass found, kg (0 when even [`MASS_MIN`] is infeasible).
    pub mass: f64,
    /// The smallest infeasible mass found (`mass + ≤ mass_tolerance`; +∞ with
    /// [`Binding::None`]), kg.
    pub next_mass: f64,
    /// The binding constraint.
    pub binding: Binding,
    /// The configuration at the limit (rad; `None` when no mass is feasible).
    pub q: Option<Vec<f64>>,
    /// Every mass checked, in order.
    pub checks: Vec<Check>,
}

fn lift_options(opts: &CapabilityOptions) -> GraspOptions {
    GraspOptions { task: GraspTask::Lift, ..opts.grasp.clone() }
}

fn pivot_options(opts: &CapabilityOptions) -> GraspOptions {
    GraspOptions { task: GraspTask::Pivot, ..opts.grasp.clone() }
}

/// σ_min / σ_max of the allocation at `q` (0 for a rank-deficient one).
fn singular_ratio(model: &RobotModel, q: &[f64]) -> Result<f64> {
    let c = model.at(q, Vector3::zeros(), Vector3::zeros())?;
    let m = DMatrix::from_fn(4, c.allocation.len(), |r, k| c.allocation[k][r]);
    let sv = m.singular_values();
    let max = sv.max();
    Ok(if max > 0.0 { sv.min() / max } else { 0.0 })
}

/// The lift statics of configuration `q` for box `b` at its mass (grasped at its CoM).
///
/// Errors: [`HydrusError::InvalidParams`] for bad inputs (no end effectors, a bad `q`).
pub fn lift_statics(
    model: &RobotModel,
    b: &BoxParams,
    q: &[f64],
    opts: &CapabilityOptions,
) -> Result<LiftStatics> {
    opts.validate()?;
    let lb = lift_box(b);
    let load = lift_load(model, &lb, opts.squeeze_safety)?;
    let row: GraspCandidates = evaluate_grasp(model, &lb, q, &[load], &lift_options(opts))?;
    let p = model.params();
    let ee = p.end_effector.as_ref().expect("checked by lift_load");
    let c = model.at(q, Vector3::zeros(), Vector3::zeros())?;
    let pos = c.ee_positions.expect("the robot has end effectors");
    // The grasp frame of the optimizer: u along the sphere line (tail → head), e away from
    // the box towards the CoG side (the box's x axis).
    let (h, t) = (pos[0].xy(), pos[1].xy());
    let m = (h + t) / 2.0;
    let u = (h - t).normalize();
    let mut e = Vector2::new(-u.y, u.x);
    if (c.cog.xy() - m).dot(&e) < 0.0 {
        e = -e;
    }
    let [fx, fz] = load.grasp_force;
    let base = Vector3::new(e.x, e.y, 0.0) * (-fx / 2.0) + Vector3::new(0.0, 0.0, -fz / 2.0);
    let u3 = Vector3::new(u.x, u.y, 0.0);
    let forces = [base + u3 * load.squeeze_force, base - u3 * load.squeeze_force];
    let friction_use = forces
        .iter()
        .zip([u3, -u3])
        .map(|(f, out)| {
            let normal = f.dot(&out);
            let tangential = (f - out * normal).norm();
            if normal > 0.0 { tangential / (ee.friction * normal) } else { f64::INFINITY }
        })
        .fold(0.0, f64::max);
    let ratio = singular_ratio(model, q)?;
    let grasp_reason = row.reason[0];
    let violation = match grasp_reason {
        Some(r) => Some(Binding::of(r)),
        None if friction_use > 1.0 => Some(Binding::GraspFriction),
        None if ratio < opts.min_singular_ratio => Some(Binding::Allocation),
        None => None,
    };
    Ok(LiftStatics {
        mass: b.mass,
        q: q.to_vec(),
        hover_thrust: row.hover_thrust,
        joint_torque: row.joint_torque,
        ee_force: forces.map(|f| [f.x, f.y, f.z]),
        ee_position: pos.map(|v| [v.x, v.y, v.z]),
        cog: [c.cog.x, c.cog.y, c.cog.z],
        squeeze: load.squeeze_force,
        friction_use,
        singular_ratio: ratio,
        violation,
        grasp_reason,
    })
}

fn counts_of(c: &GraspCandidates) -> Vec<(GraspReason, usize)> {
    c.counts().into_iter().filter_map(|(r, k)| r.map(|r| (r, k))).collect()
}

/// The most frequent load-dependent reason among `counts` (geometry when none is).
fn dominant(counts: &[(GraspReason, usize)]) -> Binding {
    counts
        .iter()
        .filter(|(r, _)| Binding::of(*r) != Binding::Geometry)
        .max_by_key(|(_, k)| *k)
        .map_or(Binding::Geometry, |(r, _)| Binding::of(*r))
}

/// Whether the robot can lift box `b` at its mass: the optimizer's configuration for the lift
/// load and its statics checks (see the module docs).
pub fn lift_check(
    model: &RobotModel,
    b: &BoxParams,
    opts: &CapabilityOptions,
    progress: &Progress,
) -> Result<Check> {
    opts.validate()?;
    let lb = lift_box(b);
    let load = lift_load(model, &lb, opts.squeeze_safety)?;
    let outcome = grasp_outcome(model, &lb, &[load], &lift_options(opts), progress);
    check_of(b.mass, outcome, |r| {
        let q = r.q_best().to_vec();
        let s = lift_statics(model, b, &q, opts)?;
        Ok(Check {
            mass: b.mass,
            violation: s.violation,
            q: Some(q),
            counts: Vec::new(),
            message: s.violation.map_or(String::new(), |v| format!("{v} at the best grasp")),
        })
    })
}

/// The [`Check`] of a grasp search at mass `mass`: `found` judges a configuration that was
/// found; no feasible candidate binds at the most common reason, no configuration reaching the
/// box binds at the geometry.
fn check_of(
    mass: f64,
    outcome: Result<GraspOutcome>,
    found: impl FnOnce(&GraspResult) -> Result<Check>,
) -> Result<Check> {
    match outcome {
        Ok(GraspOutcome::Found(r)) => found(&r),
        Ok(GraspOutcome::NoneFeasible { candidates, message }) => {
            let counts = counts_of(&candidates);
            Ok(Check { mass, violation: Some(dominant(&counts)), q: None, counts, message })
        }
        Err(HydrusError::Infeasible(message)) => Ok(Check {
            mass,
            violation: Some(Binding::Geometry),
            q: None,
            counts: Vec::new(),
            message,
        }),
        Err(e) => Err(e),
    }
}

/// The pivot plan options of the analysis (the mission's squeeze safety).
fn plan_options(
    model: &RobotModel,
    b: &BoxParams,
    opts: &CapabilityOptions,
) -> Result<PlanOptions> {
    let mut po = PlanOptions::new(model.params(), b)?;
    po.squeeze_safety = opts.squeeze_safety;
    Ok(po)
}

/// The pivot's loads at the box's mass (every plan step), or `Err` with the planner's message.
pub fn pivot_loads(
    model: &RobotModel,
    b: &BoxParams,
    opts: &CapabilityOptions,
) -> Result<std::result::Result<Vec<GraspLoad>, String>> {
    match plan_pivot(b, &plan_options(model, b, opts)?) {
        Ok(plan) => Ok(Ok(GraspLoad::every_step(&plan))),
        Err(HydrusError::Infeasible(m)) => Ok(Err(m)),
        Err(e) => Err(e),
    }
}

/// Whether the robot can pivot box `b` at its mass: a force plan and a grasp configuration
/// feasible at every step.
pub fn pivot_check(
    model: &RobotModel,
    b: &BoxParams,
    opts: &CapabilityOptions,
    progress: &Progress,
) -> Result<Check> {
    opts.validate()?;
    let loads = match pivot_loads(model, b, opts)? {
        Ok(l) => l,
        Err(message) => {
            return Ok(Check {
                mass: b.mass,
                violation: Some(Binding::GroundFriction),
                q: None,
                counts: Vec::new(),
                message,
            });
        }
    };
    let outcome = grasp_outcome(model, b, &loads, &pivot_options(opts), progress);
    check_of(b.mass, outcome, |r| {
        Ok(Check {
            mass: b.mass,
            violation: None,
            q: Some(r.q_best().to_vec()),
            counts: Vec::new(),
            message: String::new(),
        })
    })
}

/// Which task a limit is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Task {
    /// Lifting the box clear of the ground.
    Lift,
    /// Pivoting it upright about its edge.
    Pivot,
}

/// The constraint the limit configuration `q` violates at mass `m` (`None`: still feasible).
fn violation_at(
    model: &RobotModel,
    b: &BoxParams,
    q: &[f64],
    task: Task,
    opts: &CapabilityOptions,
) -> Result<Option<Binding>> {
    let heavy = b.clone();
    match task {
        Task::Lift => Ok(lift_statics(model, &heavy, q, opts)?.violation),
        Task::Pivot => match pivot_loads(model, &heavy, opts)? {
            Err(_) => Ok(Some(Binding::GroundFriction)),
            Ok(loads) => {
                let r = evaluate_grasp(model, &heavy, q, &loads, &pivot_options(opts))?;
                Ok(r.reason[0].map(Binding::of))
            }
        },
    }
}

/// The largest mass of box `b` (its shape and μ; the mass ignored) the robot can lift or
/// pivot, to `mass_tolerance`, and the binding constraint (see the module docs). `progress`
/// counts the masses checked.
pub fn mass_limit(
    model: &RobotModel,
    b: &BoxParams,
    task: Task,
    opts: &CapabilityOptions,
    progress: &Progress,
) -> Result<Limit> {
    opts.validate()?;
    b.validate()?;
    let quiet = Progress::new();
    let mut checks: Vec<Check> = Vec::new();
    let mut check = |m: f64| -> Result<Check> {
        progress.check()?;
        let bm = BoxParams { mass: m, ..b.clone() };
        let c = match task {
            Task::Lift => lift_check(model, &bm, opts, &quiet)?,
            Task::Pivot => pivot_check(model, &bm, opts, &quiet)?,
        };
        progress.advance(1);
        checks.push(c.clone());
        Ok(c)
    };
    let steps = ((opts.mass_max / opts.mass_tolerance).log2().ceil() as u64).max(1) + 6;
    progress.expect(steps);
    // Bracket [lo feasible, hi infeasible].
    let mut lo: Option<Check>;
    let hi: Option<Check>;
    let first = check(1.0_f64.min(opts.mass_max))?;
    if first.violation.is_none() {
        lo = Some(first);
        let mut m = 1.0_f64.min(opts.mass_max);
        loop {
            if m >= opts.mass_max {
                let l = lo.expect("feasible");
                return Ok(Limit {
                    mass: l.mass,
                    next_mass: f64::INFINITY,
                    binding: Binding::None,
                    q: l.q,
                    checks,
                });
            }
            m = (2.0 * m).min(opts.mass_max);
            let c = check(m)?;
            if c.violation.is_none() {
                lo = Some(c);
            } else {
                hi = Some(c);
                break;
            }
        }
    } else {
        hi = Some(first);
        let c = check(MASS_MIN)?;
        if let Some(binding) = c.violation {
            return Ok(Limit { mass: 0.0, next_mass: MASS_MIN, binding, q: None, checks });
        }
        lo = Some(c);
    }
    let (mut lo, mut hi) = (lo.expect("bracketed"), hi.expect("bracketed"));
    while hi.mass - lo.mass > opts.mass_tolerance {
        let c = check(0.5 * (lo.mass + hi.mass))?;
        if c.violation.is_none() {
            lo = c;
        } else {
            hi = c;
        }
    }
    let q = lo.q.clone().expect("a feasible check has its configuration");
    let heavy = BoxParams { mass: hi.mass, ..b.clone() };
    let binding = match violation_at(model, &heavy, &q, task, opts)? {
        Some(v) => v,
        None => hi.violation.expect("infeasible"),
    };
    Ok(Limit { mass: lo.mass, next_mass: hi.mass, binding, q: Some(q), checks })
}

/// Lift and pivot limits of one box shape.
#[derive(Debug, Clone, PartialEq)]
pub struct Capability {
    /// The box (its mass is not used).
    pub box_params: BoxParams,
    /// The lift limit.
    pub lift: Limit,
    /// The pivot limit.
    pub pivot: Limit,
}

impl Capability {
    /// Pivot limit over lift limit (+∞ when the lift limit is 0 and the pivot's is not; NaN
    /// when both are 0).
    pub fn ratio(&self) -> f64 {
        if self.lift.mass > 0.0 {
            self.pivot.mass / self.lift.mass
        } else if self.pivot.mass > 0.0 {
            f64::INFINITY
        } else {
            f64::NAN
        }
    }
}

/// Both limits of box shape `b` (see [`mass_limit`]).
pub fn capability(
    model: &RobotModel,
    b: &BoxParams,
    opts: &CapabilityOptions,
    progress: &Progress,
) -> Result<Capability> {
    let lift = mass_limit(model, b, Task::Lift, opts, progress)?;
    let pivot = mass_limit(model, b, Task::Pivot, opts, progress)?;
    Ok(Capability { box_params: b.clone(), lift, pivot })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::RobotParams;

    #[test]
    fn lift_load_scales_with_the_mass() {
        let model = RobotModel::new(RobotParams::default()).unwrap();
        let b = BoxParams::paper();
        let l = lift_load(&model, &b, 3.0).unwrap();
        let w = b.mass * model.params().gravity;
        assert_eq!(l.grasp_force, [0.0, w]);
        assert!((l.squeeze_force - 3.0 * w / 2.0).abs() < 1e-12);
        assert_eq!(lift_box(&b).grasp_from_end, b.length / 2.0);
    }

    #[test]
    fn bad_options_name_the_field() {
        let model = RobotModel::new(RobotParams::default()).unwrap();
        let b = BoxParams::paper();
        for (o, f) in [
            (CapabilityOptions { squeeze_safety: 0.5, ..Default::default() }, "squeeze_safety"),
            (CapabilityOptions { mass_tolerance: 0.0, ..Default::default() }, "mass_tolerance"),
            (CapabilityOptions { mass_max: 80.0, ..Default::default() }, "mass_max"),
        ] {
            let e = mass_limit(&model, &b, Task::Lift, &o, &Progress::new()).unwrap_err();
            assert!(e.to_string().contains(f), "{e}");
        }
    }
}
