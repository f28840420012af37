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
(travel of the grasp point on the box), ``grasp_lost``, ``max_thrust_n``, ``min_thrust_n`` (the
applied rotor thrust, ground effect included, after the ground phase), ``saturated`` (a rotor's
motor thrust, before the ground-effect gain, at ``thrust_min`` or ``thrust_max``),
``max_tilt_deg``, ``takeoff_drift_m`` / ``release_drift_m`` (largest distance from the position
target during take-off and hover / the release), ``phase_times_s``, ``sim_duration_s``,
``wall_time_s``, ``real_time_factor``, ``seed`` and the inputs.

The pivot the controller ends with and what it estimated (docs/physics.md §8.7):
``estimated_pivot_m`` (x, z: the pivot edge of the last force plan, world, m; the believed one
without estimation), ``pivot_estimate_error_m`` (its distance from the true edge in x–z),
``estimated_box_moment_nm`` (the estimated gravity moment m·g·x_g at θ = 0, N·m; null without
estimation), ``box_moment_error_nm`` (estimated minus true, N·m) and ``replans`` (force plans
re-solved on the estimate).

A metric of a phase the mission never reached has no value: NaN in :attr:`RunResult.metrics`,
``null`` in ``metrics.json``. ``max_force_error_n``, ``rms_force_error_n`` and
``max_theta_error_deg`` are null when the mission ended (aborted) before the pivot,
``takeoff_drift_m`` before the take-off and ``release_drift_m`` before the release;
``pivot_slip_m`` and ``grasp_slip_m`` when it aborted at its first sample, ``max_thrust_n`` and
``min_thrust_n`` when it never left the ground.

How it ended for the box and the robot (docs/physics.md §15, :func:`~hydrus_pivot.faults.
safety_metrics`): ``faults`` (one row per injected fault), ``detections``, ``response``,
``outcome``, ``box_drop_height_m`` (null when the grip never opened) and
``robot_impact_speed_m_s`` (null when the robot never touched the ground once airborne). With
``healthy_twin`` (the ``faults`` preset sets it), how much the faults changed the flight against
the same run without them (:func:`~hydrus_pivot.faults.flight_change`): ``flight_change_m``,
``healthy_outcome``, ``flight_changed`` and ``faults_undetected`` (null without the twin).
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core, recording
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
from ..errors import InvalidParamsError
from ..faults import fault_metrics, flight_change, parse_fault, safety_metrics
from ..grasp import grasp_json
from ..jsonio import write_json
from ..metrics import pivot_metrics
from ..result import GraspSummary, RunResult
from ..task import GRASP_LOAD_CASE, SQUEEZE_SAFETY, Task, prepare_task
from .common import fly_mission, run_report, saved

__all__ = ["COMMAND", "GRASP_LOAD_CASE", "run", "stream_to_viewer", "sweep"]


def _grasp_summary(robot: _core.RobotParams, task: Task) -> GraspSummary:
    """The grasp configuration the mission flies, as ``RunResult.grasp`` and the CLI show it."""
    q = task.grasp.q_best
    model = _core.RobotModel(robot)
    return {
        "q": q,
        "q_deg": np.degrees(q).tolist(),
        "bare_hover_thrust_n": model.at(q).hover_thrust.tolist(),
        "method": f"optimize_grasp (symmetric, 0.5 deg {task.grasp.inputs['method']}, "
        "every plan step)",
        "optimizer": task.grasp.summary(),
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
    squeeze_safety: float = SQUEEZE_SAFETY,
    box_model: _core.BoxParams | None = None,
    believed_pivot_offset: float = 0.0,
    disturbances: list[dict[str, Any]] | None = None,
    faults: list[dict[str, Any]] | None = None,
    mission: dict[str, Any] | None = None,
    max_duration: float = 80.0,
    sim: _core.SimParams | None = None,
    flight: _core.FlightParams | None = None,
    spawn: bool = False,
    healthy_twin: bool = False,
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
        believed_pivot_offset: Where the controller believes the pivot edge is relative to
            the true one, along the box axis, m (0.03: the box lies 3 cm from where the robot
            believes it, with the believed box's dimensions).
        disturbances: Scripted external wrenches, each the keywords of
            :meth:`Sim.add_disturbance` (e.g. ``{"body": "box", "force": [0, 2, 0], "start":
            10, "end": 12}``: a 2 N gust across the box for 2 s).
        faults: Faults to inject, each a dict of ``kind``, ``start`` (s), an optional
            ``duration`` (s) and the kind's settings (``Sim.add_faults``; e.g. ``{"kind":
            "rotor", "rotor": 1, "efficiency": 0.7, "start": 12.0}``). The metrics list each
            with its ``detected_at_s`` (None for a kind without a detector yet, docs/physics.md
            §15), and every detection of the controller (``detections``: kind, ``time_s``).
        mission: Overrides of the mission parameters (``MissionParams`` fields).
        max_duration: Simulated time limit, s.
        sim: Simulation parameters (seed, downwash and noise arguments override).
        flight: Flight parameters (default ``FlightParams.contact()``; ``compensation`` set).
        spawn: Once :meth:`RunResult.save` has written the run (``run.rrd`` included), also
            stream the recording to a spawned Rerun viewer; when no viewer can be reached this
            is a ``RuntimeWarning``, the run folder is written all the same.
        healthy_twin: With faults, fly the same run (seed, disturbances, everything) once more
            without them and report how much they changed the flight
            (:func:`~hydrus_pivot.faults.flight_change`: ``flight_change_m``,
            ``healthy_outcome``, ``flight_changed``, and ``faults_undetected``, the faults
            never detected in a flight they changed); None without it. Doubles the run's cost.

    Raises:
        InvalidParamsError: For bad inputs.
        InfeasibleError: Before take-off, when no force plan exists or no grasp configuration
            carries it (with the count of candidates per reason).
    """
    robot = robot or _core.RobotParams.hydrus()
    box = box or _core.BoxParams.paper()
    if mu is not None:
        box = box.replace(mu=float(mu))
    task = prepare_task(robot, box, box_model, squeeze_safety)
    plan, grasp_result, pose = task.plan, task.grasp, task.pose
    grasp = _grasp_summary(robot, task)
    q = grasp["q"]
    sim = (sim or _core.SimParams()).replace(seed=seed, downwash_gain=downwash_gain, noise=noise)
    flight = (flight or _core.FlightParams.contact()).replace(compensation=compensation)
    params = {**(mission or {}), "admittance": admittance}

    def fly(with_faults: list[dict[str, Any]], label: str) -> tuple[dict[str, Any], float]:
        world = _core.Sim(robot, box, sim, q0=q, robot_pose=pose)
        for d in disturbances or []:
            world.add_disturbance(**d)
        world.add_faults(with_faults)
        return fly_mission(
            world,
            label,
            max_duration,
            plan.core,
            q,
            params,
            flight,
            box_model=box_model,
            believed_pivot_offset=float(believed_pivot_offset),
            squeeze_safety=float(squeeze_safety),
        )

    traj, wall = fly(list(faults or []), "pivot mission")
    t_end = float(traj["time"][-1])
    fault_rows = [
        fault_metrics(f, traj["detections"], traj["weak_rotor"], traj["degraded"])
        for f in faults or []
    ]
    metrics = pivot_metrics(traj, robot, box)
    metrics |= safety_metrics(traj, box, metrics["success"], fault_rows)
    change: dict[str, Any] = dict.fromkeys(
        ("flight_change_m", "healthy_outcome", "flight_changed", "faults_undetected")
    )
    if healthy_twin and faults:
        twin, _ = fly([], "healthy twin")
        twin_safety = safety_metrics(twin, box, pivot_metrics(twin, robot, box)["success"], [])
        change = flight_change(traj, twin, (metrics["outcome"], twin_safety["outcome"]))
        missed = [f for f in fault_rows if f["detected_at_s"] is None]
        change["faults_undetected"] = len(missed) if change["flight_changed"] else 0
    metrics = (
        metrics
        | change
        | {
            "faults": fault_rows,
            "detections": [{"kind": k, "time_s": float(t)} for k, t in traj["detections"]],
            "wall_time_s": wall,
            "real_time_factor": t_end / wall,
            "seed": seed,
        }
    )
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
        "believed_pivot_offset": float(believed_pivot_offset),
        "disturbances": [
            {k: (np.asarray(v).tolist() if not isinstance(v, str) else v) for k, v in d.items()}
            for d in disturbances or []
        ],
        "faults": [dict(f) for f in faults or []],
        "mission": params,
        "max_duration": max_duration,
        "sim": sim.to_dict(),
        "flight": flight.to_dict(),
        "healthy_twin": healthy_twin,
    }
    arrays = {k: v for k, v in traj.items() if isinstance(v, np.ndarray)}
    result = RunResult("pivot", metrics, {"mission": arrays}, inputs, grasp=grasp, plan=plan)

    def write_plan(path: Any) -> None:
        plan.to_npz(path)

    def write_grasp(path: Any) -> None:
        write_json(path, {"method": grasp["method"], **grasp_json(grasp_result, robot)})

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

        recording.record_pivot(path, arrays, robot.to_dict(), box.to_dict(), plan.grasp_point)

    result.artifacts.update(
        {
            "plan.npz": write_plan,
            "grasp.json": write_grasp,
            "grasp.png": write_grasp_plot,
            "pivot.png": write_plot,
            "run.rrd": write_rrd,
        }
    )
    if spawn:

        def stream(out: Path) -> None:
            problem = stream_to_viewer(result)
            if problem is not None:
                warnings.warn(
                    f"not streamed to a viewer ({problem}); open {out / 'run.rrd'} instead",
                    RuntimeWarning,
                    stacklevel=3,
                )

        result.after_save.append(stream)
    return result


def stream_to_viewer(result: RunResult) -> str | None:
    """Streams a pivot run's recording to a spawned Rerun viewer.

    Returns:
        None when streamed, else why not, in one line (no display, no viewer executable, the
        viewer not reachable). Nothing is raised: the run is saved before this is tried.
    """
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        return "no display: neither DISPLAY nor WAYLAND_DISPLAY is set"

    assert result.plan is not None  # a pivot run always has its plan
    try:
        recording.record_pivot(
            None,
            result.trajectories["mission"],
            result.inputs["robot"],
            result.inputs["box"],
            result.plan.grasp_point,
            spawn=True,
        )
    except Exception as e:  # the viewer is optional: any failure to reach it is a warning
        lines = str(e).strip().splitlines()
        return lines[0] if lines else type(e).__name__
    return None


def sweep(seeds: range | list[int] = range(10), **kwargs: Any) -> list[dict[str, Any]]:
    """Runs the mission once per seed (other arguments as :func:`run`); one metrics row each.

    Deprecated: a serial loop on one core that stops at the first failing run. Use a campaign
    (:mod:`hydrus_pivot.campaign`, ``hydrus-pivot sweep``): every core or a Ray cluster, a
    progress bar, failing runs as rows, results in Parquet.
    """
    warnings.warn(
        "pivot.sweep is deprecated: use hydrus_pivot.campaign (hydrus-pivot sweep)",
        DeprecationWarning,
        stacklevel=2,
    )
    rows = []
    for seed in seeds:
        m = run(seed=seed, **kwargs).metrics
        rows.append({"seed": seed, **{k: v for k, v in m.items() if not isinstance(v, dict)}})
    return rows


def _arguments(p: argparse.ArgumentParser) -> None:
    add_mcap(p)
    add_number(
        p,
        "--downwash-gain",
        "scale of the rotor downwash force on the box (0 off, 1 the model's), dimensionless",
        within=(_core.SimParams, "downwash_gain"),
        fn=run,
    )
    add_squeeze_safety(p)
    p.add_argument("--no-noise", action="store_true", help="ideal sensors")
    p.add_argument(
        "--no-compensation", action="store_true", help="ablation: no wrench compensation"
    )
    p.add_argument("--no-admittance", action="store_true", help="ablation: position control only")
    robust = p.add_argument_group(
        "robustness",
        "the box the robot believes differs from the true one (--box-*): the planner and the "
        "controller use the believed box, the grasp closes on the true one",
    )
    add_number(
        robust,
        "--believed-length-error",
        "believed minus true box length (the believed pivot edge moves by as much)",
        unit="m",
        lo=-0.5,
        hi=0.5,
        default=0.0,
    )
    add_number(
        robust,
        "--believed-mass-error",
        "believed mass as a fraction above the true one (0.2: believed 20 %% heavier)",
        unit="dimensionless",
        lo=-0.9,
        hi=10.0,
        default=0.0,
    )
    add_number(
        robust,
        "--believed-mu",
        "box-ground friction coefficient the planner believes",
        unit="dimensionless",
        within=(_core.BoxParams, "mu"),
        default=None,
        default_text="the true box's",
    )
    add_number(
        robust,
        "--believed-pivot-offset",
        "where the robot believes the pivot edge is, minus where it is, along the box axis",
        unit="m",
        fn=run,
        lo=-0.5,
        hi=0.5,
    )
    robust.add_argument(
        "--admittance-frame",
        choices=["world_xz", "pivot_polar"],
        default=None,
        help="the admittance's axes: world x and z (the paper's) or the pivot's radial and "
        "tangential directions (default: MissionParams.admittance_frame, "
        f"{_core.MissionParams().to_dict()['admittance_frame']})",
    )
    robust.add_argument(
        "--estimation",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="estimate the pivot and the box's moment online and re-plan on them (default: "
        f"MissionParams.estimation, {_core.MissionParams().to_dict()['estimation']})",
    )
    p.add_argument(
        "--fault",
        action="append",
        type=_fault_arg,
        default=None,
        metavar="KIND:KEY=VAL,...",
        help="inject a fault (repeatable), e.g. rotor:rotor=1,efficiency=0.7,start=12 or "
        "ft_bias:sensor=0,force=0.5/0/0,start=8,duration=3 (kinds and settings: "
        "docs/physics.md §15)",
    )
    p.add_argument(
        "--spawn",
        action="store_true",
        help="after writing the run folder, also stream the recording to a spawned Rerun "
        "viewer (no viewer: a one-line warning, the exit code unchanged)",
    )


def _fault_arg(text: str) -> dict[str, Any]:
    try:
        return parse_fault(text)
    except InvalidParamsError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _believed_box(args: argparse.Namespace, box: _core.BoxParams) -> _core.BoxParams | None:
    """The box the robot believes from the ``--believed-*`` flags (None: the true box)."""
    changes: dict[str, float] = {}
    if args.believed_length_error:
        changes["length"] = box.length + args.believed_length_error
    if args.believed_mass_error:
        changes["mass"] = box.mass * (1.0 + args.believed_mass_error)
    if args.believed_mu is not None:
        changes["mu"] = args.believed_mu
    return box.replace(**changes) if changes else None


def _run(args: argparse.Namespace, ctx: Context) -> RunResult:
    """the pivoting mission end to end (Sec. VII-C, Fig. 7)

    The pivoting mission end to end (Sec. VII-C, Fig. 7): plans the grasp force, chooses the
    grasp configuration (as `hydrus-pivot optimize` does with the same flags), then flies it
    in the simulator: on the ground grasping the box lying flat, take-off, hover, the pivot
    with admittance control, release, retreat. Writes metrics.json (success, final box
    angle, force error, slips, thrust range, tilt, phase times; null where a phase was never
    reached), run.rrd (the Rerun recording), pivot.png, trajectory.npz, plan.npz, grasp.json
    and grasp.png. Exits 3 when the mission ran but failed.
    """
    mission: dict[str, Any] = {}
    if args.admittance_frame is not None:
        mission["admittance_frame"] = args.admittance_frame
    if args.estimation is not None:
        mission["estimation"] = args.estimation
    result = run(
        ctx.robot,
        ctx.box,
        box_model=_believed_box(args, ctx.box),
        believed_pivot_offset=args.believed_pivot_offset,
        mission=mission,
        seed=ctx.seed,
        downwash_gain=args.downwash_gain,
        noise=not args.no_noise,
        compensation=not args.no_compensation,
        admittance=not args.no_admittance,
        squeeze_safety=args.squeeze_safety,
        faults=args.fault or [],
    )
    saved(result, ctx)
    if args.spawn:
        problem = stream_to_viewer(result)
        if problem is not None:
            print(
                f"hydrus-pivot: warning: not streamed to a viewer ({problem}); "
                f"open {ctx.out / 'run.rrd'} instead",
                file=sys.stderr,
            )
    return result


def _fault_rows(m: dict[str, Any]) -> list[tuple[str, str]]:
    """The summary's rows on the injected faults and how the run ended (none for a healthy
    success)."""
    if not m["faults"] and m["outcome"] == "success":
        return []
    rows = []
    for f in m["faults"]:
        delay = f["detection_delay_s"]
        seen = "not detected" if delay is None else f"detected after {delay:.2f} s"
        rows.append((f"fault {f['kind']}", f"from {f['start']:.1f} s, {seen}, {f['response']}"))
    drop, speed = m["box_drop_height_m"], m["robot_impact_speed_m_s"]
    let_go = "never let go" if drop is None else f"let go {drop * 1000:.1f} mm up"
    touched = "" if speed is None else f", robot on the ground at {speed:.2f} m/s"
    rows.append(("outcome", f"{m['outcome']} ({m['response']}): box {let_go}{touched}"))
    return rows


def _summary(result: RunResult, args: argparse.Namespace, ctx: Context) -> Report:
    m, box, out = result.metrics, ctx.box, ctx.out
    phases = ", ".join(f"{k} {v:.1f}" for k, v in m["phase_times_s"].items())
    verdict = "SUCCESS" if m["success"] else f"FAILED ({m['abort_reason'] or 'goal not reached'})"
    size = f"{box.length} x {box.width} x {box.height} m"
    assert result.grasp is not None  # run() always sets it
    grasp_q = result.grasp["q_deg"]
    return run_report(
        f"Aerial pivoting of a {size}, {box.mass} kg box: {verdict}",
        [
            *_fault_rows(m),
            ("grasp (optimizer)", f"q = {fmt_array(grasp_q, 2)} deg"),
            ("final box angle", f"{m['final_box_angle_deg']:.2f} deg"),
            (
                "force error",
                f"max {m['max_force_error_n']:.2f} N, rms {m['rms_force_error_n']:.2f} N",
            ),
            ("box angle estimate", f"max error {m['max_theta_error_deg']:.2f} deg"),
            (
                "pivot edge",
                f"{fmt_array(m['estimated_pivot_m'], 4)} m, "
                f"{m['pivot_estimate_error_m'] * 1000:.1f} mm from the true edge, "
                f"{m['replans']} re-plans",
            ),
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
        out,
        success=m["success"],
    )


COMMAND: Command[RunResult] = Command(
    "pivot", Flags.ROBOT | Flags.BOX | Flags.SEED | Flags.OUT, _arguments, _run, _summary
)
