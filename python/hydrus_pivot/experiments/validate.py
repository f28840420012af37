"""``hydrus-pivot validate``: the physics cross-checked against closed forms and MuJoCo.

Runs :func:`hydrus_pivot.validate.run` (the reduced set with ``--quick``) and writes the
report into the run folder: ``validation.md``, ``validation.json`` and the plots. The exit code
is 0 when every check passes and 3 otherwise.
"""

from __future__ import annotations

import argparse

from ..commands import Command, Context, Flags, Report
from ..validate import Validation, run, write

__all__ = ["COMMAND"]


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--quick",
        action="store_true",
        help="the reduced set of checks (under a minute on two cores)",
    )


def _run(args: argparse.Namespace, ctx: Context) -> tuple[Validation, list[str]]:
    v = run(quick=args.quick)
    return v, write(v, ctx.out, overwrite=ctx.overwrite)


def _summary(
    result: tuple[Validation, list[str]], args: argparse.Namespace, ctx: Context
) -> Report:
    v, files = result
    rows = [
        (c.title, f"{sum(r.passed for r in c.rows)}/{len(c.rows)} {'pass' if c.passed else 'FAIL'}")
        for c in v.checks
    ]
    rows.append(("MuJoCo", v.mujoco_version or "not installed (pip install .[validate])"))
    return Report(
        f"Physics validation ({'quick' if v.quick else 'full'}): "
        f"{'every check passed' if v.passed else 'FAILED'} in {v.wall_time_s:.1f} s",
        rows,
        notes=[f"wrote {ctx.out}/{', '.join(files)}"] + [f"failed: {f}" for f in v.failures()],
        exit_code=0 if v.passed else 3,
    )


COMMAND: Command[tuple[Validation, list[str]]] = Command(
    "validate",
    "cross-check the physics against closed forms and MuJoCo, as a report",
    Flags.OUT,
    _arguments,
    _run,
    _summary,
    description=(
        "Runs the validation checks (quasi-static pivot, onset of sliding, tipping, free "
        "flight, hover statics, downwash and ground effect) in hydrus_pivot's world and in "
        "MuJoCo (when installed: pip install .[validate]) against closed forms. Writes "
        "validation.md (a table per check with the tolerances and their reasons), "
        "validation.json and one PNG per check with a plot. Exits 3 if a check fails."
    ),
)
