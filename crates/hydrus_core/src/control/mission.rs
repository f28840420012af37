//! The pivot mission (docs/physics.md §8.6, paper Sec. VII-C): a state machine around the interaction
//! controller that takes off with the box end grasped, pivots it upright along the force plan
//! with admittance, releases it and retreats.
//!
//! Phases: `Ground` (rotors idle, the joint impedance builds the squeeze) → `TakeOff` (the
//! reference rises along the grasp-point arc to `takeoff_angle`: the box starts turning
//! open-loop, as the paper reports) → `Hover` (hold until the contact force settles) → `Pivot`
//! (admittance in x and z: `p_d = p_R(θ_cmd)`, `f_d = −f_R(θ̂)`, with `θ̂` estimated from the
//! robot's position and the box geometry and `θ_cmd` advancing at `pivot_rate` but never more
//! than `lookahead` ahead of `θ̂`) → `Release` (joints open, planned wrench removed) →
//! `Retreat` → `Done`. Any phase can go to `Aborted` (grasp lost, tilt too large, thrust
//! saturating, phase timeout, a rotor lost): the grip opens and the robot holds its position,
//! after a `SetDown` when the box is off its support; a robot that cannot hold its altitude
//! makes an `EmergencyLanding` first (`response.rs`, with the degraded flight around a weak
//! rotor).
//!
//! Robustness to a box that is not what the robot believes (docs/physics.md §8.7): with
//! `estimation` on, a [`PivotEstimator`](crate::control::pivot_estimator::PivotEstimator) fits the arc the grasp point traces and the box's gravity
//! moment online; whenever the estimate moves beyond `replan_distance` (or the moment by
//! `replan_moment_fraction`) the force plan is solved again for the estimated geometry and mass,
//! and θ̂, p_d and the polar admittance's centre follow the estimated pivot. The admittance runs
//! in x–z (`admittance_frame = world_xz`, the paper's form) or in the pivot's polar frame
//! (`pivot_polar`: radial and tangential, gains `polar_stiffness`, `polar_damping`).
//!
//! Geometry: the box pivots about its bottom edge at world `(pivot_x, ·, pivot_z)` in the x–z
//! plane; the plan's `p_R(θ)`, `f_R(θ)` are relative to the pivot (`force_plan`). The robot is
//! level with a fixed yaw, so the CoG reference is the grasp point plus the constant world
//! offset from the grasp point to the CoG, and `θ̂` follows from the CoG estimate.
//!
//! One engine serves the single mission and every role of a cooperative one: a
//! [`MissionProfile`] says where the mission starts (on the ground or airborne), how it ends
//! (release and retreat, or holding the box) and where θ̂ comes from (the robot's own pose or the
//! shared schedule); [`Estimation`] says whether the estimator is off, observes, or re-plans;
//! [`Coordination`] is what the other robots' missions tell this one before each tick. The
//! parts live in `mission/`: the plan table (`table.rs`), the parameters (`params.rs`), the
//! phases (`phases.rs`), the estimation (`estimation.rs`), the abort monitor (`abort.rs`), the
//! rotor-fault responses (`response.rs`), the residual (`residual.rs`), the logged signals
//! (`signals.rs`) and the profile (`profile.rs`).

mod abort;
mod estimation;
mod lateral;
mod params;
mod phases;
mod profile;
mod regrasp;
mod residual;
mod response;
mod signals;
mod table;
mod tumble;

use nalgebra::Vector3;

use crate::control::fault_monitor::actuation::Feed;
use crate::control::fault_monitor::{Detection, FaultMonitor};
use crate::control::flight::RotorValues;
use crate::control::interaction::InteractionController;
use crate::control::{Command, Controller, JointMode, Sensors};
use crate::error::{HydrusError, Result};
use crate::model::{JointStatics, RobotModel, ground_effect_factor};
use crate::params::{BoxParams, Params};
use crate::planning::PlanOptions;

pub use abort::AbortReason;
use abort::{AbortInputs, AbortMonitor};
use estimation::Estimator;
pub use params::MissionParams;
pub use phases::Phase;
use phases::{MIN_FINAL_HOVER, opening};
pub use profile::{AngleSource, Coordination, Ending, Estimation, MissionProfile, Start};
pub use regrasp::{Chain, GraspCheck, Regrasp};
pub use residual::Residual;
use signals::SignalBlock;
pub use signals::{MISSION_SIGNALS, Signal};
pub use table::PivotTable;
pub use tumble::{MAX_TUMBLES, Tumble};

/// The time step of the first update, before there is a previous one, s (the physics step).
const FIRST_DT: f64 = 0.001;

/// The smallest time step an update takes, s (two updates at the same time).
const MIN_DT: f64 = 1e-6;

/// How often the actuator watch takes its residuals, s (the motion capture's 100 Hz).
const WATCH_PERIOD: f64 = 0.01;

/// The actuator watch is armed this long into the take-off (the lift-off's transient), s.
const WATCH_SETTLE: f64 = 0.5;

/// A horizontal force residual beyond this is a push on the robot (or its swing), not a
/// bias: the FT offset does not follow it, N.
const BIAS_MAX: f64 = 2.0;

/// Time constant with which the FT offset follows the force residual once a biased sensor is
/// found, s. The residual cannot tell a bias from the wind's drag on the links; a shorter one
/// follows a drift better (4 s: every 0.1 N/s drift of the faults campaign pivots) but follows
/// the gusts' drag too (4 s: one gusty run in nine ends short of the end angle); 10 s keeps
/// both (docs/physics.md §15).
const BIAS_FILTER: f64 = 10.0;

/// The clip of the ground-effect model the force residual predicts with (the simulator's
/// default `ground_effect_min_height`), in rotor radii.
const GROUND_EFFECT_MIN_HEIGHT: f64 = 0.5;

/// For the grasp shape evaluated in `c` with its root frame at yaw `yaw` (world, rad): the CoG
/// minus the sphere midpoint, world, m (the level robot), and the midpoint minus the CoG in the
/// CoG frame C, m.
fn grasp_offsets(c: &crate::model::Configuration, yaw: f64) -> (Vector3<f64>, Vector3<f64>) {
    let ee = c.ee_positions.expect("checked: the mission grasps with the end effectors");
    let mid = (ee[0] + ee[1]) / 2.0;
    (
        crate::model::rot_z(yaw) * (c.cog - mid),
        crate::model::rot_z(c.cog_yaw).transpose() * (mid - c.cog),
    )
}

/// The pivot mission controller.
pub struct MissionController {
    inter: InteractionController,
    /// The model configuration the actuator watch's statics solve reuses every tick.
    equilibrium_scratch: crate::model::Configuration,
    table: PivotTable,
    params: MissionParams,
    profile: MissionProfile,
    /// The pivot edge the current plan uses, world, m.
    pivot: Vector3<f64>,
    /// Grasp point in box coordinates (a along the axis, b across), m.
    grasp_box: [f64; 2],
    /// CoG minus grasp midpoint, world, m, for the level robot at its yaw (references).
    cog_offset: Vector3<f64>,
    /// Grasp midpoint minus CoG in the CoG frame C, m (estimation: rotated by the attitude).
    grasp_in_c: Vector3<f64>,
    /// Yaw of the CoG frame, world, rad.
    yaw: f64,
    /// The shape the pivot holds, rad: the planned grasp, or the one a grasp from flight closed at.
    q_grasp: Vec<f64>,
    /// The planned grasp shape (what each grasp from flight aims at), rad.
    q_planned: Vec<f64>,
    q_open: Vec<f64>,
    phase: Phase,
    phase_start: f64,
    transitions: Vec<(f64, Phase)>,
    theta_cmd: f64,
    theta_est: f64,
    /// Where the robot holds (set on entering the ground, the release, the abort), world, m.
    hold: Option<Vector3<f64>>,
    /// Start time and force of the hover's settling window.
    settled_since: Option<(f64, Vector3<f64>)>,
    /// The hover's conditions to start the pivot held at the last update.
    ready: bool,
    monitor: AbortMonitor,
    abort: Option<AbortReason>,
    coordination: Coordination,
    last_time: Option<f64>,
    signals: SignalBlock,
    estimation: Option<Estimator>,
    residual: Residual,
    regrasp: Option<Regrasp>,
    /// The grasp from flight after the pivot, until it starts.
    chain: Option<Chain>,
    /// The grasps from flight that are over (the current one is `regrasp`).
    grasps: Vec<Regrasp>,
    /// Why the chained grasp could not be planned.
    chain_error: Option<String>,
    /// The encoders' joint angles of the last update, rad.
    q_now: Vec<f64>,
    /// Fault detection and ride-through on the sensors.
    faults: FaultMonitor,
    /// The actuator watch ([`Self::watch_actuators`]): the statics' buffer, the servo
    /// residuals and when they were last taken, s.
    actuator_watch: (JointStatics, Vec<f64>, Option<f64>),
    /// Where a set-down takes the box, rad.
    set_down_angle: f64,
    /// Past this box angle a set-down stands the box up, rad.
    tip_angle: f64,
    /// The angle the set-down has to cover, rad.
    set_down_span: f64,
    /// The sensors after the monitor (its buffers reused every tick).
    clean: Sensors,
    /// Tumbling instead of pivoting upright.
    tumble: Option<Tumble>,
    /// The responses to a weak rotor and to a robot that cannot hold its altitude.
    response: response::RotorResponse,
    /// The lateral hold is on ([`Self::hold_laterally`]).
    lateral_hold: bool,
}

impl MissionController {
    /// A mission of shape `profile` for the robot grasping at `q_grasp` with its root frame
    /// level at yaw `yaw` (world), the box pivoting about `pivot` with its grasp point at box
    /// coordinates `grasp_box`, following `table`.
    pub fn new(
        inter: InteractionController,
        table: PivotTable,
        params: MissionParams,
        profile: MissionProfile,
        q_grasp: &[f64],
        yaw: f64,
        pivot: Vector3<f64>,
        grasp_box: [f64; 2],
    ) -> Result<Self> {
        table.validate()?;
        params.validate()?;
        let model: &RobotModel = inter.flight().model();
        let c = model.at(q_grasp, Vector3::zeros(), Vector3::zeros())?;
        if c.ee_positions.is_none() {
            return Err(HydrusError::invalid(
                "robot.end_effector",
                "None",
                "the mission grasps with the end effectors",
            ));
        }
        let (cog_offset, grasp_in_c) = grasp_offsets(&c, yaw);
        let q_open = opening(model, q_grasp, params.release_opening)?;
        let signals = SignalBlock::new(inter.signal_names());
        Ok(Self {
            inter,
            equilibrium_scratch: crate::model::Configuration::default(),
            table,
            params,
            profile,
            pivot,
            grasp_box,
            cog_offset,
            grasp_in_c,
            yaw: yaw + c.cog_yaw,
            q_grasp: q_grasp.to_vec(),
            q_planned: q_grasp.to_vec(),
            q_open,
            phase: Phase::Ground,
            phase_start: 0.0,
            transitions: vec![(0.0, Phase::Ground)],
            theta_cmd: 0.0,
            theta_est: 0.0,
            hold: None,
            settled_since: None,
            ready: false,
            monitor: AbortMonitor::default(),
            abort: None,
            coordination: Coordination::default(),
            last_time: None,
            signals,
            estimation: None,
            residual: Residual::default(),
            regrasp: None,
            chain: None,
            grasps: Vec::new(),
            chain_error: None,
            q_now: q_grasp.to_vec(),
            faults: FaultMonitor::default(),
            actuator_watch: (
                JointStatics {
                    torque: Vec::new(),
                    hover_thrust: Vec::new(),
                    tilt_force: Vector3::zeros(),
                },
                Vec::new(),
                None,
            ),
            set_down_angle: 0.0,
            tip_angle: std::f64::consts::FRAC_PI_2,
            set_down_span: 0.0,
            clean: Sensors::default(),
            tumble: None,
            response: response::RotorResponse::default(),
            lateral_hold: false,
        })
    }

    /// Switches the online estimation on in `mode` when `params.estimation` is set (else, or
    /// with [`Estimation::Off`], the mission does not estimate): `belief` is the box the plan
    /// was made for and `options` the planner's options (with [`Estimation::Replan`] the plan
    /// is re-solved with them on the estimated geometry and mass). The estimator's prior is
    /// the believed pivot, grasp radius and gravity moment.
    pub fn with_estimation(
        mut self,
        belief: &BoxParams,
        options: PlanOptions,
        mode: Estimation,
    ) -> Result<Self> {
        if !self.params.estimation || mode == Estimation::Off {
            return Ok(self);
        }
        let pivot = [self.pivot.x, self.pivot.z];
        let e = Estimator::new(&self.params, belief, options, pivot, self.grasp_box, mode)?;
        self.estimation = Some(e);
        Ok(self)
    }

    /// Starts the mission away from the box with the grasp from flight of `regrasp` (phases
    /// `Approach` → `Descend` → `Close` → `Verify` before `Ground`), the grasp's root frame at
    /// yaw `grasp_yaw` (world, rad) once standing around the box.
    pub fn with_regrasp(mut self, regrasp: Regrasp, grasp_yaw: f64) -> Result<Self> {
        self.set_grasp_yaw(grasp_yaw)?;
        self.start_regrasp(regrasp)?;
        self.phase = Phase::Approach;
        self.transitions = vec![(0.0, Phase::Approach)];
        Ok(self)
    }

    /// The grasp from flight's state (`None` for a mission that starts grasped): the current
    /// or last one.
    pub fn regrasp_state(&self) -> Option<&Regrasp> {
        self.regrasp.as_ref()
    }

    /// The grasps from flight that are over before the current one, in order.
    pub fn earlier_grasps(&self) -> &[Regrasp] {
        &self.grasps
    }

    /// Grasps the box again from flight after the pivot's release and retreat, as `chain`
    /// says (instead of ending the mission).
    #[must_use]
    pub fn with_chain(mut self, chain: Chain) -> Self {
        self.chain = Some(chain);
        self
    }

    /// Why the chained grasp could not be planned (the mission then ended after the retreat).
    pub fn chain_error(&self) -> Option<&str> {
        self.chain_error.as_deref()
    }

    /// The mission's shape.
    pub fn profile(&self) -> MissionProfile {
        self.profile
    }

    /// The current force plan as the mission's table (re-planned when estimating).
    pub fn table(&self) -> &PivotTable {
        &self.table
    }

    /// The pivot edge the current plan uses, world, m.
    pub fn pivot_edge(&self) -> Vector3<f64> {
        self.pivot
    }

    /// The grasp point in box coordinates the current plan uses (a, b), m.
    pub fn grasp_box(&self) -> [f64; 2] {
        self.grasp_box
    }

    /// Re-plans so far (0 without estimation).
    pub fn replans(&self) -> usize {
        self.estimation.as_ref().map_or(0, |e| e.replans)
    }

    /// The box the current plan was made for: the believed box, or with estimation the box of
    /// the estimated geometry and mass (`None` without estimation).
    pub fn estimated_box(&self) -> Option<BoxParams> {
        self.estimation.as_ref().map(|e| e.box_of(self.grasp_box, e.planned.2))
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Phase transitions: (time s, phase entered).
    pub fn transitions(&self) -> &[(f64, Phase)] {
        &self.transitions
    }

    /// Why the mission aborted, if it did.
    pub fn abort_reason(&self) -> Option<AbortReason> {
        self.abort
    }

    /// The interaction controller.
    pub fn interaction(&self) -> &InteractionController {
        &self.inter
    }

    /// Whether the hover met its conditions to start the pivot at the last update (its time
    /// and the settled contact force); `false` in every other phase.
    pub fn ready_to_pivot(&self) -> bool {
        self.phase == Phase::Hover && self.ready
    }

    /// What the other robots' missions say before the next update (see [`Coordination`]);
    /// alone, the default (gate open, no abort) holds.
    pub fn coordinate(&mut self, c: Coordination) {
        self.coordination = c;
    }

    /// Sets the correction applied from the next update on (see [`Residual`]); every value must
    /// be finite and the joint targets one per joint, else nothing changes and the error names
    /// the field.
    pub fn set_residual(&mut self, residual: Residual) -> Result<()> {
        residual.check(self.q_grasp.len())?;
        self.residual = residual;
        Ok(())
    }

    /// Aborts for `reason` at `t`. With the box off its support (a phase that carries it, the
    /// grasp not lost) it is set down first ([`Phase::SetDown`]: back to the ground, or on to
    /// standing past the tipping angle); otherwise the grip opens where the robot is.
    fn abort_with(&mut self, reason: AbortReason, t: f64) {
        self.abort = Some(reason);
        if reason == AbortReason::Sinking {
            self.begin_landing(t);
            return;
        }
        if self.phase.carries_box() && reason != AbortReason::GraspLost {
            self.prepare_set_down();
            self.enter(Phase::SetDown, t);
            return;
        }
        self.hold = Some(self.inter.flight().estimate().cog);
        self.enter(Phase::Aborted, t);
    }

    /// Where a set-down from θ̂ takes the box (back to the ground, or on to standing past
    /// the tipping angle; a tumble past 90° back onto the end face or on to the release) and
    /// the run back's start.
    fn prepare_set_down(&mut self) {
        let half = std::f64::consts::FRAC_PI_2;
        self.set_down_angle = match &self.tumble {
            // Past 90° on e₁: back onto the end face, or past e₁ on to the release.
            Some(tb) if self.theta_est > half => {
                if self.theta_est >= tb.top_angle {
                    tb.release_angle
                } else {
                    half
                }
            }
            _ if self.theta_est >= self.tip_angle => half,
            _ => 0.0,
        };
        self.theta_cmd = self.theta_est.clamp(0.0, self.angle_max());
        self.set_down_span = (self.theta_cmd - self.set_down_angle).abs();
        self.settled_since = None;
    }

    /// The box angle past which its CoG is beyond the pivot edge, so that a set-down stands it
    /// up instead of laying it down, rad (default 90°: always down; the believed box's
    /// `90° − atan(height / length)` from the mission's assembly).
    pub fn set_tip_angle(&mut self, angle: f64) {
        if angle.is_finite() {
            self.tip_angle = angle.clamp(0.0, std::f64::consts::FRAC_PI_2);
        }
    }

    /// The abort condition of this update, if any.
    fn check_abort(&mut self, s: &Sensors, cmd: &Command) -> Option<AbortReason> {
        let est = self.inter.flight().estimate();
        let (roll, pitch, _) = est.attitude.euler_angles();
        let reference = self.inter.flight().setpoint().map_or(est.cog.z, |sp| sp.position.z);
        let (_, _, squeeze) = self.table.at(self.theta_est);
        let inputs = AbortInputs {
            t: s.time,
            phase: self.phase,
            phase_start: self.phase_start,
            tilt_deg: roll.hypot(pitch).to_degrees(),
            thrust: &cmd.thrust,
            thrust_max: self.inter.flight().model().params().thrust_max,
            ft_force: [s.ft[0].force.norm(), s.ft[1].force.norm()],
            squeeze,
            sink: reference - est.cog.z,
            climb: est.cog_velocity.z,
        };
        if self.phase.is_over() {
            return self.monitor.sinking(&inputs).then_some(AbortReason::Sinking);
        }
        self.monitor.check(&self.params, &inputs)
    }

    /// Writes this update's signals: the interaction controller's, the phase and the angles,
    /// the planned force `f_d` and its error, the plan's pivot and the estimator's state.
    fn log(&mut self, f_d: Vector3<f64>) {
        self.signals.set_inner(self.inter.signals());
        let err = if self.phase.follows_plan() {
            (self.inter.force_estimate() - f_d).norm()
        } else {
            f64::NAN
        };
        let nan = f64::NAN;
        let replans = self.replans() as f64;
        let est = self.estimation.as_ref().map(|e| e.estimator.estimate());
        let b = &mut self.signals;
        b.set(Signal::Phase, self.phase as u8 as f64);
        b.set(Signal::ThetaEst, self.theta_est);
        b.set(Signal::ThetaCmd, self.theta_cmd);
        b.set(Signal::FPlanX, f_d.x);
        b.set(Signal::FPlanZ, f_d.z);
        b.set(Signal::ForceError, err);
        b.set(Signal::AbortReason, self.abort.map_or(0.0, |a| a as u8 as f64));
        b.set(Signal::PivotX, self.pivot.x);
        b.set(Signal::PivotZ, self.pivot.z);
        let values = est.map_or([nan; 9], |e| {
            [
                e.pivot[0],
                e.pivot[1],
                e.radius,
                f64::from(u8::from(e.usable)),
                e.arc_deg,
                e.residual,
                e.sigma,
                e.moment,
                replans,
            ]
        });
        let names = [
            Signal::EstPivotX,
            Signal::EstPivotZ,
            Signal::EstRadius,
            Signal::EstUsable,
            Signal::EstArcDeg,
            Signal::EstResidual,
            Signal::EstSigma,
            Signal::EstMoment,
            Signal::Replans,
        ];
        for (s, v) in names.into_iter().zip(values) {
            b.set(s, v);
        }
    }
}

impl Controller for MissionController {
    fn update(&mut self, s: &Sensors, cmd: &mut Command) {
        let mut clean = std::mem::take(&mut self.clean);
        self.faults.filter(s, &mut clean);
        self.tick(&clean, cmd);
        self.clean = clean;
    }

    fn signal_names(&self) -> &[&'static str] {
        &self.signals.names
    }

    fn signals(&self) -> &[f64] {
        &self.signals.values
    }

    fn finished(&self) -> bool {
        matches!(self.phase, Phase::Done | Phase::Aborted)
            && self.last_time.is_some_and(|t| {
                t - self.phase_start >= self.params.final_hover_time.max(MIN_FINAL_HOVER)
            })
    }
}

impl MissionController {
    /// The watch on what the sensors cannot see directly, at [`WATCH_PERIOD`] and armed
    /// while the box is carried, from [`WATCH_SETTLE`] into the take-off on: the servo
    /// residuals ([`FaultMonitor::observe_servos`], with the joints under the impedance) and
    /// the force residual ([`FaultMonitor::observe_force_residual`]): the mass times the
    /// accelerometer's specific force, minus this tick's thrust commands (as the rotors get
    /// them) along the rotor axis
    /// (each with the ground effect at its rotor's estimated height), minus the FT forces,
    /// world, N; the same without the FT forces while the robot flies free
    /// ([`FaultMonitor::observe_free_force`]); and the FT readings themselves
    /// ([`FaultMonitor::observe_ft_readings`]).
    fn watch_actuators(&mut self, s: &Sensors, phase: Phase, impedance: bool, cmd: &Command) {
        let t = s.time;
        let (statics, residual, last) = &mut self.actuator_watch;
        if last.is_some_and(|t0| t - t0 < WATCH_PERIOD) {
            return;
        }
        *last = Some(t);
        let settled = phase != Phase::TakeOff || t - self.phase_start >= WATCH_SETTLE;
        // The box in the grip: carried, or coming down in a set-down or a landing.
        let holding = self.response.landing.as_ref().is_some_and(|l| l.holding);
        let down = phase == Phase::SetDown || (phase == Phase::EmergencyLanding && holding);
        let carried = (phase.carries_box() || down) && settled;
        if self.inter.servo_residual(&cmd.joint_torque, statics, residual) {
            self.faults.observe_servos(t, residual, impedance && carried);
        }
        let f = self.inter.flight();
        let (e, c, radius) = (f.estimate(), f.configuration(), f.model().params().rotor_radius);
        // Each rotor's command times the ground effect at its estimated height (the rotor
        // points are relative to the CoG in frame C, whose axes the attitude turns).
        let given: RotorValues = (cmd.thrust.iter().zip(&c.rotor_positions))
            .map(|(f, p)| {
                let h = e.cog.z + (e.attitude * p).z;
                f * ground_effect_factor(h, radius, GROUND_EFFECT_MIN_HEIGHT)
            })
            .collect();
        // What the rotors give, with the efficiencies the controller believes.
        let thrust: f64 = given.iter().zip(f.rotor_efficiency()).map(|(g, k)| g * k).sum();
        let unexplained =
            e.attitude * s.imu.accel * c.total_mass - e.attitude * Vector3::z() * thrust;
        let r = unexplained - self.inter.force_estimate();
        self.faults.observe_force_residual(t, r, carried);
        self.faults.observe_free_force(t, unexplained, self.flies_free(phase));
        // A biased FT sensor is ridden through: the offset follows the residual's horizontal
        // part (which it enters with the opposite sign) until the two agree again.
        let w = (WATCH_PERIOD / BIAS_FILTER).min(1.0);
        let r_xy = Vector3::new(r.x, r.y, 0.0);
        let follow = carried && self.faults.ft_biased() && r_xy.norm() <= BIAS_MAX;
        let offset_step = follow.then(|| r_xy * w);
        self.faults.observe_ft_readings(t, &s.ft, carried);
        // The shares need a statics solve: only while the watch is armed (and nothing is left
        // to estimate of a rotor taken as lost).
        let lost = self.lost();
        let equilibrium: Option<RotorValues> = (self.inter.force_each())
            .filter(|_| carried && !lost)
            .and_then(|fe| f.equilibrium_thrust(&fe, &mut self.equilibrium_scratch))
            .map(RotorValues::from_slice);
        if let Some(f_eq) = equilibrium.filter(|f_eq| f_eq.len() == given.len()) {
            let shares: RotorValues =
                given.iter().zip(&f_eq).map(|(g, q)| 1.0 - q / g.max(1e-3)).collect();
            self.faults.observe_thrust_shares(t, &shares);
            self.degrade(t, &f_eq);
        }
        if let Some(step) = offset_step {
            self.inter.force_offset -= step;
        }
    }

    /// The weak rotor the fault watch found and isolated, if any.
    pub fn weak_rotor(&self) -> Option<crate::control::fault_monitor::WeakRotor> {
        self.faults.weak_rotor()
    }

    /// The motors' first-order time constant the fault monitor's actuation watch assumes, s.
    pub fn set_rotor_time_constant(&mut self, tau: f64) {
        self.faults.set_rotor_time_constant(tau);
    }

    /// What the fault monitor detected so far (kind and time of each episode).
    pub fn detections(&self) -> &[Detection] {
        self.faults.detections()
    }

    /// One update on the monitor's readings.
    fn tick(&mut self, s: &Sensors, cmd: &mut Command) {
        let t = s.time;
        if self.last_time.is_none() {
            self.inter.flight_mut().observe(s); // a valid estimate for the first set point
            self.note_ground();
        }
        let dt = self.last_time.map_or(FIRST_DT, |t0| (t - t0).max(MIN_DT));
        self.last_time = Some(t);
        if self.q_now.len() == s.joint_angle.len() {
            self.q_now.copy_from_slice(&s.joint_angle);
        }
        self.theta_est = self.estimate_theta();
        if self.estimation.is_some() {
            self.estimate_step(t, dt);
            self.theta_est = self.estimate_theta();
        }
        let phase = self.phase;
        let sp = match phase {
            Phase::Ground => self.ground(t),
            Phase::TakeOff => self.takeoff(t),
            Phase::Hover => self.hover(t),
            Phase::Pivot | Phase::Lower => self.pivot(t, dt),
            Phase::Release => self.release(t),
            Phase::Retreat => self.retreat(t),
            Phase::Done => self.done(),
            Phase::Aborted => self.aborted(t),
            Phase::Approach => self.approach(t, dt),
            Phase::Descend => self.descend(t, dt),
            Phase::Close => self.close(t, dt, s),
            Phase::Verify => self.verify(t, dt, s),
            Phase::SetDown => self.set_down(t, dt),
            Phase::EmergencyLanding => self.emergency_landing(t, dt),
        };
        self.land_if_lost(t);
        let sp = self.residual.apply(phase, sp);
        if !matches!(phase, Phase::Pivot | Phase::Lower) {
            self.inter.tangential = None;
        }
        let (admittance, impedance) = self.modes(phase);
        self.inter.admittance_enabled = admittance;
        self.inter.impedance_enabled = impedance;
        self.inter.polar_centre = Some(self.active_edge() + self.cog_offset);
        if !impedance {
            cmd.joint_mode = JointMode::Position;
        }
        self.hold_laterally(t, phase);
        let f_d = sp.ee_force[0] + sp.ee_force[1];
        self.inter.flight_mut().setpoint_override = Some(sp);
        self.inter.update(s, cmd);
        if let Some(g) = &self.regrasp {
            let k = g.thrust_scale(phase, t);
            cmd.thrust.iter_mut().for_each(|f| *f *= k); // idle while standing on the box
        } else if self.phase == Phase::Ground && self.profile.start == Start::Ground {
            cmd.thrust.iter_mut().for_each(|f| *f = 0.0); // rotors idle on the ground
        }
        if self.response.landed {
            cmd.thrust.iter_mut().for_each(|f| *f = 0.0); // landed after an emergency
        }
        self.watch_actuators(s, phase, impedance, cmd);
        let told: f64 =
            cmd.thrust.iter().zip(self.inter.flight().rotor_efficiency()).map(|(f, k)| f * k).sum();
        let accel = (self.inter.flight().estimate().attitude * s.imu.accel).z;
        let past_takeoff = phase.carries_box() && phase != Phase::TakeOff;
        // On into the free flight after the release (paused while the grip opens): a slow
        // motor from late in the pivot needs more of the correlation's window than the pivot
        // has left.
        let feed = if past_takeoff || (phase != Phase::Approach && self.flies_free(phase)) {
            Feed::On
        } else if phase == Phase::Release {
            Feed::Paused
        } else {
            Feed::Off
        };
        self.faults.observe_actuation(t, told, accel, &s.imu.gyro, feed, past_takeoff);
        // Once the mission is over only a robot that cannot hold its altitude is watched for.
        let reason = if !self.phase.is_over() {
            self.check_abort(s, cmd).or(self.coordination.abort)
        } else if self.watches_sinking() {
            self.check_abort(s, cmd)
        } else {
            None
        };
        if let Some(reason) = reason {
            self.abort_with(reason, t);
        }
        self.log(f_d);
    }
}
