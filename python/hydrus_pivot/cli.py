"""The ``hydrus-pivot`` command line.

Every subcommand prints a short human-readable result (or JSON with ``--json``), exits 0 on
success, 1 with one ``hydrus-pivot: error: ...`` line on a HydrusError, and 2 on bad flags.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import _core
from .errors import HydrusError

Handler = Callable[[argparse.Namespace], int]


def _robot_from_args(args: argparse.Namespace) -> _core.RobotParams:
    """Robot parameters from ``--robot PATH`` or the preset flags."""
    if getattr(args, "robot", None):
        robot = _core.RobotParams.from_toml(args.robot)
        if getattr(args, "no_end_effectors", False):
            robot = robot.replace(end_effector=None)
        return robot
    return _core.RobotParams.hydrus(
        n_links=getattr(args, "n_links", 4),
        end_effectors=not getattr(args, "no_end_effectors", False),
    )


def _fmt(values: Any, digits: int = 4) -> str:
    return np.array2string(np.asarray(values, dtype=float), precision=digits, suppress_small=True)


def _cmd_model(args: argparse.Namespace) -> int:
    robot = _robot_from_args(args)
    model = _core.RobotModel(robot)
    q = args.q if args.q is not None else robot.default_shape()
    c = model.at(q)
    summary = {
        "q_rad": c.q.tolist(),
        "total_mass_kg": c.total_mass,
        "cog_root_m": c.cog.tolist(),
        "inertia_cog_kgm2": c.inertia.tolist(),
        "rotor_positions_cog_m": c.rotor_positions.tolist(),
        "hover_thrust_n": c.hover_thrust.tolist(),
        "thrust_variance_n2": c.thrust_variance,
        "authority_nm": c.authority.tolist(),
        "fc_t_min_nm": c.fc_t_min,
        "fc_rp_min_nm": c.fc_rp_min,
        "joint_torque_nm": c.joint_torque.tolist(),
        "feasible": c.is_feasible,
        "infeasible_reason": c.infeasible_reason,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    ee = "with end effectors" if robot.has_end_effectors else "no end effectors"
    print(f"HYDRUS {robot.n_links}-link model ({ee}) at q = {_fmt(c.q)} rad")
    print(f"  total mass       {c.total_mass:.5f} kg")
    print(f"  CoG (root frame) {_fmt(c.cog, 5)} m")
    print(f"  inertia (C)      {_fmt(c.inertia.diagonal(), 5)} kg m^2 (diagonal)")
    print(f"  hover thrust     {_fmt(c.hover_thrust)} N (sum {c.hover_thrust.sum():.4f} N)")
    print(f"  thrust variance  {c.thrust_variance:.5f} N^2")
    print(f"  authority        {_fmt(c.authority)} N m (roll, pitch, yaw)")
    print(f"  fc_t_min         {c.fc_t_min:.4f} N m")
    print(f"  fc_rp_min        {c.fc_rp_min:.4f} N m")
    print(f"  joint torque     {_fmt(c.joint_torque)} N m")
    print(f"  feasible         {'yes' if c.is_feasible else 'no: ' + str(c.infeasible_reason)}")
    return 0


def _box_from_args(args: argparse.Namespace) -> _core.BoxParams:
    """Box parameters from ``--box PATH`` and the override flags."""
    box = _core.BoxParams.from_toml(args.box) if getattr(args, "box", None) else _core.BoxParams()
    changes = {}
    for flag, key in (("box_mass", "mass"), ("mu", "mu")):
        value = getattr(args, flag, None)
        if value is not None:
            changes[key] = value
    return box.replace(**changes) if changes else box


def _write_json(path: Path, data: Any) -> None:
    path.write_text(json.dumps(data, indent=2, allow_nan=True) + "\n")


def _cmd_plan(args: argparse.Namespace) -> int:
    from .planning import plan_pivot
    from .plots import plot_plan
    from .rundir import default_run_dir, run_dir

    box = _box_from_args(args)
    plan = plan_pivot(box, step_deg=args.step_deg, warm_start=args.warm_start)
    out = Path(args.out) if args.out else default_run_dir("plan")
    with run_dir(out) as tmp:
        plan.to_npz(tmp / "plan.npz")
        summary = plan.summary()
        _write_json(tmp / "plan.json", {"inputs": plan.inputs, "summary": summary})
        plot_plan(plan, tmp / "plan.png")
    s = summary
    print(f"Pivot force plan: {len(plan)} steps of {args.step_deg} deg, μ = {box.mu}")
    peak, at = s["peak_grasp_force_n"], s["peak_grasp_force_angle_deg"]
    print(f"  peak |f_R|        {peak:.3f} N at {at:.0f} deg")
    print(
        f"  peak lift f_R,z   {s['peak_lift_force_n']:.3f} N = "
        f"{s['peak_lift_over_box_weight']:.3f} x box weight ({s['box_weight_n']:.3f} N)"
    )
    print(f"  min ε             {s['min_friction_residual_n']:.3f} N")
    print(f"  min cone margin   {s['min_cone_margin_n']:.3f} N")
    print(f"  CoM over pivot at {s['com_over_pivot_angle_deg']:.0f} deg")
    print(f"  peak squeeze      {s['peak_squeeze_force_n']:.3f} N per end effector")
    print(f"wrote {out}/plan.npz, plan.json, plan.png")
    return 0


def _print_table(title: str, rows: list[tuple[str, str]]) -> None:
    print(title)
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"  {k.ljust(width)}  {v}")


def _cmd_hover(args: argparse.Namespace) -> int:
    from .experiments import hover
    from .rundir import default_run_dir

    robot = _robot_from_args(args)
    result = hover.run(
        robot,
        q=args.q,
        height=args.height,
        duration=args.duration,
        transform_to=args.transform,
        seed=args.seed,
    )
    out = Path(args.out) if args.out else default_run_dir("hover")
    result.save(out)
    m = result.metrics
    _print_table(
        f"Hover for {args.duration} s"
        + (f", transforming to {args.transform}" if args.transform else ""),
        [
            ("position RMS error", f"{m['rms_error_m'] * 100:.2f} cm"),
            ("max position error", f"{m['max_error_m'] * 100:.2f} cm"),
            ("max tilt", f"{m['max_tilt_deg']:.2f} deg"),
            ("saturated samples", str(m["saturated_samples"])),
            ("real-time factor", f"{m['real_time_factor']:.0f}x"),
        ],
    )
    print(f"wrote {out}/metrics.json, trajectory.npz, hover.png")
    return 0


def _cmd_compensation(args: argparse.Namespace) -> int:
    from .experiments import compensation
    from .rundir import default_run_dir

    result = compensation.run(
        _robot_from_args(args), seed=args.seed, payload_mass=args.payload_mass
    )
    out = Path(args.out) if args.out else default_run_dir("compensation")
    result.save(out)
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
    _print_table("Contact-wrench compensation (paper Sec. VII-A)", rows)
    print(f"wrote {out}/metrics.json, trajectory.npz, compensation.png")
    return 0


def _cmd_admittance(args: argparse.Namespace) -> int:
    from .experiments import admittance
    from .rundir import default_run_dir

    result = admittance.run(_robot_from_args(args), seed=args.seed, force=args.force)
    out = Path(args.out) if args.out else default_run_dir("admittance")
    result.save(out)
    m = result.metrics["modes"]
    rows = []
    for mode in ("admittance", "position"):
        mm = m[mode]
        v, fd, err = (
            mm["steady_velocity_mps"],
            mm["expected_velocity_mps"],
            mm["velocity_error_ratio"],
        )
        moved, back, end = mm["displacement_m"], mm["return_m"], mm["final_offset_m"]
        rows.append(
            (
                mode,
                f"velocity {v:.3f} m/s (f/D {fd:.3f}, error {err * 100:.1f} %), "
                f"moved {moved * 100:.1f} cm, returned {back * 100:.1f} cm, "
                f"ends {end * 100:.1f} cm from start",
            )
        )
    rows.append(("goal met", "yes" if result.metrics["goal_met"] else "no"))
    _print_table("Admittance in a cooperative task, K_x = 0 (paper Sec. VII-B)", rows)
    print(f"wrote {out}/metrics.json, trajectory.npz, admittance.png")
    return 0


def _cmd_pivot(args: argparse.Namespace) -> int:
    from .experiments import pivot
    from .rundir import default_run_dir

    robot = _robot_from_args(args)
    box = _box_from_args(args)
    result = pivot.run(
        robot,
        box,
        seed=args.seed,
        downwash_gain=args.downwash_gain,
        noise=not args.no_noise,
        compensation=not args.no_compensation,
        admittance=not args.no_admittance,
        spawn=args.spawn,
    )
    out = Path(args.out) if args.out else default_run_dir("pivot")
    result.save(out)
    m = result.metrics
    phases = ", ".join(f"{k} {v:.1f}" for k, v in m["phase_times_s"].items())
    verdict = "SUCCESS" if m["success"] else f"FAILED ({m['abort_reason'] or 'goal not reached'})"
    size = f"{box.length} x {box.width} x {box.height} m"
    _print_table(
        f"Aerial pivoting of a {size}, {box.mass} kg box: {verdict}",
        [
            ("grasp (optimizer)", f"q = {_fmt(result.extras['grasp']['q_deg'], 2)} deg"),  # type: ignore[attr-defined]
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
    )
    print(
        f"wrote {out}/ metrics.json, run.rrd, pivot.png, trajectory.npz, plan.npz, "
        "grasp.json, grasp.png"
    )
    print(f"open the recording with: rerun {out}/run.rrd")
    return 0 if m["success"] else 3


def _cmd_optimize(args: argparse.Namespace) -> int:
    from .grasp import optimize_grasp
    from .planning import plan_pivot
    from .plots import plot_grasp
    from .rundir import default_run_dir, run_dir

    robot = _robot_from_args(args)
    box = _box_from_args(args)
    plan = plan_pivot(box)
    result = optimize_grasp(
        robot,
        box,
        plan,
        symmetric=not args.asymmetric,
        resolution_deg=args.resolution_deg,
        thrust_margin=args.thrust_margin,
        load_case="all" if args.every_step else "worst",
    )
    out = Path(args.out) if args.out else default_run_dir("optimize")
    summary = result.summary()
    with run_dir(out) as tmp:
        _write_json(tmp / "grasp.json", {"inputs": result.inputs, **summary})
        plot_grasp(result, tmp / "grasp.png")
    b = summary["best"]
    family = "asymmetric" if args.asymmetric else "symmetric (S = 0)"
    print(
        f"Grasp configuration: {family}, {args.resolution_deg} deg grid, "
        f"{len(result)} candidates ({summary['counts']['feasible']} feasible)"
    )
    print(f"  best q           {_fmt(b['q_deg'], 2)} deg")
    print(f"  hover thrust     {_fmt(b['hover_thrust_n'], 3)} N")
    print(f"  joint torque     {_fmt(b['joint_torque_nm'], 3)} N m")
    print(f"  authority        {_fmt(b['authority_nm'], 3)} N m (roll, pitch, yaw)")
    t = b["terms"]
    print(
        f"  score J          {b['score']:.4f} = var {t['term_var']:.4f} - mt {t['term_mt']:.4f}"
        f" + sum {t['term_sum']:.4f} + tau {t['term_tau']:.4f} (unweighted terms)"
    )
    others = ", ".join(f"{v} {k}" for k, v in summary["counts"].items() if k != "feasible")
    print(f"  infeasible       {others or 'none'}")
    print(f"wrote {out}/grasp.json, grasp.png")
    return 0


def _add_robot_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", metavar="PATH", help="robot parameters (TOML); default: HYDRUS quad")
    p.add_argument("--n-links", type=int, default=4, help="links of the HYDRUS preset (default 4)")
    p.add_argument("--no-end-effectors", action="store_true", help="remove the two end effectors")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="hydrus-pivot",
        description="Aerial pivoting with the HYDRUS multilink drone: model, plan, simulate.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_core.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("model", help="mass properties, hover thrust and feasibility at q")
    p.add_argument(
        "--q", type=float, nargs="+", metavar="RAD", help="joint angles, rad (default 2π/n each)"
    )
    _add_robot_flags(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(handler=_cmd_model)

    p = sub.add_parser("plan", help="the sequential grasp-force plan over the pivot (Sec. V)")
    p.add_argument("--mu", type=float, help="box-ground friction coefficient (default 0.5)")
    p.add_argument("--box-mass", type=float, help="box mass, kg (default 1.06)")
    p.add_argument("--box", metavar="PATH", help="box parameters (TOML); default: the paper's")
    p.add_argument("--step-deg", type=float, default=1.0, help="angle step, deg (must divide 90)")
    p.add_argument(
        "--warm-start", choices=["zero", "solve"], default="zero", help="first-step reference"
    )
    p.add_argument("--out", metavar="DIR", help="run folder (default runs/plan-<time>)")
    p.set_defaults(handler=_cmd_plan)

    p = sub.add_parser("hover", help="hover with the shape-aware LQI (optionally transforming)")
    p.add_argument("--q", type=float, nargs="+", metavar="RAD", help="joint angles, rad")
    p.add_argument("--transform", type=float, nargs="+", metavar="RAD", help="shape to morph to")
    p.add_argument("--duration", type=float, default=10.0, help="seconds (default 10)")
    p.add_argument("--height", type=float, default=1.0, help="hover height, m (default 1)")
    p.add_argument("--seed", type=int, default=0, help="noise seed")
    p.add_argument("--out", metavar="DIR", help="run folder (default runs/hover-<time>)")
    _add_robot_flags(p)
    p.set_defaults(handler=_cmd_hover)

    p = sub.add_parser(
        "compensation", help="experiment A: grasp/release with and without compensation"
    )
    p.add_argument("--payload-mass", type=float, default=0.5, help="bar mass, kg (default 0.5)")
    p.add_argument("--seed", type=int, default=0, help="noise seed")
    p.add_argument("--out", metavar="DIR", help="run folder (default runs/compensation-<time>)")
    _add_robot_flags(p)
    p.set_defaults(handler=_cmd_compensation)

    p = sub.add_parser("admittance", help="experiment B: a human pushes the held bar (K_x = 0)")
    p.add_argument("--force", type=float, default=3.0, help="push, N (default 3)")
    p.add_argument("--seed", type=int, default=0, help="noise seed")
    p.add_argument("--out", metavar="DIR", help="run folder (default runs/admittance-<time>)")
    _add_robot_flags(p)
    p.set_defaults(handler=_cmd_admittance)

    p = sub.add_parser("pivot", help="the pivoting mission end to end (Sec. VII-C, Fig. 7)")
    p.add_argument("--out", metavar="DIR", help="run folder (default runs/pivot-<time>)")
    p.add_argument("--seed", type=int, default=0, help="noise seed")
    p.add_argument("--box-mass", type=float, help="box mass, kg (default 1.06)")
    p.add_argument("--mu", type=float, help="box-ground friction (default 0.5)")
    p.add_argument("--box", metavar="PATH", help="box parameters (TOML)")
    p.add_argument("--downwash-gain", type=float, default=1.0, help="rotor downwash on the box")
    p.add_argument("--no-noise", action="store_true", help="ideal sensors")
    p.add_argument(
        "--no-compensation", action="store_true", help="ablation: no wrench compensation"
    )
    p.add_argument("--no-admittance", action="store_true", help="ablation: position control only")
    p.add_argument("--spawn", action="store_true", help="stream the recording to a Rerun viewer")
    _add_robot_flags(p)
    p.set_defaults(handler=_cmd_pivot)

    p = sub.add_parser("optimize", help="the grasp configuration for the box (Sec. IV)")
    p.add_argument("--asymmetric", action="store_true", help="search asymmetric configurations too")
    p.add_argument(
        "--resolution-deg", type=float, default=0.5, help="grid step of the free joints, deg"
    )
    p.add_argument("--thrust-margin", type=float, default=1.0, help="thrust margin, N")
    p.add_argument(
        "--every-step", action="store_true", help="score every plan step, not only the worst"
    )
    p.add_argument("--mu", type=float, help="box-ground friction coefficient (default 0.5)")
    p.add_argument("--box-mass", type=float, help="box mass, kg (default 1.06)")
    p.add_argument("--box", metavar="PATH", help="box parameters (TOML); default: the paper's")
    _add_robot_flags(p)
    p.add_argument("--out", metavar="DIR", help="run folder (default runs/optimize-<time>)")
    p.set_defaults(handler=_cmd_optimize)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hydrus-pivot``; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    handler: Handler = args.handler
    try:
        return handler(args)
    except HydrusError as e:
        print(f"hydrus-pivot: error: {e}", file=sys.stderr)
        return 1
    except OSError as e:
        print(f"hydrus-pivot: error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
