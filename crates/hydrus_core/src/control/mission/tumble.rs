//! Tumbling (docs/physics.md §16): the mission runs a tumble plan
//! ([`plan_tumble`](crate::planning::tumble::plan_tumble)) through both pivot edges. `Pivot`
//! turns the box about e₀ to 90°, where it stands on its end face, and on about e₁ until its CoG
//! is over e₁ (the plan's push); `Lower` follows the hold-back force down to the release angle;
//! `Release` opens the grasp (the box falls the rest about e₁) and `Retreat` lifts away. With
//! more tumbles to go, the grasp from flight takes the far end of the box where the tumble laid
//! it (`L + H` towards −x, upside down, the same axis) and the next tumble follows.
//!
//! Before the switch the box is seated on its end face (the `seat_*` fields of
//! [`TumbleParams`]: θ_cmd held, the tangential spring out and the admittance giving way only
//! towards the face, the force leading towards e₁'s branch) so that the force changes branch
//! while the box stands there; where the seat begins, e₀ and the grasp's place along the box are
//! re-anchored on the circle the grasp point traced about e₀ (after a grasp from flight both
//! are believed where the plan meant the box to land, 1.2–1.5 cm off); at the switch's end the
//! yaw reference becomes the measured yaw.
//!
//! θ̂ comes from the robot's CoG estimate about e₀ until the switch (the dwell at 90°) is over
//! and about e₁ after it; the mission's pivot edge stays e₀ (the plan's grasp points are
//! relative to it), the admittance's polar centre follows the active edge. A stand-up after the
//! last tumble is the pivot's own law on the e₀ branch. A tumble runs without the online
//! estimation's re-planning (its arc fit has one circle; past 90° the grasp point turns about
//! another centre): the mission fits e₀'s circle up to the seat only.

use nalgebra::Vector3;

use super::MissionController;
use super::phases::{Phase, smoothstep};
use super::regrasp::Chain;
use super::table::PivotTable;
use crate::control::interaction::Tangential;
use crate::control::pivot_estimator::ArcFit;
use crate::control::reference::Setpoint;
use crate::error::{HydrusError, Result};
use crate::params::BoxParams;
use crate::planning::approach::{ApproachParams, BoxEnd, BoxPose};
use crate::planning::tumble::{TumbleParams, TumblePlan};

/// Most tumbles one mission flies.
pub const MAX_TUMBLES: usize = 20;

/// A tumble mission's state.
#[derive(Debug, Clone, PartialEq)]
pub struct Tumble {
    /// θ at which the box's CoG is over e₁ (the pivot's end, the lowering's start), rad.
    pub top_angle: f64,
    /// θ at which the grasp opens, rad.
    pub release_angle: f64,
    /// The box the robot believes.
    belief: BoxParams,
    /// Tumbles to fly.
    total: usize,
    /// A stand-up (the pivot to 90°) after the last tumble.
    stand_up: bool,
    /// When the stand-up's pivot ended, s.
    pub stood_up: Option<f64>,
    /// The grasp from flight's settings between tumbles.
    approach: ApproachParams,
    /// Each release: (time s, θ̂ rad, the tumble's e₀ world m).
    pub releases: Vec<(f64, f64, Vector3<f64>)>,
    /// Each switch from e₀ to e₁: (start of the dwell, its end), s.
    pub switches: Vec<(f64, f64)>,
    /// The switch's dwell (`switch_time`), θ_cmd's rate past it (`over_rate_deg`) and the seat
    /// on the end face before it (`seat_*`).
    settings: TumbleParams,
    /// When the current tumble's dwell began, s.
    switch_start: Option<f64>,
    /// Whether the current tumble is past its switch (the plan's e₁ branch).
    switched: bool,
    /// When the current tumble began seating its box, s.
    seating: Option<f64>,
    /// Whether θ̂ stands still while the box is seated.
    still: Stillness,
    /// The plan's grasp point along the box from e₀, m.
    planned_grasp: f64,
    /// The circle the grasp point traces about e₀ in the current tumble's up phase (x–z).
    arc: Option<ArcFit>,
    /// The seat's re-anchoring: e₀'s x (world, m) and the grasp's distance along the box
    /// from it (m), as believed and as the arc fit found them.
    anchor: Option<([f64; 2], [f64; 2])>,
}

impl Tumble {
    /// `tumbles` tumbles (at most [`MAX_TUMBLES`]; at least one unless `stand_up`) of the
    /// believed box `belief` along `plan`, then a stand-up if `stand_up`, regrasping with
    /// `approach` between them.
    ///
    /// # Errors
    /// [`HydrusError::InvalidParams`] for a number of tumbles out of range.
    pub fn new(
        plan: &TumblePlan,
        belief: &BoxParams,
        tumbles: usize,
        stand_up: bool,
        approach: ApproachParams,
    ) -> Result<Self> {
        let least = usize::from(!stand_up);
        if !(least..=MAX_TUMBLES).contains(&tumbles) {
            return Err(HydrusError::invalid(
                "tumbles",
                tumbles,
                format!("must be in {least}..={MAX_TUMBLES}"),
            ));
        }
        Ok(Self {
            top_angle: plan.top_angle,
            release_angle: plan.release_angle,
            belief: belief.clone(),
            total: tumbles,
            stand_up,
            stood_up: None,
            approach,
            releases: Vec::new(),
            switches: Vec::new(),
            settings: plan.settings.clone(),
            switch_start: None,
            switched: false,
            seating: None,
            still: Stillness::default(),
            planned_grasp: plan.grasp_point.first().map_or(0.0, |p| p[0]),
            arc: None,
            anchor: None,
        })
    }

    /// Tumbles to fly in all.
    pub fn total(&self) -> usize {
        self.total
    }

    /// Whether the box being seated at θ̂ `theta` (rad) at `t` (s) stands on its end face: θ̂
    /// within the seat's tolerance of 90°, or standing still near it ([`Stillness`]).
    fn seated(&mut self, t: f64, theta: f64) -> bool {
        let half = std::f64::consts::FRAC_PI_2;
        let still = self.still.update(t, theta, &self.settings);
        theta >= half - self.settings.seat_tolerance_deg.to_radians() || still
    }

    /// Whether a stand-up follows the last tumble.
    pub fn stand_up(&self) -> bool {
        self.stand_up
    }

    /// Whether the current pivot is the final stand-up.
    pub(super) fn standing_up(&self) -> bool {
        self.stand_up && self.releases.len() >= self.total
    }
}

/// Whether θ̂ stands still near 90° while a box is seated: θ̂ averaged over blocks of
/// `seat_stall_time`, the mean of a block within `seat_stall_from_deg` of 90° and within
/// `seat_stall_deg` of the block's before. θ̂ is noisy by ±0.15° sample to sample; a leaning box
/// turns by about 0.3° in such a block.
#[derive(Debug, Clone, Default, PartialEq)]
struct Stillness {
    /// The current block's start (s), sum of θ̂ (rad) and count.
    block: Option<(f64, f64, u32)>,
    /// The last block's mean, rad.
    last: Option<f64>,
}

impl Stillness {
    /// Adds θ̂ `theta` (rad) at `t` (s); whether the block it ends stood still.
    fn update(&mut self, t: f64, theta: f64, seat: &TumbleParams) -> bool {
        let (start, sum, n) = self.block.get_or_insert((t, 0.0, 0));
        *sum += theta;
        *n += 1;
        if t - *start < seat.seat_stall_time {
            return false;
        }
        let mean = *sum / f64::from(*n);
        let near = mean >= std::f64::consts::FRAC_PI_2 - seat.seat_stall_from_deg.to_radians();
        let still =
            near && self.last.is_some_and(|m| (mean - m).abs() <= seat.seat_stall_deg.to_radians());
        self.block = None;
        self.last = Some(mean);
        still
    }
}

/// How far past 90° the table puts the plan's row of e₁ at 90°, rad (the table's angles rise
/// strictly; the mission looks up each branch on its side of the switch).
const SWITCH_GAP: f64 = 1e-9;

impl From<&TumblePlan> for PivotTable {
    /// The mission's lookup table of a tumble plan: its angles (e₁'s row at 90° moved
    /// [`SWITCH_GAP`] past it), grasp forces, grasp points (relative to where e₀ starts) and
    /// squeeze.
    fn from(plan: &TumblePlan) -> Self {
        let half = std::f64::consts::FRAC_PI_2;
        let angle = plan
            .angle
            .iter()
            .zip(&plan.edge)
            .map(|(a, e)| if *e == 1 && *a <= half { half + SWITCH_GAP } else { *a })
            .collect();
        Self {
            angle,
            grasp_force: plan.grasp_force.clone(),
            grasp_point: plan.grasp_point.clone(),
            squeeze: plan.squeeze_force.clone(),
        }
    }
}

impl MissionController {
    /// A tumble's pivot and lowering: as the pivot (θ_cmd at `pivot_rate_deg`, at most
    /// `lookahead_deg` ahead of θ̂, the planned force at θ̂) up to the seat, `seat_from_deg`
    /// short of 90°: θ_cmd holds at 90°, the tangential spring is off and the force leads e₀'s
    /// hold-back towards e₁'s by `seat_lead` of the step, until the box stands on its end face
    /// (θ̂ within `seat_tolerance_deg` of 90°, or standing still). There the force blends from
    /// the seat's to e₁'s branch over `switch_time` and θ_cmd goes on. The pivot ends when the
    /// CoG is over e₁ (on into `Lower`), the lowering as close to the release angle as the
    /// pivot ends short of 90°.
    pub(super) fn tumble_pivot(&mut self, t: f64, dt: f64) -> Setpoint {
        let half = std::f64::consts::FRAC_PI_2;
        let margin = (90.0 - self.params.end_angle_deg).max(0.0).to_radians();
        let cap = self.theta_est + self.params.lookahead_deg.to_radians();
        let pivot_rate = self.params.pivot_rate_deg.to_radians();
        let theta = self.theta_est;
        let grasp = self.grasp_from_encoders();
        let believed = [self.pivot.x, self.grasp_box[0]];
        let (pivot_z, b_z) = (self.pivot.z, self.grasp_box[1]);
        let est = &self.params.estimator;
        let Some(tb) = self.tumble.as_mut() else { unreachable!("a tumble's pivot") };
        let cfg = &tb.settings;
        let rate = if tb.switched { cfg.over_rate_deg.to_radians() } else { pivot_rate };
        let (top, release) = (tb.top_angle, tb.release_angle);
        let limit = if tb.switched { release } else { half };
        let next = (self.theta_cmd + rate * dt).min(cap).min(limit);
        let moving = next > self.theta_cmd;
        self.theta_cmd =
            if tb.switch_start.is_some() && !tb.switched { half } else { self.theta_cmd.max(next) };
        let lookup = if tb.switched {
            theta.clamp(half + SWITCH_GAP, release)
        } else {
            theta.clamp(0.0, half)
        };
        let (mut f_r, _, squeeze) = self.table.at(lookup);
        // Once begun, the seat and the dwell run to their end whatever θ̂ does (the box rocks
        // on its face).
        // Up to the seat the grasp point traces a circle about e₀; where the seat begins, the
        // fitted circle re-anchors e₀ and the grasp's place along the box (after a grasp from
        // flight both are believed where the box was meant to land: 1.2–1.5 cm off, θ̂ then
        // 0.75° low on the face).
        let arc = tb.arc.get_or_insert_with(|| {
            ArcFit::from_params([believed[0], pivot_z], believed[1].hypot(b_z), est)
        });
        if !tb.switched && tb.seating.is_none() {
            arc.update([grasp.x, grasp.z]);
            if theta >= half - cfg.seat_from_deg.to_radians() {
                tb.seating = Some(t);
                let (c, r) = arc.estimate();
                tb.anchor = arc
                    .determined(est)
                    .then(|| (believed, [c[0], (r * r - b_z * b_z).max(0.0).sqrt()]));
            }
        }
        // The seat's lead comes in and the tangential spring goes out over its ramp: stopped
        // at once, the robot's momentum along the arc pressed the box by 1 N.
        let ramp = tb.seating.map_or(0.0, |t0| {
            if cfg.seat_ramp_time > 0.0 { smoothstep((t - t0) / cfg.seat_ramp_time) } else { 1.0 }
        });
        let (f_face, _, _) = self.table.at(half);
        let (f_over, _, _) = self.table.at(half + SWITCH_GAP);
        let lead = cfg.seat_lead * ramp;
        let switch_time = cfg.switch_time;
        // The switch's force step, from e₀'s branch at 90° to e₁'s.
        let step = [f_over[0] - f_face[0], f_over[1] - f_face[1]];
        let toward_e1 = |share: f64| [f_face[0] + step[0] * share, f_face[1] + step[1] * share];
        if tb.seating.is_some() && tb.switch_start.is_none() {
            f_r = [f_r[0] + step[0] * lead, f_r[1] + step[1] * lead];
            if tb.seated(t, theta) {
                tb.switch_start = Some(t);
            }
        }
        let mut anchor_yaw = false;
        // The re-anchoring comes in over the seat's ramp (a step would move the set point).
        let anchored = tb
            .anchor
            .filter(|_| !tb.switched)
            .map(|(a, b)| [a[0] + (b[0] - a[0]) * ramp, a[1] + (b[1] - a[1]) * ramp]);
        if let Some(t0) = tb.switch_start.filter(|_| !tb.switched) {
            let s = if switch_time > 0.0 { smoothstep((t - t0) / switch_time) } else { 1.0 };
            f_r = toward_e1(lead + (1.0 - lead) * s);
            if s >= 1.0 {
                tb.switched = true;
                tb.seating = None;
                tb.switches.push((t0, t));
                // Standing on its end face the box is held in yaw by the ground, and so is the
                // robot that holds it: a yaw reference still off by the 2–3° the pivot left
                // (the box on one corner of e₀ after a grasp from flight) would push the box's
                // yaw through the whole lowering, and twist it about e₁'s corner near its end.
                anchor_yaw = true;
            }
        }
        let (switched, seating) = (tb.switched, tb.seating.is_some());
        if let Some([x, b]) = anchored {
            self.pivot.x = x;
            self.grasp_box[0] = b;
        }
        if anchor_yaw {
            self.yaw = self.inter.flight().estimate().attitude.euler_angles().2;
        }
        // Seated, the tangential spring is out (its set point's error would press the standing
        // box) and the admittance gives way only towards the face: the box lands on it at the
        // lead's 1 cm/s and pushes back, and an admittance that followed that push pulled it
        // off the face again (it rebounded 0.15° and landed two or three times in the blend).
        let spring = self.params.polar_stiffness[1];
        self.inter.tangential = seating
            .then_some(Tangential { stiffness: spring * (1.0 - ramp), towards: -Vector3::x() });
        let v = if seating { Vector3::zeros() } else { self.plan_velocity(moving, rate) };
        if self.phase == Phase::Pivot && switched && self.theta_est >= top {
            self.enter(Phase::Lower, t);
        } else if self.phase == Phase::Lower && self.theta_est >= release - margin {
            self.hold = Some(self.tumble_cog_at(self.theta_cmd));
            self.tumble_released(t);
            self.enter(Phase::Release, t);
        }
        let position = self.tumble_cog_at(self.theta_cmd);
        self.setpoint(position, v, &self.q_grasp, Some(f_r), squeeze)
    }

    /// Tumbles the box along `table` (a [`TumblePlan`]'s, [`PivotTable::from`]) as `tumble`
    /// says instead of pivoting it upright; the online estimation is switched off.
    ///
    /// # Errors
    /// Those of [`PivotTable::validate`]; [`HydrusError::InvalidParams`] for a table that does
    /// not reach the release angle.
    pub fn with_tumble(mut self, table: PivotTable, tumble: Tumble) -> Result<Self> {
        table.validate()?;
        let last = table.angle.last().copied().unwrap_or(0.0);
        if (last - tumble.release_angle).abs() > 1e-9 {
            return Err(HydrusError::invalid(
                "tumble.release_angle",
                tumble.release_angle,
                format!("the table ends at {last} rad"),
            ));
        }
        self.table = table;
        self.estimation = None;
        self.tumble = Some(tumble);
        Ok(self)
    }

    /// The CoG set point at box angle `theta` (rad; [`Self::cog_at`]) with the grasp where the
    /// switch found it along the box, world, m.
    fn tumble_cog_at(&self, theta: f64) -> Vector3<f64> {
        let shift = self.tumble.as_ref().map_or(0.0, |tb| self.grasp_box[0] - tb.planned_grasp);
        self.cog_at(theta) + Vector3::new(theta.cos(), 0.0, theta.sin()) * shift
    }

    /// The largest box angle of the plan, rad: 90°, or a tumble's release angle.
    pub(super) fn angle_max(&self) -> f64 {
        self.tumble.as_ref().map_or(std::f64::consts::FRAC_PI_2, |tb| tb.release_angle)
    }

    /// The tumble's state (`None` for a pivot mission).
    pub fn tumble_state(&self) -> Option<&Tumble> {
        self.tumble.as_ref()
    }

    /// World position of the tumble's second edge e₁, m (the box along world +x).
    pub(super) fn edge_one(&self, height: f64) -> Vector3<f64> {
        self.pivot - Vector3::new(height, 0.0, 0.0)
    }

    /// The pivot edge the box turns about now, world, m: e₁ once the switch is over.
    pub(super) fn active_edge(&self) -> Vector3<f64> {
        match &self.tumble {
            Some(tb) if tb.switched => self.edge_one(tb.belief.height),
            _ => self.pivot,
        }
    }

    /// θ̂ about e₁ from the grasp point `g` relative to e₀ (world, m) once the switch is over;
    /// `theta0` (rad, about e₀) before it.
    pub(super) fn tumble_theta(&self, g: Vector3<f64>, theta0: f64) -> f64 {
        match &self.tumble {
            Some(tb) if tb.switched => {
                let h = tb.belief.height;
                let (gx, gz) = (g.x + h, g.z);
                let (bx, bz) = (self.grasp_box[0], self.grasp_box[1] - h);
                gz.atan2(gx) - bz.atan2(bx)
            }
            _ => theta0,
        }
    }

    /// The lowering reached the release at `t`: counts the tumble and, with more to go, sets
    /// the grasp from flight of the laid box's far end to follow the retreat.
    pub(super) fn tumble_released(&mut self, t: f64) {
        let (theta, pivot) = (self.theta_est, self.pivot);
        let Some(tb) = self.tumble.as_mut() else { return };
        tb.releases.push((t, theta, pivot));
        if tb.releases.len() >= tb.total && !tb.stand_up {
            return;
        }
        let b = &tb.belief;
        // Laid L + H towards −x: its centre H + L/2 behind where e₀ was.
        let pose = BoxPose {
            x: pivot.x - b.height - b.length / 2.0,
            y: pivot.y,
            yaw: 0.0,
            upright: false,
        };
        self.chain = Some(Chain {
            belief: b.clone(),
            pose,
            end: BoxEnd::Far,
            params: tb.approach.clone(),
            then_pivot: true,
        });
    }

    /// The next tumble's geometry once its grasp from flight starts: e₀ moves `L + H` towards
    /// −x and the box angle starts again from 0.
    pub(super) fn next_tumble(&mut self) {
        let Some(tb) = &self.tumble else { return };
        self.pivot.x -= tb.belief.length + tb.belief.height;
        self.grasp_box[0] = tb.planned_grasp;
        self.theta_cmd = 0.0;
        self.theta_est = 0.0;
        self.settled_since = None;
        self.ready = false;
        if let Some(tb) = self.tumble.as_mut() {
            tb.switch_start = None;
            tb.switched = false;
            tb.seating = None;
            tb.still = Stillness::default();
            tb.arc = None;
            tb.anchor = None;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seat() -> TumbleParams {
        TumbleParams {
            seat_stall_deg: 0.1,
            seat_stall_time: 1.0,
            seat_stall_from_deg: 1.5,
            ..TumbleParams::default()
        }
    }

    /// θ̂ at 1 kHz from `theta(t)` (deg) with ±0.15° of deterministic jitter; the first time it
    /// stood still, s.
    fn first_still(theta: impl Fn(f64) -> f64, until: f64) -> Option<f64> {
        let (mut s, seat) = (Stillness::default(), seat());
        (0..(until * 1000.0) as usize).find_map(|k| {
            let t = k as f64 * 1e-3;
            let jitter = 0.15 * (k as f64 * 0.7).sin();
            s.update(t, (theta(t) + jitter).to_radians(), &seat).then_some(t)
        })
    }

    #[test]
    fn a_box_standing_still_near_its_face_is_seated_after_two_blocks_and_a_turning_one_never() {
        // Standing at 89.5° (a θ̂ biased 0.5° low): the second block's mean is the first's.
        let t = first_still(|_| 89.5, 10.0).expect("a still θ̂ is seated");
        assert!((t - 2.0).abs() < 0.01, "seated at {t} s");
        // Turning at the lead's 0.3°/s: 0.3° between block means, never still.
        assert_eq!(first_still(|t| 87.0 + 0.3 * t, 9.0), None);
        // Still but 2° short of 90°: outside `stall_from_deg`, the box leans.
        assert_eq!(first_still(|_| 88.0, 10.0), None);
        // Just slow enough: 0.09° per block.
        assert!(first_still(|t| 89.0 + 0.09 * t, 5.0).is_some());
    }
}
