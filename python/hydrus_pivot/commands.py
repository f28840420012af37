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
import math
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
    "add_number",
    "default_of",
    "fmt_array",
    "json_safe",
    "number",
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
    #: ``--out DIR`` and ``--overwrite``: the run folder.
    OUT = enum.auto()


@dataclass(frozen=True)
class Context:
    """What the shared flag groups resolve to (their defaults where a command lacks a group).

    Attributes:
        robot: The robot (``--robot`` / ``--n-links`` / ``--no-end-effectors``).
        box: The box (``--box`` / ``--box-mass`` / ``--mu``).
        seed: The noise seed (``--seed``).
        out: The run folder (``--out``, default ``runs/<command>-<time>-<pid>``), checked
            before the run (:func:`~hydrus_pivot.rundir.check_out_dir`).
        overwrite: ``--overwrite``: write into an existing non-empty ``out``, replacing only
            the files the command writes.
    """

    robot: _core.RobotParams
    box: _core.BoxParams
    seed: int
    out: Path
    overwrite: bool = False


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
        description: What ``hydrus-pivot <name> --help`` prints above the flags: what the
            command does and the files it writes.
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
    description: str = ""


def default_of(fn: Callable[..., Any], name: str) -> Any:
    """The default of parameter ``name`` of ``fn``: flags take their defaults from the API."""
    return inspect.signature(fn).parameters[name].default


def _bound(x: float) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def number(
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    integer: bool = False,
) -> Callable[[str], float]:
    """An argparse ``type=``: a finite number (an integer with ``integer``) in [lo, hi].

    ``lo_open`` makes the lower bound exclusive (``lo < x``). NaN, inf, a value out of range and
    text that is no number are refused at parse time: argparse prints the flag, the value and
    the rule, and exits 2.
    """
    rule = _range_text(lo, hi, lo_open=lo_open)

    def parse(text: str) -> float:
        try:
            value: float = int(text) if integer else float(text)
        except ValueError:
            kind = "an integer" if integer else "a number"
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind} ({rule})") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not finite ({rule})")
        low_ok = lo is None or (value > lo if lo_open else value >= lo)
        if not low_ok or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{text!r} is out of range ({rule})")
        return value

    parse.__name__ = "integer" if integer else "number"
    return parse


def _range_text(lo: float | None, hi: float | None, *, lo_open: bool = False) -> str:
    """``"0 < x <= 10"``, ``"x >= 0"``, ...: the rule of :func:`number`, for the help."""
    low = "" if lo is None else f"{_bound(lo)} {'<' if lo_open else '<='} "
    high = "" if hi is None else f" <= {_bound(hi)}"
    if not low and not high:
        return "finite"
    return f"{low}x{high}"


def add_number(
    p: argparse.ArgumentParser | argparse._ArgumentGroup,
    flag: str,
    help: str,
    *,
    unit: str = "",
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    integer: bool = False,
    fn: Callable[..., Any] | None = None,
    param: str | None = None,
    default: Any = None,
    default_text: str | None = None,
    nargs: str | None = None,
    metavar: str | None = None,
) -> None:
    """Adds a numeric flag whose help ends in its unit, its default and its range.

    The default is ``fn``'s default for the parameter named like the flag (``--step-deg`` ->
    ``step_deg``, or ``param``) when ``fn`` is given, else ``default``; ``default_text`` says it
    in words where the value is not a number (e.g. "the box's"). The help reads
    ``"<help>, <unit> (default X; lo <= x <= hi)"``.
    """
    if fn is not None:
        default = default_of(fn, param or flag.lstrip("-").replace("-", "_"))
    shown = default_text if default_text is not None else "%(default)s"
    unit_text = f", {unit}" if unit else ""
    rule = _range_text(lo, hi, lo_open=lo_open)
    p.add_argument(
        flag,
        type=number(lo, hi, lo_open=lo_open, integer=integer),
        default=default,
        nargs=nargs,
        metavar=metavar or ("N" if integer else "X"),
        help=f"{help}{unit_text} (default {shown}; {rule})",
    )


def fmt_array(values: Any, digits: int = 4) -> str:
    """An array printed with ``digits`` decimals, small values as 0."""
    return np.array2string(np.asarray(values, dtype=float), precision=digits, suppress_small=True)


def json_safe(data: Any) -> Any:
    """``data`` with every non-finite float (NaN, ±inf) replaced by None, numpy scalars and
    arrays as Python numbers and lists: what strict JSON (RFC 8259) can hold.

    Where a metric can be non-finite, its documentation says what ``null`` means.
    """
    if isinstance(data, dict):
        return {k: json_safe(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [json_safe(v) for v in data]
    if isinstance(data, np.ndarray):
        return json_safe(data.tolist())
    if isinstance(data, (bool, np.bool_)):
        return bool(data)
    if isinstance(data, (int, np.integer)):
        return int(data)
    if isinstance(data, (float, np.floating)):
        return float(data) if math.isfinite(data) else None
    return data


def write_json(path: Path, data: Any) -> None:
    """``data`` as strict, indented JSON with a final newline (non-finite numbers as null)."""
    path.write_text(json.dumps(json_safe(data), indent=2, allow_nan=False) + "\n")


def registry() -> list[Command[Any]]:
    """Every subcommand: ``model``, ``plan``, ``optimize``, then each experiment module's
    ``COMMAND`` (the modules of :mod:`hydrus_pivot.experiments`, by name), then the campaign's
    ``sweep`` and ``sweep-report`` (:mod:`hydrus_pivot.campaign.command`)."""
    from . import experiments
    from .campaign.command import COMMANDS as CAMPAIGN_COMMANDS

    found: list[Command[Any]] = []
    for info in sorted(pkgutil.iter_modules(experiments.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{experiments.__name__}.{info.name}")
        command = getattr(module, "COMMAND", None)
        if isinstance(command, Command):
            found.append(command)
    return [MODEL, PLAN, OPTIMIZE, *found, *CAMPAIGN_COMMANDS]


# --- model -------------------------------------------------------------------------------------

#: Joint angles are given in radians within one turn either way (the joint limits are tighter).
JOINT_RANGE = (-2 * math.pi, 2 * math.pi)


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
    description=(
        "The robot model at one joint configuration: total mass, CoG and inertia, the hover "
        "thrust of each rotor (eq. 3), the control authority, the fc metrics, the joint torques "
        "and whether it can hover. Prints a table (or JSON with --json); writes no files."
    ),
)


# --- shared by plan, optimize and pivot --------------------------------------------------------


def squeeze_safety_default() -> float:
    """The squeeze safety factor the pivot mission uses, the default of every command's
    ``--squeeze-safety`` (one answer: ``plan`` and ``optimize`` plan what ``pivot`` flies)."""
    from .experiments import pivot

    return float(default_of(pivot.run, "squeeze_safety"))


def add_squeeze_safety(p: argparse.ArgumentParser) -> None:
    """``--squeeze-safety``: the factor of the planned squeeze over |f_R| / (2 μ_ee)."""
    add_number(
        p,
        "--squeeze-safety",
        "safety factor of each end effector's squeeze over |f_R| / (2 μ_ee), dimensionless; "
        "the default is the pivot mission's",
        lo=1.0,
        hi=100.0,
        default=squeeze_safety_default(),
    )


# --- plan --------------------------------------------------------------------------------------


def _plan_arguments(p: argparse.ArgumentParser) -> None:
    from .planning import plan_pivot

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
    from .planning import plan_pivot
    from .plots import plot_plan
    from .rundir import run_dir

    plan = plan_pivot(
        ctx.box,
        robot=ctx.robot,
        step_deg=args.step_deg,
        warm_start=args.warm_start,
        squeeze_safety=args.squeeze_safety,
    )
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
    "plan",
    "the sequential grasp-force plan over the pivot (Sec. V)",
    Flags.ROBOT | Flags.BOX | Flags.OUT,
    _plan_arguments,
    _plan_run,
    _plan_summary,
    description=(
        "The sequential grasp-force QP over the pivot (Sec. V, Alg. 1): the force of the end "
        "effectors on the box and the ground's force at every box angle from 0 to 90 deg, for "
        "the robot that grasps it. Writes plan.npz (every array and the inputs), plan.json "
        "(the inputs and the summary: peak forces, margins) and plan.png."
    ),
)


# --- optimize ----------------------------------------------------------------------------------


def _optimize_arguments(p: argparse.ArgumentParser) -> None:
    from .experiments import pivot
    from .grasp import optimize_grasp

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
        default=pivot.GRASP_LOAD_CASE,
        help="feasible at every plan step (all, as the pivot mission asks) or only under the "
        "largest |f_R| (worst) (default %(default)s)",
    )
    add_squeeze_safety(p)


def _optimize_run(args: argparse.Namespace, ctx: Context) -> GraspResult:
    from .grasp import optimize_grasp
    from .planning import plan_pivot
    from .plots import plot_grasp
    from .rundir import run_dir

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
    with run_dir(ctx.out, overwrite=ctx.overwrite) as tmp:
        write_json(tmp / "grasp.json", grasp_json(result, ctx.robot))
        plot_grasp(result, tmp / "grasp.png")
    return result


def grasp_json(result: GraspResult, robot: _core.RobotParams) -> dict[str, Any]:
    """What ``grasp.json`` holds: the inputs, the optimizer's summary and the bare robot's hover
    thrust in the chosen shape.

    Two hover thrusts, named apart: ``bare_hover_thrust_n`` is the robot alone in the chosen
    shape (no box); ``best.loaded_hover_thrust_n`` is the robot carrying its grasp force at the
    plan step ``best.load_angle_deg`` (also under ``best.hover_thrust_n``, the same values).
    """
    return {
        "inputs": result.inputs,
        "q_rad": result.q_best.tolist(),
        "q_deg": result.q_best_deg.tolist(),
        "bare_hover_thrust_n": _core.RobotModel(robot).at(result.q_best).hover_thrust.tolist(),
        **result.summary(),
    }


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
    "the grasp configuration for the box (Sec. IV)",
    Flags.ROBOT | Flags.BOX | Flags.OUT,
    _optimize_arguments,
    _optimize_run,
    _optimize_summary,
    description=(
        "The grasp configuration optimizer (Sec. IV): on a grid of joint angles whose end "
        "effectors touch the box's sides, the feasible shape with the best score J (thrust "
        "variance, control authority, joint torques) under the force plan. With the defaults "
        "it answers the configuration `hydrus-pivot pivot` flies. Writes grasp.json (the best "
        "candidate, the counts per infeasibility reason, the scales, the inputs) and grasp.png "
        "(the score landscape)."
    ),
)
