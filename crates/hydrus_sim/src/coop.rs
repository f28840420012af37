//! The cooperative pivot: several robots grasp one box, each at its own grasp point, and pivot
//! it on the ground together (docs/physics.md §13).
//!
//! Each robot flies its own [`MissionController`]: its own flight controller, joint impedance
//! and admittance on its own sensors (motion capture, IMU, encoders, FT). The robots share only
//! the k-contact force plan ([`plan_pivot_multi`](hydrus_core::planning::plan_pivot_multi)),
//! each following its own column of it, and the phase clock: every controller starts at the
//! same instant with the same phase timing, the pivot starts for all at once when every hover
//! has settled, and one robot's abort aborts all. No controller reads another robot's state or
//! sensors.

use hydrus_core::control::flight::{FlightController, FlightParams};
use hydrus_core::control::interaction::{InteractionController, InteractionParams};
use hydrus_core::control::mission::{MissionController, MissionParams, Phase, PivotTable};
use hydrus_core::control::reference::Reference;
use hydrus_core::control::{Command, Controller};
use hydrus_core::error::{HydrusError, Result};
use hydrus_core::planning::grasp_config::grasp_placement;
use hydrus_core::planning::{
    ForceLimit, GraspContact, MultiPlan, MultiPlanOptions, PivotContact, PlanOptions,
    plan_pivot_multi,
};
use hydrus_core::{BoxParams, Params, Progress, RobotModel, RobotParams};
use nalgebra::Vector3;

use crate::trajectory::Trajectory;
use crate::world::{MultiWorld, RobotSpec};

/// Everything the cooperative pivot needs besides the world.
#[derive(Debug, Clone, PartialEq)]
pub struct CoopMission {
    /// The k-contact plan; grasp `r` of the plan is robot `r`'s.
    pub plan: MultiPlan,
    /// Each robot's grasp point in box coordinates (a along the axis, b across), m.
    pub grasp_box: Vec<[f64; 2]>,
    /// Each robot's joint angles of the grasp, rad.
    pub q_grasp: Vec<Vec<f64>>,
    /// Mission parameters, the same for every robot (the shared phase timing).
    pub params: MissionParams,
    /// Flight-controller parameters, the same for every robot.
    pub flight: FlightParams,
}

/// The shared phase clock, before each tick: with several robots the hover gives way to the
/// pivot for all of them at once, when every one is ready (or already past the hover); and one
/// robot's abort is every robot's (each releases and hovers where it is). One robot is left
/// alone (its mission is the single mission).
fn coordinate(controllers: &mut [MissionController]) {
    if controllers.len() < 2 {
        return;
    }
    let go = controllers.iter().all(|c| c.ready_to_pivot() || c.phase() as u8 > Phase::Hover as u8);
    for c in controllers.iter_mut() {
        c.set_pivot_gate(go);
    }
    if let Some(reason) = controllers.iter().find_map(MissionController::abort_reason) {
        for c in controllers.iter_mut().filter(|c| c.abort_reason().is_none()) {
            c.request_abort(reason);
        }
    }
}

/// A flown cooperative mission: one trajectory and one final controller per robot.
pub struct CoopRun {
    /// Robot `r`'s recording (its state, the shared box, its controller's signals).
    pub trajectories: Vec<Trajectory>,
    /// Robot `r`'s mission controller after the run.
    pub controllers: Vec<MissionController>,
}

impl CoopMission {
    /// The cooperative ground pivot of `robot`s grasping box `b` at `q_grasp`, robot r
    /// `grasp_from_end[r]` m from the far end at mid-thickness: the k-contact plan on the ground
    /// (squeeze safety `squeeze_safety`, each grasp within its robot's thrust envelope: weight
    /// m_r g at `q_grasp`, at most n · `thrust_max` in total), the default mission (without
    /// estimation) and flight parameters, and each robot's start: level, standing at its grasp
    /// on the flat box ([`grasp_placement`]).
    ///
    /// # Errors
    /// [`HydrusError::InvalidParams`] naming the field for bad inputs (an empty list, a bad
    /// distance, a wrong `q_grasp`); [`HydrusError::Infeasible`] when no plan exists (e.g. the
    /// box is too heavy for the robots' envelopes).
    pub fn ground(
        robot: &RobotParams,
        b: &BoxParams,
        q_grasp: &[f64],
        grasp_from_end: &[f64],
        squeeze_safety: f64,
    ) -> Result<(Self, Vec<RobotSpec>)> {
        if grasp_from_end.is_empty() {
            return Err(HydrusError::invalid("grasp_from_end", "[]", "needs one per robot"));
        }
        let model = RobotModel::new(robot.clone())?;
        let c = model.at(q_grasp, Vector3::zeros(), Vector3::zeros())?;
        let limit = ForceLimit::thrust(
            c.total_mass * robot.gravity,
            robot.thrust_max * robot.n_links() as f64,
        );
        let mut points = Vec::with_capacity(grasp_from_end.len());
        let mut specs = Vec::with_capacity(grasp_from_end.len());
        for (r, d) in grasp_from_end.iter().enumerate() {
            let at = BoxParams { grasp_from_end: *d, ..b.clone() };
            at.validate().map_err(|e| match e {
                HydrusError::InvalidParams { value, reason, .. } => HydrusError::InvalidParams {
                    field: format!("grasp_from_end[{r}]"),
                    value,
                    reason,
                },
                other => other,
            })?;
            points.push([b.length - d, b.height / 2.0]);
            let (position, orientation) = grasp_placement(&model, q_grasp, &at, 0.0)?;
            specs.push(RobotSpec {
                params: robot.clone(),
                q: q_grasp.to_vec(),
                position,
                orientation,
            });
        }
        let contacts: Vec<GraspContact> = points
            .iter()
            .map(|p| GraspContact { point: *p, limit: Some(limit), squeeze_max: None })
            .collect();
        let base = PlanOptions { squeeze_safety, ..PlanOptions::new(robot, b)? };
        let plan =
            plan_pivot_multi(b, &contacts, &PivotContact::Ground, &MultiPlanOptions::new(base))?;
        let mission = Self {
            plan,
            grasp_box: points,
            q_grasp: vec![q_grasp.to_vec(); grasp_from_end.len()],
            params: MissionParams { estimation: false, ..MissionParams::default() },
            flight: FlightParams::contact(),
        };
        Ok((mission, specs))
    }

    /// Robot `r`'s column of the plan as a mission table: its force on the box, its grasp point
    /// relative to the plan's pivot and its squeeze per end effector.
    pub fn table(&self, r: usize) -> PivotTable {
        let p = &self.plan;
        PivotTable {
            angle: p.angle.clone(),
            grasp_force: p.grasp_force.iter().map(|f| f[r]).collect(),
            grasp_point: p
                .grasp_point
                .iter()
                .zip(&p.pivot_point)
                .map(|(g, o)| [g[r][0] - o[0], g[r][1] - o[1]])
                .collect(),
            squeeze: p.squeeze_force.iter().map(|s| s[r]).collect(),
        }
    }

    /// One mission controller per robot of `world`, which must hold the box and robot `r` at
    /// grasp `r` (without online estimation: its re-plan is the single robot's plan).
    pub fn controllers(&self, world: &MultiWorld) -> Result<Vec<MissionController>> {
        self.params.validate()?;
        self.flight.validate()?;
        let k = world.robot_count();
        let plan_k = self.plan.grasp_force.first().map_or(0, Vec::len);
        if plan_k != k || self.grasp_box.len() != k || self.q_grasp.len() != k {
            return Err(HydrusError::invalid(
                "plan",
                format!(
                    "{plan_k} grasps, {} grasp points, {} grasp shapes",
                    self.grasp_box.len(),
                    self.q_grasp.len()
                ),
                format!("expected one per robot ({k})"),
            ));
        }
        let (Some(b), Some(bs)) = (world.box_params(), world.box_state()) else {
            return Err(HydrusError::invalid("box", "None", "the mission needs a box"));
        };
        let mut out = Vec::with_capacity(k);
        for r in 0..k {
            let v = world.robot(r);
            let n = v.model().n_links();
            let q = &self.q_grasp[r];
            if q.len() != n - 1 {
                return Err(HydrusError::invalid(
                    format!("q_grasp[{r}]"),
                    format!("{} values", q.len()),
                    format!("expected {} joint angles", n - 1),
                ));
            }
            let [a, bb] = self.grasp_box[r];
            let grasp_world = bs.position
                + bs.orientation * Vector3::new(a - b.length / 2.0, 0.0, bb - b.height / 2.0);
            let pivot = grasp_world - bs.orientation * Vector3::new(a, 0.0, bb);
            let yaw = v.link_pose(0).1.euler_angles().2;
            let model = RobotModel::new(v.model().params().clone())?;
            let mut fp = self.flight.clone();
            let start_cog = v.robot_com().1;
            fp.integration_height =
                fp.integration_height.max(start_cog.z + self.params.integration_margin);
            let q0 = v.sensors().joint_angle.clone();
            let hold = Reference::hold([start_cog.x, start_cog.y, start_cog.z], 0.0, q.clone());
            let flight = FlightController::new(model, fp, hold, &q0)?;
            let ip = InteractionParams {
                impedance: Some(self.params.impedance(n - 1)),
                admittance: Some(self.params.interaction_admittance()),
            };
            let inter = InteractionController::new(flight, &ip)?;
            out.push(MissionController::new(
                inter,
                self.table(r),
                self.params.clone(),
                q,
                yaw,
                pivot,
                [a, bb],
            )?);
        }
        Ok(out)
    }

    /// Flies the mission in `world` for at most `max_duration` s (it stops once every robot's
    /// mission is over), recording every `record_every`-th step: the loop of
    /// [`run_multi`](crate::run_multi) with the shared phase clock between the ticks.
    pub fn fly(
        &self,
        world: &mut MultiWorld,
        max_duration: f64,
        record_every: usize,
        progress: &Progress,
    ) -> Result<CoopRun> {
        if !(max_duration.is_finite() && max_duration > 0.0) {
            return Err(HydrusError::invalid(
                "max_duration",
                max_duration,
                "must be finite and > 0",
            ));
        }
        if record_every == 0 {
            return Err(HydrusError::invalid("record_every", 0, "must be >= 1"));
        }
        let mut controllers = self.controllers(world)?;
        let steps = (max_duration / world.params().dt).round() as usize;
        progress.expect(steps as u64);
        let mut cmds = Vec::with_capacity(controllers.len());
        let mut trajectories = Vec::with_capacity(controllers.len());
        for (r, c) in controllers.iter().enumerate() {
            let v = world.robot(r);
            let q: Vec<f64> = v.joint_truth().iter().map(|(q, _)| *q).collect();
            let n = v.model().n_links();
            cmds.push(Command::new(n, &q));
            let mut t = Trajectory::new(n, true, steps / record_every + 1);
            let names = c.signal_names().to_vec();
            t.add_signal_columns(&names);
            trajectories.push(t);
        }
        for k in 0..steps {
            progress.check()?;
            coordinate(&mut controllers);
            for (r, (c, cmd)) in controllers.iter_mut().zip(cmds.iter_mut()).enumerate() {
                c.update(world.robot(r).sensors(), cmd);
            }
            world.step(&cmds)?;
            let done = controllers.iter().all(|c| c.finished());
            if (k + 1) % record_every == 0 || done {
                for (r, (t, c)) in trajectories.iter_mut().zip(&controllers).enumerate() {
                    t.record_from(&world.robot(r));
                    t.record_signals(c.signals());
                }
            }
            progress.advance(1);
            if done {
                break;
            }
        }
        Ok(CoopRun { trajectories, controllers })
    }
}
