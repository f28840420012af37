//! The pivot mission assembled from its parts (docs/architecture.md §4): the force plan, the
//! grasp shape, the mission, flight and interaction parameters, and the box the controller
//! believes, put together against a world that holds the robot at its grasp.
//!
//! This is the one place that knows how the parts fit: the Python binding hands them over and
//! a Rust program (the `pivot_step` example, the `mission_flight` test) flies the same mission.

use hydrus_core::control::flight::{FlightController, FlightParams, INTEGRATE_ALWAYS};
use hydrus_core::control::interaction::{InteractionController, InteractionParams};
use hydrus_core::control::mission::{
    Chain, Estimation, MissionController, MissionParams, MissionProfile, PivotTable, Regrasp,
    Start, Tumble,
};
use hydrus_core::control::reference::Reference;
use hydrus_core::error::check_positive;
use hydrus_core::error::{HydrusError, Result};
use hydrus_core::planning::approach::{
    ApproachParams, ApproachStart, BoxEnd, BoxPose, plan_approach,
};
use hydrus_core::planning::grasp_config::grasp_placement;
use hydrus_core::planning::tumble::{TumbleParams, TumblePlan, plan_tumble};
use hydrus_core::planning::{PivotPlan, PlanOptions, PlanSolver};
use hydrus_core::{BoxParams, Params, Progress, RobotModel, RobotParams};
use nalgebra::Vector3;

use crate::params::SimParams;
use crate::run::run_with;
use crate::trajectory::Trajectory;
use crate::world::{InitialState, RobotView, SimWorld};

/// The world at the mission's start: the box lying flat with its pivot edge at the origin and
/// the robot standing level at its grasp, shape `q_grasp`, both spheres on the box's side faces
/// at the grasp point ([`grasp_placement`]).
pub fn grasp_world(
    robot: &RobotParams,
    b: &BoxParams,
    sim: &SimParams,
    q_grasp: &[f64],
) -> Result<SimWorld> {
    let model = RobotModel::new(robot.clone())?;
    let (robot_position, robot_orientation) = grasp_placement(&model, q_grasp, b, 0.0)?;
    let init =
        InitialState { q: q_grasp.to_vec(), robot_position, robot_orientation, box_pose: None };
    SimWorld::new(robot, Some(b), sim, &init)
}

/// Everything the pivot mission needs besides the world.
#[derive(Debug, Clone, PartialEq)]
pub struct PivotMission {
    /// The force plan as the mission's lookup table over θ.
    pub table: PivotTable,
    /// Joint angles of the grasp, rad (the shape the robot holds through the pivot).
    pub q_grasp: Vec<f64>,
    /// Mission parameters (phase timing, admittance, abort limits).
    pub params: MissionParams,
    /// Flight-controller parameters (default [`FlightParams::contact`]).
    pub flight: FlightParams,
    /// The box the controller believes; `None`: the true box of the world.
    pub box_model: Option<BoxParams>,
    /// Where the controller believes the pivot edge is relative to where it is, along the box
    /// axis, m (0: where the believed box puts it; 0.03: the box lies 3 cm from where the robot
    /// believes).
    pub believed_pivot_offset: f64,
    /// The planner's options for re-planning on the estimate (`MissionParams::estimation`);
    /// `None`: [`PlanOptions::new`] for the robot and the believed box with the exact solver.
    pub plan_options: Option<PlanOptions>,
    /// The grasp from flight before the ground phase; `None`: the robot starts grasped.
    pub approach: Option<ApproachSpec>,
    /// Tumble the box instead of standing it up; `None`: the pivot.
    pub tumble: Option<TumbleSpec>,
}

/// A tumble mission's settings (docs/physics.md §16).
#[derive(Debug, Clone, PartialEq)]
pub struct TumbleSpec {
    /// The tumble planner's settings.
    pub params: TumbleParams,
    /// Tumbles to fly (the grasp from flight between two).
    pub tumbles: usize,
    /// A stand-up (the pivot to 90°) after the last tumble.
    pub stand_up: bool,
    /// The grasp from flight's settings between tumbles.
    pub approach: ApproachParams,
}

/// What the grasp from flight starts from besides the world: the robot is wherever the world
/// holds it (hovering or standing away from the box).
#[derive(Debug, Clone, PartialEq)]
pub struct ApproachSpec {
    /// The approach path's, the closing's and the verification's settings.
    pub params: ApproachParams,
    /// The box end to grasp.
    pub end: BoxEnd,
    /// Pivot once the grasp verified (else hold it standing).
    pub then_pivot: bool,
    /// Where the robot believes the box lies minus where it lies, world (x, y), m.
    pub box_offset: [f64; 2],
    /// After the pivot, release and retreat: grasp the upright box again from flight, at the
    /// end now on the ground, from the same side (needs `then_pivot`).
    pub then_regrasp: bool,
}

/// A flown mission: the recording and the controller's final state.
pub struct MissionRun {
    /// The recorded trajectory (world state and the controller's signals).
    pub trajectory: Trajectory,
    /// The mission controller after the run (phase, transitions, abort reason, gain updates).
    pub controller: MissionController,
}

impl PivotMission {
    /// The mission for `plan` grasped at `q_grasp`, with the default parameters.
    pub fn new(plan: &PivotPlan, q_grasp: Vec<f64>) -> Self {
        Self {
            table: PivotTable::from(plan),
            q_grasp,
            params: MissionParams::default(),
            flight: FlightParams::contact(),
            box_model: None,
            believed_pivot_offset: 0.0,
            plan_options: None,
            approach: None,
            tumble: None,
        }
    }

    /// The tumble plan the mission flies for the box it believes in `world` (its planner
    /// options those of the pivot, solved with Clarabel).
    ///
    /// # Errors
    /// [`HydrusError::InvalidParams`] without a tumble or a box; those of [`plan_tumble`]
    /// (a box the robot cannot tumble is refused naming the phase and the limit).
    pub fn tumble_plan(&self, world: &SimWorld) -> Result<TumblePlan> {
        let (Some(spec), Some(b)) = (&self.tumble, world.box_params()) else {
            return Err(HydrusError::invalid("tumble", "None", "needs a tumble and a box"));
        };
        let belief = self.box_model.as_ref().unwrap_or(b);
        let options = PlanOptions { solver: PlanSolver::Clarabel, ..self.options(world, belief)? };
        plan_tumble(world.model(), belief, &self.q_grasp, &options, &spec.params)
    }

    /// The planner's options for the believed box `belief`: [`PivotMission::plan_options`] or
    /// [`PlanOptions::new`] with the exact solver.
    fn options(&self, world: &SimWorld, belief: &BoxParams) -> Result<PlanOptions> {
        match &self.plan_options {
            Some(o) => Ok(o.clone()),
            None => Ok(PlanOptions {
                solver: PlanSolver::Exact,
                ..PlanOptions::new(world.model().params(), belief)?
            }),
        }
    }

    /// Re-plans on the estimate with the squeeze safety factor `safety` (the one the mission's
    /// plan was solved with) and the exact solver; the other options are
    /// [`PlanOptions::new`] for the robot of `world` and the box the controller believes.
    ///
    /// # Errors
    /// [`HydrusError::InvalidParams`] when `safety` is not finite and positive or `world` holds
    /// no box.
    pub fn set_replan_squeeze_safety(&mut self, world: &SimWorld, safety: f64) -> Result<()> {
        check_positive("squeeze_safety", safety)?;
        let Some(belief) = self.box_model.as_ref().or(world.box_params()) else {
            return Err(HydrusError::invalid(
                "box",
                "None",
                "the mission needs a box in the world",
            ));
        };
        let options = PlanOptions {
            squeeze_safety: safety,
            solver: PlanSolver::Exact,
            ..PlanOptions::new(world.model().params(), belief)?
        };
        self.plan_options = Some(options);
        Ok(())
    }

    /// The mission controller for `world`, which must hold a box and the robot at its grasp.
    ///
    /// The controller knows where it grasps (the true grasp point on the box) and believes the
    /// box dimensions of [`PivotMission::box_model`]: the pivot edge it assumes lies
    /// `length − grasp_from_end` along the box and `height / 2` below that point.
    pub fn controller(&self, world: &SimWorld) -> Result<MissionController> {
        self.params.validate()?;
        self.flight.validate()?;
        if let Some(b) = &self.box_model {
            b.validate().map_err(|e| e.under("box_model"))?;
        }
        let n = world.model().n_links();
        if self.q_grasp.len() != n - 1 {
            return Err(HydrusError::invalid(
                "q_grasp",
                format!("{} values", self.q_grasp.len()),
                format!("expected {} joint angles", n - 1),
            ));
        }
        let (Some(b), Some(bs)) = (world.box_params(), world.box_state()) else {
            return Err(HydrusError::invalid(
                "box",
                "None",
                "the mission needs a box in the world",
            ));
        };
        let belief = self.box_model.as_ref().unwrap_or(b);
        let grasp_world = bs.position
            + bs.orientation * Vector3::new(b.length / 2.0 - b.grasp_from_end, 0.0, 0.0);
        if !(self.believed_pivot_offset.is_finite() && self.believed_pivot_offset.abs() <= 1.0) {
            return Err(HydrusError::invalid(
                "believed_pivot_offset",
                self.believed_pivot_offset,
                "must be finite and within ±1 m",
            ));
        }
        let grasp_box = [belief.length - belief.grasp_from_end, belief.height / 2.0];
        let pivot = grasp_world
            - bs.orientation
                * Vector3::new(grasp_box[0] - self.believed_pivot_offset, 0.0, grasp_box[1]);
        let options = self.options(world, belief)?;
        let tumble = match &self.tumble {
            Some(spec) => {
                if self.approach.as_ref().is_some_and(|a| a.then_regrasp) {
                    return Err(HydrusError::invalid(
                        "then_regrasp",
                        true,
                        "a tumble regrasps between its tumbles itself",
                    ));
                }
                let plan = self.tumble_plan(world)?;
                let t =
                    Tumble::new(&plan, belief, spec.tumbles, spec.stand_up, spec.approach.clone())?;
                Some((PivotTable::from(&plan), t))
            }
            None => None,
        };
        let mode = if tumble.is_some() { Estimation::Off } else { Estimation::Replan };
        let regrasp = match &self.approach {
            Some(a) => Some(self.regrasp(world, a, belief)?),
            None => None,
        };
        let pivot = match &self.approach {
            Some(a) => pivot + Vector3::new(a.box_offset[0], a.box_offset[1], 0.0),
            None => pivot,
        };
        let standing_cog_z = regrasp.as_ref().map(|g| g.plan.landed_cog.z);
        let c = mission_controller(
            &world.rig(),
            RobotMission {
                table: self.table.clone(),
                params: self.params.clone(),
                flight: &self.flight,
                profile: MissionProfile::single(),
                q_grasp: &self.q_grasp,
                pivot,
                grasp_box,
                estimation: Some((belief, options, mode)),
                standing_cog_z,
            },
        )?;
        let c = match regrasp {
            Some(g) => {
                let yaw = g.plan.grasp_root.1.euler_angles().2;
                c.with_regrasp(g, yaw)?
            }
            None => c,
        };
        let c = match tumble {
            Some((table, t)) => c.with_tumble(table, t)?,
            None => c,
        };
        Ok(match &self.approach {
            // The pivot leaves the box standing on its end face about the believed pivot edge:
            // its footprint spans `height` towards −x from the edge.
            Some(a) if a.then_regrasp => c.with_chain(Chain {
                belief: belief.clone(),
                pose: BoxPose {
                    x: pivot.x - belief.height / 2.0,
                    y: pivot.y,
                    yaw: 0.0,
                    upright: true,
                },
                end: BoxEnd::Far,
                params: a.params.clone(),
                then_pivot: false,
            }),
            _ => c,
        })
    }

    /// The grasp from flight of `a` from where `world` holds the robot to the box it holds,
    /// believed to be box `belief` lying `a.box_offset` from where it lies.
    fn regrasp(&self, world: &SimWorld, a: &ApproachSpec, belief: &BoxParams) -> Result<Regrasp> {
        for (i, v) in a.box_offset.iter().enumerate() {
            if !(v.is_finite() && v.abs() <= 1.0) {
                return Err(HydrusError::invalid(
                    format!("approach.box_offset[{i}]"),
                    v,
                    "must be finite and within ±1 m",
                ));
            }
        }
        let bs = world.box_state().expect("checked by the caller");
        let yaw = bs.orientation.euler_angles().2;
        if a.then_regrasp && !a.then_pivot {
            return Err(HydrusError::invalid(
                "then_regrasp",
                true,
                "the grasp after the pivot needs then_pivot",
            ));
        }
        if a.then_pivot && (a.end != BoxEnd::Far || yaw.abs() > 1e-6) {
            return Err(HydrusError::Infeasible(format!(
                "the pivot after the grasp turns the box about world y: it needs the far end of a                  box along world +x (end '{}', box yaw {:.3} rad)",
                a.end.name(),
                yaw
            )));
        }
        let pose = BoxPose {
            x: bs.position.x + a.box_offset[0],
            y: bs.position.y + a.box_offset[1],
            yaw,
            upright: false,
        };
        let rig = world.rig();
        let (root, rot) = rig.link_pose(0);
        let start =
            ApproachStart { root, yaw: rot.euler_angles().2, q: rig.sensors().joint_angle.clone() };
        let model = world.model();
        let plan = plan_approach(model, belief, pose, a.end, &self.q_grasp, &start, &a.params)?;
        Regrasp::new(model, plan, a.params.clone(), a.then_pivot)
    }

    /// Flies the mission in `world` for at most `max_duration` s (it stops once the mission is
    /// over), recording every `record_every`-th step.
    pub fn fly(
        &self,
        world: &mut SimWorld,
        max_duration: f64,
        record_every: usize,
    ) -> Result<MissionRun> {
        self.fly_with(world, max_duration, record_every, &Progress::new())
    }

    /// [`PivotMission::fly`] counting physics steps in `progress` and stopping with
    /// [`HydrusError::Interrupted`] once it is cancelled.
    pub fn fly_with(
        &self,
        world: &mut SimWorld,
        max_duration: f64,
        record_every: usize,
        progress: &Progress,
    ) -> Result<MissionRun> {
        check_positive("max_duration", max_duration)?;
        let mut controller = self.controller(world)?;
        let steps = (max_duration / world.params().dt).round() as usize;
        let trajectory = run_with(world, &mut controller, steps, record_every, progress)?;
        Ok(MissionRun { trajectory, controller })
    }
}

/// What one robot's mission controller is built from besides its robot: the parts in which the
/// single mission and each role of a cooperative one differ.
pub struct RobotMission<'a> {
    /// The force plan (the robot's column of it) as the mission's table.
    pub table: PivotTable,
    /// Mission parameters.
    pub params: MissionParams,
    /// Flight-controller parameters.
    pub flight: &'a FlightParams,
    /// Where the mission starts, how it ends and where θ̂ comes from.
    pub profile: MissionProfile,
    /// Joint angles of the grasp, rad.
    pub q_grasp: &'a [f64],
    /// The pivot the plan's grasp points are relative to, world, m.
    pub pivot: Vector3<f64>,
    /// The grasp point relative to the pivot in box coordinates, m.
    pub grasp_box: [f64; 2],
    /// The box the controller believes, the planner's options and what the estimation does
    /// (`None`: no estimation).
    pub estimation: Option<(&'a BoxParams, PlanOptions, Estimation)>,
    /// The CoG height standing on the ground when that is not where the robot starts (the grasp
    /// from flight), m; `None`: the start's.
    pub standing_cog_z: Option<f64>,
}

/// The mission controller of `robot` for `m`: its flight controller holding the robot's start
/// (its integrators from the start in the air, from `integration_margin` above the start on
/// the ground, so they do not wind up against it), its joint impedance and admittance from
/// `m.params`, its yaw the root frame's, and the estimation of `m.estimation`.
///
/// # Errors
/// Those of the controllers' constructors (bad parameters, a grasp without end effectors).
pub fn mission_controller(robot: &RobotView<'_>, m: RobotMission<'_>) -> Result<MissionController> {
    let n = robot.model().n_links();
    let yaw = robot.link_pose(0).1.euler_angles().2;
    let model = RobotModel::new(robot.model().params().clone())?;
    let mut fp = m.flight.clone();
    let start_cog = robot.robot_com().1;
    fp.integration_height = match m.profile.start {
        Start::Airborne => INTEGRATE_ALWAYS,
        Start::Ground => fp
            .integration_height
            .max(m.standing_cog_z.unwrap_or(start_cog.z) + m.params.integration_margin),
    };
    let q0 = robot.sensors().joint_angle.clone();
    let hold = Reference::hold([start_cog.x, start_cog.y, start_cog.z], 0.0, m.q_grasp.to_vec());
    let flight = FlightController::new(model, fp, hold, &q0)?;
    let ip = InteractionParams {
        impedance: Some(m.params.impedance(n - 1)),
        admittance: Some(m.params.interaction_admittance()),
    };
    let inter = InteractionController::new(flight, &ip)?;
    let mut c = MissionController::new(
        inter,
        m.table,
        m.params,
        m.profile,
        m.q_grasp,
        yaw,
        m.pivot,
        m.grasp_box,
    )?;
    c.set_rotor_time_constant(robot.params().rotor_time_constant);
    if let Some((belief, _, _)) = &m.estimation {
        // Past 90° − atan(h / L) the CoG is beyond the pivot edge: a set-down stands it up.
        c.set_tip_angle(std::f64::consts::FRAC_PI_2 - belief.height.atan2(belief.length));
    }
    match m.estimation {
        Some((belief, options, mode)) => c.with_estimation(belief, options, mode),
        None => Ok(c),
    }
}
