//! The grasp from flight (docs/physics.md §14): the phases before `Ground` when the mission
//! starts away from the box. `Approach` flies the planned path
//! ([`plan_approach`](crate::planning::approach::plan_approach)) with the grasp open;
//! `Descend` lowers the robot onto its legs until the touch-down is detected (the CoG estimate
//! stays above the descending reference, nearly still, for `touch_window`); `Close` idles the
//! rotors and closes the joints under the joint impedance from the open shape towards the
//! closed limit until both FT sensors read a contact, then raises the squeeze to the plan's;
//! `Verify` holds it for `verify_time` and checks each sphere's squeeze, the direction of its
//! contact force against the face normal and its drift. A grasp that verifies goes on to
//! `Ground` (and the pivot) or, grasp-only, to `Done` holding it; one that does not reopens,
//! lifts by `retry_lift` and descends again, at most `max_attempts` times; a closing that
//! reaches the closed limit without contact aborts with "no contact".

use nalgebra::{UnitQuaternion, Vector3};

use super::MissionController;
use super::abort::AbortReason;
use super::phases::{Phase, smoothstep};
use crate::control::Sensors;
use crate::control::reference::{Joints, Keyframe, Reference, Setpoint};
use crate::error::Result;
use crate::model::{Configuration, RobotModel};
use crate::params::BoxParams;
use crate::planning::approach::{
    ApproachParams, ApproachPlan, ApproachStart, BoxEnd, BoxPose, plan_approach, toward_separation,
};

/// The closed limit: the spheres this many radii apart (centre to centre), or the joint limits.
const CLOSED_SEPARATION_RADII: f64 = 2.2;

/// Half-width of the central difference of the path's velocity for the acceleration
/// feed-forward, s: longer than the keyframe spacing of the transit (its velocity is constant
/// between keyframes), so that the difference follows the smooth profile, not its steps.
const FEEDFORWARD_STEP: f64 = 0.5;

/// How long the robot must stay over the landing spot before it descends, s.
const SETTLE_TIME: f64 = 0.3;

/// Duration of a retry's reopening, s.
const REOPEN_TIME: f64 = 1.0;

/// Gain of the squeeze's force feedback: the command's scale changes by this much per second
/// per unit relative error of the measured normal force, 1/s.
const SQUEEZE_GAIN: f64 = 3.0;

/// Range of the squeeze command's scale over the plan's.
const SQUEEZE_SCALE: (f64, f64) = (0.5, 2.0);

/// Rate of the closing's squaring: the joints' correction moves the tail sphere along the box
/// by this fraction of the measured skew per second, 1/s. Measured (grasps from flight of the
/// paper box and between tumbles at 1.4 kg): at 5 /s the root's motion while the joints close
/// outran it (3.4 mm left from one start), at 30 /s it overshot (2.8 mm from another).
const SQUARING_RATE: f64 = 15.0;

/// Largest squaring correction of any joint, rad.
const SQUARING_LIMIT: f64 = 0.1;

/// What the verification measured.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GraspCheck {
    /// Relative error of the squeeze (the mean of the two spheres' normal forces over the
    /// window's second half) against the plan's.
    pub squeeze_error: f64,
    /// Largest angle by which a contact force left the friction cone about its face normal, deg
    /// (0 or less: inside it).
    pub normal_angle_deg: f64,
    /// Largest drift of either sphere between the window's first and last quarters (their
    /// mean positions), m.
    pub slip: f64,
    /// How far the head sphere's centre lies along the box from the tail's (over the window's
    /// last quarter, along `ẑ × n_head`), m: 0 when the grasp line is square to the box axis.
    pub skew: f64,
}

/// What the verification accumulates over its window: the forces over its second half (the
/// first settles the squeeze feedback), the sphere positions over its first and last quarters.
#[derive(Debug, Clone, Copy, PartialEq)]
struct VerifyWindow {
    start: f64,
    force: [Vector3<f64>; 2],
    forces: usize,
    first: [Vector3<f64>; 2],
    firsts: usize,
    last: [Vector3<f64>; 2],
    lasts: usize,
}

impl VerifyWindow {
    fn new(start: f64) -> Self {
        let z = [Vector3::zeros(); 2];
        Self { start, force: z, forces: 0, first: z, firsts: 0, last: z, lasts: 0 }
    }

    /// Adds the sample at `elapsed` s of a `window` s long verification.
    fn add(&mut self, elapsed: f64, window: f64, f: [Vector3<f64>; 2], p: [Vector3<f64>; 2]) {
        let add = |sum: &mut [Vector3<f64>; 2], n: &mut usize, v: [Vector3<f64>; 2]| {
            sum[0] += v[0];
            sum[1] += v[1];
            *n += 1;
        };
        if elapsed >= window / 2.0 {
            add(&mut self.force, &mut self.forces, f);
        }
        if elapsed < window / 4.0 {
            add(&mut self.first, &mut self.firsts, p);
        }
        if elapsed >= 0.75 * window {
            add(&mut self.last, &mut self.lasts, p);
        }
    }

    /// The measurements against the faces' `normals`, the plan's `squeeze` (N) and the friction
    /// cone's half-angle `cone` (rad).
    fn check(&self, normals: [Vector3<f64>; 2], squeeze: f64, cone: f64) -> GraspCheck {
        let mean = |sum: &[Vector3<f64>; 2], n: usize, k: usize| sum[k] / n.max(1) as f64;
        let mut c = GraspCheck::default();
        let mut normal_sum = 0.0;
        for k in 0..2 {
            let f = mean(&self.force, self.forces, k);
            let normal = f.dot(&normals[k]);
            normal_sum += normal;
            let cos = (normal / f.norm().max(1e-12)).clamp(-1.0, 1.0);
            c.normal_angle_deg = c.normal_angle_deg.max((cos.acos() - cone).to_degrees());
            let drift = mean(&self.last, self.lasts, k) - mean(&self.first, self.firsts, k);
            c.slip = c.slip.max(drift.norm());
        }
        let axis = Vector3::z().cross(&normals[0]).normalize();
        c.skew = (mean(&self.last, self.lasts, 0) - mean(&self.last, self.lasts, 1)).dot(&axis);
        // The squeeze is the internal force, the mean of the two normals (their difference is a
        // push on the box that the ground's friction takes).
        c.squeeze_error = (normal_sum / 2.0 - squeeze).abs() / squeeze;
        c
    }
}

/// A set point standing still at `position` (CoG, world, m) and `yaw` (rad) with joint targets
/// `joints` (rad) and the squeeze `squeeze` (N), no planned force.
fn standing(position: Vector3<f64>, yaw: f64, joints: Vec<f64>, squeeze: f64) -> Setpoint {
    Setpoint {
        position,
        velocity: Vector3::zeros(),
        yaw,
        joints: Joints::from_vec(joints),
        ee_force: [Vector3::zeros(); 2],
        squeeze,
    }
}

/// The closing's joint targets at fraction `k` of its path: from the open shape to the grasp
/// shape (reached at `at_grasp`, the fraction of the separation's change there), then on to
/// the closed limit; each piece straight in joint space, so that a box where the plan believes
/// it is touched at the grasp shape.
fn closing_path(open: &[f64], grasp: &[f64], limit: &[f64], at_grasp: f64, k: f64) -> Vec<f64> {
    let lerp = |a: &[f64], b: &[f64], s: f64| -> Vec<f64> {
        a.iter().zip(b).map(|(x, y)| x + (y - x) * s).collect()
    };
    if k < at_grasp {
        lerp(open, grasp, k / at_grasp)
    } else if at_grasp < 1.0 {
        lerp(grasp, limit, (k - at_grasp) / (1.0 - at_grasp))
    } else {
        grasp.to_vec()
    }
}

/// The first check of `c` that fails against `p`.
fn failure(c: &GraspCheck, p: &ApproachParams) -> &'static str {
    if c.squeeze_error > p.squeeze_tolerance {
        "squeeze off the plan"
    } else if c.normal_angle_deg > p.normal_limit_deg {
        "contact force outside the friction cone"
    } else {
        "a sphere slipped"
    }
}

/// A grasp from flight that follows the pivot's release and retreat: of the box `belief`,
/// standing where the pivot left it (`pose`), at its end `end`.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// The box the robot believes.
    pub belief: BoxParams,
    /// Where it believes the box stands.
    pub pose: BoxPose,
    /// The end to grasp.
    pub end: BoxEnd,
    /// The approach's settings.
    pub params: ApproachParams,
    /// Pivot (a tumble's next) once the grasp verified; else hold it standing.
    pub then_pivot: bool,
}

/// The state of the grasp from flight.
#[derive(Debug, Clone)]
pub struct Regrasp {
    /// The planned approach.
    pub plan: ApproachPlan,
    params: ApproachParams,
    then_pivot: bool,
    reference: Reference,
    /// Time along the current path, s (the descent's waits while the robot is off its track).
    clock: f64,
    descent_start: f64,
    attempts: u32,
    touch_since: Option<f64>,
    touched_at: f64,
    close: f64,
    q_limit: Vec<f64>,
    /// The fraction of the closing path at the grasp shape.
    at_grasp: f64,
    /// The CoG standing in the grasp shape with the spheres on the faces, world, m.
    grasp_cog: Vector3<f64>,
    q_target: Vec<f64>,
    /// The squaring's correction of the closing path's joint targets, rad (n − 1).
    square: Vec<f64>,
    contact_at: Option<f64>,
    verify: Option<VerifyWindow>,
    /// The squeeze command over the plan's, from the force feedback.
    squeeze_scale: f64,
    /// Since when the robot has been over the landing spot at the end of the transit, s.
    settled_since: Option<f64>,
    /// The flight controller's own x/y gains (restored at the touch-down).
    contact_pid: [f64; 3],
    /// When the grasp verified, s.
    pub closed_at: Option<f64>,
    /// When the last touch-down was detected, s.
    pub touchdown_at: Option<f64>,
    /// The last verification's measurements.
    pub check: Option<GraspCheck>,
    /// Why each failed attempt failed: (time, s; reason).
    pub failures: Vec<(f64, &'static str)>,
}

impl Regrasp {
    /// The grasp from flight along `plan`, then the pivot (`then_pivot`) or holding the grasp.
    pub fn new(
        model: &RobotModel,
        plan: ApproachPlan,
        params: ApproachParams,
        then_pivot: bool,
    ) -> Result<Self> {
        use crate::params::Params;
        params.validate()?;
        let r = model.params().end_effector.as_ref().map_or(0.0, |e| e.sphere_radius);
        let (q_limit, _) = toward_separation(model, &plan.q_grasp, CLOSED_SEPARATION_RADII * r);
        let sep = |q: &[f64]| crate::planning::grasp_config::separation(model, q);
        let (s_open, s_grasp, s_limit) = (sep(&plan.q_open), sep(&plan.q_grasp), sep(&q_limit));
        let at_grasp = ((s_open - s_grasp) / (s_open - s_limit)).clamp(0.0, 1.0);
        let (root, rot) = plan.grasp_root;
        let grasp_cog =
            root + rot * model.at(&plan.q_grasp, Vector3::zeros(), Vector3::zeros())?.cog;
        Ok(Self {
            reference: plan.reference.clone(),
            descent_start: plan.descent_start,
            q_target: plan.q_open.clone(),
            square: vec![0.0; plan.q_open.len()],
            plan,
            params,
            then_pivot,
            clock: 0.0,
            attempts: 1,
            touch_since: None,
            touched_at: 0.0,
            close: 0.0,
            q_limit,
            at_grasp,
            grasp_cog,
            contact_at: None,
            verify: None,
            squeeze_scale: 1.0,
            settled_since: None,
            contact_pid: [0.0; 3],
            closed_at: None,
            touchdown_at: None,
            check: None,
            failures: Vec::new(),
        })
    }

    /// Attempts at the grasp so far (1 during the first).
    pub fn attempts(&self) -> u32 {
        self.attempts
    }

    /// Whether the pivot follows the grasp.
    pub fn then_pivot(&self) -> bool {
        self.then_pivot
    }

    /// The rotors' thrust scale in `phase` at `t`: 1 in the air, ramping to 0 after the
    /// touch-down, 0 while the robot stands on the box.
    pub(super) fn thrust_scale(&self, phase: Phase, t: f64) -> f64 {
        let ramp = |since: f64| {
            if self.params.thrust_ramp > 0.0 {
                smoothstep((t - since) / self.params.thrust_ramp)
            } else {
                1.0
            }
        };
        let light = self.params.closing_lift;
        match phase {
            // Closing, the rotors carry `closing_lift` of the weight so that the legs slide as
            // the shape changes; once both spheres touch, they go idle.
            Phase::Close => match self.contact_at {
                None => 1.0 - (1.0 - light) * ramp(self.touched_at),
                Some(tc) => light * (1.0 - ramp(tc)),
            },
            Phase::Verify | Phase::Ground => 0.0,
            Phase::Done if !self.then_pivot => 0.0,
            _ => 1.0,
        }
    }
}

impl MissionController {
    fn rg(&mut self) -> &mut Regrasp {
        self.regrasp.as_mut().expect("an approach phase runs only with a regrasp")
    }

    /// The path's set point at `clock` with the reference's horizontal acceleration fed
    /// forward through the position loop: the position set point leads by `a / k_p` (the loop
    /// has no acceleration input; without it the robot lags the transit by ~`a_peak / k_p`,
    /// 9 cm at the default speed).
    fn path_setpoint(&self, reference: &Reference, clock: f64) -> Setpoint {
        let kp = self.inter.flight().params().xy_pid[0];
        let mut sp = reference.at(clock);
        let h = FEEDFORWARD_STEP;
        let (t0, t1) = ((clock - h).max(0.0), clock + h);
        let a = (reference.at(t1).velocity - reference.at(t0).velocity) / (t1 - t0);
        if kp > 0.0 {
            sp.position.x += a.x / kp;
            sp.position.y += a.y / kp;
        }
        sp
    }

    /// Approach: the planned path up to the descent.
    pub(super) fn approach(&mut self, t: f64, dt: f64) -> Setpoint {
        let est = *self.inter.flight().estimate();
        let g = self.rg();
        g.clock = (g.clock + dt).min(g.descent_start);
        let (reference, clock) = (std::mem::take(&mut g.reference), g.clock);
        // Waiting over the landing spot, the reference stands still: no feed-forward.
        let sp = if clock < g.descent_start {
            self.path_setpoint(&reference, clock)
        } else {
            reference.at(clock)
        };
        let g = self.rg();
        g.reference = reference;
        // Over the landing spot at the end of the transit, the descent waits until the robot
        // has stayed within `descent_tolerance` of it for SETTLE_TIME.
        let over = (est.cog.xy() - sp.position.xy()).norm() < g.params.descent_tolerance;
        if g.clock < g.descent_start || !over {
            g.settled_since = None;
        } else if t - *g.settled_since.get_or_insert(t) >= SETTLE_TIME {
            self.enter(Phase::Descend, t);
        }
        sp
    }

    /// Descend: the path's descent until the touch-down is detected. A robot that drifts
    /// more than `margin` off the landing spot low over the box, or that
    /// touches down above the standing height (on the box), fails the attempt.
    pub(super) fn descend(&mut self, t: f64, dt: f64) -> Setpoint {
        let est = *self.inter.flight().estimate();
        let g = self.rg();
        g.clock += dt;
        let sp = g.reference.at(g.clock);
        let high = sp.position.z > g.plan.gate_z;
        // Off by the margin, a part may reach the box.
        let off = (est.cog.xy() - sp.position.xy()).norm() > g.params.margin;
        if !high && off && g.touch_since.is_none() {
            g.failures.push((t, "drifted off the landing spot"));
            if g.attempts >= g.params.max_attempts {
                self.abort_with(AbortReason::GraspNotVerified, t);
            } else {
                let q = g.plan.q_open.clone();
                self.retry(t, est.cog, &q);
            }
            return sp;
        }
        let p = &g.params;
        // Only low enough to reach the box or the ground can anything hold the robot up.
        let held = !high
            && est.cog.z - sp.position.z > p.touch_error
            && est.cog_velocity.z.abs() < p.touch_speed;
        if !held {
            g.touch_since = None;
        } else if t - *g.touch_since.get_or_insert(t) >= p.touch_window
            && est.cog.z > g.plan.landed_cog.z + p.standing_tolerance
        {
            // Held up above the standing height: wait (ground effect over the box slows the
            // descent) until the reference has come down to its end, then it is something.
            if g.clock < g.reference.keys().last().map_or(0.0, |k| k.time) {
                return sp;
            }
            g.failures.push((t, "landed on something above the ground"));
            if g.attempts >= p.max_attempts {
                self.abort_with(AbortReason::GraspNotVerified, t);
            } else {
                let q = g.plan.q_open.clone();
                self.retry(t, est.cog, &q);
            }
        } else if t - *g.touch_since.get_or_insert(t) >= p.touch_window {
            let contact_pid = g.contact_pid;
            g.touched_at = t;
            g.touchdown_at = Some(t);
            g.close = 0.0;
            g.square.fill(0.0);
            g.contact_at = None;
            g.verify = None;
            g.q_target = g.plan.q_open.clone();
            self.hold = Some(est.cog);
            // Unreachable error: the gains were the controller's own.
            let _ = self.inter.flight_mut().set_xy_pid(contact_pid);
            self.enter(Phase::Close, t);
        }
        sp
    }

    /// The squeeze command of this tick: the plan's `squeeze` times the feedback's scale, which
    /// integrates the relative error of the two spheres' mean normal force (FT force along the
    /// face normals the plan expects) at [`SQUEEZE_GAIN`].
    fn squeeze_feedback(&mut self, s: &Sensors, squeeze: f64, dt: f64) -> f64 {
        let forces = self.inter.measured_forces(s);
        let g = self.rg();
        let n = g.plan.face_normals;
        let normal = (forces[0].dot(&n[0]) + forces[1].dot(&n[1])) / 2.0;
        if squeeze > 0.0 {
            g.squeeze_scale = (g.squeeze_scale + SQUEEZE_GAIN * (squeeze - normal) / squeeze * dt)
                .clamp(SQUEEZE_SCALE.0, SQUEEZE_SCALE.1);
        }
        squeeze * g.squeeze_scale
    }

    /// Close: the joints from the open shape towards the closed limit until both spheres touch,
    /// then the squeeze rises to the plan's. On the way the joints square the grasp: the root,
    /// on its legs, lags the references by up to a degree of yaw, and the sphere that touches
    /// first sticks, so the open-loop path closed the spheres 2-7.5 mm apart along the box
    /// (the box then turns about one corner of its edge in the pivot, docs/physics.md §14); a
    /// correction of the joint targets, integrated at [`SQUARING_RATE`] on the skew the
    /// robot's estimate measures, moves the tail sphere along the box against it.
    pub(super) fn close(&mut self, t: f64, dt: f64, s: &Sensors) -> Setpoint {
        let here = self.hold.unwrap_or_else(|| self.inter.flight().estimate().cog);
        let (_, _, squeeze_plan) = self.table.at(0.0);
        let grasp_yaw = self.yaw;
        let head_normal = self.rg().plan.face_normals[0];
        let squaring = self.skew_and_squaring(&s.joint_angle, head_normal);
        let g = self.rg();
        let p = g.params.clone();
        // The CoG and yaw references follow the shape from the open landing to the grasp's.
        let f = (g.close / g.at_grasp.max(1e-9)).min(1.0);
        let open = g.plan.landed_cog;
        let mut position = open + (g.grasp_cog - open) * f;
        position.z = here.z;
        let turn = (grasp_yaw - g.plan.landed_yaw + std::f64::consts::PI)
            .rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        let yaw = grasp_yaw - turn * (1.0 - f);
        let touching = s.ft.iter().all(|w| w.force.norm() > p.contact_force);
        let mut squeeze = 0.0;
        let mut next = None;
        match g.contact_at {
            None if touching => {
                g.contact_at = Some(t);
                g.q_target = s.joint_angle.clone();
            }
            None => {
                g.close = (g.close + dt / p.close_time).min(1.0);
                let k = g.close;
                let mut path =
                    closing_path(&g.plan.q_open, &g.plan.q_grasp, &g.q_limit, g.at_grasp, k);
                if let Some((skew, dir)) = &squaring {
                    let step = (SQUARING_RATE * dt).min(1.0) * skew;
                    for (c, d) in g.square.iter_mut().zip(dir) {
                        *c = (*c + step * d).clamp(-SQUARING_LIMIT, SQUARING_LIMIT);
                    }
                }
                for (q, c) in path.iter_mut().zip(&g.square) {
                    *q += c;
                }
                g.q_target = path;
                if k >= 1.0 {
                    next = Some(Err(AbortReason::NoContact));
                }
            }
            Some(tc) => {
                let f = if p.squeeze_time > 0.0 { (t - tc) / p.squeeze_time } else { 1.0 };
                squeeze = squeeze_plan * smoothstep(f);
                if f >= 1.0 {
                    next = Some(Ok(()));
                }
            }
        }
        let q = g.q_target.clone();
        if squeeze > 0.0 {
            squeeze = self.squeeze_feedback(s, squeeze, dt);
        }
        match next {
            Some(Ok(())) => self.enter(Phase::Verify, t),
            Some(Err(reason)) => self.abort_with(reason, t),
            None => {}
        }
        standing(position, yaw, q, squeeze)
    }

    /// The root's position (world, m) and orientation the robot's own estimate gives in the
    /// configuration `c` (its CoG frame turned back by the shape's CoG yaw).
    fn root_estimate(&self, c: &Configuration) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let e = self.inter.flight().estimate();
        let root_rot = e.attitude * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -c.cog_yaw);
        (e.cog - root_rot * c.cog, root_rot)
    }

    /// The sphere centres the robot's own estimate puts them at (pose and encoders), world, m.
    fn sphere_estimate(&self, q: &[f64]) -> Option<[Vector3<f64>; 2]> {
        let model = self.inter.flight().model();
        let c = model.at(q, Vector3::zeros(), Vector3::zeros()).ok()?;
        let (root, root_rot) = self.root_estimate(&c);
        c.ee_positions.map(|p| [root + root_rot * p[0], root + root_rot * p[1]])
    }

    /// The spheres' skew along the box at the encoders' angles `q` (rad; m, as
    /// [`GraspCheck::skew`], from the robot's estimate; the box axis `ẑ × head_normal`) and the
    /// joint motion that moves the tail sphere 1 m along that axis with the least joint motion
    /// (rad/m; the head sphere sits on the root link, the joints move only the tail); `None`
    /// without end effectors or where the joints cannot move the tail along the box.
    fn skew_and_squaring(&self, q: &[f64], head_normal: Vector3<f64>) -> Option<(f64, Vec<f64>)> {
        let model = self.inter.flight().model();
        let c = model.at(q, Vector3::zeros(), Vector3::zeros()).ok()?;
        let (_, root_rot) = self.root_estimate(&c);
        let (p, jac) = (c.ee_positions?, c.ee_jacobians.as_ref()?);
        let axis = Vector3::z().cross(&head_normal).normalize();
        let skew = (root_rot * (p[0] - p[1])).dot(&axis);
        // The tail's planar Jacobian (row-major 2 × (n + 2); the joints' columns from 3 on)
        // along the axis in the root frame.
        let a = root_rot.inverse() * axis;
        let cols = q.len() + 3;
        let j: Vec<f64> =
            (0..q.len()).map(|i| a.x * jac[1][3 + i] + a.y * jac[1][cols + 3 + i]).collect();
        let norm2: f64 = j.iter().map(|v| v * v).sum();
        (norm2 > 1e-9).then(|| (skew, j.iter().map(|v| v / norm2).collect()))
    }

    /// Verify: holds the squeeze for `verify_time` and checks it.
    pub(super) fn verify(&mut self, t: f64, dt: f64, s: &Sensors) -> Setpoint {
        let here = self.hold.unwrap_or_else(|| self.inter.flight().estimate().cog);
        let (_, _, squeeze) = self.table.at(0.0);
        let command = self.squeeze_feedback(s, squeeze, dt);
        let forces = self.inter.measured_forces(s);
        let spheres = self.sphere_estimate(&s.joint_angle).unwrap_or([Vector3::zeros(); 2]);
        let model = self.inter.flight().model();
        let cone = model.params().end_effector.as_ref().map_or(0.0, |e| e.friction.atan());
        let yaw = self.yaw;
        let g = self.rg();
        let normals = g.plan.face_normals;
        let window = g.params.verify_time;
        let acc = g.verify.get_or_insert_with(|| VerifyWindow::new(t));
        acc.add(t - acc.start, window, forces, spheres);
        let t_start = acc.start;
        let check = acc.check(normals, squeeze, cone);
        let q = g.q_target.clone();
        if t - t_start >= g.params.verify_time {
            g.check = Some(check);
            let p = &g.params;
            let ok = check.squeeze_error <= p.squeeze_tolerance
                && check.normal_angle_deg <= p.normal_limit_deg
                && check.slip <= p.slip_limit;
            if ok {
                g.closed_at = Some(t);
                let then_pivot = g.then_pivot;
                let next = if then_pivot { Phase::Ground } else { Phase::Done };
                self.hold = Some(here);
                if then_pivot {
                    // Unreachable error: the shape is the encoders' within the joint limits.
                    let _ = self.adopt_grasp_shape(&q);
                }
                self.enter(next, t);
            } else {
                g.failures.push((t, failure(&check, p)));
                if g.attempts >= g.params.max_attempts {
                    self.abort_with(AbortReason::GraspNotVerified, t);
                } else {
                    self.retry(t, here, &q);
                }
            }
        }
        standing(here, yaw, q, command)
    }

    /// Another attempt: reopen where the robot stands, lift by `retry_lift` and descend again
    /// to the plan's landing.
    fn retry(&mut self, t: f64, here: Vector3<f64>, q_now: &[f64]) {
        let yaw = self.yaw;
        let g = self.rg();
        g.attempts += 1;
        let p = &g.params;
        let plan = &g.plan;
        let key = |time: f64, position: Vector3<f64>, joints: &[f64]| Keyframe {
            time,
            position: position.into(),
            yaw,
            joints: joints.to_vec(),
            ee_force: [[0.0; 3]; 2],
            squeeze: 0.0,
        };
        let up = Vector3::new(plan.landed_cog.x, plan.landed_cog.y, here.z + p.retry_lift);
        let down = plan.landed_cog - Vector3::z() * p.push_depth;
        let rise = (p.retry_lift / p.descent_speed * 1.5).max(1.0);
        let fall = ((up.z - down.z) / p.descent_speed * 1.5).max(1.0);
        let steps = 8;
        let mut keys = vec![key(0.0, here, q_now), key(REOPEN_TIME, here, &plan.q_open)];
        for (t0, dur, a, b) in [(REOPEN_TIME, rise, here, up), (REOPEN_TIME + rise, fall, up, down)]
        {
            for k in 1..=steps {
                let tau = k as f64 / steps as f64;
                keys.push(key(t0 + dur * tau, a + (b - a) * smoothstep(tau), &plan.q_open));
            }
        }
        // Unreachable: the keys' times increase and their values are finite.
        if let Ok(r) = Reference::new(keys, q_now.len()) {
            g.reference = r;
        }
        g.descent_start = REOPEN_TIME + rise;
        g.clock = 0.0;
        g.settled_since = None;
        g.touch_since = None;
        let pid = g.params.xy_pid;
        // Validated with the parameters.
        let _ = self.inter.flight_mut().set_xy_pid(pid);
        self.enter(Phase::Approach, t);
    }

    /// The grasp-only ending: standing, holding the verified grasp with the plan's squeeze.
    pub(super) fn hold_grasp(&self) -> Setpoint {
        let here = self.hold.unwrap_or_else(|| self.inter.flight().estimate().cog);
        let (_, _, squeeze) = self.table.at(0.0);
        let scale = self.regrasp.as_ref().map_or(1.0, |g| g.squeeze_scale);
        let q = self.regrasp.as_ref().map_or(self.q_grasp.clone(), |g| g.q_target.clone());
        standing(here, self.yaw, q, squeeze * scale)
    }

    /// Flies the approach with its own x/y gains, keeping the controller's for the contact.
    pub(super) fn start_regrasp(&mut self, mut g: Regrasp) -> Result<()> {
        g.contact_pid = self.inter.flight().params().xy_pid;
        self.inter.flight_mut().set_xy_pid(g.params.xy_pid)?;
        self.regrasp = Some(g);
        Ok(())
    }

    /// After the pivot's retreat: plans the chained grasp from where the robot is and starts
    /// it (phase `Approach`); `false` (the mission ends) when there is none or it cannot be
    /// planned (the reason in [`MissionController::chain_error`]).
    pub(super) fn start_chain(&mut self, t: f64, q_now: &[f64]) -> bool {
        let Some(c) = self.chain.take() else { return false };
        let model = self.inter.flight().model().clone();
        let e = *self.inter.flight().estimate();
        let planned = model.at(q_now, Vector3::zeros(), Vector3::zeros()).and_then(|cfg| {
            let root_rot =
                e.attitude * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -cfg.cog_yaw);
            let start = ApproachStart {
                root: e.cog - root_rot * cfg.cog,
                yaw: root_rot.euler_angles().2,
                q: q_now.to_vec(),
            };
            let plan = plan_approach(
                &model,
                &c.belief,
                c.pose,
                c.end,
                &self.q_planned,
                &start,
                &c.params,
            )?;
            let yaw = plan.grasp_root.1.euler_angles().2;
            Ok((Regrasp::new(&model, plan, c.params.clone(), c.then_pivot)?, yaw))
        });
        match planned.and_then(|(g, yaw)| {
            self.set_grasp_yaw(yaw)?;
            Ok(g)
        }) {
            Ok(g) => {
                if let Some(done) = self.regrasp.take() {
                    self.grasps.push(done);
                }
                if self.start_regrasp(g).is_err() {
                    return false;
                }
                self.next_tumble();
                self.enter(Phase::Approach, t);
                true
            }
            Err(err) => {
                self.chain_error = Some(err.to_string());
                false
            }
        }
    }

    /// Holds the shape `q` (rad) the grasp from flight closed at through the pivot that follows
    /// (the joint targets, the CoG offset, the grasp point in the CoG frame and the open shape),
    /// and anchors the plan's pivot edge where that grasp holds the box (x along it, y across):
    /// the planned shape would bend the joints against the faces by the difference, pressing one
    /// sphere harder than the other (measured: 3.0 against 5.6 N at the same angle, the box
    /// twisting on its edge).
    fn adopt_grasp_shape(&mut self, q: &[f64]) -> Result<()> {
        let model = self.inter.flight().model();
        let old = model.at(&self.q_grasp, Vector3::zeros(), Vector3::zeros())?;
        let root_yaw = self.yaw - old.cog_yaw;
        self.q_open = super::phases::opening(model, q, self.params.release_opening)?;
        self.q_grasp = q.to_vec();
        self.set_grasp_yaw(root_yaw)?;
        // The plan anchored where the grasp closed: the sphere midpoint is on the box's
        // mid-plane, `grasp_box[0]` along the axis from the pivot edge.
        let grasp = self.inter.flight().estimate().cog - self.cog_offset;
        self.pivot.x = grasp.x - self.grasp_box[0];
        self.pivot.y = grasp.y;
        Ok(())
    }

    /// The mission's yaw, CoG offset and grasp point in frame C for the grasp shape at root yaw
    /// `yaw`.
    pub(super) fn set_grasp_yaw(&mut self, yaw: f64) -> Result<()> {
        let model = self.inter.flight().model();
        let c = model.at(&self.q_grasp, Vector3::zeros(), Vector3::zeros())?;
        (self.cog_offset, self.grasp_in_c) = super::grasp_offsets(&c, yaw);
        self.yaw = yaw + c.cog_yaw;
        Ok(())
    }
}
