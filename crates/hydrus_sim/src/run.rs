//! The run loop: a world and one controller per robot stepped together inside Rust.
//!
//! [`Runner`] is the one loop every run uses: a mission or a flight ([`run_with`]), the
//! cooperative mission (its hook shares the phase clock between the robots' controllers), the
//! learning environment (advanced a few ticks per call) and the validation probe (its hook sets
//! the holding force). One tick: the hook sees the world and the controllers, each controller
//! reads its robot's sensors and writes its command, the world steps with every command. The
//! runner records each robot's state and its controller's signals every `record_every`-th tick
//! and at the tick that finishes the run.

use hydrus_core::control::flight::{FlightController, FlightParams};
use hydrus_core::control::interaction::{InteractionController, InteractionParams};
use hydrus_core::control::reference::Reference;
use hydrus_core::control::{Command, Controller, Sensors};
use hydrus_core::error::check_positive;
use hydrus_core::error::{HydrusError, Result};
use hydrus_core::{Progress, RobotModel};

use crate::trajectory::Trajectory;
use crate::world::{Scheduled, SimWorld, World};

/// Replays per-step thrust commands and joint targets (row-major `T × n` and `T × (n − 1)`).
#[derive(Debug, Clone)]
pub struct OpenLoop<'a> {
    thrust: &'a [f64],
    target: &'a [f64],
    n: usize,
    k: usize,
}

impl<'a> OpenLoop<'a> {
    /// Checks shapes and finiteness; `steps` rows of each.
    pub fn new(thrust: &'a [f64], target: &'a [f64], n: usize) -> Result<Self> {
        let steps = thrust.len() / n;
        if thrust.len() != steps * n || target.len() != steps * (n - 1) {
            return Err(HydrusError::invalid(
                "joint_target",
                format!("{} values for {} thrust rows", target.len(), steps),
                format!("expected {} rows of {} joint targets", steps, n - 1),
            ));
        }
        for (name, v) in [("thrust_cmd", thrust), ("joint_target", target)] {
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                let w = if name == "thrust_cmd" { n } else { n - 1 };
                return Err(HydrusError::invalid(
                    format!("{name}[{}, {}]", i / w, i % w),
                    v[i],
                    "must be finite",
                ));
            }
        }
        Ok(Self { thrust, target, n, k: 0 })
    }

    /// Number of steps.
    pub fn steps(&self) -> usize {
        self.thrust.len() / self.n
    }
}

impl Controller for OpenLoop<'_> {
    fn update(&mut self, _sensors: &Sensors, cmd: &mut Command) {
        let (n, k) = (self.n, self.k.min(self.steps().saturating_sub(1)));
        cmd.thrust.copy_from_slice(&self.thrust[k * n..(k + 1) * n]);
        cmd.joint_target.copy_from_slice(&self.target[k * (n - 1)..(k + 1) * (n - 1)]);
        self.k += 1;
    }
}

/// What a [`Runner`] calls before every tick, with the world and the controllers: the
/// cooperative mission's shared phase clock, a probe's feedback load.
pub trait TickHook<C> {
    /// Runs before the controllers read their sensors at this tick.
    fn before_tick(&mut self, world: &mut World, controllers: &mut [C]) -> Result<()>;
}

/// No hook.
impl<C> TickHook<C> for () {
    fn before_tick(&mut self, _: &mut World, _: &mut [C]) -> Result<()> {
        Ok(())
    }
}

/// The run loop of a world and its controllers (see the module docs), resumable: it can be
/// advanced a few ticks at a time and keeps its commands, its recordings and its tick count
/// between calls.
pub struct Runner<C> {
    controllers: Vec<C>,
    /// Each robot's command, kept between ticks (it starts with zero thrust and the joints
    /// where they are).
    cmds: Vec<Command>,
    /// Each robot's recording (none when not recording).
    trajectories: Vec<Trajectory>,
    record_every: Option<usize>,
    ticks: usize,
    finished: bool,
}

impl<C: Controller> Runner<C> {
    /// The loop of `controllers` (controller `r` drives robot `r` of `world`), recording every
    /// `record_every`-th tick (`None`: nothing), with room for `rows` rows.
    ///
    /// # Errors
    /// Unless there is one controller per robot and `record_every` ≥ 1.
    pub fn new(
        world: &World,
        controllers: Vec<C>,
        record_every: Option<usize>,
        rows: usize,
    ) -> Result<Self> {
        if controllers.len() != world.robot_count() {
            return Err(HydrusError::invalid(
                "controllers",
                format!("{} controllers", controllers.len()),
                format!("expected one per robot ({})", world.robot_count()),
            ));
        }
        if record_every == Some(0) {
            return Err(HydrusError::invalid("record_every", 0, "must be >= 1"));
        }
        let mut cmds = Vec::with_capacity(controllers.len());
        let mut trajectories = Vec::new();
        for (r, c) in controllers.iter().enumerate() {
            let robot = world.robot(r);
            let n = robot.model().n_links();
            cmds.push(Command::new(n, &robot.joint_state().0));
            if record_every.is_some() {
                let mut t = Trajectory::new(n, world.box_params().is_some(), rows);
                t.add_signal_columns(c.signal_names());
                trajectories.push(t);
            }
        }
        Ok(Self { controllers, cmds, trajectories, record_every, ticks: 0, finished: false })
    }

    /// One tick: the hook, every controller's update, the world's step. Returns whether every
    /// controller is finished (the run is over).
    pub fn tick(&mut self, world: &mut World, hook: &mut impl TickHook<C>) -> Result<bool> {
        hook.before_tick(world, &mut self.controllers)?;
        for (r, (c, cmd)) in self.controllers.iter_mut().zip(&mut self.cmds).enumerate() {
            c.update(world.robot(r).sensors(), cmd);
        }
        world.step(&self.cmds)?;
        self.ticks += 1;
        self.finished = self.controllers.iter().all(Controller::finished);
        if self.record_every.is_some_and(|k| self.ticks.is_multiple_of(k)) || self.finished {
            for (r, (t, c)) in self.trajectories.iter_mut().zip(&self.controllers).enumerate() {
                t.record(&world.robot(r));
                t.record_signals(c.signals());
            }
        }
        Ok(self.finished)
    }

    /// Up to `steps` ticks, stopping early once the run is over; returns the ticks run (0 once
    /// over). Each tick counts in `progress`; once it is cancelled the run stops with
    /// [`HydrusError::Interrupted`].
    pub fn advance(
        &mut self,
        world: &mut World,
        steps: usize,
        progress: &Progress,
        hook: &mut impl TickHook<C>,
    ) -> Result<usize> {
        let mut ticks = 0;
        while ticks < steps && !self.finished {
            progress.check()?;
            self.tick(world, hook)?;
            progress.advance(1);
            ticks += 1;
        }
        Ok(ticks)
    }

    /// Whether every controller is finished.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// The controllers.
    pub fn controllers(&self) -> &[C] {
        &self.controllers
    }

    /// The controllers, to change them between ticks.
    pub fn controllers_mut(&mut self) -> &mut [C] {
        &mut self.controllers
    }

    /// The recordings so far, handed over (fresh empty ones with the same columns replace
    /// them).
    pub fn take_trajectories(&mut self) -> Vec<Trajectory> {
        self.trajectories.iter_mut().map(Trajectory::take).collect()
    }

    /// The controllers and the recordings.
    pub fn into_parts(self) -> (Vec<C>, Vec<Trajectory>) {
        (self.controllers, self.trajectories)
    }
}

/// Steps `world` up to `steps` times with `controller` (stopping early once the controller is
/// finished), recording every `record_every`-th step and the last one, each step counted in
/// `progress`; stops with [`HydrusError::Interrupted`] (and no trajectory) once it is
/// cancelled.
pub fn run_with(
    world: &mut SimWorld,
    controller: &mut dyn Controller,
    steps: usize,
    record_every: usize,
    progress: &Progress,
) -> Result<Trajectory> {
    let rows = steps / record_every.max(1) + 1;
    let mut runner = Runner::new(world, vec![controller], Some(record_every), rows)?;
    progress.expect(steps as u64);
    runner.advance(world, steps, progress, &mut ())?;
    Ok(runner.into_parts().1.pop().expect("one robot, recorded"))
}

/// [`run_with`] without progress reporting.
pub fn run(
    world: &mut SimWorld,
    controller: &mut dyn Controller,
    steps: usize,
    record_every: usize,
) -> Result<Trajectory> {
    run_with(world, controller, steps, record_every, &Progress::new())
}

/// A flight with the flight controller on `reference` for `duration` s, optionally under the
/// interaction controller (joint impedance, task-space admittance), with `events` scheduled:
/// the controllers built against `world` (its robot, its encoders' angles) and run there.
/// Returns the trajectory and the times of the LQI gain updates, s. Every input is checked
/// before the world is touched.
pub fn fly_with(
    world: &mut SimWorld,
    reference: Reference,
    params: FlightParams,
    interaction: Option<&InteractionParams>,
    events: Vec<Scheduled>,
    duration: f64,
    record_every: usize,
    progress: &Progress,
) -> Result<(Trajectory, Vec<f64>)> {
    check_positive("duration", duration)?;
    if record_every == 0 {
        return Err(HydrusError::invalid("record_every", 0, "must be >= 1"));
    }
    let model = RobotModel::new(world.model().params().clone())?;
    let q0 = world.sensors().joint_angle.clone();
    let flight = FlightController::new(model, params, reference, &q0)?;
    let steps = (duration / world.params().dt).round() as usize;
    let (plain, interacting) = match interaction {
        Some(p) => (None, Some(InteractionController::new(flight, p)?)),
        None => (Some(flight), None),
    };
    for e in events {
        world.schedule(0, e)?;
    }
    if let Some(mut ctl) = interacting {
        let traj = run_with(world, &mut ctl, steps, record_every, progress)?;
        return Ok((traj, ctl.flight().gain_updates().to_vec()));
    }
    let mut ctl = plain.expect("one of the two controllers is built");
    let traj = run_with(world, &mut ctl, steps, record_every, progress)?;
    Ok((traj, ctl.gain_updates().to_vec()))
}
