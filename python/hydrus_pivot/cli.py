"""The ``hydrus-pivot`` command line: the registered commands, the shared flags, one printer.

Each subcommand is declared where it is implemented (:mod:`hydrus_pivot.commands.builtin`
for ``model``, ``plan`` and ``optimize``; ``COMMAND`` in each experiment module) and listed by
:func:`registry`; this module adds
the shared flag groups it asks for, resolves them into a :class:`~hydrus_pivot.commands.Context`,
checks the run folder, runs it and prints its :class:`~hydrus_pivot.commands.Report`, and turns
every way it can end into one exit code (:data:`EXIT_CODES`).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import os
import pkgutil
import re
import signal
import sys
import textwrap
import threading
import tomllib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

from . import _core, experiments
from .campaign.command import COMMANDS as CAMPAIGN_COMMANDS
from .commands import Command, Context, Flags, Report, add_number
from .commands.builtin import BUILTIN
from .errors import HydrusError, Interrupted, InvalidParamsError, OutputError
from .jsonio import json_safe
from .rundir import check_out_dir, default_run_dir

#: Exit code of a run stopped by Ctrl-C (SIGINT), as shells report it.
EXIT_INTERRUPTED = 130
#: Exit code of a run stopped by SIGTERM (``kill``, a job scheduler), as shells report it.
EXIT_TERMINATED = 143

#: The exit codes, as ``hydrus-pivot --help`` lists them.
EXIT_CODES = """\
exit codes:
  0  success
  1  error: an infeasible request (no force plan, no grasp configuration, a
     shape that cannot hover), a file that cannot be read, a failure at run
     time; one line "hydrus-pivot: error: ..." on stderr, no run folder written.
     An unexpected failure (a bug) also exits 1, with a traceback.
  2  bad input: an unknown command or flag, a missing value, a value of the
     wrong type, not finite or out of range (--mu nan, --seed -5, --mu lots),
     invalid parameters (from a flag or a parameter file), a run folder that
     cannot be used (--out holding files without --overwrite, --out ., a
     folder that cannot be created); checked before anything runs, the
     offending flag or file named on stderr, nothing written
  3  the run finished but missed its goal: pivot or lift (the mission aborted,
     the box not upright or the grasp lost), validate (a check failed or did
     not run: MuJoCo missing), robust (the default controller missed the
     acceptance); the report is printed and the run folder written
  130  interrupted (Ctrl-C): one line "hydrus-pivot: interrupted" on stderr;
     nothing of the run is left in the run folder (a campaign keeps its
     finished rows and says how many)
  143  terminated (SIGTERM): as 130, the line "hydrus-pivot: terminated"
  An interrupt that arrives once the run folder is complete changes nothing:
  the report is printed and the exit code is the run's.
"""


def registry() -> list[Command[Any]]:
    """Every subcommand: ``model``, ``plan``, ``optimize``, then each experiment module's
    ``COMMAND`` (the modules of :mod:`hydrus_pivot.experiments`, by name), then the campaign's
    ``sweep`` and ``sweep-report`` (:mod:`hydrus_pivot.campaign.command`).

    This is the one module that imports the experiments (and the campaign): the commands
    they declare import only the framework, so the package has no import cycle."""
    found: list[Command[Any]] = []
    for info in sorted(pkgutil.iter_modules(experiments.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{experiments.__name__}.{info.name}")
        command = getattr(module, "COMMAND", None)
        if isinstance(command, Command):
            found.append(command)
    return [*BUILTIN, *found, *CAMPAIGN_COMMANDS]


#: Parameter fields whose flag is not named after them (flag dest -> field).
_FIELD_OF_FLAG = {"box_mass": "mass", "transform": "transform_to"}

#: Range of the box mass flag, kg: the parameter's own (docs/physics.md §10).
BOX_MASS_RANGE = _core.BoxParams.ranges()["mass"][:2]
#: Range of the box-ground friction flag: the parameter's own.
MU_RANGE = _core.BoxParams.ranges()["mu"][:2]
#: Range of ``--n-links`` (the HYDRUS preset needs at least 3 links).
N_LINKS_RANGE = (3, 16)


def _add_robot_flags(p: argparse.ArgumentParser) -> None:
    preset = _core.RobotParams.hydrus()
    g = p.add_argument_group("robot")
    g.add_argument(
        "--robot",
        metavar="PATH",
        help="robot parameters (TOML), or a URDF (FILE.urdf); default: HYDRUS quad",
    )
    g.add_argument(
        "--urdf-names",
        metavar="PATH",
        help="with --robot FILE.urdf: a TOML naming its rotor and end-effector frames "
        '(rotor = "prop_{k}", end_effectors = ["a", "b"]); default: thrust{k}, end_effector1/2',
    )
    add_number(
        g,
        "--n-links",
        "links of the HYDRUS preset",
        lo=N_LINKS_RANGE[0],
        hi=N_LINKS_RANGE[1],
        integer=True,
        default=preset.n_links,
    )
    g.add_argument("--no-end-effectors", action="store_true", help="remove the two end effectors")


def _add_box_flags(p: argparse.ArgumentParser) -> None:
    paper = _core.BoxParams.paper()
    g = p.add_argument_group("box")
    g.add_argument("--box", metavar="PATH", help="box parameters (TOML); default: the paper's")
    add_number(
        g,
        "--box-mass",
        "box mass",
        unit="kg",
        lo=BOX_MASS_RANGE[0],
        hi=BOX_MASS_RANGE[1],
        lo_open=True,
        default_text=f"the box's, the paper's {paper.mass}",
    )
    add_number(
        g,
        "--mu",
        "box-ground friction coefficient, dimensionless",
        lo=MU_RANGE[0],
        hi=MU_RANGE[1],
        default_text=f"the box's, the paper's {paper.mu}",
    )


def _add_seed_flag(p: argparse.ArgumentParser) -> None:
    add_number(
        p, "--seed", "noise seed", lo=0, hi=2**64 - 1, integer=True, default=_core.SimParams().seed
    )


def _add_out_flags(p: argparse.ArgumentParser, command: str) -> None:
    g = p.add_argument_group("output")
    g.add_argument(
        "--out",
        metavar="DIR",
        help=f"run folder (default runs/{command}-<time>-<pid>); refused if it holds files, "
        "unless --overwrite",
    )
    g.add_argument(
        "--overwrite",
        action="store_true",
        help="write into an existing --out that holds files: replace the files this command "
        "writes, keep every other file",
    )


_P = TypeVar("_P")


def _robot_from_args(args: argparse.Namespace) -> _core.RobotParams:
    """Robot parameters from ``--robot PATH`` or the preset flags (the preset without them)."""
    if getattr(args, "robot", None):
        # A URDF by its suffix (the convention of docs/architecture.md §13), else TOML.
        if args.robot.lower().endswith(".urdf"):
            names = _urdf_names(getattr(args, "urdf_names", None))
            robot = _from_file(
                lambda p: _core.RobotParams.from_urdf(p, names=names), args.robot, "--robot"
            )
        else:
            robot = _from_file(_core.RobotParams.from_toml, args.robot, "--robot")
        if getattr(args, "no_end_effectors", False):
            robot = robot.replace(end_effector=None)
        return robot
    preset: dict[str, Any] = {}
    if hasattr(args, "n_links"):
        preset = {"n_links": args.n_links, "end_effectors": not args.no_end_effectors}
    return _core.RobotParams.hydrus(**preset)


def _urdf_names(path: str | None) -> dict[str, Any] | None:
    """The frame names of ``--urdf-names FILE.toml`` (None: the convention's own)."""
    if path is None:
        return None
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise InvalidParamsError(f"--urdf-names: {path}: not TOML: {e}") from None


def _from_file(load: Callable[[str], _P], path: str, flag: str) -> _P:
    """``load(path)`` (a ``from_toml``); an invalid file is an error of ``flag`` naming it.

    The file is validated on its own, before any override flag is applied, so that a bad value
    in the file is never blamed on a flag (``--box neg.toml --box-mass 1.0``).
    """
    try:
        return load(path)
    except InvalidParamsError as e:
        raise InvalidParamsError(f"{flag}: {e}") from None


def _box_from_args(args: argparse.Namespace) -> _core.BoxParams:
    """Box parameters from ``--box PATH`` and the override flags (the paper's without them)."""
    path = getattr(args, "box", None)
    box = _from_file(_core.BoxParams.from_toml, path, "--box") if path else _core.BoxParams.paper()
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
        overwrite=getattr(args, "overwrite", False),
    )


def print_report(report: Report) -> None:
    """Prints a command's report: strict JSON, or the title, the aligned rows and the notes."""
    if report.json is not None:
        print(json.dumps(json_safe(report.json), indent=2, allow_nan=False))
        return
    print(report.title)
    width = report.label_width or max((len(label) for label, _ in report.rows), default=0) + 2
    for label, value in report.rows:
        print(f"  {label.ljust(width)}{value}")
    for line in report.notes:
        print(line)


def _description(command: Command[Any]) -> str:
    return textwrap.fill(command.description or command.help, 88)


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
        p = sub.add_parser(
            command.name,
            help=command.help,
            description=_description(command),
            epilog=EXIT_CODES,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        command.add_arguments(p)
        if Flags.SEED in command.flags:
            _add_seed_flag(p)
        if Flags.OUT in command.flags:
            _add_out_flags(p, command.name)
        if Flags.ROBOT in command.flags:
            _add_robot_flags(p)
        if Flags.BOX in command.flags:
            _add_box_flags(p)
        p.set_defaults(command_spec=command, command_parser=p)
    return parser


def _naming_the_flag(message: str, parser: argparse.ArgumentParser, argv: Sequence[str]) -> str:
    """``message`` prefixed with the flag given on the command line whose field it names.

    Parameter errors name the field (``invalid `n_links` = 2: ...``); the user typed a flag.
    A message that already names its flag (``--box: FILE: ...``) is returned as it is.
    """
    if message.startswith("--"):
        return message
    fields = re.findall(r"`([^`]+)`", message)
    if not fields:
        return message
    field = re.sub(r"\[\d+\]$", "", fields[0].rsplit(".", 1)[-1])
    for action in parser._actions:
        if field not in (action.dest, _FIELD_OF_FLAG.get(action.dest)):
            continue
        for option in action.option_strings:
            if any(tok == option or tok.startswith(option + "=") for tok in argv):
                return f"{option}: {message}"
    return message


def _run(argv: Sequence[str]) -> int:
    args = build_parser().parse_args(argv)
    command: Command[Any] = args.command_spec
    try:
        ctx = _context(args, command)
        if Flags.OUT in command.flags:
            check_out_dir(ctx.out, overwrite=ctx.overwrite)
        mcap = getattr(args, "mcap_out", False)
        if mcap and importlib.util.find_spec("mcap_ros2") is None:
            raise OutputError("--mcap needs the [ros] extra: pip install 'hydrus-pivot[ros]'")
        result = command.run(args, ctx)
        if mcap:
            from .rosbag import write_mcap

            write_mcap(ctx.out)
        # The run folder is complete: an interrupt from here on must not turn the run's
        # result into 130 (nor print a traceback at the interpreter's exit).
        _ignore_signals()
        report = command.summary(result, args, ctx)
    except OutputError as e:
        print(f"hydrus-pivot: error: {e}", file=sys.stderr)
        return 2
    except InvalidParamsError as e:
        message = _naming_the_flag(str(e), args.command_parser, argv)
        print(f"hydrus-pivot: error: {message}", file=sys.stderr)
        return 2
    except (HydrusError, OSError) as e:
        print(f"hydrus-pivot: error: {e}", file=sys.stderr)
        return 1
    print_report(report)
    sys.stdout.flush()
    return report.exit_code


#: The signals a run stops on, and what the command line calls each.
_STOPS = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}


def _on_sigterm(signum: int, frame: object) -> None:
    raise Interrupted("", "SIGTERM")


def _ignore_signals() -> None:
    """From here on SIGINT and SIGTERM change nothing (in the main thread only)."""
    if threading.current_thread() is threading.main_thread():
        for sig in _STOPS:
            signal.signal(sig, signal.SIG_IGN)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hydrus-pivot``; returns the exit code (:data:`EXIT_CODES`).

    Bad command lines exit through argparse (``SystemExit(2)``). Ctrl-C prints one line and
    returns 130, SIGTERM likewise with 143, both leaving no partial run folder behind; once the
    run folder is complete both are ignored. A closed standard output (``hydrus-pivot model |
    head -1``) ends quietly. Called with ``argv`` (in-process, e.g. from tests) the signal
    handlers are restored when it returns; as the process's own entry point they stay ignored
    until it exits.
    """
    own = argv is None
    argv = list(sys.argv[1:] if argv is None else argv)
    main_thread = threading.current_thread() is threading.main_thread()
    saved = {sig: signal.getsignal(sig) for sig in _STOPS} if main_thread else {}
    try:
        if main_thread:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            signal.signal(signal.SIGTERM, _on_sigterm)
        return _run(argv)
    except KeyboardInterrupt as e:
        terminated = getattr(e, "signal_name", "SIGINT") == "SIGTERM"
        detail = f": {e}" if str(e) else ""
        word = "terminated" if terminated else "interrupted"
        print(f"hydrus-pivot: {word}{detail}", file=sys.stderr)
        return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
    except BrokenPipeError:
        # The reader went away (e.g. `| head -1`): not an error. Point stdout at /dev/null so
        # that the interpreter's final flush does not fail again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    finally:
        if own:
            _ignore_signals()
        else:
            for sig, handler in saved.items():
                signal.signal(sig, handler)


if __name__ == "__main__":
    sys.exit(main())
