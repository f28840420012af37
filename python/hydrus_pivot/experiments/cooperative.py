"""Cooperative pivoting: two robots pivot a box too heavy for one, or pivot one in the air
(docs/physics.md §13).

Each robot flies its own mission controller (flight control, joint impedance, admittance and,
for a turning robot, the pivot estimator of physics.md §8.7 without re-planning) on its own
sensors; they share only the k-contact force plan (physics.md §9.3, each grasp within
its robot's thrust envelope) and the phase clock (the pivot starts for all at once, one robot's
abort aborts all). Robots collide with each other, with the box and with the ground: every
contact is a real one in the world, and the layouts below are the ones where two quads fit.

Mode ``ground``: the box lies flat, its pivot edge on the ground. Robot 0 grasps the far end
(``grasp_from_end`` from it, mid-thickness), its body beyond the end, standing on its legs.
Robot 1 grasps 0.90 m from the pivot edge, 0.02 m below the top face, its body over the box
towards the pivot edge with its links just above the top face, hovering. Both pivot the box
0→90°, then release it and retreat. The default box, 2.0 kg of the paper's shape, is 1.35x the
quad's single-robot pivot limit of 1.48 kg (physics.md §12); ``pivot.run`` refuses it before
take-off.

Mode ``air`` (pivoting in the air): the box starts flat with its bottom ``height`` m above the
ground, held in place until the grasps close (the ground phase). Robot 0 (A) grasps it
``grasp_from_end`` from its pivot end, its body beyond that end, and holds that grasp as the
pivot: the plan's pivot force, position control, its box angle from the shared phase clock.
Robot 1 (B) grasps as far from the far end and turns the box 0→90° about A's grasp. At the end
both keep holding the box upright (the box would turn about a lone grasp). The default box is
the paper's at 0.8 kg.

The run folder holds ``metrics.json``, ``trajectory.npz``, ``plan.npz``, ``run.rrd`` (the Rerun
recording), ``cooperative.png`` (:func:`~hydrus_pivot.plots.plot_cooperative`) and
``frames.png``: four frames of the recording's 3-D scene over the run, drawn with matplotlib
(:func:`~hydrus_pivot.plots.plot_scene_frames`).

Metrics: ``success`` (every robot's mission done, the box at ≥ 88°, no grasp lost, no abort, no
robot touching another or the box with anything but its spheres, ``pivot_slip_m`` within
``pivot_slip_limit_m`` (:data:`GROUND_SLIP_LIMIT_M` on the ground, :data:`AIR_EDGE_TRAVEL_LIMIT_M`
in the air), and in the air the box never on the ground), ``final_box_angle_deg``,
``pivot_slip_m`` (ground: travel of the pivot edge on the ground; air: travel of the edge A holds,
in 3D), ``failures`` (why ``success`` is false, one phrase per broken rule),
``max_force_error_n`` (the worst robot's; informative, not part of ``success``),
``saturated`` (any robot's motor thrust at a limit), ``max_utilisation`` (per turning robot, of
its thrust envelope in the plan), ``robot_contact_steps`` and ``robot_contact_max_n`` (contacts
between the robots), ``box_part_contact_n`` (largest force on the box of a robot part other
than the spheres), ``box_lowest_m`` (the box's lowest corner over the run), ``box_ground_contact``
(the box touched the ground), ``roles``, ``airborne`` (each robot's start), and per robot under
``robots`` the metrics of :mod:`~hydrus_pivot.experiments.pivot` (force errors, slips, thrust
range, tilt, phase times) and, for a turning robot, its own pivot estimator's result
(``pivot_estimate_error_m``: its estimated pivot against where the pivot truly is at its last
pivoting sample, x-z, m; ``estimated_radius_m``: the fitted grasp radius, m; NaN for the pivot
holder, which estimates nothing, or with the estimation off).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from .. import _core
from ..commands import (
    Command,
    Context,
    Flags,
    Report,
    add_mcap,
    add_number,
    add_squeeze_safety,
    fmt_array,
)
from ..errors import InfeasibleError, InvalidParamsError
from ..geometry import box_lowest, rotate
from ..metrics import pivot_metrics
from ..phases import phase_index
from ..progress import progress_bar
from ..recording import record_cooperative
from ..result import RunResult
from ..task import SQUEEZE_SAFETY, prepare_task
from .common import run_report, run_with_flags

__all__ = [
    "AIR_BOX_MASS_KG",
    "AIR_EDGE_TRAVEL_LIMIT_M",
    "COMMAND",
    "DEFAULT_BOX_MASS_KG",
    "DEFAULT_HEIGHT_M",
    "GROUND_SLIP_LIMIT_M",
    "MODES",
    "ground_layout",
    "run",
]

#: The ground mode's default box mass: the paper's box shape at 1.35x the quad's single-robot
#: pivot limit.
DEFAULT_BOX_MASS_KG = 2.0

#: The air mode's default box mass: the paper's box at 0.8 kg.
AIR_BOX_MASS_KG = 0.8

#: Height of the box's bottom above the ground at the start of the air mode, m.
DEFAULT_HEIGHT_M = 0.5

#: The largest travel of the pivot edge on the ground (ground mode) that is a success, m.
GROUND_SLIP_LIMIT_M = 0.01

#: The largest travel of the edge robot A holds (air mode, in 3-D) that is a success, m.
AIR_EDGE_TRAVEL_LIMIT_M = 0.03

#: The modes of :func:`run`.
MODES = ("ground", "air")

#: Robot 1's grasp in the ground layout: distance from the pivot edge along the box, m, and
#: depth below the top face, m (its links then clear the top face by 2.5 cm).
_OVER_BOX_GRASP = (0.90, 0.02)

#: The per-robot metrics kept under ``robots`` in the run's metrics.
_ROBOT_KEYS = (
    "success",
    "final_phase",
    "abort_reason",
    "max_force_error_n",
    "rms_force_error_n",
    "grasp_slip_m",
    "grasp_lost",
    "max_thrust_n",
    "min_thrust_n",
    "saturated",
    "max_tilt_deg",
    "takeoff_drift_m",
    "phase_times_s",
)


def ground_layout(box: _core.BoxParams, q: Any) -> list[dict[str, Any]]:
    """The two-robot ground layout (see the module docs) as ``_core.fly_cooperative`` grasps.

    Args:
        box: The box.
        q: The grasp shape of both robots, rad, (n - 1,).

    Returns:
        Robot 0 at ``(L - grasp_from_end, H/2)``, its body on the +x side; robot 1 at
        ``(0.90, H - 0.02)`` m, its body on the -x side (box coordinates: along the box from the
        pivot edge, up from the bottom face).
    """
    a, depth = _OVER_BOX_GRASP
    qs = np.asarray(q, dtype=np.float64).tolist()
    return [
        {"point": [box.length - box.grasp_from_end, box.height / 2], "side": "+x", "q": qs},
        {"point": [a, box.height - depth], "side": "-x", "q": qs},
    ]


def _own_pivot_estimate(
    traj: dict[str, Any], box: _core.BoxParams, pivot_box: Any
) -> tuple[float, float]:
    """A turning robot's own pivot estimate at its last pivoting sample: its distance from
    where the plan's pivot (``pivot_box``, box coordinates, m) truly is then, in x-z, m, and
    the fitted grasp radius, m. NaN without an estimate (estimation off, the pivot holder, or
    no pivot)."""
    nan = float("nan")
    pivoting = np.flatnonzero(traj["ctrl_phase"] == phase_index("pivot"))
    if not pivoting.size:
        return nan, nan
    i = int(pivoting[-1])
    est = np.array([traj["ctrl_est_pivot_x"][i], traj["ctrl_est_pivot_z"][i]])
    if not (np.all(np.isfinite(est)) and traj["ctrl_est_usable"][i] == 1.0):
        return nan, nan
    local = np.array([pivot_box[0] - box.length / 2, 0.0, pivot_box[1] - box.height / 2])
    true = traj["box_position"][i] + rotate(traj["box_quaternion"][i : i + 1], local[None])[0]
    return float(np.hypot(*(est - true[[0, 2]]))), float(traj["ctrl_est_radius"][i])


def _point_motion(traj: dict[str, Any], box: _core.BoxParams, point: Any) -> float:
    """Largest 3D travel of box point ``point`` (a, b; box coordinates, m) from its start, m."""
    local = np.array([point[0] - box.length / 2, 0.0, point[1] - box.height / 2])
    q = traj["box_quaternion"]
    world = traj["box_position"] + rotate(q, np.broadcast_to(local, (len(q), 3)))
    return float(np.linalg.norm(world - world[0], axis=1).max())


def run(
    robot: _core.RobotParams | None = None,
    box: _core.BoxParams | None = None,
    *,
    mode: str = "ground",
    box_mass: float | None = None,
    height: float = DEFAULT_HEIGHT_M,
    grasps: list[dict[str, Any]] | None = None,
    seed: int = 0,
    downwash_gain: float = 1.0,
    noise: bool = True,
    squeeze_safety: float = SQUEEZE_SAFETY,
    mission: dict[str, Any] | None = None,
    max_duration: float = 90.0,
    sim: _core.SimParams | None = None,
    disturbances: list[dict[str, Any]] | None = None,
) -> RunResult:
    """Plans, chooses the grasp and flies the cooperative mission; returns metrics and one
    trajectory per robot.

    Args:
        robot: Every robot's parameters (default: the HYDRUS quad with end effectors).
        box: The box (default: the paper's shape at :data:`DEFAULT_BOX_MASS_KG` on the ground,
            at :data:`AIR_BOX_MASS_KG` in the air).
        mode: ``"ground"`` or ``"air"`` (see the module docs).
        box_mass: Overrides the box's mass, kg.
        height: Air mode: height of the box's bottom above the ground at the start, m.
        grasps: Ground mode: the robots' grasps instead of :func:`ground_layout`, each
            ``{"point": (a, b) m in box coordinates, "side": "+x" | "-x", "q": rad}``; the world
            refuses a layout whose bodies overlap.
        seed: Noise seed (robot r's sensors draw from their own streams of it).
        downwash_gain: Rotor downwash on the box (0 off).
        noise: Sensor noise on/off.
        squeeze_safety: The plan's squeeze safety factor.
        mission: Overrides of ``MissionParams``. With ``estimation`` (the default) each turning
            robot runs its own pivot estimator, without re-planning.
        max_duration: Simulated time limit, s.
        sim: Simulation parameters (``seed``, ``downwash_gain``, ``noise`` replace theirs).
        disturbances: Per robot or on the box (see ``_core.fly_cooperative``).

    Returns:
        The run: trajectories ``robot_<r>``, metrics; artifacts the plan, ``cooperative.png``,
        ``frames.png`` and ``run.rrd``.

    Raises:
        InvalidParamsError: For bad inputs (an unknown mode, a grasp off the box, grasps in the
            air mode, overlapping robots).
        InfeasibleError: Before take-off, when no k-contact plan exists or no grasp
            configuration carries a robot's share.
    """
    if mode not in MODES:
        raise InvalidParamsError(f"mode: {mode!r} is not one of {', '.join(MODES)}")
    air = mode == "air"
    if air and grasps is not None:
        raise InvalidParamsError("grasps: the air mode's layout is fixed (A at the pivot end)")
    robot = robot or _core.RobotParams.hydrus()
    default_mass = AIR_BOX_MASS_KG if air else DEFAULT_BOX_MASS_KG
    box = box or _core.BoxParams.paper().replace(mass=default_mass)
    if box_mass is not None:
        box = box.replace(mass=float(box_mass))
    # The grasp shape: the optimizer's for one robot carrying its share of the box (half on
    # the ground; in the air the whole box, which A carries at the end).
    share = box if air else box.replace(mass=box.mass / 2)
    try:
        q = prepare_task(robot, share, squeeze_safety=squeeze_safety).grasp.q_best
    except InfeasibleError as e:
        # The search saw one robot's share; the user gave the whole box.
        carries = "the whole box" if air else f"its half, {share.mass:g} kg"
        raise InfeasibleError(
            f"the {box.mass:g} kg box cannot be pivoted by two robots ({mode} mode): the grasp "
            f"of one robot carrying {carries}: {e}"
        ) from None
    if air:
        layout = [{"q": np.asarray(q).tolist()}, {"q": np.asarray(q).tolist()}]
    else:
        layout = grasps if grasps is not None else ground_layout(box, q)
    sim = (sim or _core.SimParams()).replace(seed=seed, downwash_gain=downwash_gain, noise=noise)
    t0 = time.perf_counter()
    with progress_bar(f"cooperative mission ({mode})") as progress:
        out = _core.fly_cooperative(
            robot,
            box,
            layout,
            mode=mode,
            height=float(height),
            sim=sim,
            mission=mission,
            squeeze_safety=float(squeeze_safety),
            max_duration=float(max_duration),
            disturbances=disturbances,
            progress=progress,
        )
    wall = time.perf_counter() - t0
    trajs: list[dict[str, Any]] = out["robots"]
    plan: dict[str, Any] = out["plan"]
    points = np.asarray(out["grasp_box"])
    per = [
        pivot_metrics(t, robot, box.replace(grasp_from_end=box.length - float(p[0])))
        | {"wall_time_s": wall, "real_time_factor": float(t["time"][-1]) / wall, "seed": seed}
        for t, p in zip(trajs, points, strict=True)
    ]
    first = trajs[0]
    k = len(trajs)
    shape = box.to_dict()
    lowest = float(box_lowest(first, shape).min())
    on_ground = bool(np.abs(first["ground_force"]).max() > 0.0)
    if air:
        slip = _point_motion(first, box, out["pivot_box"])
    else:
        slip = max(m["pivot_slip_m"] for m in per)
    part = max(float(np.linalg.norm(t["robot_box_force"], axis=1).max()) for t in trajs)
    contact = out["robot_contact"]
    slip_limit = AIR_EDGE_TRAVEL_LIMIT_M if air else GROUND_SLIP_LIMIT_M
    failures = [
        f"robot {r}: mission {m['final_phase']}, box at {m['final_box_angle_deg']:.1f} deg"
        for r, m in enumerate(per)
        if not m["success"]
    ]
    if not slip <= slip_limit:
        what = "the held pivot edge moved" if air else "the pivot edge slid"
        failures.append(f"{what} {slip * 1000:.1f} mm > {slip_limit * 1000:.0f} mm")
    if contact["steps"] > 0:
        failures.append(f"the robots touched each other in {int(contact['steps'])} steps")
    if part > 0.0:
        failures.append(f"a robot part other than the spheres pushed the box ({part:.2f} N)")
    if air and on_ground:
        failures.append("the box touched the ground")
    success = not failures
    metrics: dict[str, Any] = {
        "success": success,
        "mode": mode,
        "robots_count": k,
        "box_mass_kg": box.mass,
        "final_box_angle_deg": per[0]["final_box_angle_deg"],
        "pivot_slip_m": slip,
        "pivot_slip_limit_m": slip_limit,
        "failures": failures,
        "max_force_error_n": max(m["max_force_error_n"] for m in per),
        "saturated": any(m["saturated"] for m in per),
        "max_utilisation": np.max(plan["utilisation"], axis=0).tolist(),
        "robot_contact_steps": int(contact["steps"]),
        "robot_contact_max_n": float(contact["max_force_n"]),
        "box_part_contact_n": part,
        "box_lowest_m": lowest,
        "box_ground_contact": on_ground,
        "roles": list(out["roles"]),
        "airborne": [bool(a) for a in out["airborne"]],
        "grasp_q": np.asarray(q).tolist(),
        "grasp_points_m": points.tolist(),
        "robots": [
            {key: m[key] for key in _ROBOT_KEYS}
            | dict(
                zip(
                    ("pivot_estimate_error_m", "estimated_radius_m"),
                    _own_pivot_estimate(t, box, out["pivot_box"]),
                    strict=True,
                )
            )
            for m, t in zip(per, trajs, strict=True)
        ],
        "sim_duration_s": per[0]["sim_duration_s"],
        "wall_time_s": wall,
        "seed": seed,
    }
    inputs = {
        "mode": mode,
        "robot": robot.to_dict(),
        "box": box.to_dict(),
        "height": float(height) if air else None,
        "grasps": [
            {key: (np.asarray(v).tolist() if key == "q" else v) for key, v in g.items()}
            for g in layout
        ],
        "seed": seed,
        "downwash_gain": downwash_gain,
        "noise": noise,
        "squeeze_safety": squeeze_safety,
        "mission": mission or {},
        "max_duration": max_duration,
        "sim": sim.to_dict(),
    }
    arrays = {
        f"robot_{r}": {key: v for key, v in t.items() if isinstance(v, np.ndarray)}
        for r, t in enumerate(trajs)
    }
    result = RunResult("cooperative", metrics, arrays, inputs)

    def write_plan(path: Any) -> None:
        columns: dict[str, Any] = {key: np.asarray(v) for key, v in plan.items()}
        columns["grasp_box"] = points
        columns["pivot_box"] = np.asarray(out["pivot_box"])
        np.savez(path, **columns)

    def write_plot(path: Any) -> None:
        from ..plots import plot_cooperative

        ok = "success" if metrics["success"] else "failed"
        where = "in the air" if air else "on the ground"
        title = (
            f"{k} robots pivoting the {box.mass} kg box {where}: {ok}, final angle "
            f"{metrics['final_box_angle_deg']:.1f}°, max force error "
            f"{metrics['max_force_error_n']:.2f} N"
        )
        plot_cooperative(list(arrays.values()), path, title)

    def write_rrd(path: Any) -> None:

        record_cooperative(path, list(arrays.values()), robot.to_dict(), box.to_dict())

    def write_frames(path: Any) -> None:
        from ..plots import plot_scene_frames

        where = "in the air" if air else "on the ground"
        title = f"{k} robots pivoting the {box.mass} kg box {where} (the scene of run.rrd)"
        plot_scene_frames(list(arrays.values()), robot.to_dict(), box.to_dict(), path, title=title)

    result.artifacts.update(
        {
            "plan.npz": write_plan,
            "cooperative.png": write_plot,
            "frames.png": write_frames,
            "run.rrd": write_rrd,
        }
    )
    return result


def _arguments(p: argparse.ArgumentParser) -> None:
    add_mcap(p)
    p.add_argument(
        "--mode",
        choices=list(MODES),
        default="ground",
        help="pivot on the ground, or in the air (default ground)",
    )
    add_number(
        p,
        "--box-mass",
        "box mass, the paper's box shape",
        unit="kg",
        within=(_core.BoxParams, "mass"),
        default=None,
        default_text=f"{DEFAULT_BOX_MASS_KG} on the ground, {AIR_BOX_MASS_KG} in the air",
    )
    add_number(
        p,
        "--height",
        "air mode: height of the box's bottom above the ground at the start",
        unit="m",
        lo=0.0,
        lo_open=True,
        hi=10.0,
        fn=run,
    )
    add_squeeze_safety(p)
    p.add_argument("--no-noise", action="store_true", help="ideal sensors")


def _run(args: argparse.Namespace, ctx: Context) -> RunResult:
    """two robots pivot a box too heavy for one, or pivot one in the air (physics.md §13)

    Cooperative pivoting with two quads, each with its own mission controller on its own
    sensors, sharing the k-contact force plan and the phase clock; robots collide with each
    other and the box. --mode ground: a box too heavy for one (by default 2.0 kg of the
    paper's shape), robot 0 at the far end standing, robot 1 over the box hovering, pivoted
    upright about its edge on the ground. --mode air: the paper's box at 0.8 kg held 0.5 m
    up, robot 0 holding its pivot end as the pivot, robot 1 turning it upright about that
    grasp, never touching the ground. Writes metrics.json (success, final box angle, pivot
    slip, contacts, per robot the force error, thrust range and saturation), run.rrd (both
    robots under world/robot_<r>/), cooperative.png (a row per robot), frames.png (four
    frames of the 3-D scene over the run), trajectory.npz (keys robot_<r>/<name>) and
    plan.npz. Exits 3 when the mission ran but failed.
    """
    return run_with_flags(run, args, ctx, ctx.robot)


def _summary(result: RunResult, args: argparse.Namespace, ctx: Context) -> Report:
    m, out = result.metrics, ctx.out
    verdict = "SUCCESS" if m["success"] else "FAILED"
    air = m["mode"] == "air"
    rows = [
        ("grasp (each robot)", f"q = {fmt_array(np.degrees(m['grasp_q']), 2)} deg"),
        ("final box angle", f"{m['final_box_angle_deg']:.2f} deg"),
        (
            "held pivot edge moved" if air else "pivot-edge slip",
            f"{m['pivot_slip_m'] * 1000:.2f} mm (success within "
            f"{m['pivot_slip_limit_m'] * 1000:.0f} mm)",
        ),
        (
            "box lowest / on the ground",
            f"{m['box_lowest_m']:.3f} m / {'yes' if m['box_ground_contact'] else 'no'}",
        ),
        (
            "robot-robot contacts",
            f"{m['robot_contact_steps']} steps (largest {m['robot_contact_max_n']:.2f} N)",
        ),
    ]
    for r, rm in enumerate(m["robots"]):
        role = m["roles"][r]
        start = "in the air" if m["airborne"][r] else "on the ground"
        rows.append(
            (
                f"robot {r} ({role}, starts {start})",
                f"{rm['final_phase']}, max force error {rm['max_force_error_n']:.2f} N, "
                f"thrust {rm['min_thrust_n']:.2f} .. {rm['max_thrust_n']:.2f} N, "
                f"saturated {'yes' if rm['saturated'] else 'no'}",
            )
        )
    rows.append(("simulated / wall", f"{m['sim_duration_s']:.1f} s / {m['wall_time_s']:.2f} s"))
    where = "in the air" if air else "on the ground"
    return run_report(
        f"{m['robots_count']} robots pivoting a {m['box_mass_kg']} kg box {where}: {verdict}",
        rows,
        out,
        success=m["success"],
        notes=[f"failed: {f}" for f in m["failures"]],
    )


COMMAND: Command[RunResult] = Command(
    "cooperative", Flags.ROBOT | Flags.SEED | Flags.OUT, _arguments, _run, _summary
)
