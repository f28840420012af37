"""Experiment A (paper Sec. VII-A): contact-wrench compensation when a payload is grasped.

The robot hovers at 1 m. At ``attach_time`` a rigid bar of ``payload_mass`` appears between the
two end effectors, fixed to both (a real body in the simulator); at ``release_time`` it is let
go. The run is done twice: with compensation the controller is told the bar's weight at the end
effectors at the event (as the force planner would tell it a contact force), without it only the
integrators react. Metrics per mode: the largest position deviation in the ``window`` after each
event (``drift_attach_m``, ``drift_release_m``), the settling time into a 1 cm band
(``settle_attach_s``, ``settle_release_s``; inf in the metrics, ``null`` in ``metrics.json``:
never settled within the window) and the largest tilt; plus the drift ratios.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from .. import _core
from ..commands import Command, Context, Flags, Report, add_number
from ..errors import InvalidParamsError
from .common import RunResult, hover_start, max_tilt_deg, plot_on_save, run_with_flags, settle_time

__all__ = ["COMMAND", "run"]


def run(
    robot: _core.RobotParams | None = None,
    *,
    payload_mass: float = 0.5,
    height: float = 1.0,
    attach_time: float = 5.0,
    release_time: float = 15.0,
    duration: float = 20.0,
    window: float = 5.0,
    seed: int = 0,
    sim: _core.SimParams | None = None,
    flight: _core.FlightParams | None = None,
    q: list[float] | None = None,
) -> RunResult:
    """Runs both modes and returns the metrics and trajectories.

    Args:
        robot: Robot parameters (default: the HYDRUS quad with end effectors).
        payload_mass: Bar mass, kg.
        height: Hover height of the root frame, m.
        attach_time: When the bar is grasped, s.
        release_time: When it is released, s.
        duration: Run length, s.
        window: Metric window after each event, s.
        seed: Noise seed (both modes use the same).
        sim: Simulation parameters (the seed argument overrides its seed).
        flight: Flight-controller parameters (``compensation`` is set per mode).
        q: Joint angles, rad (default ``robot.default_shape()``: 2π/n each, clamped).

    Raises:
        InvalidParamsError: For bad inputs; InfeasibleError if the shape cannot hover.
    """
    robot = robot or _core.RobotParams.hydrus()
    if not robot.has_end_effectors:
        raise InvalidParamsError("invalid `robot`: the payload is held between the end effectors")
    if not 0 < attach_time < release_time < duration:
        raise InvalidParamsError(
            f"invalid `attach_time` = {attach_time}: need 0 < attach_time < release_time "
            f"({release_time}) < duration ({duration})"
        )
    q = list(q) if q is not None else robot.default_shape()
    sim = (sim or _core.SimParams()).replace(seed=seed)
    flight = flight or _core.FlightParams()
    c, pose, cog = hover_start(robot, q, height)
    share = payload_mass * robot.gravity / 2.0
    weight = [[0.0, 0.0, -share], [0.0, 0.0, -share]]
    none = [[0.0] * 3, [0.0] * 3]
    reference = [
        {"time": 0.0, "position": cog.tolist(), "yaw": c.cog_yaw, "joints": q, "ee_force": none},
        {
            "time": attach_time,
            "position": cog.tolist(),
            "yaw": c.cog_yaw,
            "joints": q,
            "ee_force": weight,
        },
        {
            "time": release_time,
            "position": cog.tolist(),
            "yaw": c.cog_yaw,
            "joints": q,
            "ee_force": none,
        },
    ]
    events = [
        {"time": attach_time, "kind": "attach_payload", "mass": payload_mass},
        {"time": release_time, "kind": "release_payload"},
    ]
    trajectories: dict[str, dict[str, Any]] = {}
    metrics: dict[str, Any] = {"modes": {}}
    wall = 0.0
    for mode, comp in (("compensated", True), ("uncompensated", False)):
        world = _core.Sim(robot, None, sim, q0=q, robot_pose=pose)
        world.set_rotor_state(c.hover_thrust)
        t0 = time.perf_counter()
        traj = world.run_flight(duration, reference, flight.replace(compensation=comp), events)
        wall += time.perf_counter() - t0
        trajectories[mode] = traj
        t = traj["time"]
        err = np.linalg.norm(traj["robot_position"] - cog, axis=1)
        m: dict[str, float] = {}
        for name, t_ev in (("attach", attach_time), ("release", release_time)):
            sel = (t >= t_ev) & (t < t_ev + window)
            m[f"drift_{name}_m"] = float(err[sel].max())
            m[f"settle_{name}_s"] = settle_time(t, err, t_ev, window, 0.01)
        m["max_tilt_deg"] = max_tilt_deg(traj)
        m["max_thrust_n"] = float(traj["thrust"].max())
        metrics["modes"][mode] = m
    comp_m, unc_m = metrics["modes"]["compensated"], metrics["modes"]["uncompensated"]
    for name in ("attach", "release"):
        metrics[f"drift_ratio_{name}"] = comp_m[f"drift_{name}_m"] / max(
            unc_m[f"drift_{name}_m"], 1e-12
        )
    metrics["goal_met"] = bool(
        max(metrics["drift_ratio_attach"], metrics["drift_ratio_release"]) <= 1 / 3
        and max(comp_m["drift_attach_m"], comp_m["drift_release_m"]) <= 0.03
    )
    metrics["sim_duration_s"] = duration
    metrics["wall_time_s"] = wall
    metrics["real_time_factor"] = 2 * duration / wall
    metrics["seed"] = seed
    inputs = {
        "robot": robot.to_dict(),
        "payload_mass": payload_mass,
        "height": height,
        "attach_time": attach_time,
        "release_time": release_time,
        "duration": duration,
        "window": window,
        "q": q,
        "sim": sim.to_dict(),
        "flight": flight.to_dict(),
    }
    result = RunResult("compensation", metrics, trajectories, inputs)
    plot_on_save(result, "compensation.png", "plot_compensation", cog)
    return result


def _arguments(p: argparse.ArgumentParser) -> None:
    add_number(
        p,
        "--payload-mass",
        "mass of the bar grasped in flight",
        unit="kg",
        lo=0,
        hi=10,
        lo_open=True,
        fn=run,
    )


def _run(args: argparse.Namespace, ctx: Context) -> RunResult:
    """experiment A: grasp/release with and without compensation

    Experiment A (Sec. VII-A): the robot hovers, a bar is grasped between its end effectors
    at 5 s and released at 15 s, once with contact-wrench compensation and once without.
    Writes metrics.json (per mode the drift after each event, m, and the settling time into
    1 cm, s, null if it never settled; the drift ratios), trajectory.npz and
    compensation.png.
    """
    return run_with_flags(run, args, ctx, ctx.robot)


def _summary(result: RunResult, args: argparse.Namespace, ctx: Context) -> Report:
    m = result.metrics
    rows = []
    for mode in ("compensated", "uncompensated"):
        mm = m["modes"][mode]
        rows.append(
            (
                mode,
                f"drift {mm['drift_attach_m'] * 100:6.2f} cm at grasp, "
                f"{mm['drift_release_m'] * 100:6.2f} cm at release; "
                f"max tilt {mm['max_tilt_deg']:.1f} deg",
            )
        )
    rows.append(
        (
            "drift ratio",
            f"{m['drift_ratio_attach']:.3f} (grasp), {m['drift_ratio_release']:.3f} (release)",
        )
    )
    rows.append(("goal met", "yes" if m["goal_met"] else "no"))
    return Report(
        "Contact-wrench compensation (paper Sec. VII-A)",
        rows,
        notes=[f"wrote {ctx.out}/metrics.json, trajectory.npz, compensation.png"],
    )


COMMAND: Command[RunResult] = Command(
    "compensation", Flags.ROBOT | Flags.SEED | Flags.OUT, _arguments, _run, _summary
)
