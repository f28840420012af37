//! Tumbling a box end over end (docs/physics.md §16): the force plan over the whole turn
//! 0 → 180° with its two pivot edges, the release angle with the predicted drop, and the
//! sequence of tumbles that moves a box a distance along its axis.
//!
//! Box coordinates as the pivot's (§9.1): the near bottom edge e₀ at the origin, the box along
//! +x, its thickness along +z, the grasp point `(L − d, H/2)`. Up (θ ∈ [0, 90°]) the box turns
//! about e₀; at 90° it stands on its near end face, whose other edge e₁ is the box point
//! `(0, H)`, at world `(−H, 0)` from e₀. Over (θ ∈ [90°, 180°]) it turns about e₁ and comes to
//! rest on its former top face, displaced by `L + H` towards −x. The world x–z positions of the
//! plan are relative to where e₀ starts.
//!
//! The gravity moment about the active edge, `(p_g − e)_x m g`, says what the grasp does: up,
//! it lifts while the CoG is beyond e₀ on the far side (θ < atan(L/H)) and holds the box back
//! past it; over, it pushes until the CoG is above e₁ (θ = π − atan(L/H)) and holds back past
//! it. Each regime's force comes from the k-contact QP (§9.3) with the robot's thrust disc and a
//! tilt cone (`|F_x| ≤ tan α F_z`, `F = f_R + m_r g ẑ`), so a box the robot cannot push over e₁
//! is refused before anything flies, naming the phase and the limit.
//!
//! The robot stays level with its body beyond the grasped end, so after the switch its body is
//! over the box: it lowers the box until its parts (beams, guards, feet) or its feet over the
//! ground would come closer than `release_margin`, and opens the grasp there. The box falls the
//! rest about e₁; its angular speed at touch-down is the free-fall closed form
//! `ω = √(2 m g Δz_g / I_e)`, `I_e = m (L² + H²) / 3`.

mod params;
mod sequence;

use nalgebra::Vector3;

pub use params::TumbleParams;
pub use sequence::{TumbleGoal, TumbleSequence, TumbleStep, plan_sequence};

use super::PlanOptions;
use super::grasp_config::{grasp_frame, grasp_placement, sphere_wrench};
use super::multi_plan::{
    ForceLimit, GraspContact, MultiPlanOptions, PivotContact, plan_span, rot,
    validate as validate_span,
};
use crate::error::{HydrusError, Result};
use crate::model::RobotModel;
use crate::params::{BoxParams, Params};

/// Radius the robot's link beams are taken with in the clearance, m (the approach's default
/// `beam_radius`).
const BEAM_RADIUS: f64 = 0.02;

/// Radius of a rotor guard's rim and of a foot, m (the guard's half-thickness, the foot sphere).
const SMALL_RADIUS: f64 = 0.01;

/// Spacing of the sample points along a beam, m.
const BEAM_SPACING: f64 = 0.02;

/// Sample points per ring of a rotor guard (three rings: centre, half radius, rim).
const GUARD_POINTS: usize = 24;

/// A sample of a robot part for the clearance: its point (m, relative to the grasp point) and
/// radius (m).
type PartSample = (Vector3<f64>, f64);

/// What the grasp does at a step: the sign of the gravity moment about the active edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Regime {
    /// Up, the CoG on the far side of e₀: the grasp lifts.
    Lift = 0,
    /// Past the CoG-over-edge angle of either edge: gravity turns the box on and the grasp
    /// holds it back.
    HoldBack = 1,
    /// Over, the CoG on the near side of e₁: the grasp pushes the box over.
    Push = 2,
}

impl Regime {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        ["lift", "hold_back", "push"][self as usize]
    }
}

/// A released box's fall about e₁ from the release angle to the ground (closed form).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DropPrediction {
    /// Angle the box falls through, rad (π − release angle; 0 when it lands grasped).
    pub fall_angle: f64,
    /// How far its CoG falls, m.
    pub com_drop: f64,
    /// Angular speed at touch-down, rad/s.
    pub angular_speed: f64,
    /// Speed of the far edge at touch-down, m/s.
    pub end_speed: f64,
}

/// The tumble's force plan, one entry per step of θ, and what follows from it.
#[derive(Debug, Clone, PartialEq)]
pub struct TumblePlan {
    /// Box angle θ, rad, ascending from 0 through 90° to the release angle; 90° twice, once on
    /// each edge (the box standing on its end face takes either force).
    pub angle: Vec<f64>,
    /// Active pivot edge per step: 0 (e₀, θ ≤ 90°) or 1 (e₁).
    pub edge: Vec<u8>,
    /// Grasp force on the box (x, z), N.
    pub grasp_force: Vec<[f64; 2]>,
    /// Ground force on the box at the active edge (x, z), N.
    pub ground_force: Vec<[f64; 2]>,
    /// Friction residual ε at the active edge, N.
    pub friction_residual: Vec<f64>,
    /// Grasp point, world x–z relative to e₀'s start, m.
    pub grasp_point: Vec<[f64; 2]>,
    /// Box CoM, world x–z relative to e₀'s start, m.
    pub box_com: Vec<[f64; 2]>,
    /// Squeeze per end effector, N (the plan's, at least `min_squeeze`).
    pub squeeze_force: Vec<f64>,
    /// Tilt from vertical of the robot's thrust the step asks for, rad.
    pub tilt: Vec<f64>,
    /// Fraction of the thrust disc the step uses.
    pub utilisation: Vec<f64>,
    /// Gravity moment about the active edge, `(p_g − e)_x m g`, N·m (its sign is the regime's).
    pub edge_moment: Vec<f64>,
    /// What the grasp does per step.
    pub regime: Vec<Regime>,
    /// θ at which the CoG is above e₀, `atan(L / H)`, rad.
    pub tip_angle: f64,
    /// θ at which the CoG is above e₁, `π − atan(L / H)`, rad.
    pub top_angle: f64,
    /// Where the grasp opens, rad (π when the robot lands with the box).
    pub release_angle: f64,
    /// Whether the robot can follow the box to the ground with the grasp closed.
    pub lands_grasped: bool,
    /// What sets the release angle.
    pub release_limit: String,
    /// (θ rad, clearance m) over the lowering: the robot's parts to the box and its feet to the
    /// ground, whichever is closer.
    pub clearance: Vec<[f64; 2]>,
    /// The fall after the release.
    pub drop: DropPrediction,
    /// How far one tumble moves the box along its axis, `L + H`, m (towards −x).
    pub displacement: f64,
    /// The settings planned with; the mission reads its switch, its rate past it and its seat
    /// on the end face from them (`switch_time`, `over_rate_deg`, the `seat_*` fields).
    pub settings: TumbleParams,
}

/// World x–z of the active edge relative to e₀'s start, m: e₀ `(0, 0)`, e₁ `(−H, 0)`.
pub fn edge_world(b: &BoxParams, edge: u8) -> [f64; 2] {
    if edge == 0 { [0.0, 0.0] } else { [-b.height, 0.0] }
}

/// Box coordinates of pivot edge `edge`, m: e₀ `(0, 0)`, e₁ `(0, H)`.
pub fn edge_box(b: &BoxParams, edge: u8) -> [f64; 2] {
    if edge == 0 { [0.0, 0.0] } else { [0.0, b.height] }
}

/// The edge the box turns about at θ: e₀ up to 90°, e₁ past it.
pub fn active_edge(theta: f64) -> u8 {
    u8::from(theta > std::f64::consts::FRAC_PI_2)
}

/// The grasp point in box coordinates, m: `grasp_from_end` from the far end, mid-thickness.
fn grasp_box_point(b: &BoxParams) -> [f64; 2] {
    [b.length - b.grasp_from_end, b.height / 2.0]
}

/// World x–z (relative to e₀'s start) of the box point `point` (box coordinates, m) at θ (rad).
pub fn box_point_world(b: &BoxParams, point: [f64; 2], theta: f64) -> [f64; 2] {
    let e = active_edge(theta);
    let (eb, ew) = (edge_box(b, e), edge_world(b, e));
    let r = rot([point[0] - eb[0], point[1] - eb[1]], theta);
    [ew[0] + r[0], ew[1] + r[1]]
}

/// The two CoG-over-edge angles (rad): above e₀ at `atan(L / H)` = 90° − atan(H/L), above e₁
/// at `π − atan(L / H)` = 90° + atan(H/L).
pub fn tip_angles(b: &BoxParams) -> (f64, f64) {
    let a = b.length.atan2(b.height);
    (a, std::f64::consts::PI - a)
}

/// The box's fall about e₁ from `theta` (rad, in [90°, 180°]) to the ground, released at rest
/// (energy: `½ I_e ω² = m g Δz_g`, `I_e = m (L² + H²) / 3` of a uniform box about an edge).
pub fn free_fall(b: &BoxParams, gravity: f64, theta: f64) -> DropPrediction {
    let com = [b.length / 2.0, b.height / 2.0];
    let z = |t: f64| box_point_world(b, com, t)[1];
    let fall = (std::f64::consts::PI - theta).max(0.0);
    let drop = (z(theta) - z(std::f64::consts::PI)).max(0.0);
    let inertia = (b.length * b.length + b.height * b.height) / 3.0;
    let w = (2.0 * gravity * drop / inertia).sqrt();
    DropPrediction { fall_angle: fall, com_drop: drop, angular_speed: w, end_speed: w * b.length }
}

/// The robot's collision parts relative to its grasp point, world frame at θ = 0 (the grasp of
/// [`grasp_placement`]): (point, radius) samples of the beams, the rotor guards and the feet.
fn parts(model: &RobotModel, q: &[f64], b: &BoxParams) -> Result<(Vec<PartSample>, f64)> {
    let p = model.params();
    let c = model.at(q, Vector3::zeros(), Vector3::zeros())?;
    let (root, rot_q) = grasp_placement(model, q, b, 0.0)?;
    let g = box_point_world(b, grasp_box_point(b), 0.0);
    let grasp = Vector3::new(g[0], 0.0, g[1]);
    let world = |v: Vector3<f64>| root + rot_q * v - grasp;
    let mut out = Vec::new();
    let n = c.n_links();
    for i in 0..n {
        let a = c.link_origins[i];
        let dir = Vector3::new(c.link_yaws[i].cos(), c.link_yaws[i].sin(), 0.0);
        let k = (p.link_length / BEAM_SPACING).ceil() as usize;
        for j in 0..=k {
            out.push((world(a + dir * (p.link_length * j as f64 / k as f64)), BEAM_RADIUS));
        }
        let centre = c.rotor_positions_root[i];
        out.push((world(centre), SMALL_RADIUS));
        for ring in [0.5, 1.0] {
            for j in 0..GUARD_POINTS {
                let ang = 2.0 * std::f64::consts::PI * j as f64 / GUARD_POINTS as f64;
                let off = Vector3::new(ang.cos(), ang.sin(), 0.0) * (ring * p.rotor_guard_radius);
                out.push((world(centre + off), SMALL_RADIUS));
            }
        }
        // A foot under each joint and under the tail link's free end.
        let down = Vector3::new(0.0, 0.0, -p.leg_length + SMALL_RADIUS);
        out.push((world(a + down), SMALL_RADIUS));
        if i == n - 1 {
            out.push((world(a + dir * p.link_length + down), SMALL_RADIUS));
        }
    }
    let feet_below = p.leg_length - p.end_effector.as_ref().map_or(0.0, |e| -e.height);
    Ok((out, feet_below))
}

/// Distance from world point `w` (relative to e₀'s start, m) to the box at θ, m.
fn box_distance(b: &BoxParams, w: Vector3<f64>, theta: f64) -> f64 {
    let e = active_edge(theta);
    let (eb, ew) = (edge_box(b, e), edge_world(b, e));
    let r = rot([w.x - ew[0], w.z - ew[1]], -theta);
    let (u, v) = (r[0] + eb[0], r[1] + eb[1]);
    let out = |x: f64, lo: f64, hi: f64| (lo - x).max(x - hi).max(0.0);
    let d = Vector3::new(
        out(u, 0.0, b.length),
        out(w.y, -b.width / 2.0, b.width / 2.0),
        out(v, 0.0, b.height),
    );
    d.norm()
}

/// The clearance of the robot grasping at `q` at box angle θ: its parts to the box, its feet to
/// the ground (m), with which is closer named.
fn clearance_at(
    b: &BoxParams,
    parts: &[PartSample],
    feet_below: f64,
    theta: f64,
) -> (f64, &'static str) {
    let g = box_point_world(b, grasp_box_point(b), theta);
    let grasp = Vector3::new(g[0], 0.0, g[1]);
    let to_box = parts
        .iter()
        .map(|(p, r)| box_distance(b, grasp + p, theta) - r)
        .fold(f64::INFINITY, f64::min);
    let to_ground = g[1] - feet_below;
    if to_box <= to_ground {
        (to_box, "the robot's parts over the box")
    } else {
        (to_ground, "its feet over the ground")
    }
}

/// Where a tumble's grasp opens (see [`plan_tumble`]).
struct Release {
    angle: f64,
    limit: &'static str,
    lands: bool,
    clearance: Vec<[f64; 2]>,
    drop: DropPrediction,
}

/// The release: the last angle of the lowering that keeps the clearance, and the drop from it.
fn release_of(
    model: &RobotModel,
    b: &BoxParams,
    q_grasp: &[f64],
    gravity: f64,
    params: &TumbleParams,
) -> Result<Release> {
    let (_, top) = tip_angles(b);
    let (parts, feet_below) = parts(model, q_grasp, b)?;
    let half = std::f64::consts::FRAC_PI_2;
    let step = params.clearance_step_deg.to_radians();
    let n_clear = ((std::f64::consts::PI - half) / step).ceil() as usize;
    let mut clearance = Vec::with_capacity(n_clear + 1);
    let (mut release, mut limit_name, mut lands) = (std::f64::consts::PI, "none", true);
    for k in 0..=n_clear {
        let theta = (half + k as f64 * step).min(std::f64::consts::PI);
        let (d, what) = clearance_at(b, &parts, feet_below, theta);
        clearance.push([theta, d]);
        if lands && d < params.release_margin {
            lands = false;
            release = (theta - step).max(half);
            limit_name = what;
        }
    }
    if release <= top {
        return Err(HydrusError::Infeasible(format!(
            "tumble over phase: {limit_name} come within release_margin = {} m at θ = {:.1}°, \
             before the box's CoG is over its edge e₁ at {:.1}° (released there it falls back)",
            params.release_margin,
            release.to_degrees() + params.clearance_step_deg,
            top.to_degrees()
        )));
    }
    let drop = if lands {
        DropPrediction { fall_angle: 0.0, com_drop: 0.0, angular_speed: 0.0, end_speed: 0.0 }
    } else {
        free_fall(b, gravity, release)
    };
    if drop.angular_speed > params.max_drop_rate {
        return Err(HydrusError::Infeasible(format!(
            "tumble release: {limit_name} come within release_margin = {} m at θ = {:.1}°; \
             released there the box falls {:.1}° and lands at {:.2} rad/s, more than \
             max_drop_rate = {} rad/s",
            params.release_margin,
            release.to_degrees(),
            drop.fall_angle.to_degrees(),
            drop.angular_speed,
            params.max_drop_rate
        )));
    }

    Ok(Release { angle: release, limit: limit_name, lands, clearance, drop })
}

/// Plans the tumble of box `b` by the robot `model` grasping at `q_grasp` (rad): the force plan
/// through both edges (the options' μ, μ_ee, step, weights, margins), the release angle and the
/// predicted drop (see the module docs).
///
/// # Errors
/// [`HydrusError::InvalidParams`] for bad inputs (naming the field);
/// [`HydrusError::Infeasible`] naming the phase (`up`, `over`) and the limit when the robot's
/// thrust or tilt cannot hold a step, or when the robot's parts reach the box before the box is
/// past e₁, or when the fall after the latest possible release is faster than `max_drop_rate`.
pub fn plan_tumble(
    model: &RobotModel,
    b: &BoxParams,
    q_grasp: &[f64],
    opts: &PlanOptions,
    params: &TumbleParams,
) -> Result<TumblePlan> {
    params.validate()?;
    let rp = model.params();
    let c = model.at(q_grasp, Vector3::zeros(), Vector3::zeros())?;
    let weight = c.total_mass * rp.gravity;
    let thrust = c.n_links() as f64 * rp.thrust_max - params.thrust_margin;
    if thrust <= weight {
        return Err(HydrusError::invalid(
            "thrust_margin",
            params.thrust_margin,
            format!(
                "leaves {thrust:.2} N of thrust, not more than the robot's weight {weight:.2} N"
            ),
        ));
    }
    let limit = ForceLimit::thrust(weight, thrust);
    let contact = GraspContact { limit: Some(limit), ..GraspContact::at(grasp_box_point(b)) };
    let mopts = MultiPlanOptions {
        tilt_limit: Some(params.tilt_limit_deg.to_radians()),
        ..MultiPlanOptions::new(PlanOptions { grasp_from_end: b.grasp_from_end, ..opts.clone() })
    };
    validate_span(b, &[contact], &PivotContact::Ground, &mopts)?;
    let (tip, top) = tip_angles(b);

    let release = release_of(model, b, q_grasp, opts.gravity, params)?;
    let Release { angle: release, limit: limit_name, lands, clearance, drop } = release;

    // The force plan: up about e₀ on the options' grid, over about e₁ to the release.
    let n = opts.n_steps()?;
    let up: Vec<f64> = (0..n).map(|s| (s as f64 * opts.step_deg).min(90.0).to_radians()).collect();
    let mut over: Vec<f64> = (0..)
        .map(|s| (90.0 + s as f64 * opts.step_deg).to_radians())
        .take_while(|t| *t < release - 1e-9)
        .collect();
    over.push(release);
    let phase_err = |phase: &str, e: HydrusError| match e {
        HydrusError::Infeasible(m) => HydrusError::Infeasible(format!("tumble {phase} phase: {m}")),
        other => other,
    };
    let ground = PivotContact::Ground;
    let plan_up = plan_span(b, &[contact], &ground, edge_box(b, 0), &up, &mopts, None)
        .map_err(|e| phase_err("up", e))?;
    let last = plan_up.grasp_force.last().map_or([0.0; 2], |f| f[0]);
    let mut over_opts = mopts.clone();
    let wd = &mut over_opts.base.weights.w_delta;
    wd.iter_mut().flatten().for_each(|w| *w *= params.over_smoothing);
    let plan_over =
        plan_span(b, &[contact], &ground, edge_box(b, 1), &over, &over_opts, Some(&[last]))
            .map_err(|e| phase_err("over", e))?;

    let mg = b.mass * opts.gravity;
    let mut plan = TumblePlan {
        angle: Vec::new(),
        edge: Vec::new(),
        grasp_force: Vec::new(),
        ground_force: Vec::new(),
        friction_residual: Vec::new(),
        grasp_point: Vec::new(),
        box_com: Vec::new(),
        squeeze_force: Vec::new(),
        tilt: Vec::new(),
        utilisation: Vec::new(),
        edge_moment: Vec::new(),
        regime: Vec::new(),
        tip_angle: tip,
        top_angle: top,
        release_angle: release,
        lands_grasped: lands,
        release_limit: limit_name.to_string(),
        clearance,
        drop,
        displacement: b.length + b.height,
        settings: params.clone(),
    };
    for (edge, span) in [(0u8, &plan_up), (1u8, &plan_over)] {
        let ew = edge_world(b, edge);
        for s in 0..span.angle.len() {
            let theta = span.angle[s];
            let pp = span.pivot_point[s];
            let world = |p: [f64; 2]| [p[0] - pp[0] + ew[0], p[1] - pp[1] + ew[1]];
            let com = world(span.box_com[s]);
            let moment = (com[0] - ew[0]) * mg;
            let grasp = world(span.grasp_point[s][0]);
            let (mut f, mut ground, mut eps) =
                (span.grasp_force[s][0], span.pivot_force[s], span.friction_residual[s]);
            let off = (theta - std::f64::consts::FRAC_PI_2).abs();
            let band = params.lift_band_deg.to_radians();
            if band > 0.0 && off < band {
                // Through the switch the grasp takes `lift_share` of the weight: along the
                // lever arm (f + t r keeps the moment), smoothly over the band.
                let w = crate::control::reference::smoothstep(1.0 - off / band);
                let r = [grasp[0] - ew[0], grasp[1] - ew[1]];
                let target = f[1] + (params.lift_share * mg - f[1]).max(0.0) * w;
                if r[1].abs() > 1e-9 {
                    let t = (target - f[1]) / r[1];
                    f = [f[0] + t * r[0], f[1] + t * r[1]];
                }
                ground = [-f[0], mg - f[1]];
                eps = (-ground[0] + opts.mu * ground[1]).min(ground[0] + opts.mu * ground[1]);
            }
            let regime = match (moment >= 0.0, edge) {
                (false, _) => Regime::HoldBack,
                (true, 0) => Regime::Lift,
                (true, _) => Regime::Push,
            };
            let thrust_vec = [f[0] - limit.center[0], f[1] - limit.center[1]];
            let squeeze = f[0].hypot(f[1]) / (2.0 * opts.mu_ee) * opts.squeeze_safety;
            plan.angle.push(theta);
            plan.edge.push(edge);
            plan.grasp_force.push(f);
            plan.ground_force.push(ground);
            plan.friction_residual.push(eps);
            plan.grasp_point.push(grasp);
            plan.box_com.push(com);
            plan.squeeze_force.push(squeeze.max(params.min_squeeze));
            plan.tilt.push(thrust_vec[0].abs().atan2(thrust_vec[1]));
            plan.utilisation.push(thrust_vec[0].hypot(thrust_vec[1]) / limit.radius);
            plan.edge_moment.push(moment);
            plan.regime.push(regime);
        }
    }
    check_rotors(model, q_grasp, &plan, params)?;
    Ok(plan)
}

/// Every step's rotor thrusts at the grasp shape with the plan's force and squeeze on the
/// spheres (the statics of the grasp configuration's check, docs/physics.md §9.2): each within
/// `[thrust_min + rotor_margin, thrust_max − rotor_margin]`; the thrust disc of the QP bounds
/// only their sum.
fn check_rotors(model: &RobotModel, q: &[f64], plan: &TumblePlan, p: &TumbleParams) -> Result<()> {
    let rp = model.params();
    let c0 = model.at(q, Vector3::zeros(), Vector3::zeros())?;
    if c0.ee_positions.is_none() {
        return Err(HydrusError::invalid("robot.end_effector", "None", "tumbling grasps"));
    }
    let (_, e, u, _) = grasp_frame(&c0);
    let (lo, hi) = (rp.thrust_min + p.rotor_margin, rp.thrust_max - p.rotor_margin);
    for k in 0..plan.angle.len() {
        let (_, f, tau) = sphere_wrench(&c0, e, u, plan.grasp_force[k], plan.squeeze_force[k]);
        let c = model.at(q, f, tau)?;
        if let Some((i, thrust)) =
            c.hover_thrust.iter().enumerate().find(|(_, f)| !(lo..=hi).contains(*f))
        {
            let phase = if plan.edge[k] == 0 { "up" } else { "over" };
            return Err(HydrusError::Infeasible(format!(
                "tumble {phase} phase: rotor {i} needs {thrust:.2} N at θ = {:.1}°, outside \
                 [{lo:.2}, {hi:.2}] N (thrust_min/thrust_max within rotor_margin = {} N)",
                plan.angle[k].to_degrees(),
                p.rotor_margin
            )));
        }
    }
    Ok(())
}
