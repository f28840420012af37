"""Running the checks and writing the report: ``validation.md``, ``validation.json`` and one
PNG per check that has a plot."""

from __future__ import annotations

import math
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..jsonio import write_json
from ..progress import progress_bar
from ..rundir import run_dir
from .checks import CHECKS, Check, Row, Setup

__all__ = ["Validation", "run", "write"]


@dataclass
class Validation:
    """The checks' results.

    Attributes:
        checks: One per check, in report order.
        quick: Whether the reduced set ran.
        mujoco_version: MuJoCo's version, or None when it did not run.
        wall_time_s: Wall time of the checks, s.
        setup: What was simulated.
    """

    checks: list[Check]
    quick: bool
    mujoco_version: str | None
    wall_time_s: float
    setup: Setup = field(default_factory=Setup)

    @property
    def passed(self) -> bool:
        """Every check that ran passed."""
        return all(c.passed for c in self.checks)

    @property
    def complete(self) -> bool:
        """Every check ran, with MuJoCo: the suite the report describes was run in full."""
        return self.mujoco_version is not None and all(c.ran for c in self.checks)

    @property
    def ok(self) -> bool:
        """Complete and passed: what exit code 0 means."""
        return self.complete and self.passed

    def not_run(self) -> list[str]:
        """The titles of the checks that did not run."""
        return [c.title for c in self.checks if not c.ran]

    def status(self) -> str:
        """One phrase: every check passed, or what failed and what did not run."""
        parts = []
        if not self.passed:
            parts.append("SOME CHECKS FAILED")
        if not self.complete:
            missing = len(self.not_run())
            parts.append(
                f"INCOMPLETE ({missing} check{'s' * (missing != 1)} not run"
                f"{', MuJoCo not installed' if self.mujoco_version is None else ''})"
            )
        return "; ".join(parts) or "every check passed"

    def failures(self) -> list[str]:
        """``"<check>: <quantity>"`` of every failing row."""
        return [f"{c.title}: {r.quantity}" for c in self.checks for r in c.rows if not r.passed]


def run(setup: Setup | None = None, *, quick: bool = False) -> Validation:
    """Runs every check (the reduced set with ``quick``), with a progress bar on a terminal."""
    setup = setup or Setup()
    mj = setup.mujoco()
    t0 = time.perf_counter()
    out: list[Check] = []
    with progress_bar("validate", unit="check") as progress:
        for i, check in enumerate(CHECKS):
            out.append(check(setup, quick))
            if progress is not None:
                progress(i + 1, len(CHECKS))
    return Validation(
        out, quick, None if mj is None else str(mj.__version__), time.perf_counter() - t0, setup
    )


def _num(x: float | None, digits: int = 6) -> str:
    if x is None:
        return "—"
    if isinstance(x, float) and math.isnan(x):
        return "NaN"
    if x == 0:
        return "0"
    return f"{x:.{digits}g}"


def _row_md(r: Row, mujoco: str) -> str:
    mj = _num(r.mujoco) if r.mujoco is not None else ("n/a" if mujoco != "ran" else "—")
    cells = [
        r.quantity.replace("|", "\\|"),  # a literal bar, not a cell border
        r.unit or "—",
        _num(r.closed),
        mj,
        _num(r.ours),
        _num(r.mujoco_error, 3),
        _num(r.ours_error, 3),
        _num(r.tolerance, 3),
        "pass" if r.passed else "**FAIL**",
    ]
    return "| " + " | ".join(cells) + " |"


def markdown(v: Validation) -> str:
    """The report as Markdown: a summary, then per check its method and its table."""
    status = v.status()
    mj = f"MuJoCo {v.mujoco_version}" if v.mujoco_version else "MuJoCo not installed"
    lines = [
        "# hydrus_pivot physics validation",
        "",
        f"{'Quick' if v.quick else 'Full'} run: {status}. {mj}; Python "
        f"{platform.python_version()}; {v.wall_time_s:.1f} s. Produced by "
        f"`hydrus-pivot validate{' --quick' if v.quick else ''}`.",
        "",
        "Errors are taken against the closed form (against MuJoCo where there is none). "
        "A row passes when every error is within its tolerance.",
        "",
        "| check | rows | result |",
        "|---|---|---|",
    ]
    for c in v.checks:
        ok = sum(r.passed for r in c.rows)
        result = "pass" if c.passed else "**FAIL**"
        if not c.rows:
            result = f"not run: MuJoCo {c.mujoco}"  # a check against MuJoCo alone
        lines.append(f"| {c.title} | {ok}/{len(c.rows)} | {result} |")
    for c in v.checks:
        lines += ["", f"## {c.title}", "", c.method, "", f"MuJoCo: {c.mujoco}.", ""]
        lines += [
            "| quantity | unit | closed form | MuJoCo | hydrus_pivot | MuJoCo error | "
            "hydrus_pivot error | tolerance | result |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        lines += [_row_md(r, c.mujoco) for r in c.rows]
        if c.notes:
            lines += [""] + [f"- {n}" for n in c.notes]
        if c.plot is not None:
            lines += ["", f"![{c.title}]({c.key}.png)"]
    return "\n".join(lines) + "\n"


def as_dict(v: Validation) -> dict[str, Any]:
    """The report as JSON-ready data."""
    return {
        "passed": v.passed,
        "complete": v.complete,
        "not_run": v.not_run(),
        "quick": v.quick,
        "mujoco_version": v.mujoco_version,
        "wall_time_s": v.wall_time_s,
        "checks": {
            c.key: {
                "title": c.title,
                "passed": c.passed,
                "mujoco": c.mujoco,
                "method": c.method,
                "notes": c.notes,
                "rows": [
                    {
                        "quantity": r.quantity,
                        "unit": r.unit,
                        "closed_form": r.closed,
                        "mujoco": r.mujoco,
                        "hydrus_pivot": r.ours,
                        "mujoco_error": r.mujoco_error,
                        "hydrus_pivot_error": r.ours_error,
                        "tolerance": r.tolerance,
                        "passed": r.passed,
                    }
                    for r in c.rows
                ],
            }
            for c in v.checks
        },
    }


def write(v: Validation, out: str | Path, *, overwrite: bool = False) -> list[str]:
    """Writes ``validation.md``, ``validation.json`` and the plots into the run folder ``out``
    (all or nothing, :func:`~hydrus_pivot.rundir.run_dir`); returns the file names."""
    names = ["validation.md", "validation.json"]
    with run_dir(out, overwrite=overwrite) as tmp:
        (tmp / "validation.md").write_text(markdown(v))
        write_json(tmp / "validation.json", as_dict(v))
        for c in v.checks:
            if c.plot is not None:
                c.plot(c, tmp / f"{c.key}.png")
                names.append(f"{c.key}.png")
    return names
