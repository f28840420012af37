//! The mission's phases, each a function of the shared mission state that returns the set
//! point of the tick and decides when the next phase begins.

use nalgebra::Vector3;

use super::MissionController;
use super::profile::{Ending, Start};
use crate::control::reference::{Joints, Setpoint};
use crate::error::{HydrusError, Result};
use crate::model::RobotModel;

/// Mission phases (logged as their number).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// On the ground, building the squeeze.
    Ground = 0,
    /// Rising along the grasp-point arc.
    TakeOff = 1,
    /// Holding until the contact force settles.
    Hover = 2,
    /// Admittance pivoting along the plan.
    Pivot = 3,
    /// Opening the grip.
    Release = 4,
    /// Moving away.
    Retreat = 5,
    /// Hovering after the retreat: the mission is over.
    Done = 6,
    /// Aborted: the grip opened, holding position.
    Aborted = 7,
    /// Flying the approach path with the grasp open (the grasp from flight).
    Approach = 8,
    /// Descending onto the legs around the box end until the touch-down.
    Descend = 9,
    /// Closing the joints onto the box faces and raising the squeeze.
    Close = 10,
    /// Holding the squeeze and checking the grasp.
    Verify = 11,
    /// After an abort with the box off its support: the plan run back (or on past the tipping
    /// angle) until the box rests, then the grip opens ([`Phase::Aborted`]).
    SetDown = 12,
    /// A tumble's lowering: past the box's CoG over its second edge e₁, the plan's hold-back
    /// force lowers it towards the release angle.
    Lower = 13,
    /// The robot cannot hold its altitude: it comes down with the grip as it was until the
    /// touch-down, then idles its rotors and opens the grip ([`Phase::Aborted`]).
    EmergencyLanding = 14,
}

impl Phase {
    /// Every phase in the order of its number (the value logged in `ctrl_phase`).
    pub const ALL: [Phase; 15] = [
        Self::Ground,
        Self::TakeOff,
        Self::Hover,
        Self::Pivot,
        Self::Release,
        Self::Retreat,
        Self::Done,
        Self::Aborted,
        Self::Approach,
        Self::Descend,
        Self::Close,
        Self::Verify,
        Self::SetDown,
        Self::Lower,
        Self::EmergencyLanding,
    ];

    /// The phases of a mission that starts grasped (the first eight; the learning
    /// environment's observation has one entry per phase of these).
    pub const GRASPED: &'static [Phase] = Self::ALL.split_at(8).0;

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        [
            "ground",
            "takeoff",
            "hover",
            "pivot",
            "release",
            "retreat",
            "done",
            "aborted",
            "approach",
            "descend",
            "close",
            "verify",
            "set_down",
            "lower",
            "emergency_landing",
        ][self as usize]
    }

    /// The phases in which the robot carries the turning box: take-off, hover, pivot, lower.
    pub fn carries_box(self) -> bool {
        matches!(self, Self::TakeOff | Self::Hover | Self::Pivot | Self::Lower)
    }

    /// The phases that follow the force plan with the admittance: pivot, lower.
    pub fn follows_plan(self) -> bool {
        matches!(self, Self::Pivot | Self::Lower)
    }

    /// The phases after the grip opened or the mission gave up (a set-down and an emergency
    /// landing included), where no abort is checked but a robot that cannot hold its
    /// altitude ([`super::AbortReason::Sinking`]).
    pub fn is_over(self) -> bool {
        matches!(
            self,
            Self::Release
                | Self::Retreat
                | Self::Done
                | Self::Aborted
                | Self::SetDown
                | Self::EmergencyLanding
        )
    }
}

/// The window over which the hover's contact force must stay within `settle_force`, s.
pub(super) const SETTLE_WINDOW: f64 = 0.5;

/// How close θ̂ must come to the set-down angle for the box to rest there, rad (1.5°).
const SET_DOWN_TOLERANCE: f64 = 1.5 * std::f64::consts::PI / 180.0;

/// Time a set-down may take beyond its run back before a box near its rest is let go, s.
const SET_DOWN_GRACE: f64 = 5.0;

/// How close to its rest a late set-down lets the box go, rad (5°).
const SET_DOWN_LOOSE: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// Step of the finite difference of the CoG reference along the plan, rad.
const ANGLE_STEP: f64 = 1e-3;

/// Shortest final hover of the done and aborted phases, s: the mission is finished once the
/// phase has lasted `final_hover_time` or this, whichever is longer.
pub(super) const MIN_FINAL_HOVER: f64 = 1.0;

impl MissionController {
    /// Ground: holding where the robot stands while the joint impedance builds the squeeze of
    /// θ = 0; ends after `ground_time`. Rotors idle from the ground ([`Start::Ground`]; the
    /// update zeroes the thrust); airborne they stay on and the planned force of θ = 0 ramps in
    /// smoothly over the phase.
    pub(super) fn ground(&mut self, t: f64) -> Setpoint {
        let elapsed = self.elapsed(t);
        if elapsed >= self.params.ground_time {
            self.enter(Phase::TakeOff, t);
        }
        let (f_r, _, squeeze) = self.table.at(0.0);
        let here = *self.hold.get_or_insert(self.inter.flight().estimate().cog);
        let force = (self.profile.start == Start::Airborne).then(|| {
            let s = if self.params.ground_time > 0.0 {
                smoothstep(elapsed / self.params.ground_time)
            } else {
                1.0
            };
            [f_r[0] * s, f_r[1] * s]
        });
        self.setpoint(here, Vector3::zeros(), &self.q_grasp, force, squeeze)
    }

    /// Take-off: the commanded box angle rises smoothly to `takeoff_angle_deg` along the
    /// grasp-point arc, with the planned force; ends after `takeoff_time`.
    pub(super) fn takeoff(&mut self, t: f64) -> Setpoint {
        let elapsed = self.elapsed(t);
        let start = self.hold.unwrap_or_else(|| self.cog_at(0.0));
        let s = smoothstep(elapsed / self.params.takeoff_time);
        self.theta_cmd = self.params.takeoff_angle_deg.to_radians() * s;
        // Along the arc, blending out the offset between where the robot stood (on its legs,
        // with the contact softness) and the arc's start.
        let position = self.cog_at(self.theta_cmd) + (start - self.cog_at(0.0)) * (1.0 - s);
        let (f_r, _, squeeze) = self.table.at(self.theta_cmd);
        if elapsed >= self.params.takeoff_time {
            self.enter(Phase::Hover, t);
        }
        self.setpoint(position, Vector3::zeros(), &self.q_grasp, Some(f_r), squeeze)
    }

    /// Hover: holds the take-off angle's set point; ends after `hover_time` once the contact
    /// force has stayed within `settle_force` for [`SETTLE_WINDOW`] and the pivot gate is open.
    pub(super) fn hover(&mut self, t: f64) -> Setpoint {
        let (f_r, _, squeeze) = self.table.at(self.theta_cmd);
        // Settled: the contact force stays within `settle_force` of its value at the start of
        // the window (under position control it need not match the plan yet; the admittance
        // brings it there).
        let f = self.inter.force_estimate();
        match self.settled_since {
            Some((_, f0)) if (f - f0).norm() < self.params.settle_force => {}
            _ => self.settled_since = Some((t, f)),
        }
        self.ready = self.elapsed(t) >= self.params.hover_time
            && self.settled_since.is_some_and(|(t0, _)| t - t0 > SETTLE_WINDOW);
        if self.ready && self.coordination.pivot_gate {
            self.enter(Phase::Pivot, t);
        }
        let position = self.cog_at(self.theta_cmd);
        self.setpoint(position, Vector3::zeros(), &self.q_grasp, Some(f_r), squeeze)
    }

    /// Pivot: θ_cmd advances at `pivot_rate_deg` (at most `lookahead_deg` ahead of θ̂) along
    /// the plan, with the planned force at θ̂; ends when θ̂ reaches `end_angle_deg`. A tumble's
    /// pivot and lowering run [`MissionController::tumble_pivot`] instead; its final stand-up is
    /// this pivot.
    pub(super) fn pivot(&mut self, t: f64, dt: f64) -> Setpoint {
        if self.tumble.as_ref().is_some_and(|tb| !tb.standing_up()) {
            return self.tumble_pivot(t, dt);
        }
        let p = &self.params;
        let rate = p.pivot_rate_deg.to_radians() * self.response.rate_scale;
        let cap = self.theta_est + p.lookahead_deg.to_radians();
        let next = (self.theta_cmd + rate * dt).min(cap).min(std::f64::consts::FRAC_PI_2);
        let moving = next > self.theta_cmd;
        self.theta_cmd = self.theta_cmd.max(next);
        let (mut f_r, _, squeeze) =
            self.table.at(self.theta_est.clamp(0.0, std::f64::consts::FRAC_PI_2));
        // A load on the box the moment fit did not learn (its innovation gate): the target
        // force carries it, so the admittance does not yield to it (docs/physics.md §8.7).
        if let Some(est) = &self.estimation {
            f_r = [f_r[0] + est.unexplained[0], f_r[1] + est.unexplained[1]];
        }
        let v = self.plan_velocity(moving, rate);
        if self.theta_est >= self.params.end_angle_deg.to_radians() {
            self.hold = Some(self.cog_at(self.theta_cmd));
            if let Some(tb) = self.tumble.as_mut() {
                tb.stood_up = Some(t); // a tumble's final stand-up
            }
            let next = match self.profile.ending {
                Ending::Hold => Phase::Done,
                Ending::ReleaseAndRetreat => Phase::Release,
            };
            self.enter(next, t);
        }
        let position = self.cog_at(self.theta_cmd);
        self.setpoint(position, v, &self.q_grasp, Some(f_r), squeeze)
    }

    /// The CoG reference's velocity at θ_cmd advancing at `rate` (rad/s) when `moving`.
    pub(super) fn plan_velocity(&self, moving: bool, rate: f64) -> Vector3<f64> {
        if moving {
            (self.cog_at(self.theta_cmd + ANGLE_STEP) - self.cog_at(self.theta_cmd)) / ANGLE_STEP
                * rate
        } else {
            Vector3::zeros()
        }
    }

    /// Set-down: θ_cmd runs at `pivot_rate_deg` towards the set-down angle (0, or 90° past the
    /// tipping angle), at most `lookahead_deg` from θ̂, with the planned force at θ̂; once θ̂
    /// has stayed within [`SET_DOWN_TOLERANCE`] of it for [`SETTLE_WINDOW`], the grip opens
    /// ([`Phase::Aborted`]) where the robot is.
    pub(super) fn set_down(&mut self, t: f64, dt: f64) -> Setpoint {
        let rate = self.params.pivot_rate_deg.to_radians();
        let target = self.set_down_angle;
        let (position, v, next) = self.run_back(dt);
        let off = (self.theta_est - target).abs();
        // Given the time the run back should take and SET_DOWN_GRACE more, a box within
        // SET_DOWN_LOOSE of the ground (or of standing) is let go: a fall of a few degrees on
        // its edge, not a drop.
        let late = self.elapsed(t) > self.set_down_span / rate + SET_DOWN_GRACE;
        if late && off < SET_DOWN_LOOSE && next == target {
            self.hold = Some(self.inter.flight().estimate().cog);
            self.enter(Phase::Aborted, t);
        }
        let there = off < SET_DOWN_TOLERANCE && next == target;
        match self.settled_since {
            Some((t0, _)) if there && t - t0 >= SETTLE_WINDOW => {
                self.hold = Some(self.inter.flight().estimate().cog);
                self.enter(Phase::Aborted, t);
            }
            Some(_) if there => {}
            _ => self.settled_since = there.then_some((t, Vector3::zeros())),
        }
        let (f_r, _, squeeze) = self.table.at(self.theta_est.clamp(0.0, self.angle_max()));
        self.setpoint(position, v, &self.q_grasp, Some(f_r), squeeze)
    }

    /// The plan run back for one tick of `dt` s: θ_cmd moves at `pivot_rate_deg` towards the
    /// set-down angle, at most `lookahead_deg` from θ̂ either way (it jumps after a box that
    /// came down faster), never past the set-down angle or back beyond where it was. Returns the CoG reference at the new
    /// θ_cmd and its velocity (world, m and m/s) and the new θ_cmd (rad).
    pub(super) fn run_back(&mut self, dt: f64) -> (Vector3<f64>, Vector3<f64>, f64) {
        let p = &self.params;
        let (rate, ahead) = (p.pivot_rate_deg.to_radians(), p.lookahead_deg.to_radians());
        let target = self.set_down_angle;
        let step = rate * dt;
        // At most `lookahead_deg` ahead of θ̂, and no more behind it either: a box that came
        // down faster than the run back (falling with a robot that sank) is not lifted again.
        let next = if target < self.theta_cmd {
            (self.theta_cmd - step)
                .max(target)
                .max(self.theta_est - ahead)
                .min(self.theta_est + ahead)
        } else {
            (self.theta_cmd + step)
                .min(target)
                .min(self.theta_est + ahead)
                .max(self.theta_est - ahead)
        };
        let next = next.clamp(target.min(self.theta_cmd), target.max(self.theta_cmd));
        let v = if (next - self.theta_cmd).abs() > 0.0 {
            let d = (next - self.theta_cmd).signum();
            (self.cog_at(next + d * ANGLE_STEP) - self.cog_at(next)) / ANGLE_STEP * rate
        } else {
            Vector3::zeros()
        };
        self.theta_cmd = next;
        (self.cog_at(next), v, next)
    }

    /// Release: opens the grip while holding position; ends after `release_time`.
    pub(super) fn release(&mut self, t: f64) -> Setpoint {
        let sp = self.open_grip(t);
        if self.elapsed(t) >= self.params.release_time {
            self.enter(Phase::Retreat, t);
        }
        sp
    }

    /// Retreat: moves by `retreat` along a smooth ramp with the grip open; ends after
    /// `retreat_time`.
    pub(super) fn retreat(&mut self, t: f64) -> Setpoint {
        let elapsed = self.elapsed(t);
        let sp = self.retreated(smoothstep(elapsed / self.params.retreat_time));
        if elapsed >= self.params.retreat_time {
            let q = std::mem::take(&mut self.q_now);
            let chained = self.start_chain(t, &q);
            self.q_now = q;
            if !chained {
                self.enter(Phase::Done, t);
            }
        }
        sp
    }

    /// Done: hovers at the end of the retreat. Ending with [`Ending::Hold`]: holds the box at
    /// the pivot's last set point with the grasp, the squeeze and the planned force of θ_cmd.
    pub(super) fn done(&self) -> Setpoint {
        if self.holds_grasp_at_end() {
            return self.hold_grasp();
        }
        if self.profile.ending == Ending::Hold {
            let (f_r, _, squeeze) = self.table.at(self.theta_cmd);
            let here = self.hold.unwrap_or_else(|| self.cog_at(self.theta_cmd));
            return self.setpoint(here, Vector3::zeros(), &self.q_grasp, Some(f_r), squeeze);
        }
        self.retreated(1.0)
    }

    /// Whether the mission ends holding the grasp from flight it closed (one not followed by
    /// a pivot).
    fn holds_grasp_at_end(&self) -> bool {
        self.regrasp.as_ref().is_some_and(|g| !g.then_pivot())
    }

    /// Whether the robot flies free in `phase`, nothing in its grip and away from the box: the
    /// retreat, the hover after it, and a grasp from flight's approach.
    pub(super) fn flies_free(&self, phase: Phase) -> bool {
        match phase {
            Phase::Retreat | Phase::Approach => true,
            Phase::Done => !self.holds_grasp_at_end() && self.profile.ending != Ending::Hold,
            _ => false,
        }
    }

    /// Aborted: opens the grip as the release does and holds where the abort happened.
    pub(super) fn aborted(&mut self, t: f64) -> Setpoint {
        self.open_grip(t)
    }

    /// Set point of the release and the abort: holding position (where the phase began unless
    /// a hold was set) with the joints blended from the grasp to the open shape over
    /// `release_time`, no force and no squeeze.
    fn open_grip(&mut self, t: f64) -> Setpoint {
        let here = *self.hold.get_or_insert(self.inter.flight().estimate().cog);
        let s = smoothstep(self.elapsed(t) / self.params.release_time);
        let q: Vec<f64> =
            self.q_grasp.iter().zip(&self.q_open).map(|(a, b)| a + (b - a) * s).collect();
        self.setpoint(here, Vector3::zeros(), &q, None, 0.0)
    }

    /// Set point of the retreat and after it: fraction `s` of the way from the hold position
    /// to the hold plus `retreat`, the grip open.
    fn retreated(&self, s: f64) -> Setpoint {
        let here = self.hold.unwrap_or_else(|| self.inter.flight().estimate().cog);
        let position = here + Vector3::from(self.params.retreat) * s;
        self.setpoint(position, Vector3::zeros(), &self.q_open, None, 0.0)
    }

    /// Whether the admittance and the joint impedance run in `phase` (the phase the update
    /// started in, not one it switched to).
    pub(super) fn modes(&self, phase: Phase) -> (bool, bool) {
        let p = &self.params;
        match phase {
            Phase::Ground => (false, true),
            Phase::TakeOff | Phase::Hover => (p.admittance && p.compliant_takeoff, true),
            Phase::Pivot | Phase::Lower => (p.admittance, true),
            // The set-down trusts position over force (the force sensor may be what failed).
            Phase::SetDown | Phase::EmergencyLanding => (false, true),
            Phase::Done if self.profile.ending == Ending::Hold => (p.admittance, true),
            Phase::Done if self.regrasp.as_ref().is_some_and(|g| !g.then_pivot()) => (false, true),
            Phase::Approach | Phase::Descend => (false, false),
            Phase::Close | Phase::Verify => (false, true),
            Phase::Release | Phase::Retreat | Phase::Done | Phase::Aborted => (false, false),
        }
    }

    pub(super) fn enter(&mut self, p: Phase, t: f64) {
        self.phase = p;
        self.phase_start = t;
        self.transitions.push((t, p));
    }

    /// Time since the current phase began, s.
    pub(super) fn elapsed(&self, t: f64) -> f64 {
        t - self.phase_start
    }

    /// CoG reference for box angle θ.
    pub(super) fn cog_at(&self, theta: f64) -> Vector3<f64> {
        let (_, p, _) = self.table.at(theta);
        self.pivot + Vector3::new(p[0], 0.0, p[1]) + self.cog_offset
    }

    pub(super) fn setpoint(
        &self,
        position: Vector3<f64>,
        velocity: Vector3<f64>,
        joints: &[f64],
        f_r: Option<[f64; 2]>,
        squeeze: f64,
    ) -> Setpoint {
        let f = f_r.map_or(Vector3::zeros(), |f| Vector3::new(-f[0] / 2.0, 0.0, -f[1] / 2.0));
        Setpoint {
            position,
            velocity,
            yaw: self.yaw,
            joints: Joints::from_slice(joints),
            ee_force: [f, f],
            squeeze,
        }
    }
}

/// Step of the finite difference of the sphere separation in [`opening`], rad.
const OPENING_STEP: f64 = 1e-6;

/// Joint targets that move the spheres `opening` m further apart (along the gradient of the
/// separation, one Newton step on a linearisation).
pub(super) fn opening(model: &RobotModel, q: &[f64], opening: f64) -> Result<Vec<f64>> {
    let sep = |q: &[f64]| -> Result<f64> {
        let c = model.at(q, Vector3::zeros(), Vector3::zeros())?;
        let p = c
            .ee_positions
            .ok_or_else(|| HydrusError::invalid("robot.end_effector", "None", "needed"))?;
        Ok((p[0] - p[1]).norm())
    };
    let s0 = sep(q)?;
    let mut grad = vec![0.0; q.len()];
    for j in 0..q.len() {
        let mut qp = q.to_vec();
        qp[j] += OPENING_STEP;
        grad[j] = (sep(&qp)? - s0) / OPENING_STEP;
    }
    let g2: f64 = grad.iter().map(|g| g * g).sum();
    // A shape whose separation does not change with the joints keeps its angles.
    if g2 < 1e-12 {
        return Ok(q.to_vec());
    }
    let lim = model.params();
    Ok(q.iter()
        .zip(&grad)
        .map(|(a, g)| (a + opening * g / g2).clamp(lim.joint_min, lim.joint_max))
        .collect())
}

pub(super) use crate::control::reference::smoothstep;
