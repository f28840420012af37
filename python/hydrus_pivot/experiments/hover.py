"""Hover with the shape-aware LQI, optionally changing shape in flight.

The robot starts at rest at ``height`` with its rotors spun up and holds its CoG position. With
``transform_to`` the joints move linearly from ``q`` to ``transform_to`` between
``transform_start`` and ``transform_start + transform_duration`` (both shapes must hover); the
LQI gains follow the encoder shape at the gain rate. Metrics: the position RMS error after the
take-over transient (``rms_error_m``), the largest position error (``max_error_m``) and tilt.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from .. import _core
from ..commands import JOINT_RANGE, Command, Context, Flags, Report, add_mcap, add_number
from ..errors import InvalidParamsError
from ..progress import progress_bar
from .common import RunResult, hover_start, max_tilt_deg, plot_on_save, run_with_flags

__all__ = ["COMMAND", "run"]


def run(
    robot: _core.RobotParams | None = None,
    *,
    q: list[float] | None = None,
    height: float = 1.0,
    duration: float = 10.0,
    transform_to: list[float] | None = None,
    transform_start: float = 2.0,
    transform_duration: float = 5.0,
    settle: float = 1.0,
    seed: int = 0,
    sim: _core.SimParams | None = None,
    flight: _core.FlightParams | None = None,
) -> RunResult:
    """Runs the hover (and transformation) and returns metrics and the trajectory.

    Raises:
        InvalidParamsError: For bad inputs; InfeasibleError if a shape cannot hover.
    """
    robot = robot or _core.RobotParams.hydrus()
    q = list(q) if q is not None else robot.default_shape()
    if not (duration > settle >= 0):
        raise InvalidParamsError(f"invalid `duration` = {duration}: must exceed settle = {settle}")
    sim = (sim or _core.SimParams()).replace(seed=seed)
    c, pose, cog = hover_start(robot, q, height)
    keys: list[dict[str, Any]] = [
        {"time": 0.0, "position": cog.tolist(), "yaw": c.cog_yaw, "joints": q}
    ]
    if transform_to is not None:
        end = transform_start + transform_duration
        if len(transform_to) != robot.n_joints or end >= duration or transform_duration <= 0:
            raise InvalidParamsError(
                f"invalid `transform_to` = {transform_to}: needs {robot.n_joints} angles and a "
                f"ramp that ends before the run does ({end} s vs {duration} s)"
            )
        hover_start(robot, list(transform_to), height)  # the target shape must hover too
        keys.append(
            {"time": transform_start, "position": cog.tolist(), "yaw": c.cog_yaw, "joints": q}
        )
        keys.append(
            {"time": end, "position": cog.tolist(), "yaw": c.cog_yaw, "joints": transform_to}
        )
    world = _core.Sim(robot, None, sim, q0=q, robot_pose=pose)
    world.set_rotor_state(c.hover_thrust)
    t0 = time.perf_counter()
    with progress_bar("hover") as progress:
        traj = world.run_flight(duration, keys, flight or _core.FlightParams(), progress=progress)
    wall = time.perf_counter() - t0
    t = traj["time"]
    err = np.linalg.norm(traj["robot_position"] - cog, axis=1)
    after = t >= settle
    fmin, fmax = robot.thrust_min, robot.thrust_max
    thrust = traj["thrust"][after]
    metrics = {
        "rms_error_m": float(np.sqrt(np.mean(err[after] ** 2))),
        "max_error_m": float(err[after].max()),
        "max_tilt_deg": max_tilt_deg(traj),
        "saturated_samples": int(np.sum((thrust <= fmin + 1e-9) | (thrust >= fmax - 1e-9))),
        "gain_updates": len(traj["gain_updates"]),
        "sim_duration_s": duration,
        "wall_time_s": wall,
        "real_time_factor": duration / wall,
        "seed": seed,
    }
    inputs = {
        "robot": robot.to_dict(),
        "q": q,
        "height": height,
        "duration": duration,
        "transform_to": transform_to,
        "transform_start": transform_start,
        "transform_duration": transform_duration,
        "sim": sim.to_dict(),
    }
    result = RunResult("hover", metrics, {"hover": traj}, inputs)
    plot_on_save(result, "hover.png", "plot_hover", cog)
    return result


def _arguments(p: argparse.ArgumentParser) -> None:
    add_mcap(p)
    lo, hi = JOINT_RANGE
    for flag, what, default in (
        ("--q", "joint angles to hover in, one per joint", "the robot's default shape"),
        ("--transform", "joint angles to morph to in flight, one per joint", "none"),
    ):
        add_number(
            p, flag, what, unit="rad", lo=lo, hi=hi, nargs="+", metavar="RAD", default_text=default
        )
    add_number(p, "--duration", "simulated time", unit="s", lo=0, hi=3600, lo_open=True, fn=run)
    add_number(
        p,
        "--height",
        "hover height of the root frame",
        unit="m",
        lo=0,
        hi=100,
        lo_open=True,
        fn=run,
    )


def _run(args: argparse.Namespace, ctx: Context) -> RunResult:
    """hover with the shape-aware LQI (optionally transforming)

    Hover at a height with the shape-aware LQI, optionally morphing to another shape in
    flight (--transform, from 2 s over 5 s). Writes metrics.json (position RMS and max error
    after the first second, m; max tilt, deg; saturated samples), trajectory.npz and
    hover.png.
    """
    return run_with_flags(run, args, ctx, ctx.robot, transform_to=args.transform)


def _summary(result: RunResult, args: argparse.Namespace, ctx: Context) -> Report:
    m = result.metrics
    return Report(
        f"Hover for {args.duration} s"
        + (f", transforming to {args.transform}" if args.transform else ""),
        [
            ("position RMS error", f"{m['rms_error_m'] * 100:.2f} cm"),
            ("max position error", f"{m['max_error_m'] * 100:.2f} cm"),
            ("max tilt", f"{m['max_tilt_deg']:.2f} deg"),
            ("saturated samples", str(m["saturated_samples"])),
            ("real-time factor", f"{m['real_time_factor']:.0f}x"),
        ],
        notes=[f"wrote {ctx.out}/metrics.json, trajectory.npz, hover.png"],
    )


COMMAND: Command[RunResult] = Command(
    "hover", Flags.ROBOT | Flags.SEED | Flags.OUT, _arguments, _run, _summary
)
