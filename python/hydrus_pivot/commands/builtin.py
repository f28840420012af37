"""The three subcommands that are no experiment: ``model`` (the robot at one shape), ``plan``
(the force plan) and ``optimize`` (the grasp configuration).

:mod:`hydrus_pivot.plots` is imported where a figure is drawn, here and in the experiments:
matplotlib comes with it (about 1.5 s), which ``--help`` and ``model`` should not pay."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .. import _core
from ..errors import OutputError
from ..grasp import GraspResult, grasp_json, optimize_grasp
from ..jsonio import write_json
from ..planning import PivotPlan, plan_pivot
from ..rundir import atomic_file, run_dir
from ..task import GRASP_LOAD_CASE
from .framework import (
    JOINT_RANGE,
    Command,
    Context,
    Flags,
    Report,
    add_number,
    add_squeeze_safety,
    default_of,
    fmt_array,
)

__all__ = ["BUILTIN", "MODEL", "OPTIMIZE", "PLAN"]


# --- model -------------------------------------------------------------------------------------


def _model_arguments(p: argparse.ArgumentParser) -> None:
    add_number(
        p,
        "--q",
        "joint angles, one per joint",
        unit="rad",
        lo=JOINT_RANGE[0],
        hi=JOINT_RANGE[1],
        nargs="+",
        metavar="RAD",
        default_text="the robot's default shape, 2π/n each, clamped",
    )
    p.add_argument("--json", action="store_true", help="print strict JSON instead of a table")
    p.add_argument(
        "--urdf",
        metavar="FILE",
        help="also write the robot at q as a URDF (links, joints, rotor and end-effector frames)",
    )
    p.add_argument(
        "--mjcf", metavar="FILE", help="also write the robot at q as a MuJoCo model (MJCF)"
    )


def _model_run(args: argparse.Namespace, ctx: Context) -> _core.Configuration:
    """mass properties, hover thrust and feasibility at q

    The robot model at one joint configuration: total mass, CoG and inertia, the hover
    thrust of each rotor (eq. 3), the control authority, the fc metrics, the joint torques
    and whether it can hover. Prints a table (or JSON with --json). Writes no run folder;
    --urdf FILE and --mjcf FILE write the robot at q as a URDF or a MuJoCo model.
    """
    q = args.q if args.q is not None else ctx.robot.default_shape()
    c = _core.RobotModel(ctx.robot).at(q)
    files = [(flag, Path(p), w) for flag, p, w in _model_files(args) if p]
    for flag, path, _ in files:  # every file checked before any is written
        if not path.parent.is_dir():
            raise OutputError(f"{flag} {path}: the folder {path.parent} does not exist")
    for _, path, write in files:
        text = write(ctx.robot, q=list(q))
        with atomic_file(path) as tmp:
            tmp.write_text(text)
    return c


def _model_files(args: argparse.Namespace) -> list[tuple[str, str | None, Any]]:
    """(flag, path or None, writer) of each file the model command can write."""
    from ..interop import robot_mjcf, robot_urdf

    return [("--urdf", args.urdf, robot_urdf), ("--mjcf", args.mjcf, robot_mjcf)]


def _model_summary(c: _core.Configuration, args: argparse.Namespace, ctx: Context) -> Report:
    if args.json:
        data = {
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
        return Report("", [], json=data)
    robot = ctx.robot
    ee = "with end effectors" if robot.has_end_effectors else "no end effectors"
    return Report(
        f"HYDRUS {robot.n_links}-link model ({ee}) at q = {fmt_array(c.q)} rad",
        [
            ("total mass", f"{c.total_mass:.5f} kg"),
            ("CoG (root frame)", f"{fmt_array(c.cog, 5)} m"),
            ("inertia (C)", f"{fmt_array(c.inertia.diagonal(), 5)} kg m^2 (diagonal)"),
            (
                "hover thrust",
                f"{fmt_array(c.hover_thrust)} N (sum {c.hover_thrust.sum():.4f} N)",
            ),
            ("thrust variance", f"{c.thrust_variance:.5f} N^2"),
            ("authority", f"{fmt_array(c.authority)} N m (roll, pitch, yaw)"),
            ("fc_t_min", f"{c.fc_t_min:.4f} N m"),
            ("fc_rp_min", f"{c.fc_rp_min:.4f} N m"),
            ("joint torque", f"{fmt_array(c.joint_torque)} N m"),
            ("feasible", "yes" if c.is_feasible else "no: " + str(c.infeasible_reason)),
        ],
        notes=[f"wrote {path}" for path in (args.urdf, args.mjcf) if path],
        label_width=17,
    )


MODEL: Command[_core.Configuration] = Command(
    "model", Flags.ROBOT, _model_arguments, _model_run, _model_summary
)


# --- plan --------------------------------------------------------------------------------------


def _plan_arguments(p: argparse.ArgumentParser) -> None:
    add_number(
        p,
        "--step-deg",
        "angle step (must divide 90)",
        unit="deg",
        lo=0,
        hi=90,
        lo_open=True,
        fn=plan_pivot,
    )
    p.add_argument(
        "--warm-start",
        choices=["zero", "solve"],
        default=default_of(plan_pivot, "warm_start"),
        help="first-step reference force: zero (as Alg. 1 writes) or the single-step optimum "
        "(default %(default)s)",
    )
    add_squeeze_safety(p)


def _plan_run(args: argparse.Namespace, ctx: Context) -> PivotPlan:
    """the sequential grasp-force plan over the pivot (Sec. V)

    The sequential grasp-force QP over the pivot (Sec. V, Alg. 1): the force of the end
    effectors on the box and the ground's force at every box angle from 0 to 90 deg, for the
    robot that grasps it. Writes plan.npz (every array and the inputs), plan.json (the
    inputs and the summary: peak forces, margins) and plan.png.
    """
    plan = plan_pivot(
        ctx.box,
        robot=ctx.robot,
        step_deg=args.step_deg,
        warm_start=args.warm_start,
        squeeze_safety=args.squeeze_safety,
    )
    from ..plots import plot_plan

    with run_dir(ctx.out, overwrite=ctx.overwrite) as tmp:
        plan.to_npz(tmp / "plan.npz")
        write_json(tmp / "plan.json", {"inputs": plan.inputs, "summary": plan.summary()})
        plot_plan(plan, tmp / "plan.png")
    return plan


def _plan_summary(plan: PivotPlan, args: argparse.Namespace, ctx: Context) -> Report:
    s = plan.summary()
    peak, at = s["peak_grasp_force_n"], s["peak_grasp_force_angle_deg"]
    return Report(
        f"Pivot force plan: {len(plan)} steps of {args.step_deg} deg, μ = {ctx.box.mu}",
        [
            ("peak |f_R|", f"{peak:.3f} N at {at:.0f} deg"),
            (
                "peak lift f_R,z",
                f"{s['peak_lift_force_n']:.3f} N = "
                f"{s['peak_lift_over_box_weight']:.3f} x box weight ({s['box_weight_n']:.3f} N)",
            ),
            ("min ε", f"{s['min_friction_residual_n']:.3f} N"),
            ("min cone margin", f"{s['min_cone_margin_n']:.3f} N"),
            ("CoM over pivot at", f"{s['com_over_pivot_angle_deg']:.0f} deg"),
            ("peak squeeze", f"{s['peak_squeeze_force_n']:.3f} N per end effector"),
        ],
        notes=[f"wrote {ctx.out}/plan.npz, plan.json, plan.png"],
        label_width=18,
    )


PLAN: Command[PivotPlan] = Command(
    "plan", Flags.ROBOT | Flags.BOX | Flags.OUT, _plan_arguments, _plan_run, _plan_summary
)


# --- optimize ----------------------------------------------------------------------------------


def _optimize_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--asymmetric", action="store_true", help="search asymmetric configurations too")
    add_number(
        p,
        "--resolution-deg",
        "grid step of the free joints",
        unit="deg",
        lo=0,
        hi=90,
        lo_open=True,
        fn=optimize_grasp,
    )
    add_number(
        p,
        "--thrust-margin",
        "every rotor this far inside its thrust limits",
        unit="N",
        lo=0,
        hi=100,
        fn=optimize_grasp,
    )
    p.add_argument(
        "--load-case",
        choices=["all", "worst"],
        default=GRASP_LOAD_CASE,
        help="feasible at every plan step (all, as the pivot mission asks) or only under the "
        "largest |f_R| (worst) (default %(default)s)",
    )
    add_squeeze_safety(p)


def _optimize_run(args: argparse.Namespace, ctx: Context) -> GraspResult:
    """the grasp configuration for the box (Sec. IV)

    The grasp configuration optimizer (Sec. IV): on a grid of joint angles whose end
    effectors touch the box's sides, the feasible shape with the best score J (thrust
    variance, control authority, joint torques) under the force plan. With the defaults it
    answers the configuration `hydrus-pivot pivot` flies. Writes grasp.json (the best
    candidate, the counts per infeasibility reason, the scales, the inputs) and grasp.png
    (the score landscape).
    """
    plan = plan_pivot(ctx.box, robot=ctx.robot, squeeze_safety=args.squeeze_safety)
    result = optimize_grasp(
        ctx.robot,
        ctx.box,
        plan,
        symmetric=not args.asymmetric,
        resolution_deg=args.resolution_deg,
        thrust_margin=args.thrust_margin,
        load_case=args.load_case,
    )
    from ..plots import plot_grasp

    with run_dir(ctx.out, overwrite=ctx.overwrite) as tmp:
        write_json(tmp / "grasp.json", grasp_json(result, ctx.robot))
        plot_grasp(result, tmp / "grasp.png")
    return result


def _optimize_summary(result: GraspResult, args: argparse.Namespace, ctx: Context) -> Report:
    summary = result.summary()
    b, t = summary["best"], summary["best"]["terms"]
    family = "asymmetric" if args.asymmetric else "symmetric (S = 0)"
    others = ", ".join(f"{v} {k}" for k, v in summary["counts"].items() if k != "feasible")
    return Report(
        f"Grasp configuration: {family}, {args.resolution_deg} deg grid, "
        f"{len(result)} candidates ({summary['counts']['feasible']} feasible)",
        [
            ("best q", f"{fmt_array(b['q_deg'], 2)} deg"),
            (
                "hover thrust",
                f"{fmt_array(b['loaded_hover_thrust_n'], 3)} N "
                f"(loaded, at {b['load_angle_deg']:.0f} deg)",
            ),
            ("joint torque", f"{fmt_array(b['joint_torque_nm'], 3)} N m"),
            ("authority", f"{fmt_array(b['authority_nm'], 3)} N m (roll, pitch, yaw)"),
            (
                "score J",
                f"{b['score']:.4f} = var {t['term_var']:.4f} - mt {t['term_mt']:.4f}"
                f" + sum {t['term_sum']:.4f} + tau {t['term_tau']:.4f} (unweighted terms)",
            ),
            ("infeasible", others or "none"),
        ],
        notes=[f"wrote {ctx.out}/grasp.json, grasp.png"],
        label_width=17,
    )


OPTIMIZE: Command[GraspResult] = Command(
    "optimize",
    Flags.ROBOT | Flags.BOX | Flags.OUT,
    _optimize_arguments,
    _optimize_run,
    _optimize_summary,
)


#: The built-in commands, in the order ``hydrus-pivot --help`` lists them.
# --- export ------------------------------------------------------------------------------------


def _export_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (trajectory.npz, metrics.json)")
    p.add_argument(
        "--mcap",
        action="store_true",
        required=True,
        help="write a ROS 2 bag (MCAP: tf, joint states, wrenches, rotor thrust, phase, URDF)",
    )
    p.add_argument("--output", metavar="FILE", help="the .mcap file (default RUN_DIR/run.mcap)")


def _export_run(args: argparse.Namespace, ctx: Context) -> Path:
    """a run folder as a ROS 2 bag (MCAP) for Foxglove, rviz2 and ros2 bag

    Reads a run folder (any command's trajectory.npz and metrics.json) and writes its
    trajectory as a ROS 2 bag with standard messages: /tf (links and box), /joint_states,
    /end_effector/{head,tail} and /ft/{head,tail} (WrenchStamped), /ground_wrench,
    /rotor_thrust, /phase and /robot_description (the URDF), stamped with the simulation
    clock. Writes RUN_DIR/run.mcap (or --output). Needs the [ros] extra: pip install
    'hydrus-pivot[ros]'.
    """
    from ..rosbag import write_mcap

    return write_mcap(args.run_dir, args.output)


def _export_summary(path: Path, args: argparse.Namespace, ctx: Context) -> Report:
    size = f"{path.stat().st_size / 1e6:.1f} MB"
    return Report(
        f"Exported {args.run_dir} as a ROS 2 bag", [("size", size)], notes=[f"wrote {path}"]
    )


EXPORT: Command[Path] = Command("export", Flags(0), _export_arguments, _export_run, _export_summary)


BUILTIN: list[Command[Any]] = [MODEL, PLAN, OPTIMIZE, EXPORT]
