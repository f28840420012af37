"""``hydrus-pivot capability``: the capability envelope (what the robot lifts and pivots).

Runs :func:`hydrus_pivot.capability.envelope` over the default grid of box shapes (lengths
0.6-2.0 m, square cross-sections 0.15-0.40 m, μ 0.3-1.0) in worker processes and writes
``capability.json``, ``capability.parquet`` and ``capability.png`` into the run folder.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

from .. import _core
from ..capability import DEFAULT_GRID, Limits, envelope, limits, write_envelope
from ..commands import Command, Context, Flags, Report, add_number

__all__ = ["COMMAND", "EnvelopeRun", "run"]


@dataclass
class EnvelopeRun:
    """The envelope's rows, the paper box shape's limits and the wall time, s."""

    rows: list[Limits]
    paper: Limits
    wall_s: float


def run(
    robot: _core.RobotParams | None = None, *, quick: bool = False, workers: int | None = None
) -> EnvelopeRun:
    """The envelope over the default grid (``quick``: the paper's section and μ only).

    Args:
        robot: Robot parameters (default: the HYDRUS quad).
        quick: Only the lengths, at the paper's 0.26 m cross-section and μ = 0.5.
        workers: Worker processes (default: the CPU count).
    """
    robot = robot or _core.RobotParams.hydrus()
    t0 = time.perf_counter()
    grid = dict(DEFAULT_GRID)
    if quick:
        grid["section"], grid["mu"] = (0.26,), (0.5,)
    rows = envelope(
        robot, lengths=grid["length"], sections=grid["section"], mus=grid["mu"], workers=workers
    )
    paper = limits(robot, _core.BoxParams.paper())
    return EnvelopeRun(rows, paper, time.perf_counter() - t0)


def _arguments(p: argparse.ArgumentParser) -> None:
    add_number(
        p,
        "--workers",
        "worker processes",
        lo=1,
        hi=256,
        integer=True,
        default=None,
        default_text="the CPU count",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="only the paper box cross section and μ, lengths 0.6 to 2.0 m: 6 shapes",
    )


def _run(args: argparse.Namespace, ctx: Context) -> EnvelopeRun:
    """what the robot can lift and what it can pivot, over box shapes

    The capability envelope: for each box shape of the grid (length 0.6 to 2.0 m, square
    cross section 0.15 to 0.40 m, box ground mu 0.3 to 1.0) the largest mass the robot can
    lift (grasped at the box's centre of mass, held in static hover) and pivot (the force
    plan and a grasp feasible at every step), by bisection to 10 g, with the constraint that
    binds. Writes capability.json, capability.parquet (one row per shape) and capability.png
    (max mass against length, the pivot over lift ratio, binding reasons as markers).
    """
    workers = None if args.workers is None else int(args.workers)
    result = run(ctx.robot, quick=args.quick, workers=workers)
    write_envelope(result.rows, ctx.out, ctx.robot, overwrite=ctx.overwrite, wall_s=result.wall_s)
    return result


def _summary(result: EnvelopeRun, args: argparse.Namespace, ctx: Context) -> Report:
    p = result.paper
    return Report(
        f"Capability envelope of the HYDRUS {ctx.robot.n_links}-link robot "
        f"({len(result.rows)} box shapes)",
        [
            ("paper box: lift", f"{p.lift_kg:.2f} kg (binds: {p.lift_binding})"),
            ("paper box: pivot", f"{p.pivot_kg:.2f} kg (binds: {p.pivot_binding})"),
            ("pivot / lift", f"{p.ratio:.2f} (the paper's payload bound: 1.2 kg)"),
            ("wall time", f"{result.wall_s:.1f} s"),
        ],
        notes=[f"wrote {ctx.out}/ capability.json, capability.parquet, capability.png"],
    )


COMMAND: Command[EnvelopeRun] = Command(
    "capability", Flags.ROBOT | Flags.OUT, _arguments, _run, _summary
)
