"""The command framework: what a ``hydrus-pivot`` subcommand declares (:class:`Command`), the
shared flag groups it takes (:class:`Flags`), what they resolve to (:class:`Context`), the
report it prints (:class:`Report`), and the helpers every command's flags use (numbers with
their unit, default and range)."""

from __future__ import annotations

import argparse
import enum
import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, TypeVar

import numpy as np

from .. import _core
from ..task import SQUEEZE_SAFETY

__all__ = [
    "JOINT_RANGE",
    "Command",
    "Context",
    "Flags",
    "Report",
    "add_mcap",
    "add_number",
    "add_squeeze_safety",
    "default_of",
    "fmt_array",
    "number",
]

R = TypeVar("R")

#: Joint angles are given in radians within one turn either way (the joint limits are tighter).
JOINT_RANGE = (-2 * math.pi, 2 * math.pi)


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

    Its help and description are its ``run`` function's docstring, as a click command's are:
    the first paragraph is the one line ``hydrus-pivot --help`` shows, the rest what
    ``hydrus-pivot <name> --help`` prints above the flags (what the command does and the
    files it writes). ``help``/``description`` given here take their place.

    Attributes:
        name: The subcommand (and the prefix of its default run folder).
        flags: The shared flag groups it takes.
        add_arguments: Adds its own flags to its subparser.
        run: Runs it from the parsed arguments and the context; writes the run folder.
        summary: The report of its result.
        help: One line for ``hydrus-pivot --help`` (default: from ``run``'s docstring).
        description: The text above the flags (default: from ``run``'s docstring).

    Raises:
        ValueError: Neither ``help`` nor a docstring of ``run`` says what the command does.
    """

    name: str
    flags: Flags
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, Context], R]
    summary: Callable[[R, argparse.Namespace, Context], Report]
    help: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        head, _, body = (inspect.getdoc(self.run) or "").partition("\n\n")
        if not self.help:
            object.__setattr__(self, "help", " ".join(head.split()))
        if not self.description:
            object.__setattr__(self, "description", " ".join(body.split()))
        if not self.help:
            raise ValueError(f"command {self.name!r}: its run function has no docstring")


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
    within: tuple[Any, str] | None = None,
) -> None:
    """Adds a numeric flag whose help ends in its unit, its default and its range.

    ``within=(ParamsClass, "field")`` takes ``lo`` and ``hi`` from the class's ``ranges()``
    (the range the parameter object enforces).

    The default is ``fn``'s default for the parameter named like the flag (``--step-deg`` ->
    ``step_deg``, or ``param``) when ``fn`` is given, else ``default``; ``default_text`` says it
    in words where the value is not a number (e.g. "the box's"). The help reads
    ``"<help>, <unit> (default X; lo <= x <= hi)"``.
    """
    if within is not None:
        lo, hi = within[0].ranges()[within[1]][:2]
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


def add_mcap(p: argparse.ArgumentParser) -> None:
    """``--mcap``: also write the run folder as a ROS 2 bag, ``run.mcap``
    (:func:`hydrus_pivot.rosbag.write_mcap`; needs the ``[ros]`` extra)."""
    p.add_argument(
        "--mcap",
        dest="mcap_out",
        action="store_true",
        help="also write run.mcap, the run as a ROS 2 bag (pip install 'hydrus-pivot[ros]')",
    )


def add_squeeze_safety(p: argparse.ArgumentParser) -> None:
    """``--squeeze-safety``: the factor of the planned squeeze over |f_R| / (2 μ_ee)."""
    add_number(
        p,
        "--squeeze-safety",
        "safety factor of each end effector's squeeze over |f_R| / (2 μ_ee), dimensionless; "
        "the default is the pivot mission's",
        lo=1.0,
        hi=100.0,
        default=SQUEEZE_SAFETY,
    )
