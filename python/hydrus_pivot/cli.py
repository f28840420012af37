"""The ``hydrus-pivot`` command line: the registered commands, the shared flags, one printer.

Each subcommand is declared where it is implemented (:mod:`hydrus_pivot.commands` for
``model``, ``plan`` and ``optimize``; ``COMMAND`` in each experiment module); this module adds
the shared flag groups it asks for, resolves them into a :class:`~hydrus_pivot.commands.Context`,
runs it and prints its :class:`~hydrus_pivot.commands.Report`.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import _core
from .commands import Command, Context, Flags, Report, registry
from .errors import HydrusError
from .rundir import default_run_dir

#: The exit codes, as ``hydrus-pivot --help`` lists them.
EXIT_CODES = """\
exit codes:
  0  success
  1  error: invalid parameters (a value out of range such as --mu -0.2, a bad
     parameter file), an infeasible request (no force plan, no grasp
     configuration), a file that cannot be read or written; one line
     "hydrus-pivot: error: ..." on stderr, no run folder written. An unexpected
     failure (a bug) also exits 1, with a traceback.
  2  bad command line: an unknown command or flag, a missing value or one of the
     wrong type (e.g. --mu lots); the usage and the offending flag on stderr
  3  pivot only: the mission ran but failed (aborted, the box not upright or the
     grasp lost); the report is printed and the run folder written
"""


def _add_robot_flags(p: argparse.ArgumentParser) -> None:
    preset = _core.RobotParams.hydrus()
    g = p.add_argument_group("robot")
    g.add_argument("--robot", metavar="PATH", help="robot parameters (TOML); default: HYDRUS quad")
    g.add_argument(
        "--n-links",
        type=int,
        default=preset.n_links,
        help="links of the HYDRUS preset (default %(default)s)",
    )
    g.add_argument("--no-end-effectors", action="store_true", help="remove the two end effectors")


def _add_box_flags(p: argparse.ArgumentParser) -> None:
    paper = _core.BoxParams.paper()
    g = p.add_argument_group("box")
    g.add_argument("--box", metavar="PATH", help="box parameters (TOML); default: the paper's")
    g.add_argument("--box-mass", type=float, help=f"box mass, kg (default {paper.mass})")
    g.add_argument("--mu", type=float, help=f"box-ground friction coefficient (default {paper.mu})")


def _add_seed_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--seed", type=int, default=_core.SimParams().seed, help="noise seed (default %(default)s)"
    )


def _add_out_flag(p: argparse.ArgumentParser, command: str) -> None:
    p.add_argument("--out", metavar="DIR", help=f"run folder (default runs/{command}-<time>)")


def _robot_from_args(args: argparse.Namespace) -> _core.RobotParams:
    """Robot parameters from ``--robot PATH`` or the preset flags (the preset without them)."""
    if getattr(args, "robot", None):
        robot = _core.RobotParams.from_toml(args.robot)
        if getattr(args, "no_end_effectors", False):
            robot = robot.replace(end_effector=None)
        return robot
    preset: dict[str, Any] = {}
    if hasattr(args, "n_links"):
        preset = {"n_links": args.n_links, "end_effectors": not args.no_end_effectors}
    return _core.RobotParams.hydrus(**preset)


def _box_from_args(args: argparse.Namespace) -> _core.BoxParams:
    """Box parameters from ``--box PATH`` and the override flags (the paper's without them)."""
    path = getattr(args, "box", None)
    box = _core.BoxParams.from_toml(path) if path else _core.BoxParams.paper()
    changes = {
        key: value
        for flag, key in (("box_mass", "mass"), ("mu", "mu"))
        if (value := getattr(args, flag, None)) is not None
    }
    return box.replace(**changes) if changes else box


def _context(args: argparse.Namespace, command: Command[Any]) -> Context:
    out = getattr(args, "out", None)
    return Context(
        robot=_robot_from_args(args),
        box=_box_from_args(args),
        seed=getattr(args, "seed", _core.SimParams().seed),
        out=Path(out) if out else default_run_dir(command.name),
    )


def print_report(report: Report) -> None:
    """Prints a command's report: JSON, or the title, the aligned rows and the notes."""
    if report.json is not None:
        print(json.dumps(report.json, indent=2))
        return
    print(report.title)
    width = report.label_width or max(len(label) for label, _ in report.rows) + 2
    for label, value in report.rows:
        print(f"  {label.ljust(width)}{value}")
    for line in report.notes:
        print(line)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="hydrus-pivot",
        description="Aerial pivoting with the HYDRUS multilink drone: model, plan, simulate.",
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_core.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in registry():
        p = sub.add_parser(command.name, help=command.help, description=command.help)
        command.add_arguments(p)
        if Flags.SEED in command.flags:
            _add_seed_flag(p)
        if Flags.OUT in command.flags:
            _add_out_flag(p, command.name)
        if Flags.ROBOT in command.flags:
            _add_robot_flags(p)
        if Flags.BOX in command.flags:
            _add_box_flags(p)
        p.set_defaults(command_spec=command)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hydrus-pivot``; returns the exit code (:data:`EXIT_CODES`).

    Bad command lines exit through argparse (``SystemExit(2)``).
    """
    args = build_parser().parse_args(argv)
    command: Command[Any] = args.command_spec
    try:
        ctx = _context(args, command)
        report = command.summary(command.run(args, ctx), args, ctx)
    except (HydrusError, OSError) as e:
        print(f"hydrus-pivot: error: {e}", file=sys.stderr)
        return 1
    print_report(report)
    return report.exit_code


if __name__ == "__main__":
    sys.exit(main())
