//! The cooperative pivot: several robots grasp one box, each at its own grasp point, and pivot
//! it together, on the ground or in the air about one robot's grasp (docs/physics.md §13).
//!
//! Each robot flies its own [`MissionController`]: its own flight controller, joint impedance
//! and admittance, and (turning robots) its own pivot estimator, on its own sensors (motion
//! capture, IMU, encoders, FT). The robots share only
//! the k-contact force plan ([`plan_pivot_multi`](hydrus_core::planning::plan_pivot_multi)),
//! each following its own column of it, and the phase clock: every controller starts at the
//! same instant with the same phase timing, the pivot starts for all at once when every hover
//! has settled, and one robot's abort aborts all. No controller reads another robot's state or
//! sensors.

use hydrus_core::control::flight::FlightParams;
use hydrus_core::control::mission::{
    Coordination, Ending, Estimation, MissionController, MissionParams, MissionProfile, Phase,
    PivotTable, Start,
};
use hydrus_core::error::check_positive;
use hydrus_core::error::{HydrusError, Result};
use hydrus_core::planning::grasp_config::{BodySide, grasp_pose_at};
use hydrus_core::planning::{
    ForceLimit, GraspContact, MultiPlan, MultiPlanOptions, PivotContact, PlanOptions,
    plan_pivot_multi,
};
use hydrus_core::{BoxParams, Params, Progress, RobotModel, RobotParams};
use nalgebra::{UnitQuaternion, Vector3};

use crate::mission::{RobotMission, mission_controller};
use crate::params::SimParams;
use crate::run::{Runner, TickHook};
use crate::trajectory::Trajectory;
use crate::world::{RobotSpec, World};

/// One robot's grasp in a cooperative mission.
#[derive(Debug, Clone, PartialEq)]
pub struct CoopGrasp {
    /// Grasp point in box coordinates (a along the axis from the pivot end, b across the
    /// thickness from the bottom face), m: the sphere midpoint, the spheres on the side faces.
    pub point: [f64; 2],
    /// Which side of the grasp the robot's body is on (at θ = 0).
    pub side: BodySide,
    /// Joint angles of the grasp, rad (n − 1).
    pub q: Vec<f64>,
}

/// What each robot does in a cooperative mission.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoopRole {
    /// Turns the box, following grasp column `c` of the plan.
    Grasp(usize),
    /// Holds the box's pivot in the air (the plan's pivot force), its box angle from the
    /// shared phase clock ([`MissionProfile::pivot_holder`]).
    Pivot,
}

/// Everything the cooperative pivot needs besides the world.
#[derive(Debug, Clone, PartialEq)]
pub struct CoopMission {
    /// The k-contact plan; grasp column c of the plan is the robot with role `Grasp(c)`.
    pub plan: MultiPlan,
    /// Each robot's role.
    pub roles: Vec<CoopRole>,
    /// Each robot's grasp: point in box coordinates (the pivot holder's is the plan's pivot),
    /// side and joint angles.
    pub grasps: Vec<CoopGrasp>,
    /// The plan's pivot in box coordinates, m: (0, 0), the edge, on the ground.
    pub pivot_box: [f64; 2],
    /// The box is held in place until the end of the ground phase (`params.ground_time`):
    /// a box that starts in the robots' hands, off the ground
    /// ([`World::hold_box_until`]).
    pub hold_box: bool,
    /// Every robot holds the box at the end instead of releasing it
    /// ([`Ending::Hold`]).
    pub hold_at_end: bool,
    /// Each robot's start (parameters, joint angles, root pose).
    pub start: Vec<RobotSpec>,
    /// The box's start pose (centre, orientation); `None`: flat with its pivot edge at the
    /// origin.
    pub box_pose: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
    /// Mission parameters, the same for every robot (the shared phase timing); the pivot
    /// holder runs them without the admittance (it stands in for the ground) and without the
    /// estimation. With `estimation` (the default) each turning robot runs its own pivot
    /// estimator without re-planning ([`Estimation::Observe`]).
    pub params: MissionParams,
    /// Flight-controller parameters, the same for every robot.
    pub flight: FlightParams,
}

/// The shared phase clock, before each tick: with several robots the hover gives way to the
/// pivot for all of them at once, when every one is ready (or already past the hover); and one
/// robot's abort is every robot's (each releases and hovers where it is). One robot is left
/// alone (its mission is the single mission).
struct PhaseClock;

impl TickHook<MissionController> for PhaseClock {
    fn before_tick(&mut self, _: &mut World, controllers: &mut [MissionController]) -> Result<()> {
        if controllers.len() < 2 {
            return Ok(());
        }
        let go =
            controllers.iter().all(|c| c.ready_to_pivot() || c.phase() as u8 > Phase::Hover as u8);
        let reason = controllers.iter().find_map(MissionController::abort_reason);
        for c in controllers.iter_mut() {
            let abort = if c.abort_reason().is_none() { reason } else { None };
            c.coordinate(Coordination { pivot_gate: go, abort });
        }
        Ok(())
    }
}

/// Where the box pivots in [`CoopMission::build`].
#[derive(Debug, Clone, Copy)]
enum PivotKind {
    /// On the ground, about its edge at the origin.
    Ground,
    /// In the air about robot A's grasp, the box's bottom this high (m).
    Air(f64),
}

/// A flown cooperative mission: one trajectory and one final controller per robot.
pub struct CoopRun {
    /// Robot `r`'s recording (its state, the shared box, its controller's signals).
    pub trajectories: Vec<Trajectory>,
    /// Robot `r`'s mission controller after the run.
    pub controllers: Vec<MissionController>,
    /// Robot–robot contacts over the run ([`World::robot_contact`]): steps with one and
    /// the largest contact force, N.
    pub robot_contact: (u64, f64),
}

/// Robot `r`'s start at `grasp`: its root pose with the spheres at box point `grasp.point` of
/// the box whose pivot-end bottom edge (box-frame origin) is at `origin`, level.
fn start_at(
    robot: &RobotParams,
    model: &RobotModel,
    grasp: &CoopGrasp,
    origin: Vector3<f64>,
    r: usize,
) -> Result<RobotSpec> {
    let [a, b] = grasp.point;
    let point = origin + Vector3::new(a, 0.0, b);
    let (position, orientation) = grasp_pose_at(model, &grasp.q, point, grasp.side)
        .map_err(|e| e.under(&format!("grasps[{r}]")))?;
    Ok(RobotSpec { params: robot.clone(), q: grasp.q.clone(), position, orientation })
}

/// Errors unless `point` lies on the box's side faces with the spheres inside them, m.
fn check_point(b: &BoxParams, point: [f64; 2], field: &str) -> Result<()> {
    let [a, h] = point;
    if !(a.is_finite() && a > 0.0 && a < b.length) {
        return Err(HydrusError::invalid(
            format!("{field}.point[0]"),
            a,
            format!("must be inside the box's length (0, {})", b.length),
        ));
    }
    if !(h.is_finite() && h > 0.0 && h < b.height) {
        return Err(HydrusError::invalid(
            format!("{field}.point[1]"),
            h,
            format!("must be inside the box's thickness (0, {})", b.height),
        ));
    }
    Ok(())
}

impl CoopMission {
    /// The cooperative ground pivot of `robot`s grasping box `b` (flat, its pivot edge at the
    /// origin) at `grasps`: the k-contact plan on the ground (squeeze safety `squeeze_safety`,
    /// each grasp within its robot's thrust envelope: weight m_r g at its grasp shape, at most
    /// n · `thrust_max` in total), the default mission and flight
    /// parameters, and each robot's start: level at its grasp, standing on its legs or, when its
    /// grasp puts its feet above the ground, in the air.
    ///
    /// # Errors
    /// [`HydrusError::InvalidParams`] naming the field for bad inputs (an empty list, a point
    /// off the box, a wrong `q`); [`HydrusError::Infeasible`] when no plan exists (e.g. the box
    /// is too heavy for the robots' envelopes).
    pub fn ground(
        robot: &RobotParams,
        b: &BoxParams,
        grasps: &[CoopGrasp],
        squeeze_safety: f64,
    ) -> Result<Self> {
        if grasps.is_empty() {
            return Err(HydrusError::invalid("grasps", "[]", "needs one per robot"));
        }
        b.validate()?;
        let roles = (0..grasps.len()).map(CoopRole::Grasp).collect();
        Self::build(robot, b, grasps, roles, PivotKind::Ground, squeeze_safety)
    }

    /// Pivoting in the air: robot A (index 0) grasps box `b` `b.grasp_from_end` m from its
    /// pivot end at mid-thickness, its body beyond that end, and holds that point as the pivot;
    /// robot B (index 1) grasps as far from the far end, its body beyond it, and turns the box
    /// 0→90° about A's grasp. The box starts flat with its bottom `height` m above the ground,
    /// held in place until the grasps are closed (the ground phase), both robots in the air.
    /// The plan's pivot is A's grasp: its force limit is A's thrust envelope and its friction
    /// A's end effectors' ([`PivotContact::Grasp`]). Every robot holds the box at the end.
    ///
    /// # Errors
    /// As [`Self::ground`]; also for a `height` that is not finite or puts a robot inside the
    /// ground.
    pub fn air(
        robot: &RobotParams,
        b: &BoxParams,
        q_pivot: &[f64],
        q_turn: &[f64],
        height: f64,
        squeeze_safety: f64,
    ) -> Result<Self> {
        check_positive("height", height)?;
        b.validate()?;
        let d = b.grasp_from_end;
        let grasps = [
            CoopGrasp { point: [d, b.height / 2.0], side: BodySide::MinusX, q: q_pivot.to_vec() },
            CoopGrasp {
                point: [b.length - d, b.height / 2.0],
                side: BodySide::PlusX,
                q: q_turn.to_vec(),
            },
        ];
        let roles = vec![CoopRole::Pivot, CoopRole::Grasp(0)];
        let mut m = Self::build(robot, b, &grasps, roles, PivotKind::Air(height), squeeze_safety)?;
        m.hold_box = true;
        m.hold_at_end = true;
        Ok(m)
    }

    fn build(
        robot: &RobotParams,
        b: &BoxParams,
        grasps: &[CoopGrasp],
        roles: Vec<CoopRole>,
        pivot: PivotKind,
        squeeze_safety: f64,
    ) -> Result<Self> {
        let model = RobotModel::new(robot.clone())?;
        let lift = match pivot {
            PivotKind::Ground => 0.0,
            PivotKind::Air(h) => h,
        };
        let origin = Vector3::new(0.0, 0.0, lift);
        let mut contacts = Vec::with_capacity(grasps.len());
        let mut start = Vec::with_capacity(grasps.len());
        let mut pivot_contact = PivotContact::Ground;
        let mut pivot_box = [0.0, 0.0];
        for (r, (g, role)) in grasps.iter().zip(&roles).enumerate() {
            check_point(b, g.point, &format!("grasps[{r}]"))?;
            let c = model
                .at(&g.q, Vector3::zeros(), Vector3::zeros())
                .map_err(|e| e.under(&format!("grasps[{r}]")))?;
            let limit = ForceLimit::thrust(
                c.total_mass * robot.gravity,
                robot.thrust_max * robot.n_links() as f64,
            );
            let contact = GraspContact { point: g.point, limit: Some(limit), squeeze_max: None };
            match role {
                CoopRole::Grasp(_) => contacts.push(contact),
                CoopRole::Pivot => {
                    pivot_contact = PivotContact::Grasp(contact);
                    pivot_box = g.point;
                }
            }
            start.push(start_at(robot, &model, g, origin, r)?);
        }
        let base = PlanOptions { squeeze_safety, ..PlanOptions::new(robot, b)? };
        let plan = plan_pivot_multi(b, &contacts, &pivot_contact, &MultiPlanOptions::new(base))?;
        let box_pose = match pivot {
            PivotKind::Ground => None,
            PivotKind::Air(h) => Some((
                Vector3::new(b.length / 2.0, 0.0, h + b.height / 2.0),
                UnitQuaternion::identity(),
            )),
        };
        Ok(Self {
            plan,
            roles,
            grasps: grasps.to_vec(),
            pivot_box,
            hold_box: false,
            hold_at_end: false,
            start,
            box_pose,
            params: MissionParams::default(),
            flight: FlightParams::contact(),
        })
    }

    /// The world the mission starts in: the ground, box `b` at the start pose and every robot
    /// at its start, airborne robots' rotors spun up to their hover thrust, the box held until
    /// the end of the ground phase if [`Self::hold_box`].
    ///
    /// # Errors
    /// Those of [`World::new`] (e.g. two robots or a robot and the box overlapping).
    pub fn world(&self, b: &BoxParams, sim: &SimParams) -> Result<World> {
        let mut w = World::new(&self.start, Some(b), self.box_pose, sim)?;
        for (r, (spec, up)) in self.start.iter().zip(self.airborne()).enumerate() {
            if up {
                let model = RobotModel::new(spec.params.clone())?;
                let c = model.at(&spec.q, Vector3::zeros(), Vector3::zeros())?;
                w.set_rotor_state(r, &c.hover_thrust)?;
            }
        }
        if self.hold_box {
            w.hold_box_until(self.params.ground_time)?;
        }
        Ok(w)
    }

    /// Grasp column `c` of the plan as a mission table: its force on the box, its grasp point
    /// relative to the plan's pivot and its squeeze per end effector.
    pub fn table(&self, c: usize) -> PivotTable {
        let p = &self.plan;
        PivotTable {
            angle: p.angle.clone(),
            grasp_force: p.grasp_force.iter().map(|f| f[c]).collect(),
            grasp_point: p
                .grasp_point
                .iter()
                .zip(&p.pivot_point)
                .map(|(g, o)| [g[c][0] - o[0], g[c][1] - o[1]])
                .collect(),
            squeeze: p.squeeze_force.iter().map(|s| s[c]).collect(),
        }
    }

    /// The pivot holder's table: the plan's pivot force on the box, its grasp point at the
    /// pivot itself and the pivot's squeeze.
    pub fn pivot_table(&self) -> PivotTable {
        let p = &self.plan;
        PivotTable {
            angle: p.angle.clone(),
            grasp_force: p.pivot_force.clone(),
            grasp_point: vec![[0.0, 0.0]; p.angle.len()],
            squeeze: p.pivot_squeeze.clone(),
        }
    }

    /// Whether each robot starts in the air (its feet, `leg_length` below its level root frame,
    /// more than 1 mm above the ground): rotors at hover thrust and
    /// [`Start::Airborne`]; else it stands on the ground.
    pub fn airborne(&self) -> Vec<bool> {
        self.start.iter().map(|s| s.position.z - s.params.leg_length > 1e-3).collect()
    }

    /// One mission controller per robot of `world`, which must hold the box and robot `r` at
    /// its grasp. With `params.estimation` each turning robot estimates the pivot and the moment
    /// on its own sensors but never re-plans: its moment fit sees only its share of the box's
    /// moment, and its plan is the shared one.
    pub fn controllers(&self, world: &World) -> Result<Vec<MissionController>> {
        self.params.validate()?;
        self.flight.validate()?;
        let k = world.robot_count();
        let columns = self.plan.grasp_force.first().map_or(0, Vec::len);
        let grasping = self.roles.iter().filter(|r| matches!(r, CoopRole::Grasp(_))).count();
        let lengths = [self.grasps.len(), self.start.len()];
        if self.roles.len() != k || columns != grasping || lengths.iter().any(|n| *n != k) {
            return Err(HydrusError::invalid(
                "plan",
                format!(
                    "{} roles, {columns} plan grasps, {} grasps",
                    self.roles.len(),
                    self.grasps.len(),
                ),
                format!("expected one per robot ({k}), a plan grasp per turning robot"),
            ));
        }
        if let Some(c) = self.roles.iter().find_map(|r| match r {
            CoopRole::Grasp(c) if *c >= columns => Some(*c),
            _ => None,
        }) {
            return Err(HydrusError::invalid("roles", c, format!("expected < {columns}")));
        }
        let (Some(b), Some(bs)) = (world.box_params(), world.box_state()) else {
            return Err(HydrusError::invalid("box", "None", "the mission needs a box"));
        };
        let origin =
            bs.position + bs.orientation * Vector3::new(-b.length / 2.0, 0.0, -b.height / 2.0);
        let [pa, pb] = self.pivot_box;
        let pivot = origin + bs.orientation * Vector3::new(pa, 0.0, pb);
        let airborne = self.airborne();
        let mut out = Vec::with_capacity(k);
        for r in 0..k {
            let v = world.robot(r);
            let n = v.model().n_links();
            let q = &self.grasps[r].q;
            if q.len() != n - 1 {
                return Err(HydrusError::invalid(
                    format!("grasps[{r}].q"),
                    format!("{} values", q.len()),
                    format!("expected {} joint angles", n - 1),
                ));
            }
            let [a, bb] = self.grasps[r].point;
            let (table, mut params) = match self.roles[r] {
                CoopRole::Grasp(c) => (self.table(c), self.params.clone()),
                CoopRole::Pivot => {
                    (self.pivot_table(), MissionParams { admittance: false, ..self.params.clone() })
                }
            };
            if self.grasps[r].side == BodySide::MinusX {
                // Retreat away from the box on the robot's own side.
                params.retreat[0] = -params.retreat[0];
            }
            let ending = if self.hold_at_end { Ending::Hold } else { Ending::ReleaseAndRetreat };
            let start = if airborne[r] { Start::Airborne } else { Start::Ground };
            let (profile, estimation) = match self.roles[r] {
                CoopRole::Pivot => (MissionProfile::pivot_holder(), None),
                // Each turning robot's own pivot estimator, on its own sensors (the pivot
                // holder's grasp does not move on a circle: it has nothing to fit).
                CoopRole::Grasp(_) => (
                    MissionProfile::turning(start, ending),
                    Some((b, PlanOptions::new(v.model().params(), b)?, Estimation::Observe)),
                ),
            };
            let c = mission_controller(
                &v,
                RobotMission {
                    table,
                    params,
                    flight: &self.flight,
                    profile,
                    q_grasp: q,
                    pivot,
                    grasp_box: [a - pa, bb - pb],
                    estimation,
                    standing_cog_z: None,
                },
            )?;
            out.push(c);
        }
        Ok(out)
    }

    /// Flies the mission in `world` for at most `max_duration` s (it stops once every robot's
    /// mission is over), recording every `record_every`-th step: the loop of
    /// [`run_multi`](crate::run_multi) with the shared phase clock between the ticks.
    pub fn fly(
        &self,
        world: &mut World,
        max_duration: f64,
        record_every: usize,
        progress: &Progress,
    ) -> Result<CoopRun> {
        check_positive("max_duration", max_duration)?;
        if record_every == 0 {
            return Err(HydrusError::invalid("record_every", 0, "must be >= 1"));
        }
        let controllers = self.controllers(world)?;
        let steps = (max_duration / world.params().dt).round() as usize;
        let rows = steps / record_every + 1;
        let mut runner = Runner::new(world, controllers, Some(record_every), rows)?;
        progress.expect(steps as u64);
        runner.advance(world, steps, progress, &mut PhaseClock)?;
        let (controllers, trajectories) = runner.into_parts();
        Ok(CoopRun { trajectories, controllers, robot_contact: world.robot_contact() })
    }
}
