//! Scoring one candidate: the grasp frame, the box-collision check, the hover thrust and joint
//! statics under every load step, the four terms of J and the reason a candidate fails, and
//! the reference scales that make the terms dimensionless.

use nalgebra::{Vector2, Vector3};
use smallvec::SmallVec;

use super::geometry::BoxStrip;
use super::options::{AuthorityCombine, GraspLoad, GraspOptions};
use super::results::{GraspCandidates, GraspReason, ReferenceScales};
use crate::error::{HydrusError, Result};
use crate::model::{Configuration, Infeasibility, JointStatics, RobotModel, rot_z};

/// Per-worker scratch (one reused configuration and statics result).
#[derive(Default)]
pub(super) struct Scratch {
    pub(super) cfg: Configuration,
    pub(super) statics: Option<JointStatics>,
}

/// One evaluated candidate (row of [`GraspCandidates`]).
#[derive(Debug, Clone)]
pub(super) struct Row {
    pub(super) score: f64,
    pub(super) terms: [f64; 4],
    pub(super) var: f64,
    pub(super) authority: [f64; 3],
    pub(super) tsum: f64,
    pub(super) tvar: f64,
    pub(super) thrust: SmallVec<[f64; 8]>,
    pub(super) torque: SmallVec<[f64; 8]>,
    pub(super) cog_offset: f64,
    pub(super) load: usize,
    pub(super) reason: Option<GraspReason>,
}

impl Row {
    pub(super) fn empty(n: usize, reason: Option<GraspReason>) -> Self {
        Self {
            score: f64::NAN,
            terms: [f64::NAN; 4],
            var: f64::NAN,
            authority: [f64::NAN; 3],
            tsum: f64::NAN,
            tvar: f64::NAN,
            thrust: SmallVec::from_elem(f64::NAN, n),
            torque: SmallVec::from_elem(f64::NAN, n - 1),
            cog_offset: f64::NAN,
            load: 0,
            reason,
        }
    }
}

/// Everything a candidate evaluation needs.
pub(super) struct Ctx<'a> {
    pub(super) model: &'a RobotModel,
    pub(super) strip: Option<BoxStrip>,
    pub(super) loads: &'a [GraspLoad],
    pub(super) scales: &'a ReferenceScales,
    pub(super) opts: &'a GraspOptions,
}

pub(super) fn variance(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n
}

/// The grasp frame of an evaluated configuration: sphere midpoint m, unit e (x', away from the
/// box) and u (y', tail → head), and x' of the CoG (all in the root frame's plane).
pub(crate) fn grasp_frame(c: &Configuration) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>, f64) {
    let pos = c.ee_positions.expect("checked: the robot has end effectors");
    let (h, t) = (pos[0].xy(), pos[1].xy());
    let m = (h + t) / 2.0;
    let u = (h - t).normalize();
    let mut e = Vector2::new(-u.y, u.x);
    let mut xc = (c.cog.xy() - m).dot(&e);
    if xc < 0.0 {
        e = -e;
        xc = -xc;
    }
    (m, e, u, xc)
}

/// The two spheres' forces on the robot for the grasp force `grasp_force` (x along `e`, z up,
/// N) on the box and the squeeze `squeeze` (N) along `u`, and their wrench about the CoG in
/// frame C (force, torque): the load of [`Ctx::evaluate`] and of the tumble's rotor check.
pub(crate) fn sphere_wrench(
    c: &Configuration,
    e: Vector2<f64>,
    u: Vector2<f64>,
    grasp_force: [f64; 2],
    squeeze: f64,
) -> ([Vector3<f64>; 2], Vector3<f64>, Vector3<f64>) {
    let pos = c.ee_positions.expect("checked: the robot has end effectors");
    let [fx, fz] = grasp_force;
    let e3 = Vector3::new(e.x, e.y, 0.0);
    let u3 = Vector3::new(u.x, u.y, 0.0);
    let base = e3 * (-fx / 2.0) + Vector3::new(0.0, 0.0, -fz / 2.0);
    let forces = [base + u3 * squeeze, base - u3 * squeeze];
    let f_root = forces[0] + forces[1];
    let cog = c.cog;
    let tau_root = (pos[0] - cog).cross(&forces[0]) + (pos[1] - cog).cross(&forces[1]);
    let rc = rot_z(c.cog_yaw);
    (forces, rc.transpose() * f_root, rc.transpose() * tau_root)
}

impl Ctx<'_> {
    /// Whether a link, arm or guard touches the box strip (or the CoG sits over the grasp line).
    fn box_collision(
        &self,
        c: &Configuration,
        m: Vector2<f64>,
        e: Vector2<f64>,
        u: Vector2<f64>,
        xc: f64,
    ) -> bool {
        let Some(strip) = self.strip else { return false };
        if xc < 1e-9 {
            return true;
        }
        let p = self.model.params();
        let to = |v: Vector2<f64>| Vector2::new((v - m).dot(&e), (v - m).dot(&u));
        let n = c.n_links();
        let r = self.opts.beam_radius;
        let end = |i: usize| {
            c.link_origins[i].xy()
                + Vector2::new(c.link_yaws[i].cos(), c.link_yaws[i].sin()) * p.link_length
        };
        for i in 0..n {
            if strip.segment_distance(to(c.link_origins[i].xy()), to(end(i))) < r {
                return true;
            }
            if strip.point_distance(to(c.rotor_positions_root[i].xy())) < p.rotor_guard_radius {
                return true;
            }
        }
        let pos = c.ee_positions.expect("checked");
        strip.segment_distance(to(c.link_origins[0].xy()), to(pos[0].xy())) < r
            || strip.segment_distance(to(end(n - 1)), to(pos[1].xy())) < r
    }

    /// The candidate `q` scored under every load: the first failing step, else the
    /// worst-scoring one.
    pub(super) fn evaluate(&self, q: &[f64], s: &mut Scratch) -> Result<Row> {
        let model = self.model;
        let p = model.params();
        let n = model.n_links();
        let zero = Vector3::zeros();
        model.evaluate_into(q, zero, zero, &mut s.cfg)?;
        let (m, e, u, xc) = grasp_frame(&s.cfg);
        let geometric = match s.cfg.infeasibility {
            Some(Infeasibility::JointLimit { .. }) => Some(GraspReason::JointLimit),
            Some(Infeasibility::SelfCollision { .. }) => Some(GraspReason::SelfCollision),
            _ => self.box_collision(&s.cfg, m, e, u, xc).then_some(GraspReason::BoxCollision),
        };
        let (lo, hi) =
            (p.thrust_min + self.opts.thrust_margin, p.thrust_max - self.opts.thrust_margin);
        let w = &self.opts.weights;
        let mut reported: Option<Row> = None;
        for (k, load) in self.loads.iter().enumerate() {
            let (forces, f_c, tau_c) =
                sphere_wrench(&s.cfg, e, u, load.grasp_force, load.squeeze_force);
            model.evaluate_into(q, f_c, tau_c, &mut s.cfg)?;
            let c = &s.cfg;
            let mut reason = geometric;
            if reason.is_none() {
                reason = match c.infeasibility {
                    Some(Infeasibility::SingularAllocation) => {
                        Some(GraspReason::SingularAllocation)
                    }
                    Some(Infeasibility::ThrustOutOfLimits { .. }) => {
                        Some(GraspReason::ThrustOutOfLimits)
                    }
                    _ if c.hover_thrust.iter().any(|f| *f < lo || *f > hi) => {
                        Some(GraspReason::ThrustOutOfLimits)
                    }
                    _ => None,
                };
            }
            let statics = s.statics.get_or_insert_with(|| JointStatics {
                torque: Vec::with_capacity(n),
                hover_thrust: Vec::with_capacity(n),
                tilt_force: Vector3::zeros(),
            });
            let singular = matches!(c.infeasibility, Some(Infeasibility::SingularAllocation));
            let torque_ok = !singular && model.joint_torques_into(c, &forces, statics).is_ok();
            let mut row = Row::empty(n, reason);
            row.cog_offset = xc;
            row.load = k;
            row.thrust = SmallVec::from_slice(&c.hover_thrust);
            row.var = c.thrust_variance;
            row.authority = c.authority;
            if torque_ok {
                row.torque = SmallVec::from_slice(&statics.torque);
                row.tsum = statics.torque.iter().map(|t| t * t).sum();
                row.tvar = variance(&statics.torque);
                if row.reason.is_none() && statics.torque.iter().any(|t| t.abs() > p.joint_effort) {
                    row.reason = Some(GraspReason::TorqueLimit);
                }
            } else if row.reason.is_none() {
                row.reason = Some(GraspReason::SingularAllocation);
            }
            let sc = self.scales;
            let ratios = (0..3)
                .filter(|&a| sc.authority[a] > 0.0)
                .map(|a| row.authority[a] / sc.authority[a]);
            let mt = match self.opts.authority_combine {
                AuthorityCombine::Mean => {
                    let (sum, cnt) = ratios.fold((0.0, 0usize), |(s, c), r| (s + r, c + 1));
                    sum / cnt as f64
                }
                AuthorityCombine::Min => ratios.fold(f64::INFINITY, f64::min),
            };
            row.terms =
                [row.var / sc.thrust_var, mt, row.tsum / sc.torque_sum, row.tvar / sc.torque_var];
            row.score = w.thrust_var * row.terms[0] - w.authority * row.terms[1]
                + w.torque_sum * row.terms[2]
                + w.torque_var * row.terms[3];
            // Report the first failing step, else the worst-scoring one.
            reported = Some(match reported {
                None => row,
                Some(prev) if prev.reason.is_some() => prev,
                Some(_) if row.reason.is_some() => row,
                Some(prev) if prev.score >= row.score || row.score.is_nan() => prev,
                Some(_) => row,
            });
            if geometric.is_some() || reported.as_ref().is_some_and(|r| r.reason.is_some()) {
                // Every step fails for the same geometric reason, or this step failed: it is
                // the one reported whatever the later steps give.
                break;
            }
        }
        Ok(reported.expect("at least one load"))
    }
}

/// The reference scales for `model` (see the module docs).
pub fn reference_scales(
    model: &RobotModel,
    reference_q: Option<&[f64]>,
) -> Result<ReferenceScales> {
    let p = model.params();
    let n = model.n_links();
    let nj = n - 1;
    let q_ref: Vec<f64> = match reference_q {
        Some(q) => q.to_vec(),
        None => p.default_shape(),
    };
    let c = model.at(&q_ref, Vector3::zeros(), Vector3::zeros()).map_err(|e| match e {
        HydrusError::InvalidParams { value, reason, .. } => {
            HydrusError::InvalidParams { field: "reference_q".into(), value, reason }
        }
        other => other,
    })?;
    if let Some(r) = &c.infeasibility {
        return Err(HydrusError::invalid(
            "reference_q",
            format!("{q_ref:?}"),
            format!("the reference configuration cannot hover ({r}); pass a feasible one"),
        ));
    }
    let authority = c.authority.map(|a| if a > 1e-9 { a } else { 0.0 });
    if authority.iter().all(|a| *a == 0.0) {
        return Err(HydrusError::invalid(
            "reference_q",
            format!("{q_ref:?}"),
            "has no control authority",
        ));
    }
    Ok(ReferenceScales {
        thrust_var: ((p.thrust_max - p.thrust_min) / 2.0).powi(2),
        authority,
        torque_sum: nj as f64 * p.joint_effort.powi(2),
        torque_var: p.joint_effort.powi(2),
        reference_q: q_ref,
    })
}

impl GraspCandidates {
    /// Appends candidate `q` (on grid point `grid_point`, its contact residual
    /// `separation_error` m) with its evaluated `row`.
    pub(super) fn push_row(
        &mut self,
        q: &[f64],
        grid_point: usize,
        separation_error: f64,
        row: Row,
    ) {
        self.q.extend_from_slice(q);
        self.grid_point.push(grid_point);
        self.separation_error.push(separation_error);
        self.score.push(row.score);
        self.terms.push(row.terms);
        self.thrust_variance.push(row.var);
        self.authority.push(row.authority);
        self.torque_sum.push(row.tsum);
        self.torque_variance.push(row.tvar);
        self.hover_thrust.extend_from_slice(&row.thrust);
        self.joint_torque.extend_from_slice(&row.torque);
        self.cog_offset.push(row.cog_offset);
        self.load_index.push(row.load);
        self.reason.push(row.reason);
    }
}
