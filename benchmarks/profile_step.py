"""Instructions per physics step of the grasped pivot scene, by stage (`make profile`).

Runs the `pivot_step` example (crates/hydrus_sim/examples/pivot_step.rs: the pivot mission's
grasp of the paper box, rotors at 80 % of hover, open loop) under callgrind twice, for
``SHORT`` and ``LONG`` steps, and divides the difference of each stage's inclusive instruction
count by the difference of steps: the set-up (grasp optimizer, world build) cancels, and the
counts do not move with the machine's load as wall-clock times do. Prints a markdown table.

Needs valgrind (callgrind_annotate) and a release build of the example (built here).
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHORT, LONG = 200, 2200

#: (stage, a substring of the function name in callgrind's inclusive listing). The largest
#: inclusive count among the lines whose function contains it is the stage's.
STAGES = [
    ("one tick of the open-loop run loop", "hydrus_sim::run::run_with"),
    ("World::step (actuators, aero, rapier, sensors, readout)", "hydrus_sim::world::World::step"),
    ("rapier PhysicsPipeline::step", "physics_pipeline::PhysicsPipeline::step"),
    ("  island solver set-up (staged_island_solver::init)", "staged_island_solver::init::"),
    ("  island solver passes (staged_island_solver::worker)", "worker::run_worker"),
    ("  narrow phase: contact manifolds", "NarrowPhase>::compute_contacts"),
    ("memset (every caller)", "__memset"),
    ("contact readout (hydrus_sim::world::contacts)", "hydrus_sim::world::contacts::"),
    ("trajectory recording", "hydrus_sim::trajectory::Trajectory::record"),
]

_LINE = re.compile(r"^\s*([\d,]+) \([^)]*\)\s+(.*)$")


def _inclusive(out_file: Path) -> list[tuple[int, str]]:
    """(inclusive Ir, 'file:function [object]') of every line of callgrind's listing."""
    text = subprocess.run(
        ["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(out_file)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    rows = []
    for line in text.splitlines():
        m = _LINE.match(line)
        if m:
            rows.append((int(m.group(1).replace(",", "")), m.group(2)))
    return rows


def _stage(rows: list[tuple[int, str]], needle: str) -> int:
    """The largest inclusive count of a function containing ``needle`` (recursion levels,
    marked ``'2``, left out)."""
    found = [ir for ir, where in rows if needle in where.split(":", 1)[-1] and "'2" not in where]
    return max(found, default=0)


def profile() -> str:
    """The markdown table of instructions per step by stage."""
    if shutil.which("valgrind") is None or shutil.which("callgrind_annotate") is None:
        return "valgrind (callgrind) is not installed: no profile"
    subprocess.run(
        ["cargo", "build", "--locked", "--release", "-q", "-p", "hydrus_sim", "--example",
         "pivot_step"],
        cwd=ROOT,
        check=True,
    )  # fmt: skip
    exe = ROOT / "target" / "release" / "examples" / "pivot_step"
    counts = {}
    with tempfile.TemporaryDirectory() as tmp:
        for steps in (SHORT, LONG):
            out = Path(tmp) / f"callgrind.{steps}"
            subprocess.run(
                ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", str(exe),
                 str(steps), "1"],
                capture_output=True,
                check=True,
            )  # fmt: skip
            counts[steps] = _inclusive(out)
    lines = [
        f"### Instructions per physics step of the grasped pivot scene (callgrind, "
        f"({LONG} − {SHORT}) steps)",
        "",
        "| stage | instructions per step | share of World::step |",
        "|---|---:|---:|",
    ]
    per_step = {
        name: (_stage(counts[LONG], needle) - _stage(counts[SHORT], needle)) / (LONG - SHORT)
        for name, needle in STAGES
    }
    world = per_step[STAGES[1][0]] or 1.0
    for name, value in per_step.items():
        lines.append(f"| {name} | {value:,.0f} | {100 * value / world:.0f} % |")
    lines += [
        "",
        "Inclusive counts: a stage holds what it calls (the solver's set-up runs some of its "
        "passes; memset is counted in whichever stage calls it as well).",
    ]
    return "\n".join(lines)


def main() -> int:
    print(profile())
    return 0


if __name__ == "__main__":
    sys.exit(main())
