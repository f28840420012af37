"""Tumbling a box end over end across the floor (docs/physics.md §16): the robot pivots the
grasped box up about its near bottom edge e₀, on through 90° about the end face's other edge
e₁, lowers it holding it back, lets go where its own parts would reach the box, and the box
falls the rest onto its former top face, ``L + H`` further along. Between tumbles it grasps the
new far end from flight (docs/physics.md §14). A box the quad cannot lift (the paper's 1.06 kg,
or 1.4 kg) travels this way with the ground carrying most of its weight the whole time.

Writes ``metrics.json``, ``trajectory.npz``, ``run.rrd`` (the whole sequence), ``tumble.png``
(the box angle, the contact force against the plan, the force error and the edge slip over
the sequence, the phases shaded) and ``frames.png`` (frames of the scene).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import _core, recording
from ..commands import Command, Context, Flags, Report, add_number, add_squeeze_safety
from ..errors import InvalidParamsError
from ..geometry import rotate
from ..jsonio import json_safe
from ..phases import in_phases
from ..result import RunResult
from ..task import SQUEEZE_SAFETY, prepare_task
from .common import fly_mission, run_report, run_with_flags

__all__ = ["COMMAND", "DEFAULT_MISSION", "energy", "plan", "run", "tumble_metrics"]

FloatArray = npt.NDArray[np.float64]

#: The mission settings a tumble flies with unless overridden (``MissionParams`` fields):
#: the admittance in the pivot's polar frame about the active edge and 1.5× its damping, twice
#: the joint impedance's stiffness and 5/3 its damping, and 60 s per phase (the pivot phase
#: runs from the ground over e₁, the seat on the end face included). Measured (docs/physics.md
#: §16): with the x–z admittance the lowering's force error reached 1.25 N and the push over
#: e₁ rocked the box on its end face (the polar frame: 0.40-0.55 N); with the pivot's joint
#: impedance (20, 3) the second tumble of the 1.4 kg box failed in 12 of 24 seeds, with
#: (40, 5) in none.
DEFAULT_MISSION: dict[str, Any] = {
    "admittance_frame": "pivot_polar",
    "polar_damping": [22.5, 30.0],
    "impedance_gains": [40.0, 5.0],
    "phase_timeout": 60.0,
}

#: The simulated time a tumble's run allows per tumble (and stand-up) unless told, s: a
#: tumble and the grasp from flight after it take 70-75 s.
TIME_PER_TUMBLE = 90.0

#: Half-width of the window about 90° (the switch from e₀ to e₁, where the box stands on its
#: end face and the contact force changes branch), deg: the force error outside it is
#: reported on its own.
SWITCH_WINDOW_DEG = 2.0

#: How long after a release the box's fall and landing are looked at, s.
LANDING_WINDOW = 2.0

#: Air density of the rotor power (momentum theory), kg/m³.
AIR_DENSITY = 1.225


def plan(
    robot: _core.RobotParams | None = None,
    box: _core.BoxParams | None = None,
    *,
    squeeze_safety: float = SQUEEZE_SAFETY,
    tumble: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The tumble plan the mission flies (``_core.plan_tumble`` for the grasp the pivot
    chooses): the force through both edges, the release angle and the predicted drop.

    Raises:
        InvalidParamsError: For bad inputs.
        InfeasibleError: Naming the phase (``up``, ``over``) and the limit (the thrust disc,
            the tilt cone, the clearance at the release, the drop).
    """
    robot = robot or _core.RobotParams.hydrus()
    box = box or _core.BoxParams.paper()
    task = prepare_task(robot, box, None, squeeze_safety)
    params = _core.TumbleParams(**(tumble or {}))
    return _core.plan_tumble(robot, box, task.q, squeeze_safety, params) | {"q": task.q}


def energy(traj: Mapping[str, Any], robot: _core.RobotParams) -> float:
    """Ideal induced rotor energy over the run, J: ``∫ Σ_i T_i^{3/2} / √(2 ρ A)`` (momentum
    theory, figure of merit 1, each rotor's thrust ``T_i`` N, disc area ``A = π r²``)."""
    r = float(robot.to_dict()["rotor_radius"])
    area = math.pi * r * r
    thrust = np.clip(np.asarray(traj["thrust"], dtype=np.float64), 0.0, None)
    power = (thrust**1.5).sum(axis=1) / math.sqrt(2.0 * AIR_DENSITY * area)
    return float(np.trapezoid(power, np.asarray(traj["time"], dtype=np.float64)))


def _edges_world(traj: Mapping[str, Any], box: _core.BoxParams) -> FloatArray:
    """The corners of the box's four edges parallel to its width, world (T, 4, 2, 3), m: body
    (±L/2, ∓W/2, ±H/2), the two ends of each edge."""
    n = len(traj["time"])
    out = np.empty((n, 4, 2, 3))
    for k, (sx, sz) in enumerate(((-1, -1), (-1, 1), (1, -1), (1, 1))):
        for j, sy in enumerate((-1, 1)):
            body = np.array([sx * box.length / 2, sy * box.width / 2, sz * box.height / 2])
            out[:, k, j] = traj["box_position"] + rotate(
                traj["box_quaternion"], np.broadcast_to(body, (n, 3))
            )
    return out


def _slip(
    edges: FloatArray, sel: npt.NDArray[np.bool_], near: Sequence[float]
) -> tuple[float, float]:
    """Over ``sel``, for the edge that starts nearest ``near`` (x, z): how far its corner that
    drifts less moves along the floor (a slide moves both; the box rolling onto one corner
    moves only the other), m, and how high its higher corner lifts, m."""
    idx = np.nonzero(sel)[0]
    if idx.size == 0:
        return 0.0, 0.0
    first = edges[idx[0]].mean(axis=1)
    k = int(np.argmin(np.hypot(first[:, 0] - near[0], first[:, 2] - near[1])))
    track = edges[idx, k]
    drift = np.linalg.norm((track - track[0])[:, :, :2], axis=2).max(axis=0)
    lift = float((track[:, :, 2].max(axis=1) - track[:, :, 2].min(axis=1)).max())
    return float(drift.min()), lift


def _axis_yaw_deg(traj: Mapping[str, Any], i: int, upright: bool = False) -> float:
    """Angle from world x in the ground plane of the box's footprint axis, deg, folded to
    [0, 90]: its long axis lying, its thickness axis standing on an end face."""
    body = [0.0, 0.0, 1.0] if upright else [1.0, 0.0, 0.0]
    axis = rotate(traj["box_quaternion"][i : i + 1], np.array([body]))[0]
    yaw = abs(math.degrees(math.atan2(axis[1], axis[0]))) % 180.0
    return min(yaw, 180.0 - yaw)


def tumble_metrics(
    traj: Mapping[str, Any],
    robot: _core.RobotParams,
    box: _core.BoxParams,
    sequence: Mapping[str, Any],
) -> dict[str, Any]:
    """The tumble mission's metrics (docs/physics.md §16): the fixed names of the whole
    sequence and, in ``tumbles``, of each tumble.

    ``traj`` is ``Sim.run_mission``'s with ``tumble``; ``sequence`` the sequence planner's
    prediction (``_core.plan_tumble_sequence``) from the box's start.
    """
    t = np.asarray(traj["time"], dtype=np.float64)
    phase = traj["ctrl_phase"].astype(int)
    state = traj["tumble"]
    follows = in_phases(phase, "pivot", "lower")
    theta = np.degrees(traj["ctrl_theta_est"])
    err = np.asarray(traj["ctrl_force_error"], dtype=np.float64)
    off_switch = np.abs(theta - 90.0) > SWITCH_WINDOW_DEG
    edges = _edges_world(traj, box)
    omega = np.linalg.norm(traj["box_angular_velocity"], axis=1)
    ground = np.linalg.norm(traj["ground_force"], axis=1)
    pivots = [tt for tt, name in traj["transitions"] if name == "pivot"]
    rows: list[dict[str, Any]] = []
    for k, (t_rel, theta_rel, pivot_x) in enumerate(state["releases"]):
        start = pivots[k] if k < len(pivots) else t[0]
        window = (t >= start) & (t <= t_rel)
        sel = window & follows
        switch = state["switches"][k] if k < len(state["switches"]) else (t_rel, t_rel)
        up = window & (t < switch[0])
        over = window & (t >= switch[1])
        fall = (t > t_rel) & (t <= t_rel + LANDING_WINDOW)
        slips = (
            _slip(edges, up, (pivot_x, 0.0)),
            _slip(edges, over, (pivot_x - box.height, 0.0)),
        )
        rows.append(
            {
                "start_s": float(start),
                "release_s": float(t_rel),
                "time_s": float(t_rel - start),
                "release_angle_deg": math.degrees(theta_rel),
                "max_force_error_n": float(np.nanmax(err[sel])) if sel.any() else math.nan,
                "max_force_error_off_switch_n": (
                    float(np.nanmax(err[sel & off_switch]))
                    if (sel & off_switch).any()
                    else math.nan
                ),
                "max_edge_slip_m": max(slips[0][0], slips[1][0]),
                "max_corner_lift_m": max(slips[0][1], slips[1][1]),
                "max_drop_angular_speed_rad_s": float(omega[fall].max())
                if fall.any()
                else math.nan,
                "max_landing_ground_force_n": float(ground[fall].max()) if fall.any() else math.nan,
                "switch_s": [float(switch[0]), float(switch[1])],
            }
        )
    done = len(rows)
    x0 = float(traj["box_position"][0, 0])
    pos = traj["box_position"][-1]
    final = sequence["final_pose"]
    direction = np.asarray(sequence["direction"], dtype=np.float64)
    moved = float(np.dot(traj["box_position"][-1, :2] - traj["box_position"][0, :2], direction))
    pos_err = math.hypot(float(pos[0]) - final["x"], float(pos[1]) - final["y"])
    yaw_err = _axis_yaw_deg(traj, len(t) - 1, bool(final["upright"]))
    end = [tt for tt, name in traj["transitions"] if name in ("done", "aborted")]
    total = float(end[-1]) if end else float(t[-1])
    want = int(sequence["tumbles"])
    stood = (not sequence["stand_up"]) or state["stood_up"] is not None
    rested = float(np.linalg.norm(traj["box_velocity"][-1])) < 0.05
    success = bool(
        traj["final_phase"] == "done"
        and traj["abort_reason"] is None
        and done == want
        and stood
        and rested
        and pos_err <= 0.05
        and yaw_err <= 3.0
    )

    def worst(key: str) -> float:
        vals = [float(r[key]) for r in rows]
        vals = [v for v in vals if not math.isnan(v)]
        return max(vals) if vals else math.nan

    joules = energy(traj, robot)
    return {
        "success": success,
        "tumbles_done": done,
        "stand_up_done": bool(sequence["stand_up"]) and state["stood_up"] is not None,
        "box_displacement_m": moved,
        "predicted_displacement_m": float(sequence["displacement"]),
        "final_position_error_m": pos_err,
        "final_yaw_error_deg": yaw_err,
        "max_force_error_n": worst("max_force_error_n"),
        "max_force_error_off_switch_n": worst("max_force_error_off_switch_n"),
        "max_edge_slip_m": worst("max_edge_slip_m"),
        "max_corner_lift_m": worst("max_corner_lift_m"),
        "max_drop_angular_speed_rad_s": worst("max_drop_angular_speed_rad_s"),
        "max_landing_ground_force_n": worst("max_landing_ground_force_n"),
        "total_time_s": total,
        "energy_j": joules,
        "energy_per_metre_j_m": joules / moved if moved > 1e-6 else math.nan,
        "final_phase": traj["final_phase"],
        "abort_reason": traj["abort_reason"],
        "box_start_x_m": x0,
        "tumbles": rows,
    }


def run(
    robot: _core.RobotParams | None = None,
    box: _core.BoxParams | None = None,
    *,
    tumbles: int | None = None,
    distance: float | None = None,
    seed: int = 0,
    tumble: dict[str, Any] | None = None,
    regrasp: dict[str, Any] | None = None,
    mission: dict[str, Any] | None = None,
    noise: bool = True,
    downwash_gain: float = 1.0,
    squeeze_safety: float = SQUEEZE_SAFETY,
    max_duration: float | None = None,
) -> RunResult:
    """Plans the sequence and the tumble, then flies it from the grasped start.

    Args:
        robot: Robot parameters (default: the HYDRUS quad with end effectors).
        box: The box (default: the paper's), lying flat with its near bottom edge at the
            origin; it travels towards −x.
        tumbles: How many tumbles (default 2 when ``distance`` is not given).
        distance: Or how far, m: the sequence planner's tumbles and, when it ends closer, a
            final stand-up.
        seed: Noise seed.
        tumble: Overrides of ``TumbleParams`` fields.
        regrasp: Overrides of ``ApproachParams`` fields (the grasp between tumbles).
        mission: Overrides of ``MissionParams`` fields (on top of :data:`DEFAULT_MISSION`).
        noise: Sensor noise on/off.
        downwash_gain: Rotor downwash on the box (0 off).
        squeeze_safety: The plan's squeeze safety factor.
        max_duration: Simulated time limit, s (default 90 s per tumble).

    Raises:
        InvalidParamsError: For bad inputs (both or a bad ``tumbles``/``distance``).
        InfeasibleError: Before take-off: no grasp, or a tumble the robot cannot fly (the
            message names the phase and the limit).
    """
    if tumbles is not None and distance is not None:
        raise InvalidParamsError(f"tumbles: {tumbles} with distance {distance} (give one of them)")
    robot = robot or _core.RobotParams.hydrus()
    box = box or _core.BoxParams.paper()
    start = (box.length / 2.0, 0.0, 0.0)
    if distance is not None:
        sequence = _core.plan_tumble_sequence(box, start, distance=float(distance))
    else:
        sequence = _core.plan_tumble_sequence(box, start, tumbles=2 if tumbles is None else tumbles)
    n, stand_up = int(sequence["tumbles"]), bool(sequence["stand_up"])
    if n == 0 and not stand_up:
        raise InvalidParamsError("tumbles: 0 (nothing to fly: the goal is where the box lies)")
    task = prepare_task(robot, box, None, squeeze_safety)
    tparams = _core.TumbleParams(**(tumble or {}))
    aparams = _core.ApproachParams(**(regrasp or {}))
    # Refused before anything flies: the plan names the phase and the limit.
    tplan = _core.plan_tumble(robot, box, task.q, float(squeeze_safety), tparams)
    lift = _core.lift_check(_core.RobotModel(robot), box, float(squeeze_safety))
    params = {**DEFAULT_MISSION, **(mission or {})}
    sim = _core.SimParams().replace(seed=seed, noise=noise, downwash_gain=downwash_gain)
    world = _core.Sim(robot, box, sim, q0=task.q, robot_pose=task.pose)
    duration = max_duration if max_duration is not None else TIME_PER_TUMBLE * (n + int(stand_up))
    traj, wall = fly_mission(
        world,
        "tumble mission",
        duration,
        task.plan.core,
        task.q,
        params,
        squeeze_safety=float(squeeze_safety),
        tumble=tparams,
        tumbles=n,
        stand_up=stand_up,
        regrasp=aparams,
    )
    metrics = tumble_metrics(traj, robot, box, sequence) | {
        "planned_release_angle_deg": math.degrees(tplan["release_angle"]),
        "planned_drop_angular_speed_rad_s": tplan["drop"]["angular_speed"],
        "release_limit": tplan["release_limit"],
        "lands_grasped": tplan["lands_grasped"],
        "lift_feasible": lift["violation"] is None,
        "lift_message": lift["message"],
        "regrasp_attempts": [g["attempts"] for g in traj.get("regrasps", [])],
        "wall_time_s": wall,
        "seed": seed,
    }
    inputs = {
        "robot": robot.to_dict(),
        "box": box.to_dict(),
        "tumbles": n,
        "stand_up": stand_up,
        "distance": distance,
        "seed": seed,
        "tumble": tparams.to_dict(),
        "regrasp": aparams.to_dict(),
        "mission": params,
        "noise": noise,
        "downwash_gain": downwash_gain,
        "squeeze_safety": squeeze_safety,
        "max_duration": duration,
        "sequence": json_safe(sequence),
    }
    arrays = {k: v for k, v in traj.items() if isinstance(v, np.ndarray)}
    result = RunResult("tumble", metrics, {"mission": arrays}, inputs, plan=task.plan)

    def write_plot(path: Any) -> None:
        from ..plots import plot_tumble

        plot_tumble(result, tplan, path)

    def write_frames(path: Any) -> None:
        from ..plots import plot_scene_frames

        ok = "success" if metrics["success"] else "not a success"
        title = (
            f"{metrics['tumbles_done']} tumble(s) of the {box.mass} kg box, moved "
            f"{metrics['box_displacement_m']:.2f} m: {ok} (the scene of run.rrd)"
        )
        times = _frame_times(traj, metrics)
        plot_scene_frames([arrays], robot.to_dict(), box.to_dict(), path, times=times, title=title)

    def write_rrd(path: Any) -> None:
        points = np.asarray(tplan["grasp_point"])
        recording.record_pivot(path, arrays, robot.to_dict(), box.to_dict(), points)

    result.artifacts.update(
        {"tumble.png": write_plot, "frames.png": write_frames, "run.rrd": write_rrd}
    )
    return result


def _frame_times(traj: Mapping[str, Any], metrics: Mapping[str, Any]) -> list[float]:
    """Start, the first tumble upright, its lowering, after its landing, the end."""
    t = np.asarray(traj["time"])
    rows = metrics["tumbles"]
    if not rows:
        return list(np.linspace(t[0], t[-1], 4))
    first = rows[0]
    return [
        float(t[0]),
        first["switch_s"][1],
        (first["switch_s"][1] + first["release_s"]) / 2.0,
        first["release_s"] + LANDING_WINDOW,
        float(t[-1]),
    ]


def _arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    add_number(
        g,
        "--tumbles",
        "how many tumbles (0 only with a distance's stand-up)",
        lo=0,
        hi=50,
        integer=True,
        default_text="2",
    )
    add_number(
        g,
        "--distance",
        "how far to move the box along its axis: the sequence planner's tumbles and, when it "
        "ends closer, a final stand-up",
        unit="m",
        lo=0.0,
        hi=100.0,
        default_text="2 tumbles",
    )
    add_squeeze_safety(p)
    p.add_argument("--no-noise", action="store_true", help="ideal sensors")


def _run(args: argparse.Namespace, ctx: Context) -> RunResult:
    """move a box the robot cannot lift by tumbling it end over end, regrasping between tumbles

    Tumbling: the robot pivots the grasped box up about its near edge, on over the end
    face's other edge, lowers it holding it back and lets go where its parts would reach the
    box; the box falls onto its former top face L + H further on. Between tumbles the robot
    grasps the new far end from flight. Writes metrics.json (success, tumbles_done,
    box_displacement_m, final_position_error_m, final_yaw_error_deg, max_force_error_n,
    max_edge_slip_m, max_drop_angular_speed_rad_s, max_landing_ground_force_n, total_time_s,
    tumbles), run.rrd, tumble.png, frames.png and trajectory.npz.
    """
    return run_with_flags(run, args, ctx, ctx.robot, ctx.box)


def _summary(result: RunResult, args: argparse.Namespace, ctx: Context) -> Report:
    m = result.metrics
    rows = [
        ("success", str(m["success"])),
        ("tumbles", f"{m['tumbles_done']} of {result.inputs['tumbles']}"),
        (
            "box moved",
            f"{m['box_displacement_m']:.3f} m (predicted {m['predicted_displacement_m']:.3f} m; "
            f"off by {m['final_position_error_m'] * 100:.1f} cm, "
            f"yaw {m['final_yaw_error_deg']:.1f} deg)",
        ),
        (
            "max force error",
            f"{m['max_force_error_n']:.2f} N ({m['max_force_error_off_switch_n']:.2f} N away "
            f"from the switch at 90 deg)",
        ),
        (
            "max edge slip",
            f"{m['max_edge_slip_m'] * 1000:.1f} mm "
            f"(corner lifted {m['max_corner_lift_m'] * 1000:.1f} mm)",
        ),
        (
            "release / drop",
            f"{m['planned_release_angle_deg']:.1f} deg ({m['release_limit']}); lands at "
            f"{m['max_drop_angular_speed_rad_s']:.2f} rad/s, peak ground force "
            f"{m['max_landing_ground_force_n']:.1f} N",
        ),
        (
            "time, energy",
            f"{m['total_time_s']:.1f} s, {m['energy_j'] / 1000:.1f} kJ "
            f"({m['energy_per_metre_j_m'] / 1000:.2f} kJ/m)",
        ),
        (
            "lifting instead",
            "feasible" if m["lift_feasible"] else "infeasible: " + m["lift_message"],
        ),
    ]
    return run_report("Tumble", rows, ctx.out, success=m["success"])


COMMAND: Command[RunResult] = Command(
    "tumble", Flags.ROBOT | Flags.BOX | Flags.SEED | Flags.OUT, _arguments, _run, _summary
)
