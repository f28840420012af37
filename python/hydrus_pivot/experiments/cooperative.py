"""Cooperative pivoting: several robots pivot a box too heavy for one (docs/physics.md §13).

Mode ``ground``: k quads (2 by default) grasp the far end of the box lying flat, robot r
``grasp_from_end + r * spacing`` from the end, each at its own grasp pair, and pivot it 0→90°
together. Each flies its own mission controller (flight control, joint impedance, admittance)
on its own sensors; they share only the k-contact force plan (physics.md §9.3, each grasp
within its robot's thrust envelope) and the phase clock (the pivot starts for all at once, one
robot's abort aborts all). The default box, 2.0 kg of the paper's shape, is 1.35x the quad's
single-robot pivot limit of 1.48 kg (physics.md §12); ``pivot.run`` refuses it before take-off.
Robots do not collide with each other in the world: with this box the robots' bodies overlap
(physics.md §13.3 says why no other placement exists). Mode ``air`` (pivoting in the air) is
not available yet.

Metrics: ``success`` (every robot's mission done, the box at ≥ 88°, no grasp lost, no abort),
``final_box_angle_deg``, ``pivot_slip_m``, ``max_force_error_n`` (the worst robot's),
``saturated`` (any robot's motor thrust at a limit), ``max_utilisation`` (per robot, of its
thrust envelope in the plan), and per robot under ``robots`` the metrics of
:mod:`~hydrus_pivot.experiments.pivot` (force errors, slips, thrust range, tilt, phase times).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from .. import _core
from ..commands import Command, Context, Flags, Report, add_number, add_squeeze_safety, fmt_array
from ..errors import InvalidParamsError
from ..grasp import optimize_grasp
from ..planning import plan_pivot
from ..progress import progress_bar
from .common import RunResult
from .pivot import GRASP_LOAD_CASE
from .pivot import _metrics as _robot_metrics

__all__ = ["COMMAND", "DEFAULT_BOX_MASS_KG", "MODES", "run"]

#: The default box mass: the paper's box shape at 1.35x the quad's single-robot pivot limit.
DEFAULT_BOX_MASS_KG = 2.0

#: The modes of :func:`run` (``air`` is not available yet).
MODES = ("ground", "air")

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


def run(
    robot: _core.RobotParams | None = None,
    box: _core.BoxParams | None = None,
    *,
    mode: str = "ground",
    box_mass: float | None = None,
    robots: int = 2,
    spacing: float = 0.12,
    seed: int = 0,
    downwash_gain: float = 1.0,
    noise: bool = True,
    squeeze_safety: float = 3.0,
    mission: dict[str, Any] | None = None,
    max_duration: float = 90.0,
    sim: _core.SimParams | None = None,
    disturbances: list[dict[str, Any]] | None = None,
) -> RunResult:
    """Plans, chooses the grasp and flies the cooperative pivot; returns metrics and one
    trajectory per robot.

    Args:
        robot: Every robot's parameters (default: the HYDRUS quad with end effectors).
        box: The box (default: the paper's shape at :data:`DEFAULT_BOX_MASS_KG`).
        mode: ``"ground"`` (``"air"`` is not available yet).
        box_mass: Overrides the box's mass, kg.
        robots: Number of robots k (≥ 2).
        spacing: Distance between neighbouring grasps along the box axis, m.
        seed: Noise seed (robot r's sensors draw from their own streams of it).
        downwash_gain: Rotor downwash on the box (0 off).
        noise: Sensor noise on/off.
        squeeze_safety: The plan's squeeze safety factor.
        mission: Overrides of ``MissionParams`` (estimation stays off by default).
        max_duration: Simulated time limit, s.
        sim: Simulation parameters (``seed``, ``downwash_gain``, ``noise`` replace theirs).
        disturbances: Per robot or on the box (see ``_core.fly_cooperative``).

    Returns:
        The run: trajectories ``robot_<r>``, metrics, the plan as an artifact.

    Raises:
        InvalidParamsError: For bad inputs (an unknown or unavailable mode, fewer than two
            robots, a grasp off the box).
        InfeasibleError: Before take-off, when no k-contact plan exists or no grasp
            configuration carries a robot's share.
    """
    if mode not in MODES:
        raise InvalidParamsError(f"mode: {mode!r} is not one of {', '.join(MODES)}")
    if mode == "air":
        raise InvalidParamsError("mode: 'air' (pivoting in the air) is not available yet")
    if int(robots) != robots or robots < 2:
        raise InvalidParamsError(f"robots: {robots!r} must be a whole number >= 2")
    robot = robot or _core.RobotParams.hydrus()
    box = box or _core.BoxParams.paper().replace(mass=DEFAULT_BOX_MASS_KG)
    if box_mass is not None:
        box = box.replace(mass=float(box_mass))
    k = int(robots)
    from_end = [box.grasp_from_end + r * float(spacing) for r in range(k)]
    # Each robot's grasp shape: the optimizer's for one robot carrying its share of the box.
    share = box.replace(mass=box.mass / k)
    share_plan = plan_pivot(share, robot=robot, squeeze_safety=squeeze_safety)
    grasp = optimize_grasp(robot, share, share_plan, load_case=GRASP_LOAD_CASE)
    q = grasp.q_best
    sim = (sim or _core.SimParams()).replace(seed=seed, downwash_gain=downwash_gain, noise=noise)
    t0 = time.perf_counter()
    with progress_bar("cooperative mission") as progress:
        out = _core.fly_cooperative(
            robot,
            box,
            q,
            from_end,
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
    per = [
        _robot_metrics(t, robot, box.replace(grasp_from_end=d), wall, seed)
        for t, d in zip(trajs, from_end, strict=True)
    ]
    metrics: dict[str, Any] = {
        "success": all(m["success"] for m in per),
        "mode": mode,
        "robots_count": k,
        "box_mass_kg": box.mass,
        "final_box_angle_deg": per[0]["final_box_angle_deg"],
        "pivot_slip_m": max(m["pivot_slip_m"] for m in per),
        "max_force_error_n": max(m["max_force_error_n"] for m in per),
        "saturated": any(m["saturated"] for m in per),
        "max_utilisation": np.max(plan["utilisation"], axis=0).tolist(),
        "grasp_q": np.asarray(q).tolist(),
        "robots": [{key: m[key] for key in _ROBOT_KEYS} for m in per],
        "sim_duration_s": per[0]["sim_duration_s"],
        "wall_time_s": wall,
        "seed": seed,
    }
    inputs = {
        "mode": mode,
        "robot": robot.to_dict(),
        "box": box.to_dict(),
        "robots": k,
        "spacing": float(spacing),
        "grasp_from_end": from_end,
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
        np.savez(path, **columns)

    def write_plot(path: Any) -> None:
        from ..plots import plot_cooperative

        ok = "success" if metrics["success"] else "failed"
        title = (
            f"{k} robots pivoting the {box.mass} kg box: {ok}, final angle "
            f"{metrics['final_box_angle_deg']:.1f}°, max force error "
            f"{metrics['max_force_error_n']:.2f} N"
        )
        plot_cooperative(list(arrays.values()), path, title)

    def write_rrd(path: Any) -> None:
        from ..recording import record_cooperative

        record_cooperative(path, list(arrays.values()), robot.to_dict(), box.to_dict())

    result.artifacts.update(
        {"plan.npz": write_plan, "cooperative.png": write_plot, "run.rrd": write_rrd}
    )
    return result


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--mode",
        choices=list(MODES),
        default="ground",
        help="pivot on the ground, or in the air (not available yet) (default ground)",
    )
    add_number(
        p,
        "--box-mass",
        "box mass, the paper's box shape",
        unit="kg",
        lo=_core.BoxParams.ranges()["mass"][0],
        hi=_core.BoxParams.ranges()["mass"][1],
        default=DEFAULT_BOX_MASS_KG,
    )
    add_number(
        p,
        "--spacing",
        "distance between neighbouring grasps along the box axis",
        unit="m",
        lo=0.0,
        hi=1.0,
        fn=run,
    )
    add_squeeze_safety(p)
    p.add_argument("--no-noise", action="store_true", help="ideal sensors")


def _run(args: argparse.Namespace, ctx: Context) -> RunResult:
    result = run(
        ctx.robot,
        mode=args.mode,
        box_mass=args.box_mass,
        spacing=args.spacing,
        seed=ctx.seed,
        noise=not args.no_noise,
        squeeze_safety=args.squeeze_safety,
    )
    result.save(ctx.out, overwrite=ctx.overwrite)
    return result


def _summary(result: RunResult, args: argparse.Namespace, ctx: Context) -> Report:
    m, out = result.metrics, ctx.out
    verdict = "SUCCESS" if m["success"] else "FAILED"
    rows = [
        ("grasp (each robot)", f"q = {fmt_array(np.degrees(m['grasp_q']), 2)} deg"),
        ("final box angle", f"{m['final_box_angle_deg']:.2f} deg"),
        ("pivot-edge slip", f"{m['pivot_slip_m'] * 1000:.2f} mm"),
    ]
    for r, rm in enumerate(m["robots"]):
        rows.append(
            (
                f"robot {r}",
                f"{rm['final_phase']}, max force error {rm['max_force_error_n']:.2f} N, "
                f"thrust {rm['min_thrust_n']:.2f} .. {rm['max_thrust_n']:.2f} N, "
                f"saturated {'yes' if rm['saturated'] else 'no'}",
            )
        )
    rows.append(("simulated / wall", f"{m['sim_duration_s']:.1f} s / {m['wall_time_s']:.2f} s"))
    return Report(
        f"{m['robots_count']} robots pivoting a {m['box_mass_kg']} kg box ({m['mode']}): {verdict}",
        rows,
        notes=[
            f"wrote {out}/ metrics.json, run.rrd, cooperative.png, trajectory.npz, plan.npz",
            f"open the recording with: rerun {out}/run.rrd",
        ],
        exit_code=0 if m["success"] else 3,
    )


COMMAND: Command[RunResult] = Command(
    "cooperative",
    "several robots pivot a box too heavy for one (physics.md §13)",
    Flags.ROBOT | Flags.SEED | Flags.OUT,
    _arguments,
    _run,
    _summary,
    description=(
        "Cooperative pivoting on the ground: two quads grasp the far end of a box too heavy "
        "for one (by default 2.0 kg of the paper's shape) and pivot it upright together, each "
        "with its own mission controller on its own sensors, sharing the k-contact force plan "
        "and the phase clock. Robots do not collide with each other in the simulation (with "
        "this box their bodies overlap). Writes metrics.json (success, final box angle, pivot "
        "slip, per robot the force error, thrust range and saturation), run.rrd (both robots "
        "under world/robot_<r>/), cooperative.png (a row per robot), trajectory.npz (keys "
        "robot_<r>/<name>) and plan.npz. Exits 3 when the mission ran but failed."
    ),
)
