//! The approach planner of the grasp from flight (docs/physics.md §14): from where the robot is
//! to standing around one end of a box lying flat, with the grasp shape opened so that the two
//! end-effector spheres straddle the end.
//!
//! The path is a CoG reference (position, yaw of the CoG frame, joint angles) in four
//! segments: **rise** (or sink) vertically to the transit height, where the robot's lowest
//! point (its legs or its spheres) is `transit_height` above the box top; **reshape** there,
//! turning to the grasp yaw and moving the joints from the start shape to the open shape `q_o`;
//! **transit** level to above the landing spot; **descend** vertically onto the legs. Each
//! segment follows the smooth profile `s(τ) = 3τ² − 2τ³` (peak speed `1.5 D/T`, peak
//! acceleration `6 D/T²`) with `T` the shortest time that keeps the speed within `speed`
//! (`descent_speed` downwards) and the acceleration within `g tan(tilt_limit)` (the tilt a
//! multirotor needs for it), sampled at [`KEYS_PER_SEGMENT`] keyframes. The shape changes only
//! at the transit height, where no part can reach the box, at most at 80 % of the servos'
//! `joint_velocity`.
//!
//! The open shape puts the spheres `opening` m off the two side faces: the sphere separation
//! `W + 2r + 2·opening` (Newton steps on the separation from the grasp shape `q_g`, within the
//! joint limits). The landing pose is the grasp placement's rule ([`grasp_pose_at`]) at the grasp
//! point of the chosen end, in the frame whose +x points from the box centre to that end: the
//! sphere line across the box, the body beyond the end.
//!
//! Clearance (the model's geometry, not the world's contacts) at every sample: the plan-view
//! distance `d` from the box's footprint (the rectangle `L × W`) to each link beam and arm
//! (segments of radius `beam_radius`) and rotor guard (circles of `rotor_guard_radius`), and,
//! separately, to the spheres (radius `sphere_radius`); while the robot's lowest point (legs or
//! spheres) is a height `h` above the box top, `√(h² + max(d, 0)²)` (every part taken as low
//! as that point). The plan is refused unless the parts
//! keep `margin` at every sample and the spheres keep a positive gap until the descent ends.

use nalgebra::{UnitQuaternion, Vector2, Vector3};

use crate::control::reference::{Keyframe, Reference, smoothstep};
use crate::error::{HydrusError, Result};
use crate::model::{RobotModel, rot_z};
use crate::params::{BoxParams, Params};
use crate::planning::grasp_config::{BodySide, grasp_pose_at};
use crate::planning::grasp_config::{BoxStrip, separation};

mod params;

pub use params::{ApproachParams, BoxEnd, MAX_ATTEMPTS};

/// Gravity, m/s² (the tilt bound's acceleration `g tan(tilt_limit)`).
const G: f64 = 9.80665;

/// Keyframes each segment of the path is sampled at (the smooth profile between them is linear).
pub const KEYS_PER_SEGMENT: usize = 12;

/// Samples per segment of the clearance check.
const CLEARANCE_SAMPLES: usize = 60;

/// Height above the box top of the robot's lowest point below which the descent is gated, m.
pub const GATE_HEIGHT: f64 = 0.05;

/// Shortest duration of a segment, s.
const MIN_SEGMENT: f64 = 0.5;

/// Fraction of the servos' `joint_velocity` the reshaping uses.
const JOINT_SPEED_FRACTION: f64 = 0.8;

/// Newton steps of the open shape's separation, at most.
const OPEN_ITERATIONS: usize = 30;

/// Where a box stands on the ground: its footprint's centre (x, y), m, the yaw of its long axis
/// (lying flat) or of its height axis (upright), rad, and whether it stands on an end face (as
/// a pivot leaves it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxPose {
    /// Centre, world x, m.
    pub x: f64,
    /// Centre, world y, m.
    pub y: f64,
    /// Yaw of the footprint's +x axis, rad.
    pub yaw: f64,
    /// Standing on an end face: the footprint is `height × width` and the box `length` high;
    /// the grasp is `grasp_from_end` in from the footprint's +x (far) or −x (near) face, at the
    /// robot's standing height.
    pub upright: bool,
}

impl BoxPose {
    /// The box as the approach sees it: lying flat, `b`; upright, `b` with its length and
    /// height swapped (the footprint along x is then the box's height).
    fn seen(&self, b: &BoxParams) -> BoxParams {
        if self.upright {
            BoxParams { length: b.height, height: b.length, ..b.clone() }
        } else {
            b.clone()
        }
    }
}

/// One sample of the planned path's clearance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClearanceSample {
    /// Time along the path, s.
    pub time: f64,
    /// Clearance of the parts other than the spheres, m.
    pub parts: f64,
    /// Clearance of the spheres, m.
    pub spheres: f64,
}

/// The planned approach (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct ApproachPlan {
    /// The CoG reference of the whole path (time from the start of the approach).
    pub reference: Reference,
    /// The open shape, rad (n − 1).
    pub q_open: Vec<f64>,
    /// The grasp shape the closing aims at, rad (n − 1).
    pub q_grasp: Vec<f64>,
    /// When the descent begins, s.
    pub descent_start: f64,
    /// When the reference reaches the standing height, s.
    pub touchdown_time: f64,
    /// The end of the path, s.
    pub duration: f64,
    /// The CoG standing in the open shape at the landing spot, world, m.
    pub landed_cog: Vector3<f64>,
    /// The CoG-frame yaw of the open shape at the landing spot, rad.
    pub landed_yaw: f64,
    /// The root pose standing in the grasp shape with the spheres on the faces (position, m;
    /// orientation).
    pub grasp_root: (Vector3<f64>, UnitQuaternion<f64>),
    /// The planned sphere centres of the grasp shape on the faces (head, tail), world, m.
    pub grasp_points: [Vector3<f64>; 2],
    /// Unit normal of each sphere's face, pointing out of the box (head, tail), world.
    pub face_normals: [Vector3<f64>; 2],
    /// The clearance at every checked sample.
    pub clearance: Vec<ClearanceSample>,
    /// Smallest clearance of the parts other than the spheres, m.
    pub min_clearance: f64,
    /// Largest tilt the path's accelerations need, rad.
    pub peak_tilt: f64,
    /// The CoG height of the transit, m.
    pub transit_z: f64,
    /// The CoG height below which the robot's lowest point is within [`GATE_HEIGHT`] of the box
    /// top: the descent waits for the robot to be over the landing spot only below it, m.
    pub gate_z: f64,
}

/// The robot's pose at the start of the approach: root (link 1) position, m, root yaw, rad,
/// and joint angles, rad.
#[derive(Debug, Clone, PartialEq)]
pub struct ApproachStart {
    /// Root position, world, m.
    pub root: Vector3<f64>,
    /// Root yaw, rad (the robot is level).
    pub yaw: f64,
    /// Joint angles, rad (n − 1).
    pub q: Vec<f64>,
}

/// The widest the two spheres can open, centre to centre, m: the largest separation over the
/// joint limits (a grid of 15 values per joint, then coordinate steps that halve down to
/// 10⁻⁴ rad).
pub fn max_separation(model: &RobotModel) -> f64 {
    let p = model.params();
    let nj = model.n_links() - 1;
    let k = 15usize;
    let value = |i: usize| p.joint_min + (p.joint_max - p.joint_min) * i as f64 / (k - 1) as f64;
    let mut best = (f64::NEG_INFINITY, vec![0.0; nj]);
    let mut q = vec![0.0; nj];
    for idx in 0..k.pow(nj as u32) {
        let mut r = idx;
        for qj in q.iter_mut() {
            *qj = value(r % k);
            r /= k;
        }
        let s = separation(model, &q);
        if s > best.0 {
            best = (s, q.clone());
        }
    }
    let (mut s, mut q) = best;
    let mut step = (p.joint_max - p.joint_min) / (k - 1) as f64;
    while step > 1e-4 {
        let mut moved = false;
        for j in 0..nj {
            for d in [step, -step] {
                let mut t = q.clone();
                t[j] = (t[j] + d).clamp(p.joint_min, p.joint_max);
                let st = separation(model, &t);
                if st > s {
                    (s, q, moved) = (st, t, true);
                }
            }
        }
        if !moved {
            step /= 2.0;
        }
    }
    s
}

/// The sphere separation the open shape needs for box `b`, m: `W + 2r + 2·opening`.
fn open_separation(model: &RobotModel, b: &BoxParams, p: &ApproachParams) -> Result<f64> {
    let ee = model.params().end_effector.as_ref().ok_or_else(|| {
        HydrusError::invalid("robot.end_effector", "None", "grasping needs end effectors")
    })?;
    Ok(b.width + 2.0 * ee.sphere_radius + 2.0 * p.opening)
}

/// Refuses a box whose end the open shape cannot straddle: [`HydrusError::Infeasible`] naming
/// the box width, the separation it needs and the widest the spheres open.
pub fn check_straddle(model: &RobotModel, b: &BoxParams, p: &ApproachParams) -> Result<()> {
    b.validate().map_err(|e| e.under("box"))?;
    p.validate()?;
    let need = open_separation(model, b, p)?;
    let widest = max_separation(model);
    if need > widest {
        return Err(HydrusError::Infeasible(format!(
            "the open shape cannot straddle a box {:.3} m wide (box.width): the spheres must open \
             to {need:.3} m apart (width + 2 sphere radii + 2 × opening {:.3} m), the widest they \
             open is {widest:.3} m",
            b.width, p.opening
        )));
    }
    Ok(())
}

/// Newton steps on the sphere separation from `q` towards `target` m, each joint within its
/// limits: the shape reached and whether its separation is within 0.1 mm of the target.
pub(crate) fn toward_separation(model: &RobotModel, q: &[f64], target: f64) -> (Vec<f64>, bool) {
    let lim = model.params();
    let mut q = q.to_vec();
    let h = 1e-6;
    for _ in 0..OPEN_ITERATIONS {
        let s0 = separation(model, &q);
        if (s0 - target).abs() < 1e-7 {
            break;
        }
        let grad: Vec<f64> = (0..q.len())
            .map(|j| {
                let mut t = q.clone();
                t[j] += h;
                (separation(model, &t) - s0) / h
            })
            .collect();
        let g2: f64 = grad.iter().map(|g| g * g).sum();
        if g2 < 1e-12 {
            break;
        }
        for (qj, g) in q.iter_mut().zip(&grad) {
            *qj = (*qj + (target - s0) * g / g2).clamp(lim.joint_min, lim.joint_max);
        }
    }
    let reached = (separation(model, &q) - target).abs() < 1e-4;
    (q, reached)
}

/// The open shape of `q_grasp` for a separation of `target` m; `None` when the joint limits
/// stop it short.
fn open_shape(model: &RobotModel, q_grasp: &[f64], target: f64) -> Option<Vec<f64>> {
    let (q, reached) = toward_separation(model, q_grasp, target);
    reached.then_some(q)
}

/// A sample of the path: CoG position, CoG-frame yaw and joints.
#[derive(Debug, Clone)]
struct Pose {
    cog: Vector3<f64>,
    yaw: f64,
    q: Vec<f64>,
}

/// The shortest time of the smooth profile over `d` m at peak speed `v` and acceleration `a`.
fn profile_time(d: f64, v: f64, a: f64) -> f64 {
    (1.5 * d / v).max((6.0 * d / a).sqrt()).max(MIN_SEGMENT)
}

fn lerp_pose(a: &Pose, b: &Pose, s: f64) -> Pose {
    Pose {
        cog: a.cog + (b.cog - a.cog) * s,
        yaw: a.yaw + (b.yaw - a.yaw) * s,
        q: a.q.iter().zip(&b.q).map(|(x, y)| x + (y - x) * s).collect(),
    }
}

/// The plan-view geometry of the robot at a pose, for the clearance.
struct Clearance<'a> {
    model: &'a RobotModel,
    b: &'a BoxParams,
    pose: BoxPose,
    beam: f64,
}

impl Clearance<'_> {
    /// (parts, spheres) clearance at CoG `cog`, CoG-frame yaw `yaw`, joints `q`, m.
    fn at(&self, cog: Vector3<f64>, yaw: f64, q: &[f64]) -> Result<(f64, f64)> {
        let model = self.model;
        let p = model.params();
        let c = model.at(q, Vector3::zeros(), Vector3::zeros())?;
        let root_yaw = yaw - c.cog_yaw;
        let rot = rot_z(root_yaw);
        let root = cog - rot * c.cog;
        let ee = p.end_effector.as_ref();
        let r = ee.map_or(0.0, |e| e.sphere_radius);
        let lowest = (root.z - p.leg_length)
            .min(ee.map_or(f64::INFINITY, |e| root.z + e.height - e.sphere_radius));
        // Above the box top, a part's distance combines the vertical gap with the plan-view one
        // (the box is a prism; every part is taken as low as the robot's lowest point).
        let dz = (lowest - self.b.height).max(0.0);
        let combine = |d: f64| if dz > 0.0 { dz.hypot(d.max(0.0)) } else { d };
        // Plan view, in the box frame (centre at the origin, +x along the box).
        let strip = BoxStrip {
            x_near: -self.b.length / 2.0,
            x_far: self.b.length / 2.0,
            half_width: self.b.width / 2.0,
            link_height: 0.0,
            theta_far: 0.0,
        };
        let to_box = |v: Vector3<f64>| {
            let w = root + rot * v - Vector3::new(self.pose.x, self.pose.y, 0.0);
            let (s, co) = self.pose.yaw.sin_cos();
            Vector2::new(co * w.x + s * w.y, -s * w.x + co * w.y)
        };
        let n = c.n_links();
        let end = |i: usize| {
            c.link_origins[i]
                + Vector3::new(c.link_yaws[i].cos(), c.link_yaws[i].sin(), 0.0) * p.link_length
        };
        let mut parts = f64::INFINITY;
        for i in 0..n {
            let d = strip.segment_distance(to_box(c.link_origins[i]), to_box(end(i)));
            parts = parts.min(d - self.beam);
            let g = strip.point_distance(to_box(c.rotor_positions_root[i]));
            parts = parts.min(g - p.rotor_guard_radius);
        }
        let mut spheres = f64::INFINITY;
        if let Some(pos) = c.ee_positions {
            let arms = [(c.link_origins[0], pos[0]), (end(n - 1), pos[1])];
            for (a, b) in arms {
                parts = parts.min(strip.segment_distance(to_box(a), to_box(b)) - self.beam);
            }
            for s in pos {
                spheres = spheres.min(strip.point_distance(to_box(s)) - r);
            }
        }
        Ok((combine(parts), combine(spheres)))
    }
}

/// Plans the approach of `model` from `start` to standing around end `end` of box `b` lying at
/// `pose`, to close on it in the grasp shape `q_grasp` (see the module docs).
///
/// # Errors
/// [`HydrusError::InvalidParams`] for bad inputs (naming the field);
/// [`HydrusError::Infeasible`] for a box end the open shape cannot straddle (naming the box
/// width), a grasp height outside the box's side faces, a start inside the box, or a path that
/// comes closer than `margin` to the box (naming the segment and the time).
pub fn plan_approach(
    model: &RobotModel,
    b: &BoxParams,
    pose: BoxPose,
    end: BoxEnd,
    q_grasp: &[f64],
    start: &ApproachStart,
    p: &ApproachParams,
) -> Result<ApproachPlan> {
    check_inputs(model, b, pose, q_grasp, start, p)?;
    let seen = pose.seen(b);
    let b = &seen;
    check_straddle(model, b, p)?;
    let params = model.params();
    let ee = params.end_effector.as_ref().expect("checked by check_straddle");
    let target = open_separation(model, b, p)?;
    let q_open = open_shape(model, q_grasp, target).ok_or_else(|| {
        HydrusError::Infeasible(format!(
            "the grasp shape cannot open to {target:.3} m between the spheres within the joint \
             limits (box.width {:.3} m, opening {:.3} m)",
            b.width, p.opening
        ))
    })?;
    // The grasped end's frame: +x from the box centre towards the end.
    let end_yaw = match end {
        BoxEnd::Far => pose.yaw,
        BoxEnd::Near => pose.yaw + std::f64::consts::PI,
    };
    let stand_z = params.leg_length;
    let sphere_z = stand_z + ee.height;
    if sphere_z - ee.sphere_radius < 0.0
        || sphere_z > b.height - ee.sphere_radius.min(b.height / 2.0)
    {
        return Err(HydrusError::Infeasible(format!(
            "standing on its legs the robot's spheres sit {sphere_z:.3} m up, not on the side \
             faces of a box {:.3} m high (box.height)",
            b.height
        )));
    }
    let axis = Vector3::new(end_yaw.cos(), end_yaw.sin(), 0.0);
    let centre = Vector3::new(pose.x, pose.y, 0.0);
    let grasp_point = centre + axis * (b.length / 2.0 - b.grasp_from_end) + Vector3::z() * sphere_z;
    // grasp_pose_at works in a frame whose +x is the end's axis; turn its answer by end_yaw.
    let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), end_yaw);
    let place = |q: &[f64]| -> Result<(Vector3<f64>, UnitQuaternion<f64>)> {
        let (pos, rot) = grasp_pose_at(model, q, Vector3::zeros(), BodySide::PlusX)?;
        Ok((grasp_point + turn * pos, turn * rot))
    };
    let (open_root, open_rot) = place(&q_open)?;
    let (grasp_root, grasp_rot) = place(q_grasp)?;
    let cog_pose = |root: Vector3<f64>, root_yaw: f64, q: &[f64]| -> Result<Pose> {
        let c = model.at(q, Vector3::zeros(), Vector3::zeros())?;
        Ok(Pose { cog: root + rot_z(root_yaw) * c.cog, yaw: root_yaw + c.cog_yaw, q: q.to_vec() })
    };
    let landed = cog_pose(open_root, open_rot.euler_angles().2, &q_open)?;
    let first = cog_pose(start.root, start.yaw, &start.q)?;
    // The lowest point below the CoG of a shape (legs or spheres), m (negative).
    let low = |q: &[f64]| -> Result<f64> {
        let c = model.at(q, Vector3::zeros(), Vector3::zeros())?;
        Ok((-params.leg_length).min(ee.height - ee.sphere_radius) - c.cog.z)
    };
    let transit_z = b.height + p.transit_height - low(&start.q)?.min(low(&q_open)?);
    let check = Clearance { model, b, pose, beam: p.beam_radius };
    let (parts0, spheres0) = check.at(first.cog, first.yaw, &first.q)?;
    if parts0.min(spheres0) < 0.0 {
        return Err(HydrusError::Infeasible(format!(
            "the start puts the robot inside the box (a part overlaps it by {:.3} m)",
            -parts0.min(spheres0)
        )));
    }
    // The landed yaw, taken the short way round from the start's.
    let mut yaw_open = landed.yaw;
    while yaw_open - first.yaw > std::f64::consts::PI {
        yaw_open -= std::f64::consts::TAU;
    }
    while yaw_open - first.yaw < -std::f64::consts::PI {
        yaw_open += std::f64::consts::TAU;
    }
    let acc = G * p.tilt_limit.tan();
    let up = Pose { cog: Vector3::new(first.cog.x, first.cog.y, transit_z), ..first.clone() };
    let reshaped = Pose { cog: up.cog, yaw: yaw_open, q: q_open.clone() };
    let over =
        Pose { cog: Vector3::new(landed.cog.x, landed.cog.y, transit_z), ..reshaped.clone() };
    let down = Pose { cog: landed.cog - Vector3::z() * p.push_depth, ..over.clone() };
    let dq = start.q.iter().zip(&q_open).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    let segments: [(&str, &Pose, &Pose, f64); 4] = [
        ("rise", &first, &up, profile_time((transit_z - first.cog.z).abs(), p.speed, acc)),
        (
            "reshape",
            &up,
            &reshaped,
            (dq / (JOINT_SPEED_FRACTION * params.joint_velocity))
                .max((yaw_open - first.yaw).abs() / p.yaw_rate)
                .max(MIN_SEGMENT),
        ),
        ("transit", &reshaped, &over, profile_time((over.cog - reshaped.cog).norm(), p.speed, acc)),
        ("descend", &over, &down, profile_time(transit_z - down.cog.z, p.descent_speed, acc)),
    ];
    let landed_z = landed.cog.z;
    let touch_fraction = (over.cog.z - landed_z) / (over.cog.z - down.cog.z);
    let path = sample_path(&segments, &first, landed.cog, touch_fraction, &check, p.margin)?;
    let Sampled { keys, clearance, peak_acc, descent_start, touchdown_time, duration: t } = path;
    let grasp_c = model.at(q_grasp, Vector3::zeros(), Vector3::zeros())?;
    let pos = grasp_c.ee_positions.expect("checked");
    let grasp_points = [grasp_root + grasp_rot * pos[0], grasp_root + grasp_rot * pos[1]];
    let across = Vector3::new(-end_yaw.sin(), end_yaw.cos(), 0.0);
    let side =
        |x: Vector3<f64>| if (x - grasp_point).dot(&across) >= 0.0 { across } else { -across };
    let min_clearance = clearance.iter().map(|c| c.parts).fold(f64::INFINITY, f64::min);
    Ok(ApproachPlan {
        reference: Reference::new(keys, q_grasp.len())?,
        q_open,
        q_grasp: q_grasp.to_vec(),
        descent_start,
        touchdown_time,
        duration: t,
        landed_cog: landed.cog,
        landed_yaw: yaw_open,
        grasp_root: (grasp_root, grasp_rot),
        grasp_points,
        face_normals: [side(grasp_points[0]), side(grasp_points[1])],
        clearance,
        min_clearance,
        peak_tilt: (peak_acc / G).atan(),
        transit_z,
        gate_z: transit_z - p.transit_height + GATE_HEIGHT,
    })
}

/// The path's keyframes and clearance samples (see the module docs).
struct Sampled {
    keys: Vec<Keyframe>,
    clearance: Vec<ClearanceSample>,
    peak_acc: f64,
    descent_start: f64,
    touchdown_time: f64,
    duration: f64,
}

/// One segment of the path: its name, its two ends and its duration, s.
type Segment<'a> = (&'a str, &'a Pose, &'a Pose, f64);

/// Samples `segments` from `first`: [`KEYS_PER_SEGMENT`] keyframes and [`CLEARANCE_SAMPLES`]
/// clearance samples each; the descent reaches the standing CoG `landed` at `touch_fraction`
/// of its profile; refused where the parts come closer than `margin` or a sphere touches.
fn sample_path(
    segments: &[Segment<'_>],
    first: &Pose,
    landed: Vector3<f64>,
    touch_fraction: f64,
    check: &Clearance<'_>,
    margin: f64,
) -> Result<Sampled> {
    let mut keys = Vec::with_capacity(4 * KEYS_PER_SEGMENT + 1);
    let key = |t: f64, x: &Pose| Keyframe {
        time: t,
        position: x.cog.into(),
        yaw: x.yaw,
        joints: x.q.clone(),
        ee_force: [[0.0; 3]; 2],
        squeeze: 0.0,
    };
    keys.push(key(0.0, first));
    let (parts0, spheres0) = check.at(first.cog, first.yaw, &first.q)?;
    let mut clearance = Vec::with_capacity(4 * CLEARANCE_SAMPLES + 1);
    clearance.push(ClearanceSample { time: 0.0, parts: parts0, spheres: spheres0 });
    let (mut t, mut peak_acc) = (0.0, 0.0f64);
    let mut descent_start = 0.0;
    let mut touchdown_time = 0.0;
    for &(name, a, b2, dur) in segments {
        let d = (b2.cog - a.cog).norm();
        peak_acc = peak_acc.max(if name == "reshape" { 0.0 } else { 6.0 * d / (dur * dur) });
        if name == "descend" {
            descent_start = t;
            touchdown_time = t + dur * invert_smoothstep(touch_fraction);
        }
        for k in 1..=KEYS_PER_SEGMENT {
            let tau = k as f64 / KEYS_PER_SEGMENT as f64;
            keys.push(key(t + dur * tau, &lerp_pose(a, b2, smoothstep(tau))));
        }
        for k in 1..=CLEARANCE_SAMPLES {
            let tau = k as f64 / CLEARANCE_SAMPLES as f64;
            let x = lerp_pose(a, b2, smoothstep(tau));
            // Below the standing height the legs hold the robot where it landed.
            let cog = if x.cog.z < landed.z { landed } else { x.cog };
            let (parts, spheres) = check.at(cog, x.yaw, &x.q)?;
            let time = t + dur * tau;
            if parts < margin {
                return Err(HydrusError::Infeasible(format!(
                    "the approach's {name} comes {parts:.3} m from the box at {time:.2} s, closer \
                     than the margin {margin:.3} m"
                )));
            }
            if spheres <= 0.0 {
                return Err(HydrusError::Infeasible(format!(
                    "the approach's {name} puts a sphere on the box at {time:.2} s"
                )));
            }
            clearance.push(ClearanceSample { time, parts, spheres });
        }
        t += dur;
    }
    Ok(Sampled { keys, clearance, peak_acc, descent_start, touchdown_time, duration: t })
}

/// The plain checks of [`plan_approach`]'s inputs (values, lengths).
fn check_inputs(
    model: &RobotModel,
    b: &BoxParams,
    pose: BoxPose,
    q_grasp: &[f64],
    start: &ApproachStart,
    p: &ApproachParams,
) -> Result<()> {
    p.validate()?;
    b.validate().map_err(|e| e.under("box"))?;
    for (name, v) in [("box_pose.x", pose.x), ("box_pose.y", pose.y), ("box_pose.yaw", pose.yaw)] {
        crate::error::check_finite(name, v)?;
    }
    let nj = model.n_links() - 1;
    for (name, q) in [("q_grasp", q_grasp), ("start.q", &start.q)] {
        if q.len() != nj {
            return Err(HydrusError::invalid(
                name,
                format!("{} values", q.len()),
                format!("expected {nj} joint angles"),
            ));
        }
    }
    for (i, v) in start.root.iter().chain([&start.yaw]).enumerate() {
        crate::error::check_finite(&format!("start.root[{i}]"), *v)?;
    }
    Ok(())
}

/// τ with `s(τ) = f` on [0, 1] (bisection).
fn invert_smoothstep(f: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..60 {
        let mid = (lo + hi) / 2.0;
        if smoothstep(mid) < f {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (lo + hi) / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::RobotParams;

    fn quad() -> RobotModel {
        RobotModel::new(RobotParams::default()).unwrap()
    }

    #[test]
    fn the_open_shape_has_the_target_separation() {
        let m = quad();
        let q = [1.35, 1.4, 1.35];
        let s = separation(&m, &q);
        let open = open_shape(&m, &q, s + 0.08).unwrap();
        assert!((separation(&m, &open) - s - 0.08).abs() < 1e-6);
    }

    #[test]
    fn the_widest_opening_beats_every_grid_point() {
        let m = quad();
        let widest = max_separation(&m);
        let p = m.params();
        for a in [p.joint_min, 0.0, p.joint_max] {
            for b in [p.joint_min, 0.0, p.joint_max] {
                assert!(separation(&m, &[a, b, a]) <= widest + 1e-12);
            }
        }
    }

    #[test]
    fn smooth_inverts() {
        for f in [0.0, 0.2, 0.5, 0.93, 1.0] {
            assert!((smoothstep(invert_smoothstep(f)) - f).abs() < 1e-9);
        }
    }
}
