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
//! saturating, phase timeout): the grip opens and the robot holds its position.
//!
//! Robustness to a box that is not what the robot believes (docs/physics.md §8.7): with
//! `estimation` on, a [`PivotEstimator`] fits the arc the grasp point traces and the box's gravity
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

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::control::interaction::{
    AdmittanceFrame, AdmittanceParams, ImpedanceParams, InteractionController,
};
use crate::control::pivot_estimator::{PivotEstimator, PivotEstimatorParams};
use crate::control::reference::Setpoint;
use crate::control::{Command, Controller, JointMode, Sensors};
use crate::error::{HydrusError, Result, check_non_negative, check_positive};
use crate::model::RobotModel;
use crate::params::{BoxParams, FieldRange, Params, range};
use crate::planning::{PivotPlan, PlanOptions, plan_pivot};

/// A pivot plan as a lookup table over the box angle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PivotTable {
    /// Box angle θ, rad, ascending.
    pub angle: Vec<f64>,
    /// Grasp force f_R on the box (x, z), N.
    pub grasp_force: Vec<[f64; 2]>,
    /// Grasp point p_R relative to the pivot (x, z), m.
    pub grasp_point: Vec<[f64; 2]>,
    /// Squeeze per end effector, N.
    pub squeeze: Vec<f64>,
}

impl From<&PivotPlan> for PivotTable {
    /// The mission's lookup table of a force plan: its angles, grasp forces, grasp points
    /// (relative to the pivot edge, which the plan puts at the origin) and squeeze.
    fn from(plan: &PivotPlan) -> Self {
        Self {
            angle: plan.angle.clone(),
            grasp_force: plan.grasp_force.clone(),
            grasp_point: plan.grasp_point.clone(),
            squeeze: plan.squeeze_force.clone(),
        }
    }
}

impl PivotTable {
    /// Checks lengths, ordering and finiteness.
    pub fn validate(&self) -> Result<()> {
        let n = self.angle.len();
        if n < 2
            || self.grasp_force.len() != n
            || self.grasp_point.len() != n
            || self.squeeze.len() != n
        {
            return Err(HydrusError::invalid(
                "plan",
                format!("{n} angles"),
                "needs >= 2 steps and equal lengths",
            ));
        }
        if self.angle.windows(2).any(|w| w[1] <= w[0]) {
            return Err(HydrusError::invalid("plan.angle", "?", "must be strictly increasing"));
        }
        let all = self
            .angle
            .iter()
            .chain(self.squeeze.iter())
            .chain(self.grasp_force.iter().flatten())
            .chain(self.grasp_point.iter().flatten());
        if let Some(v) = all.into_iter().find(|v| !v.is_finite()) {
            return Err(HydrusError::invalid("plan", v, "must be finite"));
        }
        Ok(())
    }

    /// Linear interpolation at θ (clamped to the table): (f_R, p_R, squeeze).
    pub fn at(&self, theta: f64) -> ([f64; 2], [f64; 2], f64) {
        let a = &self.angle;
        let th = theta.clamp(a[0], a[a.len() - 1]);
        let i = a.partition_point(|x| *x <= th).clamp(1, a.len() - 1);
        let s = (th - a[i - 1]) / (a[i] - a[i - 1]);
        let lerp = |p: [f64; 2], q: [f64; 2]| [p[0] + (q[0] - p[0]) * s, p[1] + (q[1] - p[1]) * s];
        (
            lerp(self.grasp_force[i - 1], self.grasp_force[i]),
            lerp(self.grasp_point[i - 1], self.grasp_point[i]),
            self.squeeze[i - 1] + (self.squeeze[i] - self.squeeze[i - 1]) * s,
        )
    }
}

/// Mission parameters (angles in degrees where the name says so).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MissionParams {
    /// Time on the ground building the squeeze with the rotors idle, s.
    pub ground_time: f64,
    /// Box angle reached by the take-off, degrees.
    pub takeoff_angle_deg: f64,
    /// Take-off duration, s.
    pub takeoff_time: f64,
    /// Minimum hover time before pivoting, s.
    pub hover_time: f64,
    /// Contact-force change below which the hover counts as settled (over 0.5 s), N.
    pub settle_force: f64,
    /// Rate of the commanded box angle during the pivot, degrees/s.
    pub pivot_rate_deg: f64,
    /// Largest lead of the commanded over the estimated box angle, degrees.
    pub lookahead_deg: f64,
    /// Estimated box angle at which the box is released, degrees.
    pub end_angle_deg: f64,
    /// Time to open the grip, s.
    pub release_time: f64,
    /// Increase of the sphere separation when opening the grip, m.
    pub release_opening: f64,
    /// Retreat displacement after the release, world, m.
    pub retreat: [f64; 3],
    /// Retreat duration, s.
    pub retreat_time: f64,
    /// Hover time after the retreat before the mission is done, s.
    pub final_hover_time: f64,
    /// Timeout of each phase, s (abort when exceeded).
    pub phase_timeout: f64,
    /// Abort above this tilt, degrees.
    pub abort_tilt_deg: f64,
    /// Grasp counts as lost when an FT force falls below this fraction of the commanded squeeze…
    pub grasp_lost_fraction: f64,
    /// …for this long, s.
    pub grasp_lost_time: f64,
    /// Abort when a rotor stays at its thrust limit this long, s.
    pub saturation_time: f64,
    /// Use the admittance during the pivot (off: position control only; the paper's ablation).
    pub admittance: bool,
    /// Keep the admittance on during take-off and hover too. The paper takes off open-loop;
    /// in simulation the position loop then drags the box along the ground (the pivot edge slid
    /// 0.5 m in a run without it), so by default the robot is compliant from the take-off.
    pub compliant_takeoff: bool,
    /// Admittance gains during the pivot.
    pub admittance_params: AdmittanceParams,
    /// Joint-impedance stiffness and damping (diagonal), N·m/rad and N·m·s/rad.
    pub impedance_gains: [f64; 2],
    /// The flight controller's integrators start once the CoG is this far above its height on
    /// the ground, m: after lift-off, so they do not wind up against the ground.
    pub integration_margin: f64,
    /// The frame the admittance runs in: `world_xz` (the paper's x and z, gains
    /// `admittance_params.stiffness`/`damping`) or `pivot_polar` (radial and tangential about
    /// the pivot, gains `polar_stiffness`/`polar_damping`).
    pub admittance_frame: AdmittanceFrame,
    /// Spring K of the polar admittance (radial, tangential), N/m.
    pub polar_stiffness: [f64; 2],
    /// Damping D of the polar admittance (radial, tangential), N·s/m.
    pub polar_damping: [f64; 2],
    /// Estimate the pivot and the box's moment online and re-plan on the estimate.
    pub estimation: bool,
    /// Settings of the pivot estimator.
    pub estimator: PivotEstimatorParams,
    /// Re-plan when the estimated pivot edge or grasp radius has moved this far from the
    /// geometry of the current plan, m.
    pub replan_distance: f64,
    /// Re-plan when the estimated gravity moment differs from the current plan's by this
    /// fraction, 1.
    pub replan_moment_fraction: f64,
}

impl Default for MissionParams {
    fn default() -> Self {
        Self {
            ground_time: 0.5,
            takeoff_angle_deg: 8.0,
            takeoff_time: 3.0,
            hover_time: 1.5,
            settle_force: 1.5,
            pivot_rate_deg: 5.0,
            lookahead_deg: 4.0,
            end_angle_deg: 89.0,
            release_time: 1.5,
            release_opening: 0.08,
            retreat: [0.5, 0.0, 0.3],
            retreat_time: 3.0,
            final_hover_time: 1.0,
            phase_timeout: 40.0,
            abort_tilt_deg: 30.0,
            grasp_lost_fraction: 0.3,
            grasp_lost_time: 0.2,
            saturation_time: 0.5,
            admittance: true,
            compliant_takeoff: true,
            // The planned wrench is already cancelled by the contact-wrench compensation; a
            // measured-force feed-forward would also "cancel" the planned force before the
            // contact carries it (at take-off) and tilt the robot through the lever arm.
            // Softer springs than the position loop and joint impedance put together leave the
            // admittance room to settle the radial (internal) force: with K = (40, 60) N/m
            // the 7–9 mm offset between the CoG estimate and the planned path cost 0.9 N of
            // force error at the start and the end of the pivot, with (20, 30) N/m 0.6 N.
            admittance_params: AdmittanceParams {
                axes: [true, true],
                stiffness: [20.0, 30.0],
                damping: [15.0, 20.0],
                force_feedforward: false,
                force_deadband: 0.2,
                ..AdmittanceParams::default()
            },
            impedance_gains: [20.0, 3.0],
            integration_margin: 0.03,
            // Measured over the robustness cases (docs/physics.md §8.7): with the estimation
            // the paper's x–z admittance tracks within 0.65 N in every case but the push, the
            // polar frame reaches 0.8 N with an exact model. The estimation is what matters.
            admittance_frame: AdmittanceFrame::WorldXz,
            polar_stiffness: [0.0, 30.0],
            polar_damping: [15.0, 20.0],
            estimation: true,
            estimator: PivotEstimatorParams::default(),
            replan_distance: 0.003,
            replan_moment_fraction: 0.03,
        }
    }
}

impl MissionParams {
    /// Impedance parameters for `n_joints`.
    pub fn impedance(&self, n_joints: usize) -> ImpedanceParams {
        ImpedanceParams::diagonal(n_joints, self.impedance_gains[0], self.impedance_gains[1])
    }

    /// The admittance the interaction controller runs: `admittance_params` in the frame
    /// `admittance_frame`, with the polar gains in the polar frame.
    pub fn interaction_admittance(&self) -> AdmittanceParams {
        match self.admittance_frame {
            AdmittanceFrame::WorldXz => self.admittance_params.clone(),
            AdmittanceFrame::PivotPolar => AdmittanceParams {
                frame: AdmittanceFrame::PivotPolar,
                stiffness: self.polar_stiffness,
                damping: self.polar_damping,
                ..self.admittance_params.clone()
            },
        }
    }
}

impl Params for MissionParams {
    const NAME: &'static str = "MissionParams";
    const RANGES: &'static [FieldRange] = &[
        range("ground_time", 0.0, 60.0, "s"),
        range("takeoff_angle_deg", 0.0, 45.0, "deg"),
        range("takeoff_time", 0.1, 60.0, "s"),
        range("hover_time", 0.0, 60.0, "s"),
        range("settle_force", 0.01, 50.0, "N"),
        range("pivot_rate_deg", 0.1, 90.0, "deg/s"),
        range("lookahead_deg", 0.01, 45.0, "deg"),
        range("end_angle_deg", 1.0, 90.0, "deg"),
        range("release_time", 0.01, 60.0, "s"),
        range("release_opening", 0.0, 1.5, "rad"),
        range("retreat[*]", -5.0, 5.0, "m"),
        range("retreat_time", 0.1, 60.0, "s"),
        range("final_hover_time", 0.0, 60.0, "s"),
        range("phase_timeout", 0.1, 3600.0, "s"),
        range("abort_tilt_deg", 1.0, 90.0, "deg"),
        range("grasp_lost_fraction", 0.0, 1.0, "1"),
        range("grasp_lost_time", 0.001, 60.0, "s"),
        range("saturation_time", 0.001, 60.0, "s"),
        range("admittance_params.stiffness[*]", 0.0, 1e4, "N/m"),
        range("admittance_params.damping[*]", 0.01, 1e4, "N s/m"),
        range("admittance_params.ft_time_constant", 0.0, 1.0, "s"),
        range("admittance_params.max_speed", 0.001, 5.0, "m/s"),
        range("admittance_params.force_deadband", 0.0, 50.0, "N"),
        range("impedance_gains[*]", 0.0, 1e4, "N m/rad, N m s/rad"),
        range("integration_margin", 0.0, 1.0, "m"),
        range("polar_stiffness[*]", 0.0, 1e4, "N/m"),
        range("polar_damping[*]", 0.01, 1e4, "N s/m"),
        range("estimator.prior_sigma[*]", 1e-4, 1.0, "m"),
        range("estimator.noise", 1e-5, 0.1, "m"),
        range("estimator.spacing", 1e-4, 0.1, "m"),
        range("estimator.min_arc_deg", 0.0, 90.0, "deg"),
        range("estimator.max_sigma", 1e-5, 1.0, "m"),
        range("estimator.prior_gate", 0.1, 100.0, "1"),
        range("estimator.outlier_sigma", 1.0, 100.0, "1"),
        range("estimator.moment_prior_fraction", 1e-3, 10.0, "1"),
        range("estimator.moment_noise", 1e-4, 100.0, "N m"),
        range("estimator.moment_interval", 1e-3, 10.0, "s"),
        range("estimator.lateral_force", 1e-3, 100.0, "N"),
        range("replan_distance", 1e-4, 1.0, "m"),
        range("replan_moment_fraction", 1e-4, 1.0, "1"),
    ];

    fn validate(&self) -> Result<()> {
        self.check_ranges()?;
        let positive = [
            ("takeoff_time", self.takeoff_time),
            ("settle_force", self.settle_force),
            ("pivot_rate_deg", self.pivot_rate_deg),
            ("lookahead_deg", self.lookahead_deg),
            ("release_time", self.release_time),
            ("retreat_time", self.retreat_time),
            ("phase_timeout", self.phase_timeout),
            ("abort_tilt_deg", self.abort_tilt_deg),
            ("grasp_lost_time", self.grasp_lost_time),
            ("saturation_time", self.saturation_time),
        ];
        for (f, v) in positive {
            check_positive(f, v)?;
        }
        let non_negative = [
            ("ground_time", self.ground_time),
            ("hover_time", self.hover_time),
            ("release_opening", self.release_opening),
            ("final_hover_time", self.final_hover_time),
            ("grasp_lost_fraction", self.grasp_lost_fraction),
            ("integration_margin", self.integration_margin),
        ];
        for (f, v) in non_negative {
            check_non_negative(f, v)?;
        }
        self.estimator.validate()?;
        check_positive("replan_distance", self.replan_distance)?;
        check_positive("replan_moment_fraction", self.replan_moment_fraction)?;
        if !(0.0..90.0).contains(&self.takeoff_angle_deg) {
            return Err(HydrusError::invalid(
                "takeoff_angle_deg",
                self.takeoff_angle_deg,
                "must be in [0, 90)",
            ));
        }
        if !(self.end_angle_deg > self.takeoff_angle_deg && self.end_angle_deg <= 90.0) {
            return Err(HydrusError::invalid(
                "end_angle_deg",
                self.end_angle_deg,
                "must be in (takeoff_angle_deg, 90]",
            ));
        }
        if !self.retreat.iter().all(|v| v.is_finite()) {
            return Err(HydrusError::invalid(
                "retreat",
                format!("{:?}", self.retreat),
                "must be finite",
            ));
        }
        Ok(())
    }
}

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
}

impl Phase {
    /// Every phase in the order of its number (the value logged in `ctrl_phase`).
    pub const ALL: [Phase; 8] = [
        Self::Ground,
        Self::TakeOff,
        Self::Hover,
        Self::Pivot,
        Self::Release,
        Self::Retreat,
        Self::Done,
        Self::Aborted,
    ];

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        ["ground", "takeoff", "hover", "pivot", "release", "retreat", "done", "aborted"]
            [self as usize]
    }
}

/// Why the mission aborted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AbortReason {
    /// An FT sensor lost its contact force.
    GraspLost = 1,
    /// Tilt above the limit.
    Tilt = 2,
    /// A rotor stayed saturated.
    ThrustSaturation = 3,
    /// A phase took too long.
    Timeout = 4,
}

impl AbortReason {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::GraspLost => "grasp lost",
            Self::Tilt => "tilt too large",
            Self::ThrustSaturation => "thrust saturating",
            Self::Timeout => "phase timeout",
        }
    }
}

/// Names of the mission's own signals (logged after the interaction controller's). The pivot
/// the plan uses (`pivot_x`, `pivot_z`, m), the estimator's pivot, radius (m), whether it is
/// usable (0/1), the arc it covered (deg), its residual and largest standard deviation (m), the
/// estimated gravity moment at θ = 0 (N·m; NaN without estimation) and the re-plans so far.
pub const MISSION_SIGNALS: [&str; 18] = [
    "phase",
    "theta_est",
    "theta_cmd",
    "f_plan_x",
    "f_plan_z",
    "force_error",
    "abort_reason",
    "pivot_x",
    "pivot_z",
    "est_pivot_x",
    "est_pivot_z",
    "est_radius",
    "est_usable",
    "est_arc_deg",
    "est_residual",
    "est_sigma",
    "est_moment",
    "replans",
];

/// What the estimation needs besides the estimator: the believed box and the planner's options
/// to re-plan with, the grasp point on the flat box and the moment of the current plan.
struct Robust {
    estimator: PivotEstimator,
    belief: BoxParams,
    options: PlanOptions,
    /// Sum and count of the grasp-point samples on the ground (the box flat), world x–z, m.
    ground: ([f64; 2], usize),
    /// The current plan's pivot (x, z), grasp radius, m, and `m a`, kg·m.
    planned: ([f64; 2], f64, f64),
    replans: usize,
}

/// The pivot mission controller.
pub struct MissionController {
    inter: InteractionController,
    table: PivotTable,
    params: MissionParams,
    pivot: Vector3<f64>,
    /// Grasp point in box coordinates (a along the axis, b across), m.
    grasp_box: [f64; 2],
    /// CoG minus grasp midpoint, world, m, for the level robot at its yaw (references).
    cog_offset: Vector3<f64>,
    /// Grasp midpoint minus CoG in the CoG frame C, m (estimation: rotated by the attitude).
    grasp_in_c: Vector3<f64>,
    yaw: f64,
    q_grasp: Vec<f64>,
    q_open: Vec<f64>,
    phase: Phase,
    phase_start: f64,
    transitions: Vec<(f64, Phase)>,
    theta_cmd: f64,
    theta_est: f64,
    hold: Option<Vector3<f64>>,
    settled_since: Option<(f64, Vector3<f64>)>,
    lost_since: [Option<f64>; 2],
    saturated_since: Option<f64>,
    abort: Option<AbortReason>,
    last_time: Option<f64>,
    names: Vec<&'static str>,
    signals: Vec<f64>,
    robust: Option<Robust>,
    residual: Residual,
    /// The hover may start the pivot (a cooperative mission holds it until every robot is
    /// ready); `true` unless closed.
    pivot_gate: bool,
    /// The hover's conditions to start the pivot held at the last update.
    ready: bool,
    /// An abort asked for from outside, taken at the next update.
    requested_abort: Option<AbortReason>,
    /// The robot starts in the air (see [`Self::airborne`]).
    airborne: bool,
    /// θ̂ is the commanded angle (see [`Self::scheduled_angle`]).
    scheduled: bool,
    /// The mission ends holding the box (see [`Self::hold_at_end`]).
    hold_at_end: bool,
    /// The estimate may re-plan (see [`Self::without_replanning`]).
    replan: bool,
}

impl MissionController {
    /// A mission for the robot grasping at `q_grasp` with its root frame level at yaw `yaw`
    /// (world), the box pivoting about `pivot` with its grasp point at box coordinates
    /// `grasp_box`, following `table`.
    pub fn new(
        inter: InteractionController,
        table: PivotTable,
        params: MissionParams,
        q_grasp: &[f64],
        yaw: f64,
        pivot: Vector3<f64>,
        grasp_box: [f64; 2],
    ) -> Result<Self> {
        table.validate()?;
        params.validate()?;
        let model: &RobotModel = inter.flight().model();
        let c = model.at(q_grasp, Vector3::zeros(), Vector3::zeros())?;
        let Some(ee) = c.ee_positions else {
            return Err(HydrusError::invalid(
                "robot.end_effector",
                "None",
                "the mission grasps with the end effectors",
            ));
        };
        let rot = crate::model::rot_z(yaw);
        let mid = (ee[0] + ee[1]) / 2.0;
        let cog_offset = rot * (c.cog - mid);
        let grasp_in_c = crate::model::rot_z(c.cog_yaw).transpose() * (mid - c.cog);
        let q_open = opening(model, q_grasp, params.release_opening)?;
        let mut names: Vec<&'static str> = inter.signal_names().to_vec();
        names.extend(MISSION_SIGNALS);
        let signals = vec![0.0; names.len()];
        Ok(Self {
            inter,
            table,
            params,
            pivot,
            grasp_box,
            cog_offset,
            grasp_in_c,
            yaw: yaw + c.cog_yaw,
            q_grasp: q_grasp.to_vec(),
            q_open,
            phase: Phase::Ground,
            phase_start: 0.0,
            transitions: vec![(0.0, Phase::Ground)],
            theta_cmd: 0.0,
            theta_est: 0.0,
            hold: None,
            settled_since: None,
            lost_since: [None, None],
            saturated_since: None,
            abort: None,
            last_time: None,
            names,
            signals,
            robust: None,
            residual: Residual::default(),
            pivot_gate: true,
            ready: false,
            requested_abort: None,
            airborne: false,
            scheduled: false,
            hold_at_end: false,
            replan: true,
        })
    }

    /// The online estimation (when switched on by [`Self::with_estimation`]) runs on the robot's
    /// own sensors and is recorded, and θ̂ is taken about the plan's pivot as with it, but the
    /// plan is never re-solved: for a robot of a cooperative mission, whose force carries only
    /// its share of the box's moment (the moment fit is then not the box's) and whose plan is
    /// the shared k-contact plan.
    pub fn without_replanning(mut self) -> Self {
        self.replan = false;
        self
    }

    /// The robot starts in the air, already grasping (in a cooperative mission: over the box, or
    /// holding a box off the ground). Its ground phase then keeps the rotors on and holds the
    /// start position while the joint impedance builds the squeeze and the planned force at
    /// θ = 0 comes in along a smooth ramp; the rest of the mission is unchanged.
    pub fn airborne(mut self) -> Self {
        self.airborne = true;
        self
    }

    /// θ̂ is the commanded angle θ_cmd: for a robot that holds the pivot itself (pivoting in the
    /// air), whose own pose says nothing about the box angle. Its θ_cmd then runs on the shared
    /// phase clock alone: the take-off ramp, then `pivot_rate_deg` from the start of the pivot.
    pub fn scheduled_angle(mut self) -> Self {
        self.scheduled = true;
        self
    }

    /// The mission ends holding the box where the pivot ended instead of releasing it: the done
    /// phase keeps the grasp, the squeeze and the planned force at the final angle (pivoting in
    /// the air, where the box would fall if a robot let go).
    pub fn hold_at_end(mut self) -> Self {
        self.hold_at_end = true;
        self
    }

    /// Switches the online estimation on (when `params.estimation` is set): `belief` is the box
    /// the plan was made for and `options` the planner's options (the plan is re-solved with
    /// them on the estimated geometry and mass). The estimator's prior is the believed pivot,
    /// grasp radius and gravity moment. Without this call the mission does not estimate.
    pub fn with_estimation(mut self, belief: &BoxParams, options: PlanOptions) -> Result<Self> {
        if !self.params.estimation {
            return Ok(self);
        }
        belief.validate()?;
        let radius = self.grasp_box[0].hypot(self.grasp_box[1]);
        let ma = belief.mass * belief.length / 2.0;
        let mb = belief.mass * belief.height / 2.0;
        let pivot = [self.pivot.x, self.pivot.z];
        let estimator =
            PivotEstimator::new(&self.params.estimator, pivot, radius, [ma, mb], options.gravity)?;
        self.robust = Some(Robust {
            estimator,
            belief: belief.clone(),
            options,
            ground: ([0.0, 0.0], 0),
            planned: (pivot, radius, ma),
            replans: 0,
        });
        Ok(self)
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
        self.robust.as_ref().map_or(0, |r| r.replans)
    }

    /// The box the current plan was made for: the believed box, or with estimation the box of
    /// the estimated geometry and mass (`None` without estimation).
    pub fn estimated_box(&self) -> Option<BoxParams> {
        self.robust.as_ref().map(|r| Self::box_of(r, self.grasp_box, r.planned.2))
    }

    /// The box of the grasp point `(a, b)` in box coordinates and moment term `ma` kg·m: the
    /// believed box with length `a + grasp_from_end`, height `2 b` and mass `ma / (length / 2)`.
    fn box_of(r: &Robust, grasp_box: [f64; 2], ma: f64) -> BoxParams {
        let length = grasp_box[0] + r.options.grasp_from_end;
        BoxParams {
            length,
            height: 2.0 * grasp_box[1],
            mass: ma / (length / 2.0),
            ..r.belief.clone()
        }
    }

    /// With estimation: the angle of the grasp point about the current pivot when the box lay
    /// flat (the mean of its estimates on the ground; the plan's before the ground phase has
    /// any), rad. θ̂ is the grasp point's angle from there, so a wrong pivot scales θ̂ by the
    /// ratio of the radii instead of offsetting it.
    fn start_angle(&self, r: &Robust) -> f64 {
        match r.ground {
            (sum, n) if n > 0 => {
                (sum[1] / n as f64 - self.pivot.z).atan2(sum[0] / n as f64 - self.pivot.x)
            }
            _ => self.grasp_box[1].atan2(self.grasp_box[0]),
        }
    }

    /// The grasp midpoint from the estimated pose and the encoder shape (forward kinematics at
    /// the joint encoders), world, m.
    fn grasp_from_encoders(&self) -> Vector3<f64> {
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
    /// the box is held and turning, and re-plans when the estimate has moved far enough.
    fn estimate_step(&mut self, t: f64) {
        let phase = self.phase;
        let elapsed = self.elapsed(t);
        let g = self.grasp_from_encoders();
        let f_box = -self.inter.force_estimate();
        let theta = self.theta_est;
        let takeoff = self.params.takeoff_angle_deg.to_radians();
        let Some(r) = self.robust.as_mut() else { return };
        let gx = [g.x, g.z];
        match phase {
            Phase::Ground => {
                if gx.iter().all(|v| v.is_finite()) {
                    r.ground.0[0] += gx[0];
                    r.ground.0[1] += gx[1];
                    r.ground.1 += 1;
                }
                return;
            }
            // A push across the box (a force on the grasp across the pivot plane) moves the
            // grasp point out of the plane of its arc: nothing is learnt while it lasts.
            Phase::TakeOff | Phase::Hover | Phase::Pivot
                if (-f_box.y).abs() > r.estimator.lateral_force() => {}
            Phase::TakeOff | Phase::Hover | Phase::Pivot => {
                r.estimator.observe_grasp(gx);
                let settled = phase == Phase::Pivot || (phase == Phase::Hover && elapsed >= 0.5);
                if settled && theta > 0.5 * takeoff {
                    r.estimator.observe_force(gx, [f_box.x, f_box.z], theta, t);
                }
            }
            _ => return,
        }
        if !self.replan {
            return;
        }
        let e = r.estimator.estimate();
        let ma = r.estimator.moment().estimate()[0];
        let (pivot0, radius0, ma0) = r.planned;
        let moved = e.usable
            && ((e.pivot[0] - pivot0[0]).hypot(e.pivot[1] - pivot0[1])
                > self.params.replan_distance
                || (e.radius - radius0).abs() > self.params.replan_distance);
        let heavier = r.estimator.moment().samples() >= 8
            && (ma - ma0).abs() > self.params.replan_moment_fraction * ma0.abs();
        if !(moved || heavier) {
            return;
        }
        let (pivot, radius) = if e.usable { (e.pivot, e.radius) } else { (pivot0, radius0) };
        // The grasp point on the flat box seen from the estimated pivot, at the fitted radius.
        let (sum, n) = r.ground;
        let phi = if n > 0 {
            (sum[1] / n as f64 - pivot[1]).atan2(sum[0] / n as f64 - pivot[0])
        } else {
            self.grasp_box[1].atan2(self.grasp_box[0])
        };
        let (a, b_half) = (radius * phi.cos(), radius * phi.sin());
        if !(a > 0.0 && b_half > 0.0) {
            return;
        }
        let ma = if heavier { ma } else { ma0 };
        let b = Self::box_of(r, [a, b_half], ma);
        // A geometry the planner refuses (or a box outside its ranges) keeps the current plan.
        let Ok(plan) = b.validate().and_then(|()| plan_pivot(&b, &r.options)) else {
            return;
        };
        let table = PivotTable::from(&plan);
        if table.validate().is_err() {
            return;
        }
        r.planned = (pivot, radius, ma);
        r.replans += 1;
        self.table = table;
        self.pivot = Vector3::new(pivot[0], self.pivot.y, pivot[1]);
        self.grasp_box = [a, b_half];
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

    /// Opens (`true`, the default) or closes the gate from the hover to the pivot: with it
    /// closed a ready hover keeps hovering. A cooperative mission opens every robot's gate at
    /// once when all are ready (the shared phase clock).
    pub fn set_pivot_gate(&mut self, open: bool) {
        self.pivot_gate = open;
    }

    /// Aborts with `reason` at the next update unless the mission is already over (released,
    /// retreating, done or aborted): a cooperative mission aborts every robot when one does.
    pub fn request_abort(&mut self, reason: AbortReason) {
        self.requested_abort = Some(reason);
    }

    fn enter(&mut self, p: Phase, t: f64) {
        self.phase = p;
        self.phase_start = t;
        self.transitions.push((t, p));
    }

    /// CoG reference for box angle θ.
    fn cog_at(&self, theta: f64) -> Vector3<f64> {
        let (_, p, _) = self.table.at(theta);
        self.pivot + Vector3::new(p[0], 0.0, p[1]) + self.cog_offset
    }

    /// θ̂ from the robot's estimated pose and the box geometry: the grasp midpoint is where the
    /// CoG estimate and the estimated attitude put it; the box angle follows from where that
    /// point lies on its circle about the pivot edge.
    ///
    /// With estimation the grasp point comes from the encoder shape ([`Self::grasp_from_encoders`])
    /// and the pivot and grasp point are the current plan's (the estimated ones once re-planned).
    fn estimate_theta(&self) -> f64 {
        if self.scheduled {
            return self.theta_cmd;
        }
        if let Some(r) = &self.robust {
            let g = self.grasp_from_encoders() - self.pivot;
            return g.z.atan2(g.x) - self.start_angle(r);
        }
        let e = self.inter.flight().estimate();
        let g = e.cog + e.attitude * self.grasp_in_c - self.pivot;
        g.z.atan2(g.x) - self.grasp_box[1].atan2(self.grasp_box[0])
    }

    fn setpoint(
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
            joints: joints.to_vec(),
            ee_force: [f, f],
            squeeze,
        }
    }

    /// Time since the current phase began, s.
    fn elapsed(&self, t: f64) -> f64 {
        t - self.phase_start
    }

    /// Whether the admittance and the joint impedance run in `phase` (the phase the update
    /// started in, not one it switched to).
    fn modes(&self, phase: Phase) -> (bool, bool) {
        let p = &self.params;
        match phase {
            Phase::Ground => (false, true),
            Phase::TakeOff | Phase::Hover => (p.admittance && p.compliant_takeoff, true),
            Phase::Pivot => (p.admittance, true),
            Phase::Done if self.hold_at_end => (p.admittance, true),
            Phase::Release | Phase::Retreat | Phase::Done | Phase::Aborted => (false, false),
        }
    }

    /// Ground: rotors idle, holding where the robot stands while the joint impedance builds
    /// the squeeze of θ = 0; ends after `ground_time`. Airborne ([`Self::airborne`]): the
    /// rotors stay on and the planned force of θ = 0 ramps in smoothly over the phase.
    fn ground(&mut self, t: f64) -> Setpoint {
        let elapsed = self.elapsed(t);
        if elapsed >= self.params.ground_time {
            self.enter(Phase::TakeOff, t);
        }
        let (f_r, _, squeeze) = self.table.at(0.0);
        let here = *self.hold.get_or_insert(self.inter.flight().estimate().cog);
        let force = self.airborne.then(|| {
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
    fn takeoff(&mut self, t: f64) -> Setpoint {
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
    /// force has stayed within `settle_force` for 0.5 s.
    fn hover(&mut self, t: f64) -> Setpoint {
        let (f_r, _, squeeze) = self.table.at(self.theta_cmd);
        // Settled: the contact force stays within `settle_force` of its value at the start of
        // a 0.5 s window (under position control it need not match the plan yet; the
        // admittance brings it there).
        let f = self.inter.force_estimate();
        match self.settled_since {
            Some((_, f0)) if (f - f0).norm() < self.params.settle_force => {}
            _ => self.settled_since = Some((t, f)),
        }
        self.ready = self.elapsed(t) >= self.params.hover_time
            && self.settled_since.is_some_and(|(t0, _)| t - t0 > 0.5);
        if self.ready && self.pivot_gate {
            self.enter(Phase::Pivot, t);
        }
        let position = self.cog_at(self.theta_cmd);
        self.setpoint(position, Vector3::zeros(), &self.q_grasp, Some(f_r), squeeze)
    }

    /// Pivot: θ_cmd advances at `pivot_rate_deg` (at most `lookahead_deg` ahead of θ̂) along
    /// the plan, with the planned force at θ̂; ends when θ̂ reaches `end_angle_deg`.
    fn pivot(&mut self, t: f64, dt: f64) -> Setpoint {
        let p = &self.params;
        let rate = p.pivot_rate_deg.to_radians();
        let cap = self.theta_est + p.lookahead_deg.to_radians();
        let next = (self.theta_cmd + rate * dt).min(cap).min(std::f64::consts::FRAC_PI_2);
        let moving = next > self.theta_cmd;
        self.theta_cmd = self.theta_cmd.max(next);
        let (f_r, _, squeeze) =
            self.table.at(self.theta_est.clamp(0.0, std::f64::consts::FRAC_PI_2));
        let v = if moving {
            (self.cog_at(self.theta_cmd + 1e-3) - self.cog_at(self.theta_cmd)) / 1e-3 * rate
        } else {
            Vector3::zeros()
        };
        if self.theta_est >= self.params.end_angle_deg.to_radians() {
            self.hold = Some(self.cog_at(self.theta_cmd));
            self.enter(if self.hold_at_end { Phase::Done } else { Phase::Release }, t);
        }
        let position = self.cog_at(self.theta_cmd);
        self.setpoint(position, v, &self.q_grasp, Some(f_r), squeeze)
    }

    /// Release: opens the grip while holding position; ends after `release_time`.
    fn release(&mut self, t: f64) -> Setpoint {
        let sp = self.open_grip(t);
        if self.elapsed(t) >= self.params.release_time {
            self.enter(Phase::Retreat, t);
        }
        sp
    }

    /// Retreat: moves by `retreat` along a smooth ramp with the grip open; ends after
    /// `retreat_time`.
    fn retreat(&mut self, t: f64) -> Setpoint {
        let elapsed = self.elapsed(t);
        let sp = self.retreated(smoothstep(elapsed / self.params.retreat_time));
        if elapsed >= self.params.retreat_time {
            self.enter(Phase::Done, t);
        }
        sp
    }

    /// Done: hovers at the end of the retreat; the mission is finished once this phase has
    /// lasted `final_hover_time` (at least 1 s). With [`Self::hold_at_end`]: holds the box at the
    /// pivot's last set point with the grasp, the squeeze and the planned force of θ_cmd.
    fn done(&self) -> Setpoint {
        if self.hold_at_end {
            let (f_r, _, squeeze) = self.table.at(self.theta_cmd);
            let here = self.hold.unwrap_or_else(|| self.cog_at(self.theta_cmd));
            return self.setpoint(here, Vector3::zeros(), &self.q_grasp, Some(f_r), squeeze);
        }
        self.retreated(1.0)
    }

    /// Aborted: opens the grip as the release does and holds where the abort happened; the
    /// mission is finished once this phase has lasted `final_hover_time` (at least 1 s).
    fn aborted(&mut self, t: f64) -> Setpoint {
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

    fn check_abort(&mut self, s: &Sensors, cmd: &Command) -> Option<AbortReason> {
        let t = s.time;
        let (roll, pitch, _) = self.inter.flight().estimate().attitude.euler_angles();
        if roll.hypot(pitch).to_degrees() > self.params.abort_tilt_deg {
            return Some(AbortReason::Tilt);
        }
        let limits = self.inter.flight().model().params();
        let saturated = cmd.thrust.iter().any(|f| *f >= limits.thrust_max - 1e-9);
        if saturated && self.phase != Phase::Ground {
            let since = *self.saturated_since.get_or_insert(t);
            if t - since > self.params.saturation_time {
                return Some(AbortReason::ThrustSaturation);
            }
        } else {
            self.saturated_since = None;
        }
        if matches!(self.phase, Phase::TakeOff | Phase::Hover | Phase::Pivot) {
            let (_, _, squeeze) = self.table.at(self.theta_est);
            for k in 0..2 {
                if s.ft[k].force.norm() < self.params.grasp_lost_fraction * squeeze {
                    let since = *self.lost_since[k].get_or_insert(t);
                    if t - since > self.params.grasp_lost_time {
                        return Some(AbortReason::GraspLost);
                    }
                } else {
                    self.lost_since[k] = None;
                }
            }
        }
        if t - self.phase_start > self.params.phase_timeout
            && !matches!(self.phase, Phase::Done | Phase::Aborted)
        {
            return Some(AbortReason::Timeout);
        }
        None
    }
}

/// Joint targets that move the spheres `opening` m further apart (along the gradient of the
/// separation, one Newton step on a linearisation).
fn opening(model: &RobotModel, q: &[f64], opening: f64) -> Result<Vec<f64>> {
    let sep = |q: &[f64]| -> Result<f64> {
        let c = model.at(q, Vector3::zeros(), Vector3::zeros())?;
        let p = c
            .ee_positions
            .ok_or_else(|| HydrusError::invalid("robot.end_effector", "None", "needed"))?;
        Ok((p[0] - p[1]).norm())
    };
    let s0 = sep(q)?;
    let h = 1e-6;
    let mut grad = vec![0.0; q.len()];
    for j in 0..q.len() {
        let mut qp = q.to_vec();
        qp[j] += h;
        grad[j] = (sep(&qp)? - s0) / h;
    }
    let g2: f64 = grad.iter().map(|g| g * g).sum();
    if g2 < 1e-12 {
        return Ok(q.to_vec());
    }
    let lim = model.params();
    Ok(q.iter()
        .zip(&grad)
        .map(|(a, g)| (a + opening * g / g2).clamp(lim.joint_min, lim.joint_max))
        .collect())
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

impl Controller for MissionController {
    fn update(&mut self, s: &Sensors, cmd: &mut Command) {
        let t = s.time;
        if self.last_time.is_none() {
            self.inter.flight_mut().observe(s); // a valid estimate for the first set point
        }
        let dt = self.last_time.map_or(0.001, |t0| (t - t0).max(1e-6));
        self.last_time = Some(t);
        self.theta_est = self.estimate_theta();
        if self.robust.is_some() {
            self.estimate_step(t);
            self.theta_est = self.estimate_theta();
        }
        let phase = self.phase;
        let sp = match phase {
            Phase::Ground => self.ground(t),
            Phase::TakeOff => self.takeoff(t),
            Phase::Hover => self.hover(t),
            Phase::Pivot => self.pivot(t, dt),
            Phase::Release => self.release(t),
            Phase::Retreat => self.retreat(t),
            Phase::Done => self.done(),
            Phase::Aborted => self.aborted(t),
        };
        let sp = self.residual.apply(phase, sp);
        let (admittance, impedance) = self.modes(phase);
        self.inter.admittance_enabled = admittance;
        self.inter.impedance_enabled = impedance;
        self.inter.polar_centre = Some(self.pivot + self.cog_offset);
        if !impedance {
            cmd.joint_mode = JointMode::Position;
        }
        let f_d = sp.ee_force[0] + sp.ee_force[1];
        self.inter.flight_mut().setpoint_override = Some(sp);
        self.inter.update(s, cmd);
        if self.phase == Phase::Ground && !self.airborne {
            cmd.thrust.iter_mut().for_each(|f| *f = 0.0); // rotors idle on the ground
        }
        if !matches!(self.phase, Phase::Aborted | Phase::Done | Phase::Retreat | Phase::Release)
            && let Some(reason) = self.check_abort(s, cmd).or(self.requested_abort)
        {
            self.abort = Some(reason);
            self.hold = Some(self.inter.flight().estimate().cog);
            self.enter(Phase::Aborted, t);
        }
        let n = self.inter.signal_names().len();
        self.signals[..n].copy_from_slice(self.inter.signals());
        let err = if self.phase == Phase::Pivot {
            (self.inter.force_estimate() - f_d).norm()
        } else {
            f64::NAN
        };
        self.signals[n..n + 9].copy_from_slice(&[
            self.phase as u8 as f64,
            self.theta_est,
            self.theta_cmd,
            f_d.x,
            f_d.z,
            err,
            self.abort.map_or(0.0, |a| a as u8 as f64),
            self.pivot.x,
            self.pivot.z,
        ]);
        let est = self.robust.as_ref().map(|r| r.estimator.estimate());
        let nan = f64::NAN;
        let replans = self.replans() as f64;
        self.signals[n + 9..].copy_from_slice(&est.map_or([nan; 9], |e| {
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
        }));
    }

    fn signal_names(&self) -> &[&'static str] {
        &self.names
    }

    fn signals(&self) -> &[f64] {
        &self.signals
    }

    fn finished(&self) -> bool {
        matches!(self.phase, Phase::Done | Phase::Aborted)
            && self
                .last_time
                .is_some_and(|t| t - self.phase_start >= self.params.final_hover_time.max(1.0))
    }
}

/// An external correction of the mission's set point while it carries the box (take-off, hover,
/// pivot), e.g. a learned policy's action; the default (all zero, no override) leaves the
/// mission exactly as it is. Ground, release, retreat and abort are never changed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Residual {
    /// Offset of the CoG position set point (the admittance's `p_d`) in world x and z, m.
    pub position: [f64; 2],
    /// Offset of the planned force on the box `f_R` in world x and z, N (the force target on
    /// the robot, `f_d = −f_R`, moves by minus this, half on each end effector).
    pub force: [f64; 2],
    /// Replaces the set point's CoG position (world, m), yaw (rad) and joint targets (rad, n − 1)
    /// with zero velocity; the offsets above then act on it.
    pub setpoint: Option<(Vector3<f64>, f64, Vec<f64>)>,
}

impl Residual {
    /// `sp` corrected in `phase` (the phase the update started in).
    fn apply(&self, phase: Phase, mut sp: Setpoint) -> Setpoint {
        if *self == Self::default()
            || !matches!(phase, Phase::TakeOff | Phase::Hover | Phase::Pivot)
        {
            return sp;
        }
        if let Some((p, yaw, q)) = &self.setpoint
            && q.len() == sp.joints.len()
        {
            sp.position = *p;
            sp.velocity = Vector3::zeros();
            sp.yaw = *yaw;
            sp.joints.copy_from_slice(q);
        }
        sp.position.x += self.position[0];
        sp.position.z += self.position[1];
        for f in &mut sp.ee_force {
            f.x -= self.force[0] / 2.0;
            f.z -= self.force[1] / 2.0;
        }
        sp
    }
}

impl MissionController {
    /// Sets the correction applied from the next update on (see [`Residual`]); every value must
    /// be finite and the joint targets one per joint, else nothing changes and the error names
    /// the field.
    pub fn set_residual(&mut self, residual: Residual) -> Result<()> {
        let (p, yaw, q) = match &residual.setpoint {
            Some((p, yaw, q)) => (p.as_slice(), *yaw, q.as_slice()),
            None => (&[][..], 0.0, &[][..]),
        };
        if q.len() != self.q_grasp.len() && residual.setpoint.is_some() {
            return Err(HydrusError::invalid(
                "residual.joints",
                format!("{} values", q.len()),
                format!("expected {} joint targets", self.q_grasp.len()),
            ));
        }
        let fields = [
            ("residual.position", &residual.position[..]),
            ("residual.force", &residual.force[..]),
            ("residual.setpoint_position", p),
            ("residual.yaw", &[yaw][..]),
            ("residual.joints", q),
        ];
        for (name, v) in fields {
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(HydrusError::invalid(name, x, "must be finite"));
            }
        }
        self.residual = residual;
        Ok(())
    }
}
