//! The flight controller of HYDRUS: state estimation from the sensors, the position cascade,
//! the shape-aware LQI attitude/altitude loop and the contact-wrench compensation (Sec. III).
//!
//! Rates: the attitude/altitude loop runs at every physics tick (1 kHz); the position loop runs
//! whenever a motion-capture sample arrives (100 Hz by default); the LQI gains are redesigned at
//! `gain_rate` (15 Hz, like the robot) and at once when a joint moves more than
//! `gain_recompute_threshold` from the angles the gains were designed at.
//!
//! Control law (per rotor i, errors `e = target − measured`):
//! `F_i = F_ff,i + Σ_k (k_p,ik e_k + k_d,ik ė_k + k_i,ik ∫e_k) + F_gyro,i` over the axes z, roll,
//! pitch, yaw, with `F_ff` the hover thrust (3) at the encoder shape — including the planned
//! contact wrench when compensation is on — and `F_gyro = pinv(Q)_rpy (ω × Iω)`. Saturation
//! policy of the real robot: if a rotor would exceed its maximum, yaw is dropped and the
//! altitude part (feed-forward and z terms) is shrunk until it fits; otherwise the yaw part is
//! scaled down until every rotor is within its limits.

use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use smallvec::SmallVec;

use crate::control::lqi::{LqiDesigner, LqiGains, LqiWeights};
use crate::control::reference::{Reference, Setpoint};
use crate::control::{Command, Controller, JointMode, Sensors};
use crate::error::{HydrusError, Result};
use crate::model::{Configuration, RobotModel, rot_z};
use crate::params::Params;

/// One value per rotor (thrusts, N), inline for up to 8 rotors: the per-tick scratch of the
/// attitude loop and the mission's actuator watch.
pub(crate) type RotorValues = SmallVec<[f64; 8]>;

/// An integration height below any height a robot reaches, m: the integrators run from the
/// start (the default, and a robot that starts in the air).
pub const INTEGRATE_ALWAYS: f64 = -1e9;

/// A lost rotor is re-allocated around while the others' hover thrusts stay within their
/// limits and at most this fraction over the upper one, 1: the saturation policy gives up
/// altitude before attitude, so a shape that is just short of hovering keeps its attitude and
/// sinks slowly (the default quad's inner rotors at the late pivot ask 20.2–20.6 N of 20 N),
/// while beyond (its outer rotors: 27–33 N) a controller that asks the impossible of the
/// others would throw the robot about; it keeps its allocation then.
pub const REALLOCATION_MARGIN: f64 = 0.1;

/// Parameters of the flight controller (defaults from the lab's configs where they exist).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlightParams {
    /// LQI weights.
    pub lqi: LqiWeights,
    /// LQI gain redesign rate, Hz.
    pub gain_rate: f64,
    /// Joint change that triggers an immediate redesign, rad.
    pub gain_recompute_threshold: f64,
    /// x/y position PID gains (p 1/s², i 1/s³, d 1/s).
    pub xy_pid: [f64; 3],
    /// Limit of the commanded horizontal acceleration, m/s².
    pub xy_acc_limit: f64,
    /// Limit of the x/y integrators, m·s.
    pub xy_integral_limit: f64,
    /// Limit of the roll/pitch targets, rad.
    pub tilt_limit: f64,
    /// Limit of the LQI z integrator, m·s.
    pub z_integral_limit: f64,
    /// Limit of the LQI attitude integrators, rad·s.
    pub attitude_integral_limit: f64,
    /// Integrators run only while the CoG is above this height, m.
    pub integration_height: f64,
    /// Time constant of the motion-capture correction of the gyro-integrated attitude, s.
    pub attitude_filter_time_constant: f64,
    /// Gyroscopic feed-forward ω × Iω.
    pub gyro_feedforward: bool,
    /// Contact-wrench compensation (Sec. III-B): feed-forward of the planned end-effector
    /// forces in the thrust and in the attitude targets; off = only the integrators react.
    pub compensation: bool,
}

impl Default for FlightParams {
    fn default() -> Self {
        Self {
            lqi: LqiWeights::default(),
            gain_rate: 15.0,
            gain_recompute_threshold: 0.02,
            xy_pid: [2.3, 0.02, 4.0],
            xy_acc_limit: 3.0,
            xy_integral_limit: 2.0,
            tilt_limit: 0.35,
            z_integral_limit: 5.0,
            attitude_integral_limit: 1.0,
            integration_height: INTEGRATE_ALWAYS,
            attitude_filter_time_constant: 0.05,
            gyro_feedforward: true,
            compensation: true,
        }
    }
}

impl FlightParams {
    /// Gains for contact work (holding, pushing, pivoting): stiffer attitude and position
    /// loops than the lab's free-flight defaults.
    ///
    /// The lab's weights make the attitude loop overdamped with a slow closed-loop pole near
    /// `−√(p/d) ≈ −3 1/s`; that 0.3 s lag, with the soft x/y PID (2.3 / 0.02 / 4.0), lets a 3 N
    /// push carry the robot on after the push ends and back by 4–6 cm. Roll/pitch weights
    /// 4000 / 250 / 20 (p, d, i) and x/y PID 3.0 / 0.2 / 6.0 bring that under 2 cm and the
    /// admittance velocity error under 10 % (experiment B), keep hover noise-free of
    /// saturation, and leave the closed loop stable at every feasible shape of the test grid.
    pub fn contact() -> Self {
        Self {
            lqi: LqiWeights { roll_pitch: [4000.0, 250.0, 20.0], ..LqiWeights::default() },
            xy_pid: [3.0, 0.2, 6.0],
            ..Self::default()
        }
    }
}

impl Params for FlightParams {
    const NAME: &'static str = "FlightParams";

    /// The ranges (each field's bounds, hence finite and of the right sign) and the LQI
    /// weights'.
    fn validate(&self) -> Result<()> {
        self.check_ranges()?;
        self.lqi.validate()
    }
}

/// What the controller believes about the robot at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// CoG position, world, m.
    pub cog: Vector3<f64>,
    /// CoG velocity, world, m/s.
    pub cog_velocity: Vector3<f64>,
    /// Orientation of the CoG frame (the baselink's axes).
    pub attitude: UnitQuaternion<f64>,
    /// Angular velocity, CoG frame, rad/s.
    pub rate: Vector3<f64>,
}

/// Names of the internal signals logged per tick (see [`FlightController::signals`]).
pub const SIGNAL_NAMES: [&str; 20] = [
    "target_x",
    "target_y",
    "target_z",
    "est_x",
    "est_y",
    "est_z",
    "est_vx",
    "est_vy",
    "est_vz",
    "roll",
    "pitch",
    "yaw",
    "target_roll",
    "target_pitch",
    "target_yaw",
    "int_z",
    "int_roll",
    "int_pitch",
    "int_yaw",
    "gain_update",
];

/// The flight controller; implements [`Controller`].
pub struct FlightController {
    model: RobotModel,
    params: FlightParams,
    reference: Reference,
    designer: LqiDesigner,
    gains: LqiGains,
    gain_time: f64,
    gain_updates: Vec<f64>,
    cfg: Configuration,
    /// Reused buffer for the next model evaluation.
    scratch: Configuration,
    /// Feed-forward thrust (hover at the encoder shape, with the planned wrench if compensating).
    ff: Vec<f64>,
    /// pinv(Q) restricted to the torque rows (n × 3), for the gyroscopic feed-forward.
    torque_map: DMatrix<f64>,
    /// Reused buffers of the gyroscopic feed-forward: the moment ω × Iω (3) and the thrusts
    /// that cancel it (n), so a control tick does not allocate.
    gyro_scratch: (DVector<f64>, DVector<f64>),
    attitude: Option<UnitQuaternion<f64>>,
    est: Estimate,
    xy_int: Vector3<f64>,
    lqi_int: [f64; 4],
    target_rp: [f64; 2],
    setpoint: Option<Setpoint>,
    last_time: Option<f64>,
    signals: [f64; 20],
    /// Each rotor's believed efficiency (what it gives of what it is told, 1 = healthy).
    efficiency: Vec<f64>,
    /// The rotor taken as lost (efficiency 0): the gains, the feed-forward and the torque
    /// map are those of the others alone.
    lost: Option<usize>,
    /// Extra forces on the head and tail end effectors that the controller should cancel, world,
    /// N, on top of the planned ones (set by an outer loop, e.g. the admittance's measured-force
    /// feed-forward); applied whether or not `compensation` is on. Like the planned wrench, the
    /// vertical force and the moments go into the thrust feed-forward and the horizontal force
    /// into the attitude targets.
    pub ee_force_offset: [Vector3<f64>; 2],
    /// The y axis's PID gains (`[k_p, k_i, k_d]`, 1/s², 1/s³, 1/s) while set (an outer loop's
    /// lateral hold, docs/physics.md §15), else `FlightParams.xy_pid`'s.
    pub lateral_pid: Option<[f64; 3]>,
    /// Position and velocity reference overrides from an outer loop (admittance), world.
    pub reference_override: Option<(Vector3<f64>, Vector3<f64>)>,
    /// A set point computed online by an outer state machine (the pivot mission); replaces
    /// the keyframe reference while set.
    pub setpoint_override: Option<Setpoint>,
}

impl FlightController {
    /// A controller for `model` following `reference`; designs the first gains at `q0`.
    pub fn new(
        model: RobotModel,
        params: FlightParams,
        reference: Reference,
        q0: &[f64],
    ) -> Result<Self> {
        params.validate()?;
        model.check_q(q0)?;
        let mut designer = LqiDesigner::new(params.lqi.clone())?;
        let cfg = model.at(q0, Vector3::zeros(), Vector3::zeros())?;
        if !cfg.is_feasible() {
            return Err(HydrusError::Infeasible(format!(
                "cannot fly at q = {q0:?}: {}",
                cfg.infeasibility.as_ref().map(|r| r.to_string()).unwrap_or_default()
            )));
        }
        let gains = designer.design(&cfg)?;
        let torque_map = torque_map(&cfg);
        let model_links = model.n_links();
        let efficiency = vec![1.0; model_links];
        Ok(Self {
            ff: cfg.hover_thrust.clone(),
            model,
            params,
            reference,
            designer,
            gains,
            gain_time: 0.0,
            gain_updates: vec![0.0],
            scratch: cfg.clone(),
            cfg,
            torque_map,
            gyro_scratch: (DVector::zeros(3), DVector::zeros(model_links)),
            attitude: None,
            est: Estimate {
                cog: Vector3::zeros(),
                cog_velocity: Vector3::zeros(),
                attitude: UnitQuaternion::identity(),
                rate: Vector3::zeros(),
            },
            xy_int: Vector3::zeros(),
            lqi_int: [0.0; 4],
            target_rp: [0.0; 2],
            setpoint: None,
            last_time: None,
            signals: [0.0; 20],
            efficiency,
            lost: None,
            ee_force_offset: [Vector3::zeros(); 2],
            lateral_pid: None,
            reference_override: None,
            setpoint_override: None,
        })
    }

    /// Takes rotor `rotor` (0-based) to give `efficiency` ∈ [0, 1] of the thrust it is told
    /// from now on (a weak rotor the fault monitor isolated). Above 0 the thrusts are
    /// allocated as before and that rotor's limits shrink to `efficiency` times the command
    /// range, so its command is what it must be told for its share (its share divided by
    /// `efficiency`). At 0 the rotor is lost: it is told nothing, and the gains, the hover
    /// feed-forward and the gyroscopic map are redesigned at once for the others alone (with
    /// three left, on z, roll and pitch: yaw is given up) — if the others can hover at the
    /// current shape with the planned wrench (within [`REALLOCATION_MARGIN`]).
    ///
    /// # Errors
    /// [`HydrusError::InvalidParams`] naming `rotor` (out of range, or a second lost rotor) or
    /// `efficiency` (not in [0, 1]); [`HydrusError::Infeasible`] when the others cannot
    /// hover (a thrust outside the limits, named) or be designed for. Nothing changes then.
    pub fn set_rotor_efficiency(&mut self, rotor: usize, efficiency: f64) -> Result<()> {
        if rotor >= self.efficiency.len() {
            return Err(HydrusError::invalid("rotor", rotor, "must be below the rotor count"));
        }
        if !(0.0..=1.0).contains(&efficiency) {
            return Err(HydrusError::invalid("efficiency", efficiency, "must be in [0, 1]"));
        }
        if efficiency == 0.0 && self.lost != Some(rotor) {
            if self.lost.is_some() {
                return Err(HydrusError::invalid("rotor", rotor, "one rotor is already lost"));
            }
            let planned = self.setpoint.as_ref().map_or([Vector3::zeros(); 2], |sp| sp.ee_force);
            let hover = hover_without(&self.hover_with(&self.expected_ee_force(&planned))?, rotor);
            let p = self.model.params();
            let outside = |(j, f): &(usize, &f64)| {
                *j != rotor
                    && !(p.thrust_min..=p.thrust_max * (1.0 + REALLOCATION_MARGIN)).contains(*f)
            };
            if let Some((_, f)) = hover.iter().enumerate().find(outside) {
                return Err(HydrusError::Infeasible(format!(
                    "without rotor {rotor} the others cannot hover at q = {:?}: one would have \
                     to give {f:.2} N (limits {} to {} N)",
                    self.cfg.q, p.thrust_min, p.thrust_max
                )));
            }
            let reduced = without(&self.cfg, rotor);
            let gains = self.designer.design(&reduced)?;
            self.lost = Some(rotor);
            self.gains = gains;
            self.torque_map = self.torque_map_of(&self.cfg);
            self.gain_updates.push(self.last_time.unwrap_or(0.0));
            self.ff = hover;
        }
        self.efficiency[rotor] = efficiency;
        Ok(())
    }

    /// Each rotor's believed efficiency (1 = healthy; see [`Self::set_rotor_efficiency`]).
    pub fn rotor_efficiency(&self) -> &[f64] {
        &self.efficiency
    }

    /// The current gains.
    pub fn gains(&self) -> &LqiGains {
        &self.gains
    }

    /// Times at which the gains were redesigned, s.
    pub fn gain_updates(&self) -> &[f64] {
        &self.gain_updates
    }

    /// The latest state estimate.
    pub fn estimate(&self) -> &Estimate {
        &self.est
    }

    /// The model at the encoder shape (updated at the gain rate).
    pub fn configuration(&self) -> &Configuration {
        &self.cfg
    }

    /// The robot model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// Sets the x/y PID gains (`[k_p, k_i, k_d]`, 1/s², 1/s³, 1/s) from the next tick on: a
    /// gain schedule of an outer state machine (the grasp from flight flies free between
    /// contacts). Each gain must be finite and within the parameters' range.
    pub fn set_xy_pid(&mut self, pid: [f64; 3]) -> Result<()> {
        let mut p = self.params.clone();
        p.xy_pid = pid;
        p.validate()?;
        self.params = p;
        Ok(())
    }

    /// The parameters.
    pub fn params(&self) -> &FlightParams {
        &self.params
    }

    /// The reference.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// The set point at time `t`: the online override if set, else the keyframe reference.
    pub fn current_setpoint(&self, t: f64) -> Setpoint {
        self.setpoint_override.clone().unwrap_or_else(|| self.reference.at(t))
    }

    /// The set point of the last tick.
    pub fn setpoint(&self) -> Option<&Setpoint> {
        self.setpoint.as_ref()
    }

    /// Internal signals of the last tick, in the order of [`SIGNAL_NAMES`].
    pub fn signals(&self) -> &[f64; 20] {
        &self.signals
    }

    /// The feed-forward thrust of the last tick, N.
    pub fn feedforward(&self) -> &[f64] {
        &self.ff
    }

    /// CoG frame (baselink) offset: position of the CoG in the baselink frame.
    fn cog_in_base(&self) -> Vector3<f64> {
        let b = self.model.params().baselink - 1;
        rot_z(self.cfg.link_yaws[b]).transpose() * (self.cfg.cog - self.cfg.link_origins[b])
    }

    fn estimate_state(&mut self, s: &Sensors, dt: f64) {
        let gyro = s.imu.gyro;
        let q = match self.attitude {
            None => s.mocap.orientation,
            Some(q) => q * UnitQuaternion::from_scaled_axis(gyro * dt),
        };
        let q = if s.mocap_fresh {
            let alpha = (1.0 / self.model_mocap_rate_hint())
                .min(self.params.attitude_filter_time_constant)
                / self.params.attitude_filter_time_constant;
            q.slerp(&s.mocap.orientation, alpha.clamp(0.0, 1.0))
        } else {
            q
        };
        self.attitude = Some(q);
        let r = self.cog_in_base();
        let base_rot = s.mocap.orientation;
        let cog = s.mocap.position + base_rot * r;
        let omega_w = base_rot * s.mocap.angular_velocity;
        let vel = s.mocap.velocity + omega_w.cross(&(base_rot * r));
        self.est = Estimate { cog, cog_velocity: vel, attitude: q, rate: gyro };
    }

    /// The mocap sample period is not known to the controller; a 100 Hz nominal suffices for
    /// the filter gain (the correction is a fraction of the error per sample).
    fn model_mocap_rate_hint(&self) -> f64 {
        100.0
    }

    /// Refreshes the model at the encoder shape (CoG offset, inertia, allocation, feed-forward)
    /// when `refresh` is set, and redesigns the gains at the gain rate or on a large change.
    fn update_model(&mut self, q: &[f64], t: f64, ee_force: &[Vector3<f64>; 2], refresh: bool) {
        let due = t - self.gain_time >= 1.0 / self.params.gain_rate - 1e-9;
        let moved = q
            .iter()
            .zip(&self.gains.q)
            .any(|(a, b)| (a - b).abs() > self.params.gain_recompute_threshold);
        if !(due || moved || refresh) {
            return;
        }
        let ok = self
            .model
            .evaluate_into(q, Vector3::zeros(), Vector3::zeros(), &mut self.scratch)
            .is_ok()
            && self
                .scratch
                .infeasibility
                .as_ref()
                .is_none_or(|r| r.kind() != "singular allocation");
        if !ok {
            return; // keep the last model and gains rather than use a singular shape
        }
        std::mem::swap(&mut self.cfg, &mut self.scratch);
        if due || moved {
            let design = match self.lost {
                Some(i) => self.designer.design(&without(&self.cfg, i)),
                None => self.designer.design(&self.cfg),
            };
            if let Ok(g) = design {
                self.gains = g;
                self.gain_time = t;
                self.gain_updates.push(t);
                self.signals[19] = 1.0;
            }
            self.torque_map = self.torque_map_of(&self.cfg);
        }
        self.update_feedforward(ee_force);
    }

    /// Hover thrust at the current shape with the planned contact wrench (if compensating).
    fn update_feedforward(&mut self, ee_force: &[Vector3<f64>; 2]) {
        // Into the spare configuration (free between two model refreshes).
        let mut c = std::mem::take(&mut self.scratch);
        if self.hover_into(&self.expected_ee_force(ee_force), &mut c).is_ok() {
            match self.lost {
                None => self.ff.copy_from_slice(&c.hover_thrust),
                Some(i) => self.ff = hover_without(&c, i),
            }
        }
        self.scratch = c;
    }

    /// [`torque_map`] of `c`, of the rotors other than the lost one (a zero row for it).
    fn torque_map_of(&self, c: &Configuration) -> DMatrix<f64> {
        let Some(i) = self.lost else { return torque_map(c) };
        let m = torque_map(&without(c, i));
        DMatrix::from_fn(c.allocation.len(), 3, |r, k| match r.cmp(&i) {
            std::cmp::Ordering::Less => m[(r, k)],
            std::cmp::Ordering::Equal => 0.0,
            std::cmp::Ordering::Greater => m[(r - 1, k)],
        })
    }

    /// The end-effector forces the feed-forward cancels: the planned ones when compensating,
    /// plus the outer loop's offsets.
    fn expected_ee_force(&self, planned: &[Vector3<f64>; 2]) -> [Vector3<f64>; 2] {
        let on = if self.params.compensation { 1.0 } else { 0.0 };
        [planned[0] * on + self.ee_force_offset[0], planned[1] * on + self.ee_force_offset[1]]
    }

    /// The rotor thrusts that hold the robot at the current shape and attitude estimate with
    /// the end-effector forces `ee_force` (world, N) on it: the hover thrust of the model with
    /// that wrench (N, one per rotor); `None` where the model cannot solve it.
    /// The model is evaluated into `scratch` (a caller's reused configuration: no allocation
    /// once it has held one of this robot).
    pub fn equilibrium_thrust<'a>(
        &self,
        ee_force: &[Vector3<f64>; 2],
        scratch: &'a mut Configuration,
    ) -> Option<&'a [f64]> {
        self.hover_into(ee_force, scratch).ok()?;
        Some(&scratch.hover_thrust)
    }

    /// The model at the current shape with the end-effector forces `ee_force` (world, N) as a
    /// wrench about the CoG: its hover thrust holds them.
    fn hover_with(&self, ee_force: &[Vector3<f64>; 2]) -> Result<Configuration> {
        let mut c = Configuration::default();
        self.hover_into(ee_force, &mut c)?;
        Ok(c)
    }

    /// [`FlightController::hover_with`] written into `out` (its buffers reused).
    fn hover_into(&self, ee_force: &[Vector3<f64>; 2], out: &mut Configuration) -> Result<()> {
        let (f_c, t_c) = self.wrench_in_c(ee_force);
        self.model.evaluate_into(&self.cfg.q, f_c, t_c, out)
    }

    /// End-effector forces (world) as a wrench about the CoG in frame C.
    fn wrench_in_c(&self, ee_force: &[Vector3<f64>; 2]) -> (Vector3<f64>, Vector3<f64>) {
        let Some(ee) = self.cfg.ee_positions else { return (Vector3::zeros(), Vector3::zeros()) };
        let att = self.est.attitude;
        let b = self.model.params().baselink - 1;
        let to_base = rot_z(self.cfg.link_yaws[b]).transpose();
        let mut f = Vector3::zeros();
        let mut t = Vector3::zeros();
        for k in 0..2 {
            let arm_c = to_base * (ee[k] - self.cfg.cog); // lever arm in frame C
            let f_c = att.inverse() * ee_force[k];
            f += f_c;
            t += arm_c.cross(&f_c);
        }
        (f, t)
    }

    fn position_loop(&mut self, sp: &Setpoint, dt: f64, ee_force: &[Vector3<f64>; 2]) {
        let g = self.model.params().gravity;
        let (p_ref, v_ref) = self.reference_override.unwrap_or((sp.position, sp.velocity));
        let e = p_ref - self.est.cog;
        let de = v_ref - self.est.cog_velocity;
        let [kp, ki, kd] = self.params.xy_pid;
        let [kp_y, ki_y, kd_y] = self.lateral_pid.unwrap_or(self.params.xy_pid);
        if self.est.cog.z > self.params.integration_height {
            let lim = self.params.xy_integral_limit;
            self.xy_int.x = (self.xy_int.x + e.x * dt).clamp(-lim, lim);
            self.xy_int.y = (self.xy_int.y + e.y * dt).clamp(-lim, lim);
        }
        let mut a = Vector3::new(
            kp * e.x + ki * self.xy_int.x + kd * de.x,
            kp_y * e.y + ki_y * self.xy_int.y + kd_y * de.y,
            0.0,
        );
        let norm = a.norm();
        if norm > self.params.xy_acc_limit {
            a *= self.params.xy_acc_limit / norm;
        }
        // The thrust must also cancel the expected horizontal contact force.
        let [f0, f1] = self.expected_ee_force(ee_force);
        let f = f0 + f1;
        a -= Vector3::new(f.x, f.y, 0.0) / self.cfg.total_mass;
        let yaw = self.est.attitude.euler_angles().2;
        let a_yaw = rot_z(yaw).transpose() * a;
        let lim = self.params.tilt_limit;
        self.target_rp = [(-a_yaw.y / g).clamp(-lim, lim), (a_yaw.x / g).clamp(-lim, lim)];
    }

    fn attitude_loop(&mut self, sp: &Setpoint, dt: f64, cmd: &mut Command) {
        let n = self.model.n_links();
        let (roll, pitch, yaw) = self.est.attitude.euler_angles();
        let (p_ref, v_ref) = self.reference_override.unwrap_or((sp.position, sp.velocity));
        let ez = p_ref.z - self.est.cog.z;
        let dez = v_ref.z - self.est.cog_velocity.z;
        let e_yaw = wrap(sp.yaw - yaw);
        let errors = [ez, self.target_rp[0] - roll, self.target_rp[1] - pitch, e_yaw];
        let rates = [dez, -self.est.rate.x, -self.est.rate.y, -self.est.rate.z];
        if self.est.cog.z > self.params.integration_height {
            let limits = [
                self.params.z_integral_limit,
                self.params.attitude_integral_limit,
                self.params.attitude_integral_limit,
                self.params.attitude_integral_limit,
            ];
            for k in 0..4 {
                self.lqi_int[k] = (self.lqi_int[k] + errors[k] * dt).clamp(-limits[k], limits[k]);
            }
        }
        let ax = self.gains.axes;
        let g = &self.gains;
        let gyro = if self.params.gyro_feedforward {
            let i = self.cfg.inertia;
            let w = self.est.rate;
            let (m, out) = &mut self.gyro_scratch;
            m.copy_from(&w.cross(&(i * w)));
            self.torque_map.mul_to(m, out);
            Some(&*out)
        } else {
            None
        };
        let fmax = self.model.params().thrust_max;
        let fmin = self.model.params().thrust_min;
        let mut base = RotorValues::from_elem(0.0, n);
        let mut rp = RotorValues::from_elem(0.0, n);
        let mut yw = RotorValues::from_elem(0.0, n);
        for i in 0..n {
            // The gains of a lost rotor's design have no row for it.
            let j = match self.lost {
                Some(l) if i == l => continue,
                Some(l) if i > l => i - 1,
                _ => i,
            };
            let part = |k: usize| {
                g.kp(j, k) * errors[k] + g.kd(j, k) * rates[k] + g.ki(j, k) * self.lqi_int[k]
            };
            base[i] = self.ff[i] + part(0);
            rp[i] = part(1) + part(2) + gyro.as_ref().map_or(0.0, |v| v[i]);
            yw[i] = if ax == 4 { part(3) } else { 0.0 };
        }
        // Saturation policy: drop yaw and shrink the altitude part first. The limits are on
        // what each rotor gives (its efficiency times the command range); the command is what
        // it must be told for that.
        let eff = &self.efficiency;
        let (hi, lo) = (|i: usize| fmax * eff[i], |i: usize| fmin * eff[i]);
        let total: RotorValues = (0..n).map(|i| base[i] + rp[i] + yw[i]).collect();
        if (0..n).any(|i| total[i] > hi(i)) {
            let mut scale: f64 = 1.0;
            for i in 0..n {
                if base[i] + rp[i] > hi(i) && base[i] > 0.0 {
                    scale = scale.min(((hi(i) - rp[i]) / base[i]).max(0.0));
                }
            }
            for i in 0..n {
                cmd.thrust[i] = told((base[i] * scale + rp[i]).clamp(lo(i), hi(i)), eff[i]);
            }
        } else {
            let mut lam: f64 = 1.0;
            for i in 0..n {
                let f0 = base[i] + rp[i];
                if yw[i] > 0.0 && f0 + yw[i] > hi(i) {
                    lam = lam.min(((hi(i) - f0) / yw[i]).max(0.0));
                }
                if yw[i] < 0.0 && f0 + yw[i] < lo(i) {
                    lam = lam.min(((lo(i) - f0) / yw[i]).max(0.0));
                }
            }
            for i in 0..n {
                cmd.thrust[i] = told((base[i] + rp[i] + lam * yw[i]).clamp(lo(i), hi(i)), eff[i]);
            }
        }
        let s = &mut self.signals;
        s[0] = p_ref.x;
        s[1] = p_ref.y;
        s[2] = p_ref.z;
        s[3] = self.est.cog.x;
        s[4] = self.est.cog.y;
        s[5] = self.est.cog.z;
        s[6] = self.est.cog_velocity.x;
        s[7] = self.est.cog_velocity.y;
        s[8] = self.est.cog_velocity.z;
        s[9] = roll;
        s[10] = pitch;
        s[11] = yaw;
        s[12] = self.target_rp[0];
        s[13] = self.target_rp[1];
        s[14] = sp.yaw;
        s[15..19].copy_from_slice(&self.lqi_int);
    }

    /// Updates the state estimate and the model from `s` without commanding anything (an
    /// outer state machine can read a valid estimate before its first control tick).
    pub fn observe(&mut self, s: &Sensors) {
        if self.last_time.is_none() {
            self.estimate_state(s, 0.001);
            let q = s.joint_angle.clone();
            let ee = self.current_setpoint(s.time).ee_force;
            self.update_model(&q, s.time, &ee, true);
        }
    }

    /// One control tick; `joint` selects what the joint servos get (position targets from the
    /// reference unless an outer loop set torque mode).
    pub fn tick(&mut self, s: &Sensors, cmd: &mut Command) {
        let dt = self.last_time.map_or(0.001, |t0| (s.time - t0).max(1e-6));
        self.last_time = Some(s.time);
        self.signals[19] = 0.0;
        let sp = self.current_setpoint(s.time);
        let ee_force = sp.ee_force;
        // A jump of the planned wrench (a contact made or lost) updates the feed-forward at
        // once; gradual changes follow at the model refresh (the mocap rate).
        let wrench_changed = self
            .setpoint
            .as_ref()
            .is_none_or(|old| (0..2).any(|k| (old.ee_force[k] - ee_force[k]).amax() > 0.25));
        self.estimate_state(s, dt);
        self.update_model(&s.joint_angle, s.time, &ee_force, s.mocap_fresh);
        if wrench_changed {
            self.update_feedforward(&ee_force);
        }
        if s.mocap_fresh || self.setpoint.is_none() {
            self.position_loop(&sp, 0.01, &ee_force);
        }
        self.attitude_loop(&sp, dt, cmd);
        if cmd.joint_mode == JointMode::Position {
            cmd.joint_target.copy_from_slice(&sp.joints);
        }
        self.setpoint = Some(sp);
    }
}

impl Controller for FlightController {
    fn update(&mut self, sensors: &Sensors, cmd: &mut Command) {
        self.tick(sensors, cmd);
    }

    fn signal_names(&self) -> &[&'static str] {
        &SIGNAL_NAMES
    }

    fn signals(&self) -> &[f64] {
        &self.signals
    }
}

/// pinv(Q) restricted to the torque rows: thrust change (n) per unit torque (3).
fn torque_map(c: &Configuration) -> DMatrix<f64> {
    let n = c.allocation.len();
    let q = DMatrix::from_fn(4, n, |r, j| c.allocation[j][r]);
    let pinv = q.clone().pseudo_inverse(1e-9).unwrap_or_else(|_| DMatrix::zeros(n, 4));
    pinv.columns(0, 3).into_owned()
}

/// What a rotor of efficiency `k` must be told to give `f`, N (nothing for a lost rotor).
fn told(f: f64, k: f64) -> f64 {
    if k > 0.0 { f / k } else { 0.0 }
}

/// `c` without rotor `i`'s allocation column (what the LQI design reads of it).
fn without(c: &Configuration, i: usize) -> Configuration {
    let mut r = c.clone();
    r.allocation.remove(i);
    r
}

/// The thrusts of the rotors other than `i` that give the wrench the hover thrust of `c`
/// gives (0 for rotor `i`), N: with four or more left, the least-norm ones; with three, those
/// that give its roll and pitch torque and its thrust (the yaw torque is what remains).
fn hover_without(c: &Configuration, i: usize) -> Vec<f64> {
    let n = c.allocation.len();
    let q = DMatrix::from_fn(4, n, |r, j| c.allocation[j][r]);
    let w = &q * nalgebra::DVector::from_column_slice(&c.hover_thrust);
    let keep: Vec<usize> = (0..n).filter(|j| *j != i).collect();
    let rows: &[usize] = if keep.len() >= 4 { &[0, 1, 2, 3] } else { &[0, 1, 3] };
    let a = DMatrix::from_fn(rows.len(), keep.len(), |r, k| q[(rows[r], keep[k])]);
    let b = nalgebra::DVector::from_fn(rows.len(), |r, _| w[rows[r]]);
    let f = a.pseudo_inverse(1e-9).map_or_else(|_| nalgebra::DVector::zeros(keep.len()), |p| p * b);
    let mut out = vec![0.0; n];
    for (k, j) in keep.iter().enumerate() {
        out[*j] = f[k];
    }
    out
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut x = a % t;
    if x > std::f64::consts::PI {
        x -= t;
    } else if x < -std::f64::consts::PI {
        x += t;
    }
    x
}
