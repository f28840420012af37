//! Interaction control (paper Sec. VI): joint-space impedance and task-space admittance around
//! the flight controller, without changing its structure.
//!
//! **Joint impedance** (VI-A): `τ = τ_d + K_τ (q_d − q̂) + D_τ (q̇_d − q̇̂)` with `q̇_d = 0`, where
//! `τ_d` is the static torque (5) at `q_d` that makes both end effectors press on the held
//! object with the commanded squeeze (and holds the shape against the rotor drag moments),
//! limited by the servo effort limit. It drives the servos in torque mode from the encoders.
//!
//! **Task-space admittance** (VI-B) in x and z with `M_x = 0`:
//! `D_x ṗ_ref = K_x (p_d(t) − p̂) − (f_d(t) − f̂)`, integrated into the position and velocity
//! references of the position controller. `f̂` is the sum of the two end-effector FT readings
//! in the world frame (the contact force **on the robot**), low-pass filtered; `f_d` is the
//! planned force on the robot (the sum of the reference's `ee_force`), `p_d` its position.
//! With `K_x = 0` the robot moves with `ṗ = (f̂ − f_d)/D_x` and stays where it is left.
//!
//! **Constraint-frame admittance** ([`AdmittanceFrame::PivotPolar`]): the same law in the polar
//! frame of a pivot, about the centre [`InteractionController::polar_centre`] (the centre of the
//! circle the CoG moves on while the box turns): the radial axis `e_r = (p̂ − c)/|p̂ − c|` in x–z
//! (the direction the box constrains) and the tangential axis `e_t = (−e_r,z, e_r,x)` (the
//! direction of increasing box angle). Each axis has its own K and D; the spring, the force
//! deviation and the speed limit act on the projections onto the axes, and the reference moves
//! along them. Without a centre the law falls back to x and z.

use nalgebra::{DMatrix, DVector, Vector3};
use serde::{Deserialize, Serialize};

use crate::control::flight::FlightController;
use crate::control::{Command, Controller, JointMode, Sensors};
use crate::error::{HydrusError, Result, check_non_negative, check_positive};
use crate::model::JointStatics;
use crate::params::Params;

/// Joint-impedance gains: stiffness and damping matrices ((n−1) × (n−1), row-major).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImpedanceParams {
    /// Stiffness K_τ, N·m/rad (row-major square matrix).
    pub stiffness: Vec<Vec<f64>>,
    /// Damping D_τ, N·m·s/rad.
    pub damping: Vec<Vec<f64>>,
}

impl ImpedanceParams {
    /// Diagonal gains for `n_joints` joints.
    pub fn diagonal(n_joints: usize, k: f64, d: f64) -> Self {
        let diag = |v: f64| {
            (0..n_joints)
                .map(|i| (0..n_joints).map(|j| if i == j { v } else { 0.0 }).collect())
                .collect()
        };
        Self { stiffness: diag(k), damping: diag(d) }
    }

    /// Checks the gains without a joint count: both square of the same size, finite, PSD.
    fn validate_values(&self) -> Result<()> {
        let n = self.stiffness.len();
        if n == 0 {
            return Err(HydrusError::invalid(
                "impedance.stiffness",
                "[]",
                "needs one row per joint (at least one)",
            ));
        }
        Self::matrix("impedance.stiffness", &self.stiffness, n)?;
        Self::matrix("impedance.damping", &self.damping, n)?;
        Ok(())
    }

    fn matrix(field: &str, m: &[Vec<f64>], n: usize) -> Result<DMatrix<f64>> {
        if m.len() != n || m.iter().any(|r| r.len() != n) {
            return Err(HydrusError::invalid(
                field,
                format!("{m:?}"),
                format!("expected a {n}×{n} matrix"),
            ));
        }
        let out = DMatrix::from_fn(n, n, |i, j| m[i][j]);
        if !out.iter().all(|v| v.is_finite()) {
            return Err(HydrusError::invalid(field, format!("{m:?}"), "must be finite"));
        }
        let sym = (&out + out.transpose()) * 0.5;
        if sym.symmetric_eigenvalues().min() < 0.0 {
            return Err(HydrusError::invalid(
                field,
                format!("{m:?}"),
                "must be positive semidefinite",
            ));
        }
        Ok(out)
    }
}

/// The axes the admittance acts along.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AdmittanceFrame {
    /// World x and z (the paper's form): axis 0 is x, axis 1 is z.
    #[default]
    WorldXz,
    /// The pivot's polar frame: axis 0 is radial (away from the pivot), axis 1 tangential (the
    /// direction of increasing box angle), about [`InteractionController::polar_centre`].
    PivotPolar,
}

impl AdmittanceFrame {
    /// The name used in parameter files (`"world_xz"`, `"pivot_polar"`).
    pub fn name(self) -> &'static str {
        match self {
            Self::WorldXz => "world_xz",
            Self::PivotPolar => "pivot_polar",
        }
    }
}

/// Task-space admittance parameters for two axes of the x–z plane (x and z, or radial and
/// tangential, per [`AdmittanceParams::frame`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdmittanceParams {
    /// The frame of the two axes (`world_xz`: x, z; `pivot_polar`: radial, tangential).
    pub frame: AdmittanceFrame,
    /// Which axes comply: `[x, z]` (or `[radial, tangential]`).
    pub axes: [bool; 2],
    /// Spring K per axis (x, z or radial, tangential), N/m; 0 allowed.
    pub stiffness: [f64; 2],
    /// Damping D per axis (x, z or radial, tangential), N·s/m (> 0).
    pub damping: [f64; 2],
    /// Time constant of the first-order FT filter, s.
    pub ft_time_constant: f64,
    /// Limit of the reference speed, m/s.
    pub max_speed: f64,
    /// Feed the measured force deviation `f̂ − f_d` of the compliant axes forward into the
    /// position loop, so that the reference alone moves the robot. Without it the position
    /// loop's own stiffness (M k_p ≈ 9 N/m with the lab's gains) lets a push displace the robot
    /// from the reference, and it springs back when the push ends.
    pub force_feedforward: bool,
    /// Force deviations smaller than this do not move the reference, N (sensor noise and
    /// residual dynamics would otherwise make the robot creep).
    pub force_deadband: f64,
}

impl Default for AdmittanceParams {
    fn default() -> Self {
        Self {
            frame: AdmittanceFrame::WorldXz,
            axes: [true, true],
            stiffness: [0.0, 0.0],
            damping: [20.0, 40.0],
            ft_time_constant: 0.05,
            max_speed: 0.5,
            force_feedforward: true,
            force_deadband: 0.3,
        }
    }
}

impl AdmittanceParams {
    fn validate(&self) -> Result<()> {
        for (k, axis) in ["x", "z"].into_iter().enumerate() {
            check_non_negative(&format!("admittance.stiffness[{axis}]"), self.stiffness[k])?;
            check_positive(&format!("admittance.damping[{axis}]"), self.damping[k])?;
        }
        check_non_negative("admittance.ft_time_constant", self.ft_time_constant)?;
        check_non_negative("admittance.force_deadband", self.force_deadband)?;
        check_positive("admittance.max_speed", self.max_speed)
    }
}

/// Interaction-control parameters; either part may be off (`None`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InteractionParams {
    /// Joint impedance (replaces the servos' position PD); `None` keeps the PD.
    pub impedance: Option<ImpedanceParams>,
    /// Task-space admittance; `None` leaves the position controller on the reference.
    pub admittance: Option<AdmittanceParams>,
}

impl Params for InteractionParams {
    const NAME: &'static str = "InteractionParams";

    /// Checks what does not depend on the robot; the impedance gains' length is checked
    /// against the joint count when the controller is built.
    fn validate(&self) -> Result<()> {
        self.check_ranges()?;
        if let Some(a) = &self.admittance {
            a.validate()?;
        }
        if let Some(i) = &self.impedance {
            i.validate_values()?;
        }
        Ok(())
    }
}

/// A first-order low-pass filter of a 3-vector, `y += (1 − e^{−dt/τ}) (x − y)`.
#[derive(Debug, Clone, PartialEq)]
pub struct LowPass3 {
    tau: f64,
    state: Option<Vector3<f64>>,
}

impl LowPass3 {
    /// A filter with time constant `tau` s (0: pass-through).
    pub fn new(tau: f64) -> Self {
        Self { tau, state: None }
    }

    /// Filters one sample taken `dt` s after the previous one; the first sample initialises.
    pub fn update(&mut self, x: Vector3<f64>, dt: f64) -> Vector3<f64> {
        let alpha = if self.tau > 0.0 { 1.0 - (-dt / self.tau).exp() } else { 1.0 };
        let y = match self.state {
            None => x,
            Some(s) => s + (x - s) * alpha,
        };
        self.state = Some(y);
        y
    }

    /// Sets the state (e.g. to start from a known force).
    pub fn reset(&mut self, x: Vector3<f64>) {
        self.state = Some(x);
    }
}

/// Names of the signals logged by [`InteractionController`] (after the flight controller's).
pub const INTERACTION_SIGNALS: [&str; 12] = [
    "f_hat_x",
    "f_hat_y",
    "f_hat_z",
    "f_d_x",
    "f_d_y",
    "f_d_z",
    "p_ref_x",
    "p_ref_z",
    "v_ref_x",
    "v_ref_z",
    "squeeze_cmd",
    "tau_d_max",
];

/// The flight controller with joint impedance and task-space admittance around it.
pub struct InteractionController {
    flight: FlightController,
    impedance: Option<(DMatrix<f64>, DMatrix<f64>)>,
    admittance: Option<AdmittanceParams>,
    ft: LowPass3,
    ft_each: [LowPass3; 2],
    p_ref: Option<Vector3<f64>>,
    tau_d: Vec<f64>,
    /// `(q_d, τ at zero squeeze, τ per newton of squeeze)` for the last shape.
    tau_key: Option<(Vec<f64>, Vec<f64>, Vec<f64>)>,
    last_time: Option<f64>,
    names: Vec<&'static str>,
    signals: Vec<f64>,
    /// Admittance on/off at run time (an outer state machine switches it per phase).
    pub admittance_enabled: bool,
    /// Joint impedance on/off at run time (off: the servos' position PD on the set point).
    pub impedance_enabled: bool,
    /// Centre of the polar admittance frame, world, m (only x and z are used): the centre of
    /// the circle the CoG moves on about the pivot. `None`: the polar frame falls back to x, z.
    pub polar_centre: Option<Vector3<f64>>,
    /// What the FT sensors read beyond the forces on the end effectors together (a bias an
    /// outer watch estimated), world, N: taken off their readings, half from each.
    pub force_offset: Vector3<f64>,
    /// Factors on the joint impedance's stiffness and damping (`[K, D]`, 1; an outer loop's
    /// lateral hold stiffens the grip, docs/physics.md §15), `[1, 1]` by default.
    pub impedance_scale: [f64; 2],
    /// The polar admittance's tangential axis as an outer state machine overrides it (`None`:
    /// as configured; a tumble's box seated on its end face, docs/physics.md §16).
    pub tangential: Option<Tangential>,
    /// Reused buffers of the joint impedance (n − 1 each): the angle error, the joint rates,
    /// the feedback torque and its damping part, so a control tick does not allocate.
    impedance_scratch: [DVector<f64>; 4],
}

/// An override of the polar admittance's tangential axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tangential {
    /// The spring K instead of the configured one, N/m (0 where the set point's position must
    /// not press).
    pub stiffness: f64,
    /// The axis moves its reference only towards this world direction (unit or not; only its
    /// sense along the axis counts): a box standing on its end face pushes back when it lands
    /// there, and an admittance that gave way would pull it off the face again.
    pub towards: Vector3<f64>,
}

impl InteractionController {
    /// Wraps `flight` with the interaction laws of `params`.
    pub fn new(flight: FlightController, params: &InteractionParams) -> Result<Self> {
        let nj = flight.model().n_links() - 1;
        let impedance = match &params.impedance {
            Some(p) => Some((
                ImpedanceParams::matrix("impedance.stiffness", &p.stiffness, nj)?,
                ImpedanceParams::matrix("impedance.damping", &p.damping, nj)?,
            )),
            None => None,
        };
        if let Some(a) = &params.admittance {
            a.validate()?;
        }
        let tau = params.admittance.as_ref().map_or(0.05, |a| a.ft_time_constant);
        let mut names: Vec<&'static str> = flight.signal_names().to_vec();
        names.extend(INTERACTION_SIGNALS);
        let signals = vec![0.0; names.len()];
        Ok(Self {
            flight,
            impedance,
            admittance: params.admittance.clone(),
            ft: LowPass3::new(tau),
            ft_each: [LowPass3::new(tau), LowPass3::new(tau)],
            p_ref: None,
            tau_d: vec![0.0; nj],
            impedance_scratch: std::array::from_fn(|_| DVector::zeros(nj)),
            tau_key: None,
            last_time: None,
            names,
            signals,
            admittance_enabled: true,
            impedance_enabled: true,
            polar_centre: None,
            force_offset: Vector3::zeros(),
            impedance_scale: [1.0, 1.0],
            tangential: None,
        })
    }

    /// The wrapped flight controller.
    pub fn flight(&self) -> &FlightController {
        &self.flight
    }

    /// The wrapped flight controller, mutable (for outer state machines).
    pub fn flight_mut(&mut self) -> &mut FlightController {
        &mut self.flight
    }

    /// The filtered end-effector force on the robot, world, N.
    pub fn force_estimate(&self) -> Vector3<f64> {
        self.ft.state.unwrap_or_else(Vector3::zeros)
    }

    /// The servo residual of each joint: the torque `tau_cmd` commanded to it (N·m) minus the
    /// static torque it carries at the estimated shape with the filtered FT forces on the end
    /// effectors (the joint statics of docs/physics.md §2.5), N·m, written into `out` (`statics`
    /// is the solve's buffer). A healthy servo under the impedance settles where the two agree
    /// up to a slowly varying offset (the statics take the hover thrust); a stalled one holds
    /// its angle whatever it is told, so the residual steps. Returns false when the statics
    /// cannot be solved (or before the FT filters have a reading).
    pub fn servo_residual(
        &self,
        tau_cmd: &[f64],
        statics: &mut JointStatics,
        out: &mut Vec<f64>,
    ) -> bool {
        let Some(forces) = self.force_each() else { return false };
        let (model, c) = (self.flight.model(), self.flight.configuration());
        if model.joint_torques_into(c, &forces, statics).is_err()
            || statics.torque.len() != tau_cmd.len()
        {
            return false;
        }
        out.clear();
        out.extend(tau_cmd.iter().zip(&statics.torque).map(|(a, b)| a - b));
        true
    }

    /// The filtered FT force on each end effector (head, tail), world, N (`None` before the
    /// first reading).
    pub fn force_each(&self) -> Option<[Vector3<f64>; 2]> {
        Some([self.ft_each[0].state?, self.ft_each[1].state?])
    }

    /// The two FT readings rotated into the world with the estimated attitude and shape.
    pub(crate) fn measured_forces(&self, s: &Sensors) -> [Vector3<f64>; 2] {
        let cfg = self.flight.configuration();
        let n = cfg.link_yaws.len();
        let b = self.flight.model().params().baselink - 1;
        let att = self.flight.estimate().attitude;
        let mut f = [Vector3::zeros(); 2];
        for (k, link) in [0usize, n - 1].into_iter().enumerate() {
            let yaw = cfg.link_yaws[link] - cfg.link_yaws[b];
            let rot = att * nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
            f[k] = rot * s.ft[k].force;
        }
        f
    }

    /// τ_d at `q_d` for a squeeze of `squeeze` N (pushing the spheres apart is the object's
    /// reaction). The squeeze is an internal force (no net wrench, so the rotor allocation does
    /// not see it), hence τ is affine in it: the two statics solves are cached per shape and
    /// the squeeze, which follows the plan every tick, only scales the second.
    fn static_torque(&mut self, q_d: &[f64], squeeze: f64) {
        if !self.tau_key.as_ref().is_some_and(|(q, _, _)| q.as_slice() == q_d) {
            let model = self.flight.model();
            let solve = |s: f64| {
                model.at(q_d, Vector3::zeros(), Vector3::zeros()).ok().and_then(|c| {
                    let p = c.ee_positions?;
                    let u = (p[0] - p[1]).normalize();
                    model.joint_torques(q_d, &[u * s, -u * s]).ok().map(|st| st.torque.to_vec())
                })
            };
            match (solve(0.0), solve(1.0)) {
                (Some(t0), Some(t1)) => {
                    let per: Vec<f64> = t1.iter().zip(&t0).map(|(a, b)| a - b).collect();
                    self.tau_key = Some((q_d.to_vec(), t0, per));
                }
                // A shape the statics cannot solve keeps the last τ_d.
                _ => self.tau_key = Some((q_d.to_vec(), self.tau_d.clone(), vec![0.0; q_d.len()])),
            }
        }
        let effort = self.flight.model().params().joint_effort;
        if let Some((_, t0, per)) = &self.tau_key {
            for (j, tau) in self.tau_d.iter_mut().enumerate() {
                *tau = (t0[j] + squeeze * per[j]).clamp(-effort, effort);
            }
        }
    }
}

impl Controller for InteractionController {
    fn update(&mut self, s: &Sensors, cmd: &mut Command) {
        let dt = self.last_time.map_or(0.001, |t0| (s.time - t0).max(1e-6));
        self.last_time = Some(s.time);
        let sp = self.flight.current_setpoint(s.time);
        let mut f_each = self.measured_forces(s);
        for f in &mut f_each {
            *f -= self.force_offset / 2.0;
        }
        let f_hat = self.ft.update(f_each[0] + f_each[1], dt);
        let each_hat =
            [self.ft_each[0].update(f_each[0], dt), self.ft_each[1].update(f_each[1], dt)];
        let f_d = sp.ee_force[0] + sp.ee_force[1];
        let mut v_ref = sp.velocity;
        let admittance = self.admittance.as_ref().filter(|_| self.admittance_enabled);
        if admittance.is_none() && self.p_ref.take().is_some() {
            self.flight.reference_override = None;
            self.flight.ee_force_offset = [Vector3::zeros(); 2];
        }
        let polar = admittance
            .filter(|a| a.frame == AdmittanceFrame::PivotPolar)
            .and(self.polar_centre)
            .and_then(|c| polar_axes(self.flight.estimate().cog, c));
        if let (Some(a), Some((e_r, e_t))) = (admittance, polar) {
            let p_hat = self.flight.estimate().cog;
            let p_ref = self.p_ref.get_or_insert(sp.position);
            let mut rate = Vector3::zeros();
            for (k, e) in [e_r, e_t].into_iter().enumerate() {
                if !a.axes[k] {
                    // A stiff axis: the reference sits on the set point along it.
                    *p_ref += e * e.dot(&(sp.position - *p_ref));
                    rate += e * e.dot(&sp.velocity);
                    continue;
                }
                let dev = e.dot(&(f_hat - f_d));
                let dev = if dev.abs() < a.force_deadband { 0.0 } else { dev };
                let over = self.tangential.filter(|_| k == 1);
                let stiffness = over.map_or(a.stiffness[k], |o| o.stiffness);
                let mut r = (stiffness * e.dot(&(sp.position - p_hat)) + dev) / a.damping[k];
                if over.is_some_and(|o| r * e.dot(&o.towards) < 0.0) {
                    r = 0.0;
                }
                rate += e * r.clamp(-a.max_speed, a.max_speed);
            }
            *p_ref += rate * dt;
            p_ref.y = sp.position.y;
            v_ref.x = rate.x;
            v_ref.z = rate.z;
            self.flight.reference_override = Some((*p_ref, v_ref));
            if a.force_feedforward {
                let mask = e_r * f64::from(u8::from(a.axes[0])) * e_r.transpose()
                    + e_t * f64::from(u8::from(a.axes[1])) * e_t.transpose();
                for k in 0..2 {
                    self.flight.ee_force_offset[k] = mask * (each_hat[k] - sp.ee_force[k]);
                }
            }
        } else if let Some(a) = admittance {
            let p_hat = self.flight.estimate().cog;
            let p_ref = self.p_ref.get_or_insert(sp.position);
            for (k, axis) in [0usize, 2].into_iter().enumerate() {
                if !a.axes[k] {
                    p_ref[axis] = sp.position[axis];
                    continue;
                }
                let dev = f_hat[axis] - f_d[axis];
                let dev = if dev.abs() < a.force_deadband { 0.0 } else { dev };
                let rate =
                    (a.stiffness[k] * (sp.position[axis] - p_hat[axis]) + dev) / a.damping[k];
                let rate = rate.clamp(-a.max_speed, a.max_speed);
                p_ref[axis] += rate * dt;
                v_ref[axis] = rate;
            }
            p_ref.y = sp.position.y;
            self.flight.reference_override = Some((*p_ref, v_ref));
            if a.force_feedforward {
                let mask = Vector3::new(
                    f64::from(u8::from(a.axes[0])),
                    0.0,
                    f64::from(u8::from(a.axes[1])),
                );
                for k in 0..2 {
                    let dev = each_hat[k] - sp.ee_force[k];
                    self.flight.ee_force_offset[k] = dev.component_mul(&mask);
                }
            }
        }
        let impedance = self.impedance.as_ref().filter(|_| self.impedance_enabled);
        if impedance.is_some() {
            self.static_torque(&sp.joints, sp.squeeze);
        } else {
            cmd.joint_mode = JointMode::Position;
        }
        if let Some((k, d)) = self.impedance.as_ref().filter(|_| self.impedance_enabled) {
            cmd.joint_mode = JointMode::Torque;
            let nj = sp.joints.len();
            let [e, qd, fb, damp] = &mut self.impedance_scratch;
            for (j, (a, b)) in sp.joints.iter().zip(&s.joint_angle).enumerate() {
                e[j] = a - b;
            }
            qd.copy_from_slice(&s.joint_rate);
            let [sk, sd] = self.impedance_scale;
            // fb = K e sk − D q̇ sd, the same products in the same order as the expression.
            k.mul_to(e, fb);
            *fb *= sk;
            d.mul_to(qd, damp);
            *damp *= sd;
            *fb -= &*damp;
            let effort = self.flight.model().params().joint_effort;
            for j in 0..nj {
                cmd.joint_torque[j] = (self.tau_d[j] + fb[j]).clamp(-effort, effort);
            }
        }
        self.flight.tick(s, cmd);
        let nf = self.flight.signal_names().len();
        self.signals[..nf].copy_from_slice(self.flight.signals());
        let p_ref = self.p_ref.unwrap_or(sp.position);
        let extra = [
            f_hat.x,
            f_hat.y,
            f_hat.z,
            f_d.x,
            f_d.y,
            f_d.z,
            p_ref.x,
            p_ref.z,
            v_ref.x,
            v_ref.z,
            sp.squeeze,
            self.tau_d.iter().fold(0.0f64, |m, t| m.max(t.abs())),
        ];
        self.signals[nf..].copy_from_slice(&extra);
    }

    fn signal_names(&self) -> &[&'static str] {
        &self.names
    }

    fn signals(&self) -> &[f64] {
        &self.signals
    }
}

/// The polar axes at the CoG estimate `p` about `centre` (x–z only): radial (away from the
/// centre) and tangential (the radial axis turned +90° from x towards z); `None` at the centre.
fn polar_axes(p: Vector3<f64>, centre: Vector3<f64>) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let d = Vector3::new(p.x - centre.x, 0.0, p.z - centre.z);
    let n = d.norm();
    if !(n.is_finite() && n > 1e-6) {
        return None;
    }
    let e_r = d / n;
    Some((e_r, Vector3::new(-e_r.z, 0.0, e_r.x)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn low_pass_reaches_63_percent_after_one_time_constant() {
        let tau = 0.05;
        let dt = 0.001;
        let mut f = LowPass3::new(tau);
        f.update(Vector3::zeros(), dt);
        let mut y = Vector3::zeros();
        for _ in 0..50 {
            y = f.update(Vector3::new(2.0, 0.0, -4.0), dt);
        }
        let expected = 1.0 - (-1.0f64).exp();
        assert!((y.x / 2.0 - expected).abs() < 1e-12 && (y.z / -4.0 - expected).abs() < 1e-12);
    }

    #[test]
    fn cached_static_torque_equals_the_direct_statics_at_any_squeeze() {
        use crate::RobotModel;
        use crate::control::flight::FlightParams;
        use crate::control::reference::Reference;
        use crate::params::RobotParams;
        let q = vec![1.35, 1.4, 1.35];
        let model = RobotModel::new(RobotParams::default()).unwrap();
        let flight = FlightController::new(
            model.clone(),
            FlightParams::default(),
            Reference::hold([0.0, 0.0, 1.0], 0.0, q.clone()),
            &q,
        )
        .unwrap();
        let ip = InteractionParams {
            impedance: Some(ImpedanceParams::diagonal(3, 20.0, 3.0)),
            admittance: None,
        };
        let mut ctl = InteractionController::new(flight, &ip).unwrap();
        let p = model.at(&q, Vector3::zeros(), Vector3::zeros()).unwrap().ee_positions.unwrap();
        let u = (p[0] - p[1]).normalize();
        for squeeze in [0.0, 2.5, 7.3, 0.4] {
            ctl.static_torque(&q, squeeze);
            let direct = model.joint_torques(&q, &[u * squeeze, -u * squeeze]).unwrap().torque;
            for j in 0..3 {
                assert!(
                    (ctl.tau_d[j] - direct[j]).abs() < 1e-9,
                    "{squeeze}: {:?} vs {direct:?}",
                    ctl.tau_d
                );
            }
        }
    }

    /// The tangential distance (m) the polar admittance's reference moves in 0.3 s when the
    /// end effectors push together with the world force `push` (N) from the start, its centre
    /// 1 m below the robot (the tangent is then ∓x), the axis overridden by `tangential`.
    fn tangential_travel(push: Vector3<f64>, tangential: Option<Tangential>) -> f64 {
        use crate::RobotModel;
        use crate::control::flight::FlightParams;
        use crate::control::reference::Reference;
        use crate::control::{Command, Controller, MocapSample, Wrench};
        use crate::params::RobotParams;
        use nalgebra::UnitQuaternion;
        let q = vec![1.35, 1.4, 1.35];
        let model = RobotModel::new(RobotParams::default()).unwrap();
        let flight = FlightController::new(
            model,
            FlightParams::default(),
            Reference::hold([0.0, 0.0, 1.0], 0.0, q.clone()),
            &q,
        )
        .unwrap();
        let admittance =
            AdmittanceParams { frame: AdmittanceFrame::PivotPolar, ..AdmittanceParams::default() };
        let ip = InteractionParams { impedance: None, admittance: Some(admittance) };
        let mut ctl = InteractionController::new(flight, &ip).unwrap();
        ctl.tangential = tangential;
        let mut s = Sensors {
            mocap: MocapSample {
                position: Vector3::new(0.0, 0.0, 1.0),
                orientation: UnitQuaternion::identity(),
                velocity: Vector3::zeros(),
                angular_velocity: Vector3::zeros(),
                stamp: 0.0,
            },
            mocap_fresh: true,
            joint_angle: q.clone(),
            joint_rate: vec![0.0; 3],
            ..Sensors::default()
        };
        let mut cmd = Command::new(4, &q);
        ctl.update(&s, &mut cmd);
        ctl.polar_centre = Some(ctl.flight.estimate().cog - Vector3::z());
        let start = ctl.p_ref.unwrap_or_else(|| ctl.flight.estimate().cog);
        for k in 1..=300 {
            s.time = k as f64 * 1e-3;
            s.mocap.stamp = s.time;
            // Each sensor reads half the push in its own link's axes.
            let world = ctl.measured_forces(&Sensors {
                ft: [Wrench { force: Vector3::x(), torque: Vector3::zeros() }; 2],
                ..s.clone()
            });
            for (k, w) in world.iter().enumerate() {
                let yaw = w.y.atan2(w.x);
                s.ft[k].force =
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -yaw) * push / 2.0;
            }
            ctl.update(&s, &mut cmd);
        }
        ctl.p_ref.map_or(0.0, |p| p.x - start.x)
    }

    #[test]
    fn a_one_sided_tangential_axis_gives_way_only_towards_its_direction() {
        let push = Vector3::new(2.0, 0.0, 0.0);
        // As configured the reference follows a push either way along the tangent.
        let (plus, minus) = (tangential_travel(push, None), tangential_travel(-push, None));
        assert!(plus.abs() > 1e-3 && minus.abs() > 1e-3 && plus * minus < 0.0, "{plus} {minus}");
        // Overridden towards −x it follows only the push that moves it that way.
        let over = Some(Tangential { stiffness: 0.0, towards: -Vector3::x() });
        let (p, m) = (tangential_travel(push, over), tangential_travel(-push, over));
        let (towards, away) = if plus < 0.0 { (p, m) } else { (m, p) };
        assert!(towards < -1e-3, "towards −x: {towards}");
        assert!(away.abs() < 1e-9, "away from −x: {away}");
    }

    #[test]
    fn impedance_gains_must_be_square_and_psd() {
        let bad = ImpedanceParams {
            stiffness: vec![vec![1.0, 2.0], vec![2.0, 1.0]],
            damping: vec![vec![0.0; 2]; 2],
        };
        assert!(
            ImpedanceParams::matrix("impedance.stiffness", &bad.stiffness, 2)
                .unwrap_err()
                .to_string()
                .contains("semidefinite")
        );
        assert!(ImpedanceParams::matrix("impedance.damping", &bad.damping, 3).is_err());
    }
}
