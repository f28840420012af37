"""The pivoting mission end to end (paper Sec. VII-C, Fig. 7).

The robot starts on the ground already grasping the far end of the box lying flat, in the
configuration chosen by the grasp optimizer (:func:`~hydrus_pivot.optimize_grasp`, feasible at
every plan step), squeezing with the force plan's squeeze; it takes off (the box starts
turning), hovers, pivots the box upright with admittance control along the force plan, releases
it and retreats. See :mod:`hydrus_core::control::mission` for the state machine.

Metrics: ``success`` (the mission completed, the box ends at ≥ 88°, the grasp held, no abort),
``final_box_angle_deg``, ``max_force_error_n`` / ``rms_force_error_n`` (|f̂ − f_d| while
pivoting), ``max_theta_error_deg`` (estimated versus true box angle while pivoting),
``pivot_slip_m`` (travel of the pivot edge on the ground until the release), ``grasp_slip_m``
(travel of the grasp point on the box), ``grasp_lost``, ``max_thrust_n``, ``min_thrust_n``
(after the ground phase), ``saturated``, ``max_tilt_deg``, ``phase_times_s``,
``sim_duration_s``, ``wall_time_s``, ``real_time_factor``, ``seed`` and the inputs.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from .. import _core
from ..commands import Command, Context, Flags, Report, default_of, fmt_array
from ..geometry import grasp_placement, rotate
from ..grasp import GraspResult, optimize_grasp
from ..planning import PivotPlan, plan_pivot
from ..progress import progress_bar
from .common import GraspSummary, RunResult, in_phases, max_tilt_deg, phase_index

__all__ = ["COMMAND", "run", "sweep"]


def _choose_grasp(
    robot: _core.RobotParams, box: _core.BoxParams, plan: PivotPlan
) -> tuple[GraspResult, GraspSummary]:
    """The grasp optimizer's configuration (Sec. IV), feasible at every step of the plan."""
    result = optimize_grasp(robot, box, plan, load_case="all")
    q = result.q_best
    model = _core.RobotModel(robot)
    return result, {
        "q": q,
        "q_deg": np.degrees(q).tolist(),
        "hover_thrust_n": model.at(q).hover_thrust.tolist(),
        "method": "optimize_grasp (symmetric, 0.5 deg grid, every plan step)",
        "optimizer": result.summary(),
    }


def run(
    robot: _core.RobotParams | None = None,
    box: _core.BoxParams | None = None,
    *,
    mu: float | None = None,
    seed: int = 0,
    downwash_gain: float = 1.0,
    noise: bool = True,
    compensation: bool = True,
    admittance: bool = True,
    squeeze_safety: float = 3.0,
    box_model: _core.BoxParams | None = None,
    disturbances: list[dict[str, Any]] | None = None,
    mission: dict[str, Any] | None = None,
    max_duration: float = 80.0,
    sim: _core.SimParams | None = None,
    flight: _core.FlightParams | None = None,
    spawn: bool = False,
) -> RunResult:
    """Plans, chooses the grasp and flies the mission; returns metrics and the trajectory.

    Args:
        robot: Robot parameters (default: the HYDRUS quad with end effectors).
        box: The box (default: the paper's).
        mu: Box-ground friction (default: the box's).
        seed: Noise seed.
        downwash_gain: Rotor downwash on the box (0 off).
        noise: Sensor noise on/off.
        compensation: Contact-wrench compensation (the paper's ablation when off).
        admittance: Admittance during the pivot (the paper's ablation when off).
        squeeze_safety: Safety factor of the squeeze over |f_R| / (2 μ_ee). The plan's default
            1.5 leaves the grasp slipping under flight transients in simulation; 3 holds it.
        box_model: The box the planner and the controller believe (default: the true box);
            e.g. ``box.replace(length=1.11)`` puts the assumed pivot edge 3 cm off, the
            modelling error the admittance is there for. The grasp shape closes on the true
            box.
        disturbances: Scripted external wrenches, each the keywords of
            :meth:`Sim.add_disturbance` (e.g. ``{"body": "box", "force": [0, 2, 0], "start":
            10, "end": 12}``: a 2 N gust across the box for 2 s).
        mission: Overrides of the mission parameters (``MissionParams`` fields).
        max_duration: Simulated time limit, s.
        sim: Simulation parameters (seed, downwash and noise arguments override).
        flight: Flight parameters (default ``FlightParams.contact()``; ``compensation`` set).
        spawn: Stream the recording to a spawned Rerun viewer when saving.

    Raises:
        InvalidParamsError: For bad inputs.
        InfeasibleError: Before take-off, when no force plan exists or no grasp configuration
            carries it (with the count of candidates per reason).
    """
    robot = robot or _core.RobotParams.hydrus()
    box = box or _core.BoxParams.paper()
    if mu is not None:
        box = box.replace(mu=float(mu))
    plan = plan_pivot(box_model or box, robot=robot, squeeze_safety=squeeze_safety)
    grasp_result, grasp = _choose_grasp(robot, box, plan)
    q = grasp["q"]
    model = _core.RobotModel(robot)
    pose = grasp_placement(model, q, box)
    sim = (sim or _core.SimParams()).replace(seed=seed, downwash_gain=downwash_gain, noise=noise)
    flight = (flight or _core.FlightParams.contact()).replace(compensation=compensation)
    params = {**(mission or {}), "admittance": admittance}
    world = _core.Sim(robot, box, sim, q0=q, robot_pose=pose)
    for d in disturbances or []:
        world.add_disturbance(**d)
    t0 = time.perf_counter()
    with progress_bar("pivot mission") as progress:
        traj = world.run_mission(
            max_duration, plan.core, q, params, flight, box_model=box_model, progress=progress
        )
    wall = time.perf_counter() - t0
    metrics = _metrics(traj, robot, box, wall, seed)
    inputs = {
        "robot": robot.to_dict(),
        "box": box.to_dict(),
        "seed": seed,
        "downwash_gain": downwash_gain,
        "noise": noise,
        "compensation": compensation,
        "admittance": admittance,
        "squeeze_safety": squeeze_safety,
        "box_model": box_model.to_dict() if box_model is not None else None,
        "disturbances": [
            {k: (np.asarray(v).tolist() if not isinstance(v, str) else v) for k, v in d.items()}
            for d in disturbances or []
        ],
        "mission": params,
        "max_duration": max_duration,
        "sim": sim.to_dict(),
        "flight": flight.to_dict(),
    }
    arrays = {k: v for k, v in traj.items() if isinstance(v, np.ndarray)}
    result = RunResult("pivot", metrics, {"mission": arrays}, inputs, grasp=grasp, plan=plan)

    def write_plan(path: Any) -> None:
        plan.to_npz(path)

    def write_grasp(path: Any) -> None:
        flat = {k: v for k, v in grasp.items() if k != "optimizer"}
        data = {**flat, **grasp["optimizer"], "q": list(q)}
        path.write_text(json.dumps(data, indent=2) + "\n")

    def write_grasp_plot(path: Any) -> None:
        from ..plots import plot_grasp

        plot_grasp(grasp_result, path)

    def write_plot(path: Any) -> None:
        from ..plots import plot_pivot

        ok = "success" if metrics["success"] else f"failed ({metrics['abort_reason'] or 'goal'})"
        angle, err = metrics["final_box_angle_deg"], metrics["max_force_error_n"]
        title = f"Pivoting the {box.mass} kg box: {ok}, final angle {angle:.1f}°, "
        plot_pivot(arrays, path, title + f"max force error {err:.2f} N")

    def write_rrd(path: Any) -> None:
        from ..recording import record_pivot

        record_pivot(path, arrays, robot.to_dict(), box.to_dict(), plan.grasp_point, spawn=spawn)

    result.artifacts.update(
        {
            "plan.npz": write_plan,
            "grasp.json": write_grasp,
            "grasp.png": write_grasp_plot,
            "pivot.png": write_plot,
            "run.rrd": write_rrd,
        }
    )
    return result


def _metrics(
    traj: dict[str, Any], robot: _core.RobotParams, box: _core.BoxParams, wall: float, seed: int
) -> dict[str, Any]:
    t = traj["time"]
    phase = traj["ctrl_phase"].astype(int)
    pivoting = in_phases(phase, "pivot")
    flying = ~in_phases(phase, "ground")
    before_release = phase < phase_index("release")
    err = traj["ctrl_force_error"][pivoting]
    th_err = np.degrees(np.abs(traj["ctrl_theta_est"] - traj["box_angle"]))[pivoting]
    # The pivot edge (box coordinates (0, 0)) and the grasp midpoint on the box.
    half = np.array([box.length / 2, 0.0, box.height / 2])
    edge = traj["box_position"] + rotate(
        traj["box_quaternion"], np.broadcast_to(-half, (len(t), 3))
    )
    slip = np.linalg.norm((edge - edge[0])[before_release][:, :2], axis=1)
    ee = robot.to_dict()["end_effector"]
    ll = robot.link_length
    n = robot.n_links
    head = traj["link_position"][:, 0] + rotate(
        traj["link_quaternion"][:, 0],
        np.broadcast_to([-ee["arm_length"], 0.0, ee["height"]], (len(t), 3)),
    )
    tail = traj["link_position"][:, n - 1] + rotate(
        traj["link_quaternion"][:, n - 1],
        np.broadcast_to([ll + ee["arm_length"], 0.0, ee["height"]], (len(t), 3)),
    )
    mid = (head + tail) / 2
    qb = traj["box_quaternion"]
    inv = qb * np.array([-1.0, -1.0, -1.0, 1.0])
    in_box = rotate(inv, mid - traj["box_position"])
    grasp_slip = float(np.linalg.norm((in_box - in_box[0])[before_release], axis=1).max())
    thrust = traj["thrust"][flying]
    target = np.c_[traj["ctrl_target_x"], traj["ctrl_target_y"], traj["ctrl_target_z"]]
    deviation = np.linalg.norm(traj["robot_position"] - target, axis=1)

    def drift(*phases: str) -> float:
        sel = in_phases(phase, *phases)
        return float(deviation[sel].max()) if sel.any() else float("nan")

    abort = traj["abort_reason"]
    final = float(np.degrees(traj["box_angle"][-1]))
    grasp_lost = abort == "grasp lost" or grasp_slip > 0.02
    success = bool(
        traj["final_phase"] == "done" and final >= 88.0 and not grasp_lost and abort is None
    )
    return {
        "success": success,
        "final_phase": traj["final_phase"],
        "abort_reason": abort,
        "final_box_angle_deg": final,
        "max_force_error_n": float(np.nanmax(err)) if err.size else float("nan"),
        "rms_force_error_n": float(np.sqrt(np.nanmean(err**2))) if err.size else float("nan"),
        "max_theta_error_deg": float(th_err.max()) if th_err.size else float("nan"),
        "pivot_slip_m": float(slip.max()),
        "grasp_slip_m": grasp_slip,
        "grasp_lost": bool(grasp_lost),
        "max_thrust_n": float(thrust.max()),
        "min_thrust_n": float(thrust.min()),
        "saturated": bool(
            (thrust >= robot.thrust_max - 1e-9).any() or (thrust <= robot.thrust_min + 1e-9).any()
        ),
        "max_tilt_deg": max_tilt_deg(traj),
        "takeoff_drift_m": drift("takeoff", "hover"),
        "release_drift_m": drift("release"),
        "phase_times_s": {k: float(v) for k, v in traj["phase_times"].items()},
        "sim_duration_s": float(t[-1]),
        "wall_time_s": wall,
        "real_time_factor": float(t[-1]) / wall,
        "seed": seed,
    }


def sweep(seeds: range | list[int] = range(10), **kwargs: Any) -> list[dict[str, Any]]:
    """Runs the mission once per seed (other arguments as :func:`run`); one metrics row each."""
    rows = []
    for seed in seeds:
        m = run(seed=seed, **kwargs).metrics
        rows.append({"seed": seed, **{k: v for k, v in m.items() if not isinstance(v, dict)}})
    return rows


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--downwash-gain",
        type=float,
        default=default_of(run, "downwash_gain"),
        help="rotor downwash on the box (default %(default)s)",
    )
    p.add_argument("--no-noise", action="store_true", help="ideal sensors")
    p.add_argument(
        "--no-compensation", action="store_true", help="ablation: no wrench compensation"
    )
    p.add_argument("--no-admittance", action="store_true", help="ablation: position control only")
    p.add_argument("--spawn", action="store_true", help="stream the recording to a Rerun viewer")


def _run(args: argparse.Namespace, ctx: Context) -> RunResult:
    result = run(
        ctx.robot,
        ctx.box,
        seed=ctx.seed,
        downwash_gain=args.downwash_gain,
        noise=not args.no_noise,
        compensation=not args.no_compensation,
        admittance=not args.no_admittance,
        spawn=args.spawn,
    )
    result.save(ctx.out)
    return result


def _summary(result: RunResult, args: argparse.Namespace, ctx: Context) -> Report:
    m, box, out = result.metrics, ctx.box, ctx.out
    phases = ", ".join(f"{k} {v:.1f}" for k, v in m["phase_times_s"].items())
    verdict = "SUCCESS" if m["success"] else f"FAILED ({m['abort_reason'] or 'goal not reached'})"
    size = f"{box.length} x {box.width} x {box.height} m"
    assert result.grasp is not None  # run() always sets it
    grasp_q = result.grasp["q_deg"]
    return Report(
        f"Aerial pivoting of a {size}, {box.mass} kg box: {verdict}",
        [
            ("grasp (optimizer)", f"q = {fmt_array(grasp_q, 2)} deg"),
            ("final box angle", f"{m['final_box_angle_deg']:.2f} deg"),
            (
                "force error",
                f"max {m['max_force_error_n']:.2f} N, rms {m['rms_force_error_n']:.2f} N",
            ),
            ("box angle estimate", f"max error {m['max_theta_error_deg']:.2f} deg"),
            ("pivot-edge slip", f"{m['pivot_slip_m'] * 1000:.2f} mm"),
            (
                "grasp slip",
                f"{m['grasp_slip_m'] * 1000:.2f} mm (lost: {'yes' if m['grasp_lost'] else 'no'})",
            ),
            ("rotor thrust", f"{m['min_thrust_n']:.2f} .. {m['max_thrust_n']:.2f} N"),
            ("max tilt", f"{m['max_tilt_deg']:.2f} deg"),
            ("phases (s)", phases),
            (
                "simulated / wall",
                f"{m['sim_duration_s']:.1f} s / {m['wall_time_s']:.2f} s "
                f"({m['real_time_factor']:.0f}x real time)",
            ),
        ],
        notes=[
            f"wrote {out}/ metrics.json, run.rrd, pivot.png, trajectory.npz, plan.npz, "
            "grasp.json, grasp.png",
            f"open the recording with: rerun {out}/run.rrd",
        ],
        exit_code=0 if m["success"] else 3,
    )


COMMAND: Command[RunResult] = Command(
    "pivot",
    "the pivoting mission end to end (Sec. VII-C, Fig. 7)",
    Flags.ROBOT | Flags.BOX | Flags.SEED | Flags.OUT,
    _arguments,
    _run,
    _summary,
)
