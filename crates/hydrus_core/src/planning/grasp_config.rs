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
mod layout;
mod options;
mod placement;
mod results;
mod scoring;
pub mod search;
mod space;

pub use geometry::{
    BoxStrip, box_footprint, box_strip, dependent_arms, point_segment_distance, roots_bisect,
    separation, solve_single_joint, sphere_centres,
};
pub use options::{
    AuthorityCombine, GraspLoad, GraspMethod, GraspOptions, GraspTask, GraspWeights,
    MAX_GRID_POINTS,
};
pub use placement::{BodySide, grasp_placement, grasp_pose_at, grasp_yaw};
pub use results::{GraspCandidates, GraspOutcome, GraspReason, GraspResult, ReferenceScales};
pub use scoring::reference_scales;
pub(crate) use scoring::{grasp_frame, sphere_wrench};

use layout::{Layout, grid_axis};
use scoring::{Ctx, Scratch};
use space::{PointEval, Space};

use crate::error::{HydrusError, Result, check_finite, check_non_negative, check_positive};
use crate::model::RobotModel;
use crate::params::{BoxParams, Params, RobotParams};
use crate::planning::PivotPlan;
use crate::progress::Progress;

/// What every evaluation of a box shares: the region the robot must keep clear of (by the
/// task), the score's reference scales and the required sphere-centre distance w + 2r, m.
struct Problem {
    strip: Option<BoxStrip>,
    scales: ReferenceScales,
    target: f64,
}

impl Problem {
    /// The inputs checked, then the problem of box `b` for `model` under `opts`.
    fn new(
        model: &RobotModel,
        b: &BoxParams,
        loads: &[GraspLoad],
        opts: &GraspOptions,
    ) -> Result<Self> {
        validate(model, b, loads, opts)?;
        let ee = model.params().end_effector.as_ref().expect("validated");
        let strip = match opts.task {
            GraspTask::Pivot => box_strip(b, -ee.height)?,
            GraspTask::Lift => box_footprint(b, -ee.height)?,
        };
        let scales = reference_scales(model, opts.reference_q.as_deref())?;
        Ok(Self { strip, scales, target: b.width + 2.0 * ee.sphere_radius })
    }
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

/// The mission's grasp for box `b` and its force plan: the best configuration (default
/// options) feasible at every step of `plan` ([`GraspLoad::every_step`]), joint angles, rad.
/// The plan may be of the box the robot believes; the grasp is on `b`, the box it grasps.
///
/// Errors: as [`optimize_grasp`].
pub fn mission_grasp(robot: &RobotParams, b: &BoxParams, plan: &PivotPlan) -> Result<Vec<f64>> {
    let model = RobotModel::new(robot.clone())?;
    let loads = GraspLoad::every_step(plan);
    Ok(optimize_grasp(&model, b, &loads, &GraspOptions::default())?.q_best().to_vec())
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

/// [`optimize_grasp_with`], but a search without a feasible candidate returns its candidates
/// (to see which constraint binds) instead of an error.
pub fn grasp_outcome(
    model: &RobotModel,
    b: &BoxParams,
    loads: &[GraspLoad],
    opts: &GraspOptions,
    progress: &Progress,
) -> Result<GraspOutcome> {
    let Problem { strip, scales, target } = Problem::new(model, b, loads, opts)?;
    let p = model.params();
    let n = model.n_links();
    let nj = n - 1;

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
        _ => space.evaluate_grid(points, progress)?,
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
            let residual =
                if e.has_root { (separation(model, q) - target).abs() } else { f64::NAN };
            c.push_row(q, e.point, residual, row);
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
    let Problem { strip, scales, target } = Problem::new(model, b, loads, opts)?;
    model.check_q(q)?;
    let ctx = Ctx { model, strip, loads, scales: &scales, opts };
    let row = ctx.evaluate(q, &mut Scratch::default())?;
    let mut c = GraspCandidates { n_joints: q.len(), ..Default::default() };
    c.push_row(q, 0, (separation(model, q) - target).abs(), row);
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::RobotParams;
    use crate::planning::{PlanOptions, plan_pivot};
    use nalgebra::Vector3;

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
