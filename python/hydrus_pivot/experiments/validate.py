"""``hydrus-pivot validate``: the physics cross-checked against closed forms and MuJoCo.

Runs :func:`hydrus_pivot.validate.run` (the reduced set with ``--quick``) and writes the
report into the run folder: ``validation.md``, ``validation.json`` and the plots. The exit code
is 0 when every check ran (MuJoCo installed) and passed, and 3 otherwise: a check that did not run
is named as such, and the suite is then incomplete.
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
    """cross-check the physics against closed forms and MuJoCo, as a report

    Runs the validation checks (quasi-static pivot, onset of sliding, tipping, free flight,
    hover statics, downwash and ground effect) in hydrus_pivot's world and in MuJoCo (when
    installed: pip install .[validate]) against closed forms. Writes validation.md (a table
    per check with the tolerances and their reasons), validation.json and one PNG per check
    with a plot. Exits 3 if a check fails or did not run (the suite is complete only with
    MuJoCo).
    """
    v = run(quick=args.quick)
    return v, write(v, ctx.out, overwrite=ctx.overwrite)


def _summary(
    result: tuple[Validation, list[str]], args: argparse.Namespace, ctx: Context
) -> Report:
    v, files = result
    rows = [
        (
            c.title,
            f"{sum(r.passed for r in c.rows)}/{len(c.rows)} {'pass' if c.passed else 'FAIL'}"
            if c.ran
            else f"not run (MuJoCo {c.mujoco})",
        )
        for c in v.checks
    ]
    rows.append(("MuJoCo", v.mujoco_version or "not installed (pip install .[validate])"))
    return Report(
        f"Physics validation ({'quick' if v.quick else 'full'}): {v.status()} "
        f"in {v.wall_time_s:.1f} s",
        rows,
        notes=[f"wrote {ctx.out}/{', '.join(files)}"]
        + [f"failed: {f}" for f in v.failures()]
        + [f"not run: {t}" for t in v.not_run()],
        exit_code=0 if v.ok else 3,
    )


COMMAND: Command[tuple[Validation, list[str]]] = Command(
    "validate", Flags.OUT, _arguments, _run, _summary
)
