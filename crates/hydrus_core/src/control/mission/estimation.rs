//! The box angle θ̂ the mission follows, and the online estimation of the pivot and the box's
//! moment with the re-planning on it (docs/physics.md §8.7).

use nalgebra::Vector3;

use super::phases::Phase;
use super::profile::{AngleSource, Estimation};
use super::table::PivotTable;
use super::{MissionController, MissionParams};
use crate::control::pivot_estimator::PivotEstimator;
use crate::error::Result;
use crate::params::{BoxParams, Params};
use crate::planning::{PlanOptions, plan_pivot};

/// The hover must have lasted this long before its forces feed the moment fit, s (the same
/// window as the hover's settling, [`super::phases::SETTLE_WINDOW`]).
const HOVER_SETTLED: f64 = super::phases::SETTLE_WINDOW;

/// The moment fit takes forces only above this fraction of the take-off angle (below it the
/// box has barely left the ground, which still carries most of it).
const FORCE_FIT_FROM_TAKEOFF: f64 = 0.5;

/// A moment estimate may re-plan once it rests on this many force samples.
const MOMENT_SAMPLES_TO_REPLAN: usize = 8;

/// Time constant of the low-pass on the unexplained grasp force the pivot adds to its plan, s
/// (ten moment samples: one noisy sample past the gate moves the force target little).
const UNEXPLAINED_TIME_CONSTANT: f64 = 0.2;

/// What the estimation needs besides the estimator: the believed box and the planner's options
/// to re-plan with, the grasp point on the flat box and the moment of the current plan.
pub(super) struct Estimator {
    pub(super) estimator: PivotEstimator,
    /// Observe only, or re-plan too.
    mode: Estimation,
    belief: BoxParams,
    options: PlanOptions,
    /// Sum and count of the grasp-point samples on the ground (the box flat), world x–z, m.
    ground: ([f64; 2], usize),
    /// The current plan's pivot (x, z), grasp radius, m, and `m a`, kg·m.
    pub(super) planned: ([f64; 2], f64, f64),
    pub(super) replans: usize,
    /// The low-passed unexplained grasp force on the box (x, z), N
    /// ([`PivotEstimator::unexplained_force`]): the pivot's force target adds it.
    pub(super) unexplained: [f64; 2],
    /// Whether the arc fit has called the edge sliding.
    slid: bool,
}

/// A new plan from the estimate: its table, pivot (world x, z) and grasp point in box
/// coordinates.
struct Replan {
    table: PivotTable,
    pivot: [f64; 2],
    grasp_box: [f64; 2],
}

impl Estimator {
    /// The estimator for the grasp at box coordinates `grasp_box` about `pivot` (world x, z)
    /// on the believed box, its prior the believed pivot, grasp radius and gravity moment.
    pub(super) fn new(
        params: &MissionParams,
        belief: &BoxParams,
        options: PlanOptions,
        pivot: [f64; 2],
        grasp_box: [f64; 2],
        mode: Estimation,
    ) -> Result<Self> {
        belief.validate()?;
        let radius = grasp_box[0].hypot(grasp_box[1]);
        let ma = belief.mass * belief.length / 2.0;
        let mb = belief.mass * belief.height / 2.0;
        let estimator =
            PivotEstimator::new(&params.estimator, pivot, radius, [ma, mb], options.gravity)?;
        Ok(Self {
            estimator,
            mode,
            belief: belief.clone(),
            options,
            ground: ([0.0, 0.0], 0),
            planned: (pivot, radius, ma),
            replans: 0,
            unexplained: [0.0; 2],
            slid: false,
        })
    }

    /// The box of the grasp point `(a, b)` in box coordinates and moment term `ma` kg·m: the
    /// believed box with length `a + grasp_from_end`, height `2 b` and mass `ma / (length / 2)`.
    pub(super) fn box_of(&self, grasp_box: [f64; 2], ma: f64) -> BoxParams {
        let length = grasp_box[0] + self.options.grasp_from_end;
        BoxParams {
            length,
            height: 2.0 * grasp_box[1],
            mass: ma / (length / 2.0),
            ..self.belief.clone()
        }
    }

    /// The angle of the grasp point about `pivot` when the box lay flat (the mean of its
    /// estimates on the ground; the plan's `grasp_box` before the ground phase has any), rad.
    /// θ̂ is the grasp point's angle from there, so a wrong pivot scales θ̂ by the ratio of the
    /// radii instead of offsetting it.
    fn start_angle(&self, pivot: [f64; 2], grasp_box: [f64; 2]) -> f64 {
        match self.ground {
            (sum, n) if n > 0 => (sum[1] / n as f64 - pivot[1]).atan2(sum[0] / n as f64 - pivot[0]),
            _ => grasp_box[1].atan2(grasp_box[0]),
        }
    }

    /// Feeds the estimator the grasp point `g` (world x, z) and the force on the box `f_box`
    /// (world) in `phase`, `elapsed` s into it, at θ̂ = `theta` and time `t`; returns whether
    /// anything was learnt from the turning box (the estimate may then re-plan).
    fn observe(
        &mut self,
        phase: Phase,
        elapsed: f64,
        g: [f64; 2],
        f_box: Vector3<f64>,
        theta: f64,
        takeoff: f64,
        t: f64,
    ) -> bool {
        match phase {
            Phase::Ground => {
                if g.iter().all(|v| v.is_finite()) {
                    self.ground.0[0] += g[0];
                    self.ground.0[1] += g[1];
                    self.ground.1 += 1;
                }
                false
            }
            // A push across the box (a force on the grasp across the pivot plane) moves the
            // grasp point out of the plane of its arc: nothing is learnt while it lasts.
            _ if phase.carries_box() && (-f_box.y).abs() > self.estimator.lateral_force() => true,
            _ if phase.carries_box() => {
                self.estimator.observe_grasp(g);
                let settled =
                    phase == Phase::Pivot || (phase == Phase::Hover && elapsed >= HOVER_SETTLED);
                if settled && theta > FORCE_FIT_FROM_TAKEOFF * takeoff {
                    self.estimator.observe_force(g, [f_box.x, f_box.z], theta, t);
                }
                true
            }
            _ => false,
        }
    }

    /// The plan for the estimate when it has moved beyond `replan_distance` (or the moment by
    /// `replan_moment_fraction`) from the current plan's geometry and mass, and the planner
    /// accepts it; `grasp_box` is the current plan's grasp point.
    fn replan(&mut self, params: &MissionParams, grasp_box: [f64; 2]) -> Option<Replan> {
        let e = self.estimator.estimate();
        let ma = self.estimator.moment().estimate()[0];
        let (pivot0, radius0, ma0) = self.planned;
        let moved = e.usable
            && ((e.pivot[0] - pivot0[0]).hypot(e.pivot[1] - pivot0[1]) > params.replan_distance
                || (e.radius - radius0).abs() > params.replan_distance);
        let heavier = self.estimator.conditioned()
            && self.estimator.moment().samples() >= MOMENT_SAMPLES_TO_REPLAN
            && (ma - ma0).abs() > params.replan_moment_fraction * ma0.abs();
        if !(moved || heavier) {
            return None;
        }
        let (pivot, radius) = if e.usable { (e.pivot, e.radius) } else { (pivot0, radius0) };
        // The grasp point on the flat box seen from the estimated pivot, at the fitted radius.
        let (sum, n) = self.ground;
        let phi = if n > 0 {
            (sum[1] / n as f64 - pivot[1]).atan2(sum[0] / n as f64 - pivot[0])
        } else {
            grasp_box[1].atan2(grasp_box[0])
        };
        let (a, b_half) = (radius * phi.cos(), radius * phi.sin());
        if !(a > 0.0 && b_half > 0.0) {
            return None;
        }
        let ma = if heavier { ma } else { ma0 };
        let b = self.box_of([a, b_half], ma);
        // A geometry the planner refuses (or a box outside its ranges) keeps the current plan.
        let plan = b.validate().and_then(|()| plan_pivot(&b, &self.options)).ok()?;
        let table = PivotTable::from(&plan);
        table.validate().ok()?;
        self.planned = (pivot, radius, ma);
        self.replans += 1;
        Some(Replan { table, pivot, grasp_box: [a, b_half] })
    }
}

impl MissionController {
    /// The grasp midpoint from the estimated pose and the encoder shape (forward kinematics at
    /// the joint encoders), world, m.
    pub(super) fn grasp_from_encoders(&self) -> Vector3<f64> {
        let f = self.inter.flight();
        let c = f.configuration();
        let e = f.estimate();
        match &c.ee_positions {
            Some(ee) => {
                let mid = (ee[0] + ee[1]) / 2.0;
                let in_c = crate::model::rot_z(c.cog_yaw).transpose() * (mid - c.cog);
                e.cog + e.attitude * in_c
            }
            None => e.cog + e.attitude * self.grasp_in_c,
        }
    }

    /// One estimation step (before the phase logic): feeds the estimator in the phases where
    /// the box is held and turning, and with [`Estimation::Replan`] re-plans when the estimate
    /// has moved far enough; `dt` s is the time since the last update.
    pub(super) fn estimate_step(&mut self, t: f64, dt: f64) {
        let phase = self.phase;
        let elapsed = self.elapsed(t);
        let g = self.grasp_from_encoders();
        let f_box = -self.inter.force_estimate();
        let theta = self.theta_est;
        let takeoff = self.params.takeoff_angle_deg.to_radians();
        let Some(est) = self.estimation.as_mut() else { return };
        let learnt = est.observe(phase, elapsed, [g.x, g.z], f_box, theta, takeoff, t);
        // The arc fit assumes a fixed edge: a grasp point that leaves its circle is a slide.
        if est.estimator.arc().sliding() {
            self.faults.detect_edge_slide(t);
            est.slid = true;
        }
        // Only the pivot of a re-planning mission adds the unexplained force to its target (an
        // observing robot of a cooperative mission carries a share of the box's moment, which
        // its fit does not explain), and only about an edge that has not slid (the moment's arm
        // is then no longer known); elsewhere it decays.
        let acts = phase == Phase::Pivot && est.mode == Estimation::Replan && !est.slid;
        let target = if acts { est.estimator.unexplained_force() } else { [0.0; 2] };
        let k = 1.0 - (-dt / UNEXPLAINED_TIME_CONSTANT).exp();
        for (u, v) in est.unexplained.iter_mut().zip(target) {
            *u += k * (v - *u);
        }
        if !learnt || est.mode != Estimation::Replan {
            return;
        }
        if let Some(r) = est.replan(&self.params, self.grasp_box) {
            self.table = r.table;
            self.pivot = Vector3::new(r.pivot[0], self.pivot.y, r.pivot[1]);
            self.grasp_box = r.grasp_box;
        }
    }

    /// θ̂: the commanded angle on the schedule ([`AngleSource::Schedule`]), else from the
    /// robot's estimated pose and the box geometry: the grasp midpoint is where the CoG
    /// estimate and the estimated attitude put it; the box angle follows from where that point
    /// lies on its circle about the pivot edge.
    ///
    /// With estimation the grasp point comes from the encoder shape
    /// ([`Self::grasp_from_encoders`]) and the pivot and grasp point are the current plan's
    /// (the estimated ones once re-planned).
    pub(super) fn estimate_theta(&self) -> f64 {
        if self.profile.angle == AngleSource::Schedule {
            return self.theta_cmd;
        }
        if let Some(est) = &self.estimation {
            let g = self.grasp_from_encoders() - self.pivot;
            let start = est.start_angle([self.pivot.x, self.pivot.z], self.grasp_box);
            return g.z.atan2(g.x) - start;
        }
        let e = self.inter.flight().estimate();
        let g = e.cog + e.attitude * self.grasp_in_c - self.pivot;
        let theta0 = g.z.atan2(g.x) - self.grasp_box[1].atan2(self.grasp_box[0]);
        self.tumble_theta(g, theta0)
    }
}
