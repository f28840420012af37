"""The ``hydrus-pivot`` subcommands: what each declares, and the three that are no experiment.

A subcommand is a :class:`Command`: its name and help, the shared flag groups it takes
(:class:`Flags`: robot, box, seed, out, defined once in :mod:`hydrus_pivot.cli`), its own
flags, how it runs from the parsed arguments and the :class:`Context` the shared groups resolve
to, and the :class:`Report` it prints. ``model``, ``plan`` and ``optimize`` are declared here;
every experiment declares its own as ``COMMAND`` in its module under
:mod:`hydrus_pivot.experiments`, and :func:`registry` finds it there: adding an experiment
touches that one file.
"""

from __future__ import annotations

import argparse
import enum
import importlib
import inspect
import json
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Generic, TypeVar

import numpy as np

from . import _core

if TYPE_CHECKING:
    from .grasp import GraspResult
    from .planning import PivotPlan

__all__ = [
    "Command",
    "Context",
    "Flags",
    "Report",
    "default_of",
    "fmt_array",
    "registry",
    "write_json",
]

R = TypeVar("R")


class Flags(enum.Flag):
    """The shared flag groups a command can take (defined in :mod:`hydrus_pivot.cli`)."""

    #: ``--robot PATH``, ``--n-links N``, ``--no-end-effectors``.
    ROBOT = enum.auto()
    #: ``--box PATH``, ``--box-mass KG``, ``--mu MU``.
    BOX = enum.auto()
    #: ``--seed N``: the noise seed.
    SEED = enum.auto()
    #: ``--out DIR``: the run folder.
    OUT = enum.auto()


@dataclass(frozen=True)
class Context:
    """What the shared flag groups resolve to (their defaults where a command lacks a group).

    Attributes:
        robot: The robot (``--robot`` / ``--n-links`` / ``--no-end-effectors``).
        box: The box (``--box`` / ``--box-mass`` / ``--mu``).
        seed: The noise seed (``--seed``).
        out: The run folder (``--out``, default ``runs/<command>-<time>``).
    """

    robot: _core.RobotParams
    box: _core.BoxParams
    seed: int
    out: Path


@dataclass
class Report:
    """What a command prints: a title line, a two-column table and closing lines.

    Attributes:
        title: The first line.
        rows: ``(label, value)`` pairs, printed indented under the title.
        notes: Lines printed after the table (the files written, how to open them).
        label_width: Width of the label column (default: the longest label plus two).
        exit_code: The process exit code (0 success, 3 a mission that ran but failed).
        json: Printed as JSON instead of the table when set (``model --json``).
    """

    title: str
    rows: list[tuple[str, str]]
    notes: list[str] = field(default_factory=list)
    label_width: int | None = None
    exit_code: int = 0
    json: dict[str, Any] | None = None


@dataclass(frozen=True)
class Command(Generic[R]):
    """One subcommand.

    Attributes:
        name: The subcommand (and the prefix of its default run folder).
        help: One line for ``hydrus-pivot --help``.
        flags: The shared flag groups it takes.
        add_arguments: Adds its own flags to its subparser.
        run: Runs it from the parsed arguments and the context; writes the run folder.
        summary: The report of its result.
    """

    name: str
    help: str
    flags: Flags
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, Context], R]
    summary: Callable[[R, argparse.Namespace, Context], Report]


def default_of(fn: Callable[..., Any], name: str) -> Any:
    """The default of parameter ``name`` of ``fn``: flags take their defaults from the API."""
    return inspect.signature(fn).parameters[name].default


def fmt_array(values: Any, digits: int = 4) -> str:
    """An array printed with ``digits`` decimals, small values as 0."""
    return np.array2string(np.asarray(values, dtype=float), precision=digits, suppress_small=True)


def write_json(path: Path, data: Any) -> None:
    """``data`` as indented JSON (NaN allowed) with a final newline."""
    path.write_text(json.dumps(data, indent=2, allow_nan=True) + "\n")


def registry() -> list[Command[Any]]:
    """Every subcommand: ``model``, ``plan``, ``optimize``, then each experiment module's
    ``COMMAND`` (the modules of :mod:`hydrus_pivot.experiments`, by name)."""
    from . import experiments

    found: list[Command[Any]] = []
    for info in sorted(pkgutil.iter_modules(experiments.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{experiments.__name__}.{info.name}")
        command = getattr(module, "COMMAND", None)
        if isinstance(command, Command):
            found.append(command)
    return [MODEL, PLAN, OPTIMIZE, *found]


# --- model -------------------------------------------------------------------------------------


def _model_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--q",
        type=float,
        nargs="+",
        metavar="RAD",
        help="joint angles, rad (default: the robot's default shape, 2π/n each, clamped)",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")


def _model_run(args: argparse.Namespace, ctx: Context) -> _core.Configuration:
    q = args.q if args.q is not None else ctx.robot.default_shape()
    return _core.RobotModel(ctx.robot).at(q)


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
        label_width=17,
    )


MODEL: Command[_core.Configuration] = Command(
    "model",
    "mass properties, hover thrust and feasibility at q",
    Flags.ROBOT,
    _model_arguments,
    _model_run,
    _model_summary,
)


# --- plan --------------------------------------------------------------------------------------


def _plan_arguments(p: argparse.ArgumentParser) -> None:
    from .planning import plan_pivot

    p.add_argument(
        "--step-deg",
        type=float,
        default=default_of(plan_pivot, "step_deg"),
        help="angle step, deg (must divide 90; default %(default)s)",
    )
    p.add_argument(
        "--warm-start",
        choices=["zero", "solve"],
        default=default_of(plan_pivot, "warm_start"),
        help="first-step reference (default %(default)s)",
    )


def _plan_run(args: argparse.Namespace, ctx: Context) -> PivotPlan:
    from .planning import plan_pivot
    from .plots import plot_plan
    from .rundir import run_dir

    plan = plan_pivot(ctx.box, robot=ctx.robot, step_deg=args.step_deg, warm_start=args.warm_start)
    with run_dir(ctx.out) as tmp:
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
    "plan",
    "the sequential grasp-force plan over the pivot (Sec. V)",
    Flags.BOX | Flags.OUT,
    _plan_arguments,
    _plan_run,
    _plan_summary,
)


# --- optimize ----------------------------------------------------------------------------------


def _optimize_arguments(p: argparse.ArgumentParser) -> None:
    from .grasp import optimize_grasp

    p.add_argument("--asymmetric", action="store_true", help="search asymmetric configurations too")
    p.add_argument(
        "--resolution-deg",
        type=float,
        default=default_of(optimize_grasp, "resolution_deg"),
        help="grid step of the free joints, deg (default %(default)s)",
    )
    p.add_argument(
        "--thrust-margin",
        type=float,
        default=default_of(optimize_grasp, "thrust_margin"),
        help="thrust margin, N (default %(default)s)",
    )
    p.add_argument(
        "--every-step", action="store_true", help="score every plan step, not only the worst"
    )


def _optimize_run(args: argparse.Namespace, ctx: Context) -> GraspResult:
    from .grasp import optimize_grasp
    from .planning import plan_pivot
    from .plots import plot_grasp
    from .rundir import run_dir

    plan = plan_pivot(ctx.box, robot=ctx.robot)
    result = optimize_grasp(
        ctx.robot,
        ctx.box,
        plan,
        symmetric=not args.asymmetric,
        resolution_deg=args.resolution_deg,
        thrust_margin=args.thrust_margin,
        load_case="all" if args.every_step else "worst",
    )
    with run_dir(ctx.out) as tmp:
        write_json(tmp / "grasp.json", {"inputs": result.inputs, **result.summary()})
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
            ("hover thrust", f"{fmt_array(b['hover_thrust_n'], 3)} N"),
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
    "the grasp configuration for the box (Sec. IV)",
    Flags.ROBOT | Flags.BOX | Flags.OUT,
    _optimize_arguments,
    _optimize_run,
    _optimize_summary,
)
