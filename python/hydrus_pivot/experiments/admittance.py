"""Experiment B (paper Sec. VII-B): admittance control in a cooperative task, K_x = 0.

The robot hovers holding a light bar between its end effectors (a free body held by the friction
of the joint-impedance squeeze). A scripted "human" force acts on the bar along +x (``force`` N
for ``push_duration`` s), later along −x. With admittance the robot moves with velocity ≈ f/D_x
and stays where it is left; with only the position controller it pushes back and returns.

Metrics per mode (the worse of the two pushes; each push in ``pushes``): ``steady_velocity_mps``
(slope of x over the last ``push_duration − 1`` s of the push), ``expected_velocity_mps`` (f/D_x),
``velocity_error_ratio``, ``displacement_m`` (during the push, along it), ``return_m`` (how far it
moves back in the 3 s after the push), ``final_offset_m`` (mean distance from where the push
started over the last 0.5 s before the next push or the end of the run), ``end_offset_m`` (mean
distance from the run's start over its last 0.5 s: the pushes are opposite, so an admittance that
follows both ends near it), ``max_tilt_deg``.
"""

from __future__ import annotations

import argparse
import math
import time
from typing import Any

import numpy as np

from .. import _core
from ..commands import Command, Context, Flags, Report, add_number
from ..errors import InvalidParamsError
from .common import RunResult, grasp_shape, hover_start, max_tilt_deg, plot_on_save, run_with_flags

__all__ = ["COMMAND", "run"]


def _grasp_yaw(robot: _core.RobotParams, q: list[float]) -> float:
    """Root yaw putting the sphere line along world y with the CoG on the +x side, rad."""
    return _core.grasp_yaw(_core.RobotModel(robot), q)


def run(
    robot: _core.RobotParams | None = None,
    *,
    force: float = 3.0,
    push_duration: float = 3.0,
    first_push: float = 2.0,
    second_push: float = 9.0,
    duration: float = 16.0,
    damping: float = 20.0,
    bar_mass: float = 0.3,
    bar_width: float = 0.26,
    squeeze: float = 8.0,
    impedance_stiffness: float = 20.0,
    impedance_damping: float = 3.0,
    height: float = 1.0,
    seed: int = 0,
    sim: _core.SimParams | None = None,
    flight: _core.FlightParams | None = None,
) -> RunResult:
    """Runs the admittance and the position-only modes; returns metrics and trajectories.

    Raises:
        InvalidParamsError: For bad inputs; InfeasibleError if the grasp shape cannot hover.
    """
    robot = robot or _core.RobotParams.hydrus()
    if not (0 < first_push < first_push + push_duration < second_push):
        raise InvalidParamsError(f"invalid `first_push` = {first_push}: pushes must not overlap")
    if second_push + push_duration + 3.0 > duration:
        raise InvalidParamsError(
            f"invalid `duration` = {duration}: needs 3 s after the second push to measure return"
        )
    if damping <= 0 or force <= 0 or bar_mass <= 0:
        raise InvalidParamsError("invalid `damping`, `force` or `bar_mass`: must be > 0")
    q = grasp_shape(robot, bar_width)
    sim = (sim or _core.SimParams()).replace(seed=seed)
    flight = flight or _core.FlightParams.contact()
    # Orient the robot like for the pivot: the line between the spheres along world y and the
    # CoG on the +x side of the bar, so that a push along x acts along the lever arm from the
    # CoG to the bar and does not ask for yaw torque (HYDRUS has little: ~0.5 N·m).
    c, _, _ = hover_start(robot, q, height)
    yaw = _grasp_yaw(robot, q)
    rot = np.array(
        [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
    )
    pose = [0.0, 0.0, height, 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]
    cog = rot @ c.cog + np.array([0.0, 0.0, height])
    cog_yaw = c.cog_yaw + yaw
    g = robot.gravity
    weight = [[0.0, 0.0, -bar_mass * g / 2], [0.0, 0.0, -bar_mass * g / 2]]
    reference = [
        {
            "time": 0.0,
            "position": cog.tolist(),
            "yaw": cog_yaw,
            "joints": q,
            "ee_force": weight,
            "squeeze": squeeze,
        }
    ]
    events = [{"time": 0.0, "kind": "attach_payload", "mass": bar_mass, "weld": False}]
    nj = robot.n_joints
    impedance = {
        "stiffness": (np.eye(nj) * impedance_stiffness).tolist(),
        "damping": (np.eye(nj) * impedance_damping).tolist(),
    }
    modes: dict[str, dict[str, Any]] = {
        "admittance": {
            "impedance": impedance,
            "admittance": {
                "axes": [True, False],
                "stiffness": [0.0, 0.0],
                "damping": [damping, 40.0],
            },
        },
        "position": {"impedance": impedance, "admittance": None},
    }
    pushes = [(first_push, +1.0), (second_push, -1.0)]
    trajectories: dict[str, dict[str, Any]] = {}
    metrics: dict[str, Any] = {"modes": {}}
    wall = 0.0
    for mode, interaction in modes.items():
        world = _core.Sim(robot, None, sim, q0=q, robot_pose=pose)
        world.set_rotor_state(c.hover_thrust)
        for start, sign in pushes:
            world.add_disturbance(
                "payload", force=[sign * force, 0.0, 0.0], start=start, end=start + push_duration
            )
        t0 = time.perf_counter()
        traj = world.run_flight(duration, reference, flight, events, 10, interaction)
        wall += time.perf_counter() - t0
        trajectories[mode] = traj
        t, x = traj["time"], traj["robot_position"][:, 0]
        per_push = []
        for i, (start, sign) in enumerate(pushes):
            end = start + push_duration
            quiet_end = pushes[i + 1][0] if i + 1 < len(pushes) else duration
            sel = (t >= start + 1.0) & (t <= end)
            slope = float(np.polyfit(t[sel], x[sel], 1)[0]) * sign
            x_start, x_end = np.interp(start, t, x), np.interp(end, t, x)
            after = (t >= end) & (t <= end + 3.0)
            back = float(np.max((x_end - x[after]) * sign))
            per_push.append(
                {
                    "steady_velocity_mps": slope,
                    "expected_velocity_mps": force / damping,
                    "velocity_error_ratio": abs(slope - force / damping) / (force / damping),
                    "displacement_m": float((x_end - x_start) * sign),
                    "return_m": max(back, 0.0),
                    "final_offset_m": float(
                        np.mean(np.abs(x[(t >= quiet_end - 0.5) & (t <= quiet_end)] - x_start))
                    ),
                }
            )
        worst = {
            key: max(p[key] for p in per_push)
            for key in ("velocity_error_ratio", "return_m", "final_offset_m")
        }
        metrics["modes"][mode] = {
            "steady_velocity_mps": min(p["steady_velocity_mps"] for p in per_push),
            "expected_velocity_mps": force / damping,
            **worst,
            "displacement_m": min(p["displacement_m"] for p in per_push),
            "end_offset_m": float(np.mean(np.abs(x[t >= duration - 0.5] - x[0]))),
            "max_tilt_deg": max_tilt_deg(traj),
            "pushes": per_push,
        }
    adm, pos = metrics["modes"]["admittance"], metrics["modes"]["position"]
    metrics["goal_met"] = bool(
        adm["velocity_error_ratio"] <= 0.10
        and adm["return_m"] <= 0.02
        and pos["final_offset_m"] <= 0.02
    )
    metrics.update(
        sim_duration_s=duration, wall_time_s=wall, real_time_factor=2 * duration / wall, seed=seed
    )
    inputs = {
        "robot": robot.to_dict(),
        "force": force,
        "push_duration": push_duration,
        "pushes": pushes,
        "damping": damping,
        "bar_mass": bar_mass,
        "bar_width": bar_width,
        "squeeze": squeeze,
        "q": q,
        "sim": sim.to_dict(),
        "flight": flight.to_dict(),
        "interaction": modes,
    }
    result = RunResult("admittance", metrics, trajectories, inputs)
    plot_on_save(result, "admittance.png", "plot_admittance", cog)
    return result


def _arguments(p: argparse.ArgumentParser) -> None:
    add_number(
        p,
        "--force",
        "the human's push on the bar, each way",
        unit="N",
        lo=0,
        hi=100,
        lo_open=True,
        fn=run,
    )


def _run(args: argparse.Namespace, ctx: Context) -> RunResult:
    """experiment B: a human pushes the held bar (K_x = 0)

    Experiment B (Sec. VII-B): the robot hovers holding a light bar; a scripted human pushes
    it along +x for 3 s at 2 s, then along -x at 9 s; once with admittance control (K_x = 0)
    and once with position control only. Writes metrics.json (per mode the steady velocity
    against f/D, m/s; how far it moved, returned and ends from its start, m; max tilt, deg),
    trajectory.npz and admittance.png.
    """
    return run_with_flags(run, args, ctx, ctx.robot)


def _summary(result: RunResult, args: argparse.Namespace, ctx: Context) -> Report:
    rows = []
    pushes = result.inputs["pushes"]
    for mode in ("admittance", "position"):
        mm = result.metrics["modes"][mode]
        v, fd, err = (
            mm["steady_velocity_mps"],
            mm["expected_velocity_mps"],
            mm["velocity_error_ratio"],
        )
        rows.append((mode, f"velocity {v:.3f} m/s (f/D {fd:.3f}, error {err * 100:.1f} %)"))
        # Each push on its own row: its values belong together (the worse-of-two metrics do not).
        for (_, sign), p in zip(pushes, mm["pushes"], strict=True):
            rows.append(
                (
                    f"  push {'+x' if sign > 0 else '-x'}",
                    f"moved {p['displacement_m'] * 100:.1f} cm, came back "
                    f"{p['return_m'] * 100:.1f} cm, rests {p['final_offset_m'] * 100:.1f} cm "
                    "from where the push began",
                )
            )
        rows.append(("  end of run", f"{mm['end_offset_m'] * 100:.1f} cm from its start"))
    rows.append(("goal met", "yes" if result.metrics["goal_met"] else "no"))
    return Report(
        "Admittance in a cooperative task, K_x = 0 (paper Sec. VII-B)",
        rows,
        notes=[f"wrote {ctx.out}/metrics.json, trajectory.npz, admittance.png"],
    )


COMMAND: Command[RunResult] = Command(
    "admittance", Flags.ROBOT | Flags.SEED | Flags.OUT, _arguments, _run, _summary
)
