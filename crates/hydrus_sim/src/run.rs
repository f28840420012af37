//! The run loop: the world and a controller stepped together inside Rust.

use hydrus_core::control::flight::{FlightController, FlightParams};
use hydrus_core::control::interaction::{InteractionController, InteractionParams};
use hydrus_core::control::reference::Reference;
use hydrus_core::control::{Command, Controller, Sensors};
use hydrus_core::error::{HydrusError, Result};
use hydrus_core::{Progress, RobotModel};

use crate::trajectory::Trajectory;
use crate::world::{MultiWorld, Scheduled, SimWorld};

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

/// One tick of the loop: `controller` reads the sensors and writes `cmd` (kept between ticks),
/// `world` steps with it. Returns whether the controller is finished.
pub fn tick(
    world: &mut SimWorld,
    controller: &mut dyn Controller,
    cmd: &mut Command,
) -> Result<bool> {
    controller.update(world.sensors(), cmd);
    world.step(cmd)?;
    Ok(controller.finished())
}

/// Steps `world` up to `steps` times with `controller` (stopping early once the controller is
/// finished), recording every `record_every`-th step and the last one.
pub fn run(
    world: &mut SimWorld,
    controller: &mut dyn Controller,
    steps: usize,
    record_every: usize,
) -> Result<Trajectory> {
    run_with(world, controller, steps, record_every, &Progress::new())
}

/// [`run`] counting each physics step in `progress` and stopping with
/// [`HydrusError::Interrupted`] (and no trajectory) once it is cancelled.
pub fn run_with(
    world: &mut SimWorld,
    controller: &mut dyn Controller,
    steps: usize,
    record_every: usize,
    progress: &Progress,
) -> Result<Trajectory> {
    if record_every == 0 {
        return Err(HydrusError::invalid("record_every", 0, "must be >= 1"));
    }
    progress.expect(steps as u64);
    let n = world.model().n_links();
    let (q, _) = world.joint_state();
    let mut cmd = Command::new(n, &q);
    let mut traj = Trajectory::new(n, world.box_params().is_some(), steps / record_every + 1);
    let names = controller.signal_names().to_vec();
    traj.add_signal_columns(&names);
    for k in 0..steps {
        progress.check()?;
        let done = tick(world, controller, &mut cmd)?;
        if (k + 1) % record_every == 0 || done {
            traj.record(world);
            traj.record_signals(controller.signals());
        }
        progress.advance(1);
        if done {
            break;
        }
    }
    Ok(traj)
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
    if !(duration.is_finite() && duration > 0.0) {
        return Err(HydrusError::invalid("duration", duration, "must be finite and > 0"));
    }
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
        world.schedule(e)?;
    }
    if let Some(mut ctl) = interacting {
        let traj = run_with(world, &mut ctl, steps, record_every, progress)?;
        return Ok((traj, ctl.flight().gain_updates().to_vec()));
    }
    let mut ctl = plain.expect("one of the two controllers is built");
    let traj = run_with(world, &mut ctl, steps, record_every, progress)?;
    Ok((traj, ctl.gain_updates().to_vec()))
}

/// The loop of [`run_with`] for a world with several robots: controller `r` reads robot `r`'s
/// sensors and writes its command, then the world steps with every command. It stops early
/// once every controller is finished, and records each robot's trajectory (its state, the
/// shared box, its controller's signals) every `record_every`-th step and the last one.
///
/// Errors before anything runs unless there is one controller per robot and
/// `record_every` ≥ 1; with [`HydrusError::Interrupted`] (and no trajectory) once `progress`
/// is cancelled.
pub fn run_multi(
    world: &mut MultiWorld,
    controllers: &mut [&mut dyn Controller],
    steps: usize,
    record_every: usize,
    progress: &Progress,
) -> Result<Vec<Trajectory>> {
    if controllers.len() != world.robot_count() {
        return Err(HydrusError::invalid(
            "controllers",
            format!("{} controllers", controllers.len()),
            format!("expected one per robot ({})", world.robot_count()),
        ));
    }
    if record_every == 0 {
        return Err(HydrusError::invalid("record_every", 0, "must be >= 1"));
    }
    progress.expect(steps as u64);
    let has_box = world.box_params().is_some();
    let mut cmds = Vec::with_capacity(controllers.len());
    let mut trajs = Vec::with_capacity(controllers.len());
    for (r, c) in controllers.iter().enumerate() {
        let v = world.robot(r);
        let q: Vec<f64> = v.joint_truth().iter().map(|(q, _)| *q).collect();
        let n = v.model().n_links();
        cmds.push(Command::new(n, &q));
        let mut t = Trajectory::new(n, has_box, steps / record_every + 1);
        let names = c.signal_names().to_vec();
        t.add_signal_columns(&names);
        trajs.push(t);
    }
    for k in 0..steps {
        progress.check()?;
        for (r, (c, cmd)) in controllers.iter_mut().zip(cmds.iter_mut()).enumerate() {
            c.update(world.robot(r).sensors(), cmd);
        }
        world.step(&cmds)?;
        let done = controllers.iter().all(|c| c.finished());
        if (k + 1) % record_every == 0 || done {
            for (r, (t, c)) in trajs.iter_mut().zip(controllers.iter()).enumerate() {
                t.record_from(&world.robot(r));
                t.record_signals(c.signals());
            }
        }
        progress.advance(1);
        if done {
            break;
        }
    }
    Ok(trajs)
}
