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
from ..commands import Command, Context, Flags, Report

__all__ = ["COMMAND"]


@dataclass
class _Result:
    rows: list[Limits]
    paper: Limits
    wall_s: float


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: the CPU count)"
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="only the paper's cross-section and μ (lengths 0.6-2.0 m): 6 shapes",
    )


def _run(args: argparse.Namespace, ctx: Context) -> _Result:
    if args.workers is not None and args.workers < 1:
        from ..errors import InvalidParamsError

        raise InvalidParamsError(f"invalid `--workers` = {args.workers}: must be >= 1")
    t0 = time.perf_counter()
    grid = dict(DEFAULT_GRID)
    if args.quick:
        grid["section"], grid["mu"] = (0.26,), (0.5,)
    rows = envelope(
        ctx.robot,
        lengths=grid["length"],
        sections=grid["section"],
        mus=grid["mu"],
        workers=args.workers,
    )
    paper = limits(ctx.robot, _core.BoxParams.paper())
    wall = time.perf_counter() - t0
    write_envelope(rows, ctx.out, ctx.robot, overwrite=ctx.overwrite, wall_s=wall)
    return _Result(rows, paper, wall)


def _summary(result: _Result, args: argparse.Namespace, ctx: Context) -> Report:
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


COMMAND: Command[_Result] = Command(
    "capability",
    "what the robot can lift and what it can pivot, over box shapes",
    Flags.ROBOT | Flags.OUT,
    _arguments,
    _run,
    _summary,
    description=(
        "The capability envelope: for each box shape of the grid (length 0.6-2.0 m, square "
        "cross-section 0.15-0.40 m, box-ground mu 0.3-1.0) the largest mass the robot can lift "
        "(grasped at the box's centre of mass, held in static hover) and pivot (the force plan "
        "and a grasp feasible at every step), by bisection to 10 g, with the constraint that "
        "binds. Writes capability.json, capability.parquet (one row per shape) and "
        "capability.png (max mass against length, the pivot/lift ratio, binding reasons as "
        "markers)."
    ),
)
