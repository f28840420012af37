//! A stepper for learning environments: the pivot mission's world and controller advanced a
//! fixed number of physics steps per call, with an optional [`Residual`] on the mission's set
//! point, and the robot's own estimates (the observation) and the true state read out after it.
//!
//! One call of [`PivotEnv::step`] runs `substeps` ticks of the same loop as [`crate::run`]
//! ([`tick`]), so a zero residual flies exactly the mission [`PivotMission::fly`] flies: the
//! state after call `k` is the state `run` records at step `k · substeps` with
//! `record_every = substeps`. [`step_batch`] steps many environments in parallel (rayon, one
//! world per task), each exactly as [`PivotEnv::step`] would.

use hydrus_core::Progress;
use hydrus_core::control::Controller;
use hydrus_core::control::mission::{MissionController, Phase, Residual};
use hydrus_core::error::{HydrusError, Result};
use nalgebra::Vector3;
use rayon::prelude::*;

use crate::mission::PivotMission;
use crate::run::Runner;
use crate::trajectory::Trajectory;
use crate::world::SimWorld;

/// The observation's entries in order, with their widths, for a robot with `n` links: the
/// robot's own estimates only (sensors and the controller's state), never the true state.
///
/// `time` (s); `mocap_position` (world, m), `mocap_quaternion` (`[x, y, z, w]`),
/// `mocap_velocity` (world, m/s), `mocap_angular_velocity` (baselink, rad/s) of the latest
/// motion-capture sample; `imu_gyro` (rad/s), `imu_accel` (m/s²); `joint_angle` (encoders,
/// rad, n − 1); `ft_head`, `ft_tail` (filtered FT forces, sensor frame, N); `force_estimate`
/// (the admittance's filtered contact force on the robot, world, N); `theta_est`, `theta_cmd`
/// (estimated and commanded box angle, rad); `plan_force` (the plan's `f_R(θ̂)` on the box,
/// world x and z, N), `plan_point` (`p_R(θ̂)` relative to the pivot, x and z, m),
/// `plan_squeeze` (N); `phase` (one-hot over the mission's phases).
pub fn observation_layout(n: usize) -> Vec<(&'static str, usize)> {
    vec![
        ("time", 1),
        ("mocap_position", 3),
        ("mocap_quaternion", 4),
        ("mocap_velocity", 3),
        ("mocap_angular_velocity", 3),
        ("imu_gyro", 3),
        ("imu_accel", 3),
        ("joint_angle", n - 1),
        ("ft_head", 3),
        ("ft_tail", 3),
        ("force_estimate", 3),
        ("theta_est", 1),
        ("theta_cmd", 1),
        ("plan_force", 2),
        ("plan_point", 2),
        ("plan_squeeze", 1),
        ("phase", Phase::GRASPED.len()),
    ]
}

/// The true state's entries in order, with their widths, for a robot with `n` links.
///
/// `box_angle` (rad), `box_angular_velocity` (world, rad/s), `box_position` (centre, world,
/// m), `pivot_edge` (the box's pivot edge centre, box coordinates `(−length/2, 0,
/// −height/2)`, world, m), `robot_com` (world, m), `tilt` (angle of the baselink's z axis from
/// the vertical, rad), `ground_force` (ground on box, world, N), `cone_margin` (`μ f_n − |f_t|`
/// of that force, N: negative outside the friction cone), `ee_force` (contact forces on the two
/// spheres, world, N), `thrust` (rotor thrusts, N, n), `plan_force_error` (`|f̂ − f_d|` against
/// the plan at θ̂ without the residual, N), `force_error` (the mission's logged force error,
/// NaN outside the pivot), `phase` and `abort_reason` (the mission's numbers, 0 none).
pub fn truth_layout(n: usize) -> Vec<(&'static str, usize)> {
    vec![
        ("box_angle", 1),
        ("box_angular_velocity", 3),
        ("box_position", 3),
        ("pivot_edge", 3),
        ("robot_com", 3),
        ("tilt", 1),
        ("ground_force", 3),
        ("cone_margin", 1),
        ("ee_force", 6),
        ("thrust", n),
        ("plan_force_error", 1),
        ("force_error", 1),
        ("phase", 1),
        ("abort_reason", 1),
    ]
}

/// The pivot mission as a steppable environment.
pub struct PivotEnv {
    world: SimWorld,
    mission: PivotMission,
    runner: Runner<MissionController>,
    substeps: usize,
}

impl PivotEnv {
    /// The mission in `world` (the robot at its grasp, as [`PivotMission::controller`] needs),
    /// advanced `substeps` physics steps per [`PivotEnv::step`]; with `record`, the state after
    /// every call is recorded as [`crate::run`] records it (see [`PivotEnv::take_recording`]).
    pub fn new(
        world: SimWorld,
        mission: PivotMission,
        substeps: usize,
        record: bool,
    ) -> Result<Self> {
        if substeps == 0 {
            return Err(HydrusError::invalid("substeps", 0, "must be >= 1"));
        }
        mission.table.validate()?;
        let controller = mission.controller(&world)?;
        let runner = Runner::new(&world, vec![controller], record.then_some(substeps), 1024)?;
        Ok(Self { world, mission, runner, substeps })
    }

    /// Runs up to `substeps` ticks with `residual` on the set point (stopping early once the
    /// mission is finished); returns the number of ticks run, 0 once finished. A residual with a
    /// non-finite value or a wrong joint count is an error and nothing runs.
    pub fn step(&mut self, residual: Residual) -> Result<usize> {
        self.runner.controllers_mut()[0].set_residual(residual)?;
        self.runner.advance(&mut self.world, self.substeps, &Progress::new(), &mut ())
    }

    /// Whether the mission is over (done or aborted, after its final hover).
    pub fn finished(&self) -> bool {
        self.runner.finished()
    }

    /// Physics steps per [`PivotEnv::step`].
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// The world.
    pub fn world(&self) -> &SimWorld {
        &self.world
    }

    /// The world, to add disturbances or events before (or while) stepping.
    pub fn world_mut(&mut self) -> &mut SimWorld {
        &mut self.world
    }

    /// The mission controller.
    pub fn controller(&self) -> &MissionController {
        &self.runner.controllers()[0]
    }

    /// The recording so far (empty afterwards), if recording.
    pub fn take_recording(&mut self) -> Option<Trajectory> {
        self.runner.take_trajectories().pop()
    }

    /// The mission's logged signal called `name` (`theta_est`, `f_hat_x`, …).
    fn signal(&self, name: &str) -> f64 {
        let c = self.controller();
        c.signal_names().iter().position(|s| *s == name).map_or(f64::NAN, |i| c.signals()[i])
    }

    /// Writes the observation (layout [`observation_layout`]) into `out`, replacing its contents.
    pub fn observation(&self, out: &mut Vec<f64>) {
        out.clear();
        let s = self.world.sensors();
        out.push(s.time);
        out.extend(s.mocap.position.iter());
        let q = s.mocap.orientation.quaternion();
        out.extend([q.i, q.j, q.k, q.w]);
        out.extend(s.mocap.velocity.iter());
        out.extend(s.mocap.angular_velocity.iter());
        out.extend(s.imu.gyro.iter());
        out.extend(s.imu.accel.iter());
        out.extend(&s.joint_angle);
        out.extend(s.ft[0].force.iter());
        out.extend(s.ft[1].force.iter());
        out.extend(self.controller().interaction().force_estimate().iter());
        let theta = self.signal("theta_est");
        out.push(theta);
        out.push(self.signal("theta_cmd"));
        let (f, p, squeeze) = self.mission.table.at(theta.clamp(0.0, std::f64::consts::FRAC_PI_2));
        out.extend(f);
        out.extend(p);
        out.push(squeeze);
        let phase = self.controller().phase();
        // A set-down is the abort's first part: it shows as `aborted`.
        let shown = if matches!(phase, Phase::SetDown | Phase::EmergencyLanding) {
            Phase::Aborted
        } else {
            phase
        };
        out.extend(Phase::GRASPED.iter().map(|p| if *p == shown { 1.0 } else { 0.0 }));
    }

    /// Writes the true state (layout [`truth_layout`]) into `out`, replacing its contents.
    pub fn truth(&self, out: &mut Vec<f64>) {
        out.clear();
        let w = &self.world;
        let nan3 = [f64::NAN; 3];
        match (w.box_state(), w.box_params()) {
            (Some(b), Some(bp)) => {
                out.push(w.box_angle().unwrap_or(f64::NAN));
                out.extend(b.angular_velocity.iter());
                out.extend(b.position.iter());
                let edge = b.position
                    + b.orientation * Vector3::new(-bp.length / 2.0, 0.0, -bp.height / 2.0);
                out.extend(edge.iter());
            }
            _ => {
                out.push(f64::NAN);
                out.extend(nan3.iter().chain(&nan3).chain(&nan3));
            }
        }
        out.extend(w.robot_com().1.iter());
        let base = w.model().params().baselink - 1;
        let up = w.link_pose(base).1 * Vector3::z();
        out.push(up.z.clamp(-1.0, 1.0).acos());
        let c = w.contacts();
        let g = c.ground_force;
        out.extend(g.iter());
        let mu = w.box_params().map_or(0.0, |b| b.mu);
        out.push(mu * g.z.max(0.0) - g.x.hypot(g.y));
        out.extend(c.ee_force[0].iter());
        out.extend(c.ee_force[1].iter());
        out.extend(w.rotor_thrust().0);
        let theta = self.signal("theta_est");
        let (f, _, _) = self.mission.table.at(theta.clamp(0.0, std::f64::consts::FRAC_PI_2));
        let f_hat = self.controller().interaction().force_estimate();
        out.push((f_hat - Vector3::new(-f[0], 0.0, -f[1])).norm());
        out.push(self.signal("force_error"));
        out.push(self.controller().phase() as u8 as f64);
        out.push(self.controller().abort_reason().map_or(0.0, |a| a as u8 as f64));
    }
}

/// Steps every environment once with its residual, in parallel (one rayon task per world);
/// each result is what [`PivotEnv::step`] returns for it. `residuals` must hold one per env.
pub fn step_batch(envs: &mut [&mut PivotEnv], residuals: Vec<Residual>) -> Result<Vec<usize>> {
    if residuals.len() != envs.len() {
        return Err(HydrusError::invalid(
            "residuals",
            format!("{} residuals", residuals.len()),
            format!("expected one per environment ({})", envs.len()),
        ));
    }
    let run = || envs.par_iter_mut().zip(residuals).map(|(e, r)| e.step(r)).collect();
    BATCH_POOL.with(|pool| match pool {
        Some(pool) => pool.install(run),
        None => run(),
    })
}

thread_local! {
    /// The pool [`step_batch`] runs in, one per calling thread: as many workers as rayon's
    /// global pool, the calling thread one of them. A batch then starts on the caller at once
    /// and only the other worlds wait for a sleeping worker to wake (tens of µs on a shared
    /// machine), where the global pool's would first wake one worker to take the batch and
    /// then another for its second half. None on a thread already in a pool (the batch then
    /// runs in that pool).
    static BATCH_POOL: Option<rayon::ThreadPool> = if rayon::current_thread_index().is_some() {
        None
    } else {
        rayon::ThreadPoolBuilder::new()
            .num_threads(rayon::current_num_threads())
            .use_current_thread()
            .build()
            .ok()
    };
}
