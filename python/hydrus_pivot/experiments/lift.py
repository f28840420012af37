"""Lifting the box clear of the ground (the capability envelope's lift, flown).

The robot starts on the ground grasping the box lying flat, at the box's centre of mass (the
lift's grasp rule, :mod:`hydrus_pivot.capability`: two point contacts carry no moment about
the line between them, so the line must pass through the CoM), in the configuration the lift
analysis chooses (:func:`~hydrus_pivot.capability.lift_grasp`), placed by
:func:`~hydrus_pivot.geometry.grasp_placement` with ``grasp_from_end = L/2``. It squeezes with
the analysis' squeeze (3 × the friction minimum), is told the box's weight at the end
effectors (contact-wrench compensation on), raises its CoG target by ``lift_height`` over
``rise_time`` and holds. The flight and interaction controllers are the pivot mission's
(``FlightParams.contact()``, joint impedance of the mission's defaults) through
:meth:`Sim.run_flight`.

Metrics: ``success`` (the box's lowest corner ≥ ``lift_height − clearance_tolerance`` over the
last ``hold_window`` s, the grasp held: the sphere midpoint moved < 2 cm on the box, no rotor
at a thrust limit after take-off), ``min_clearance_m`` (lowest box corner over the hold window),
``final_clearance_m``, ``grasp_slip_m``, ``box_tilt_deg`` (largest over the hold window),
``max_thrust_n``, ``min_thrust_n``, ``saturated``, ``max_tilt_deg``, ``sim_duration_s``,
``wall_time_s``, ``seed``.
"""

from __future__ import annotations

import argparse
import math
import time
from typing import Any

import numpy as np

from .. import _core
from ..capability import lift_grasp, limits
from ..commands import Command, Context, Flags, Report, add_mcap, add_number, fmt_array
from ..errors import InfeasibleError, InvalidParamsError
from ..geometry import box_lowest, grasp_placement, rotate
from ..metrics import grasp_in_box
from ..progress import progress_bar
from ..recording import record_lift
from ..task import SQUEEZE_SAFETY
from .common import RunResult, max_tilt_deg, run_report, run_with_flags

__all__ = ["CLEARANCE_TOLERANCE_M", "COMMAND", "LIFT_BOX_MASS_KG", "run"]

#: How far below ``lift_height`` the box's lowest corner may hang and still count as lifted, m
#: (the position loop's steady sag under a load it is told about).
CLEARANCE_TOLERANCE_M = 0.03


#: The default box of the lift: the paper's shape at a mass the quad lifts (its lift limit for
#: that shape is 0.76 kg, physics.md §12; the paper's 1.06 kg is pivoted, not lifted).
LIFT_BOX_MASS_KG = 0.5


def _lift_grasp(
    robot: _core.RobotParams, box: _core.BoxParams, squeeze_safety: float
) -> list[float]:
    """The analysis' lift configuration; for a box too heavy to lift, the error names the
    robot's lift limit for this box shape and how to ask for a lighter box."""
    try:
        return lift_grasp(robot, box, squeeze_safety=squeeze_safety)
    except InfeasibleError as e:
        lim = limits(robot, box, squeeze_safety=squeeze_safety)
        raise InfeasibleError(
            f"{e}; the lift limit of this robot for a {box.length} x {box.width} x "
            f"{box.height} m box is {lim.lift_kg:.2f} kg ({lim.lift_binding} beyond it): lift a "
            f"lighter box (box.mass, --box-mass below {lim.lift_kg:.2f}) or pivot this one "
            "(hydrus-pivot pivot)"
        ) from None


def run(
    robot: _core.RobotParams | None = None,
    box: _core.BoxParams | None = None,
    *,
    seed: int = 0,
    lift_height: float = 0.3,
    rise_time: float = 4.0,
    hold_time: float = 6.0,
    hold_window: float = 3.0,
    squeeze_safety: float = SQUEEZE_SAFETY,
    noise: bool = True,
    sim: _core.SimParams | None = None,
    flight: _core.FlightParams | None = None,
) -> RunResult:
    """Grasps the box at its CoM, lifts it ``lift_height`` clear of the ground and holds.

    Args:
        robot: Robot parameters (default: the HYDRUS quad with end effectors).
        box: The box (default: the paper's shape at :data:`LIFT_BOX_MASS_KG`).
        seed: Noise seed.
        lift_height: Rise of the CoG target, m (the box's clearance goal).
        rise_time: Duration of the rise, s.
        hold_time: Hold after the rise, s.
        hold_window: The final part of the hold the success is judged on, s.
        squeeze_safety: Squeeze over the friction minimum (the analysis' 3).
        noise: Sensor noise on/off.
        sim: Simulation parameters (seed and noise arguments override).
        flight: Flight parameters (default ``FlightParams.contact()``, compensation on).

    Raises:
        InvalidParamsError: For bad inputs.
        InfeasibleError: Before take-off when the lift analysis finds the box too heavy,
            naming the binding reason and the robot's lift limit for the box shape.
    """
    robot = robot or _core.RobotParams.hydrus()
    box = box or _core.BoxParams.paper().replace(mass=LIFT_BOX_MASS_KG)
    if not (lift_height > 0 and rise_time > 0 and 0 < hold_window <= hold_time):
        raise InvalidParamsError(
            f"invalid `lift_height` = {lift_height} / `rise_time` = {rise_time} / `hold_window` = "
            f"{hold_window}: need lift_height > 0, rise_time > 0, 0 < hold_window <= hold_time"
        )
    q = _lift_grasp(robot, box, squeeze_safety)
    model = _core.RobotModel(robot)
    held = box.replace(grasp_from_end=box.length / 2)
    pose = grasp_placement(model, q, held)
    c = model.at(q)
    cog = np.asarray(pose[:3]) + rotate(pose[3:], c.cog)
    yaw0 = 2 * math.atan2(pose[5], pose[6])
    yaw = c.cog_yaw + yaw0
    g = robot.gravity
    ee = robot.to_dict()["end_effector"]
    squeeze = squeeze_safety * box.mass * g / (2 * ee["friction"])
    weight = [[0.0, 0.0, -box.mass * g / 2]] * 2
    t_up = 1.0
    t_top = t_up + rise_time
    duration = t_top + hold_time
    top = cog + np.array([0.0, 0.0, lift_height])
    key = {"yaw": yaw, "joints": list(q), "squeeze": squeeze}
    reference = [
        {"time": 0.0, "position": cog.tolist(), "ee_force": [[0.0] * 3] * 2, **key},
        {"time": 0.5, "position": cog.tolist(), "ee_force": weight, **key},
        {"time": t_up, "position": cog.tolist(), "ee_force": weight, **key},
        {"time": t_top, "position": top.tolist(), "ee_force": weight, **key},
        {"time": duration, "position": top.tolist(), "ee_force": weight, **key},
    ]
    sim = (sim or _core.SimParams()).replace(seed=seed, noise=noise)
    flight = (flight or _core.FlightParams.contact()).replace(compensation=True)
    k, d = _core.MissionParams().impedance_gains
    nj = robot.n_joints
    impedance = {"stiffness": (np.eye(nj) * k).tolist(), "damping": (np.eye(nj) * d).tolist()}
    interaction = {"impedance": impedance, "admittance": None}
    world = _core.Sim(robot, box, sim, q0=q, robot_pose=pose)
    t0 = time.perf_counter()
    with progress_bar("lift") as progress:
        traj = world.run_flight(duration, reference, flight, None, 10, interaction, progress)
    wall = time.perf_counter() - t0
    metrics = _metrics(traj, robot, box, duration, hold_window, lift_height, t_up)
    metrics.update({"wall_time_s": wall, "seed": seed, "q_deg": np.degrees(q).tolist()})
    inputs = {
        "robot": robot.to_dict(),
        "box": box.to_dict(),
        "seed": seed,
        "lift_height": lift_height,
        "rise_time": rise_time,
        "hold_time": hold_time,
        "hold_window": hold_window,
        "squeeze_safety": squeeze_safety,
        "noise": noise,
        "sim": sim.to_dict(),
        "flight": flight.to_dict(),
        "grasp_rule": "the box's centre of mass (grasp_from_end = length / 2)",
    }
    arrays = {k: v for k, v in traj.items() if isinstance(v, np.ndarray)}
    result = RunResult("lift", metrics, {"lift": arrays}, inputs)
    events = {"rise": t_up, "hold": t_top}

    def write_plot(path: Any) -> None:
        from ..plots import plot_lift

        plot_lift(result, events, lift_height, path)

    def write_rrd(path: Any) -> None:
        record_lift(path, arrays, robot.to_dict(), box.to_dict(), lift_height)

    result.artifacts.update({"lift.png": write_plot, "run.rrd": write_rrd})
    return result


def _metrics(
    traj: dict[str, Any],
    robot: _core.RobotParams,
    box: _core.BoxParams,
    duration: float,
    window: float,
    lift_height: float,
    t_up: float,
) -> dict[str, Any]:
    t = traj["time"]
    qb = traj["box_quaternion"]
    lowest = box_lowest(traj, box)
    hold = t >= duration - window
    # Box tilt: angle of its z axis from the vertical.
    x, y = qb[:, 0], qb[:, 1]
    tilt = np.degrees(np.arccos(np.clip(1 - 2 * (x * x + y * y), -1, 1)))
    in_box = grasp_in_box(traj, robot)
    slip = float(np.linalg.norm(in_box - in_box[0], axis=1).max())
    flying = t >= t_up
    thrust = traj["thrust"][flying]
    saturated = bool(
        (thrust >= robot.thrust_max - 1e-9).any() or (thrust <= robot.thrust_min + 1e-9).any()
    )
    min_clear = float(lowest[hold].min())
    grasp_lost = slip > 0.02
    success = bool(
        min_clear >= lift_height - CLEARANCE_TOLERANCE_M and not grasp_lost and not saturated
    )
    return {
        "success": success,
        "min_clearance_m": min_clear,
        "final_clearance_m": float(lowest[-1]),
        "clearance_tolerance_m": CLEARANCE_TOLERANCE_M,
        "grasp_slip_m": slip,
        "grasp_lost": grasp_lost,
        "box_tilt_deg": float(tilt[hold].max()),
        "max_thrust_n": float(thrust.max()),
        "min_thrust_n": float(thrust.min()),
        "saturated": saturated,
        "max_tilt_deg": max_tilt_deg(traj),
        "sim_duration_s": float(t[-1]),
    }


def _arguments(p: argparse.ArgumentParser) -> None:
    add_mcap(p)
    add_number(
        p,
        "--lift-height",
        "rise of the box above the ground",
        unit="m",
        lo=0,
        hi=2,
        lo_open=True,
        fn=run,
    )


def _box(args: argparse.Namespace, ctx: Context) -> _core.BoxParams:
    """The box of the command line: ``--box`` / ``--box-mass`` when given, else the lift's
    default (the paper's shape at :data:`LIFT_BOX_MASS_KG`)."""
    if args.box is None and args.box_mass is None:
        return ctx.box.replace(mass=LIFT_BOX_MASS_KG)
    return ctx.box


def _run(args: argparse.Namespace, ctx: Context) -> RunResult:
    """grasp the box at its centre of mass and lift it clear of the ground"""
    return run_with_flags(run, args, ctx, ctx.robot, _box(args, ctx))


def _summary(result: RunResult, args: argparse.Namespace, ctx: Context) -> Report:
    m, box = result.metrics, _box(args, ctx)
    verdict = "SUCCESS" if m["success"] else "FAILED"
    return run_report(
        f"Lifting the {box.mass} kg box {args.lift_height} m clear of the ground: {verdict}",
        [
            ("grasp (lift analysis)", f"q = {fmt_array(m['q_deg'], 2)} deg at the box's CoM"),
            (
                "lowest corner",
                f"{m['min_clearance_m']:.3f} m over the hold "
                f"(goal ≥ {args.lift_height - m['clearance_tolerance_m']:.2f} m)",
            ),
            ("grasp slip", f"{m['grasp_slip_m'] * 1000:.1f} mm"),
            ("box tilt", f"{m['box_tilt_deg']:.1f} deg"),
            (
                "rotor thrust",
                f"{m['min_thrust_n']:.2f} .. {m['max_thrust_n']:.2f} N "
                f"(saturated: {'yes' if m['saturated'] else 'no'})",
            ),
        ],
        ctx.out,
        success=m["success"],
    )


COMMAND: Command[RunResult] = Command(
    "lift",
    Flags.ROBOT | Flags.BOX | Flags.SEED | Flags.OUT,
    _arguments,
    _run,
    _summary,
    # Not the docstring's: it names the lift's default mass.
    description=(
        "Lifting the box: the robot starts on the ground grasping the box lying flat at its "
        "centre of mass, in the configuration of the lift analysis (hydrus-pivot capability), "
        "squeezes, takes off with contact wrench compensation and raises the box by --lift-height "
        "clear of the ground, then holds. The box is the paper's shape at "
        f"{LIFT_BOX_MASS_KG} kg unless --box or --box-mass says otherwise. Refused before "
        "takeoff when the box is heavier than the lift limit (naming the limit for its shape "
        "and the binding constraint). Writes metrics.json, trajectory.npz, lift.png (the "
        "box's clearance, the rotor thrusts, the squeeze) and run.rrd. Exits 3 when the run "
        "failed."
    ),
)
