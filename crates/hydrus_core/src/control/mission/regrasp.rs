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
use crate::control::reference::{Keyframe, Reference, Setpoint};
use crate::error::Result;
use crate::model::{RobotModel, rot_z};
use crate::planning::approach::{ApproachParams, ApproachPlan, toward_separation};

/// The closed limit: the spheres this many radii apart (centre to centre), or the joint limits.
const CLOSED_SEPARATION_RADII: f64 = 2.2;

/// Duration of a retry's reopening, s.
const REOPEN_TIME: f64 = 1.0;

/// Gain of the squeeze's force feedback: the command's scale changes by this much per second
/// per unit relative error of the measured normal force, 1/s.
const SQUEEZE_GAIN: f64 = 3.0;

/// Range of the squeeze command's scale over the plan's.
const SQUEEZE_SCALE: (f64, f64) = (0.5, 2.0);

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
        // The squeeze is the internal force, the mean of the two normals (their difference is a
        // push on the box that the ground's friction takes).
        c.squeeze_error = (normal_sum / 2.0 - squeeze).abs() / squeeze;
        c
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
    q_target: Vec<f64>,
    contact_at: Option<f64>,
    verify: Option<VerifyWindow>,
    /// The squeeze command over the plan's, from the force feedback.
    squeeze_scale: f64,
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
        let r = model.params().end_effector.as_ref().map_or(0.0, |e| e.sphere_radius);
        let (q_limit, _) = toward_separation(model, &plan.q_grasp, CLOSED_SEPARATION_RADII * r);
        Ok(Self {
            reference: plan.reference.clone(),
            descent_start: plan.descent_start,
            q_target: plan.q_open.clone(),
            plan,
            params,
            then_pivot,
            clock: 0.0,
            attempts: 1,
            touch_since: None,
            touched_at: 0.0,
            close: 0.0,
            q_limit,
            contact_at: None,
            verify: None,
            squeeze_scale: 1.0,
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
        match phase {
            Phase::Close if self.params.thrust_ramp > 0.0 => {
                1.0 - smoothstep((t - self.touched_at) / self.params.thrust_ramp)
            }
            Phase::Close | Phase::Verify | Phase::Ground => 0.0,
            Phase::Done if !self.then_pivot => 0.0,
            _ => 1.0,
        }
    }
}

impl MissionController {
    fn rg(&mut self) -> &mut Regrasp {
        self.regrasp.as_mut().expect("an approach phase runs only with a regrasp")
    }

    /// A set point of the grasp from flight: no planned force.
    fn grasp_setpoint(&self, sp: Setpoint, joints: &[f64], squeeze: f64) -> Setpoint {
        Setpoint { joints: joints.to_vec(), ee_force: [Vector3::zeros(); 2], squeeze, ..sp }
    }

    /// Approach: the planned path up to the descent.
    pub(super) fn approach(&mut self, t: f64, dt: f64) -> Setpoint {
        let g = self.rg();
        g.clock += dt;
        let sp = g.reference.at(g.clock);
        if g.clock >= g.descent_start {
            self.enter(Phase::Descend, t);
        }
        sp
    }

    /// Descend: the path's descent, waiting while the robot is off its track horizontally,
    /// until the touch-down is detected; a touch-down above the standing height (on the box)
    /// is a failed attempt.
    pub(super) fn descend(&mut self, t: f64, dt: f64) -> Setpoint {
        let est = *self.inter.flight().estimate();
        let g = self.rg();
        let sp = g.reference.at(g.clock);
        let high = sp.position.z > g.plan.gate_z;
        if high || (est.cog.xy() - sp.position.xy()).norm() < g.params.descent_tolerance {
            g.clock += dt;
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
            g.touched_at = t;
            g.touchdown_at = Some(t);
            g.close = 0.0;
            g.contact_at = None;
            g.verify = None;
            g.q_target = g.plan.q_open.clone();
            self.hold = Some(est.cog);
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
    /// then the squeeze rises to the plan's.
    pub(super) fn close(&mut self, t: f64, dt: f64, s: &Sensors) -> Setpoint {
        let here = self.hold.unwrap_or_else(|| self.inter.flight().estimate().cog);
        let (_, _, squeeze_plan) = self.table.at(0.0);
        let yaw = self.yaw;
        let g = self.rg();
        let p = g.params.clone();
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
                g.q_target =
                    g.plan.q_open.iter().zip(&g.q_limit).map(|(a, b)| a + (b - a) * k).collect();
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
        let sp = Setpoint {
            position: here,
            velocity: Vector3::zeros(),
            yaw,
            joints: vec![],
            ee_force: [Vector3::zeros(); 2],
            squeeze: 0.0,
        };
        self.grasp_setpoint(sp, &q, squeeze)
    }

    /// The sphere centres the robot's own estimate puts them at (pose and encoders), world, m.
    fn sphere_estimate(&self, q: &[f64]) -> Option<[Vector3<f64>; 2]> {
        let model = self.inter.flight().model();
        let c = model.at(q, Vector3::zeros(), Vector3::zeros()).ok()?;
        let e = self.inter.flight().estimate();
        let root_rot = e.attitude * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -c.cog_yaw);
        let root = e.cog - root_rot * c.cog;
        c.ee_positions.map(|p| [root + root_rot * p[0], root + root_rot * p[1]])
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
                let next = if g.then_pivot { Phase::Ground } else { Phase::Done };
                self.hold = Some(here);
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
        let sp = Setpoint {
            position: here,
            velocity: Vector3::zeros(),
            yaw,
            joints: vec![],
            ee_force: [Vector3::zeros(); 2],
            squeeze: 0.0,
        };
        self.grasp_setpoint(sp, &q, command)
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
        g.touch_since = None;
        self.enter(Phase::Approach, t);
    }

    /// The grasp-only ending: standing, holding the verified grasp with the plan's squeeze.
    pub(super) fn hold_grasp(&self) -> Setpoint {
        let here = self.hold.unwrap_or_else(|| self.inter.flight().estimate().cog);
        let (_, _, squeeze) = self.table.at(0.0);
        let scale = self.regrasp.as_ref().map_or(1.0, |g| g.squeeze_scale);
        let squeeze = squeeze * scale;
        let q = self.regrasp.as_ref().map_or(self.q_grasp.clone(), |g| g.q_target.clone());
        Setpoint {
            position: here,
            velocity: Vector3::zeros(),
            yaw: self.yaw,
            joints: q,
            ee_force: [Vector3::zeros(); 2],
            squeeze,
        }
    }

    /// The mission's yaw and CoG offset for the grasp shape at root yaw `yaw`.
    pub(super) fn set_grasp_yaw(&mut self, yaw: f64) -> Result<()> {
        let model = self.inter.flight().model();
        let c = model.at(&self.q_grasp, Vector3::zeros(), Vector3::zeros())?;
        let ee = c.ee_positions.expect("checked by the constructor");
        let mid = (ee[0] + ee[1]) / 2.0;
        self.cog_offset = rot_z(yaw) * (c.cog - mid);
        self.yaw = yaw + c.cog_yaw;
        Ok(())
    }
}
