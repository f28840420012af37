"""Instructions per physics step and per mission tick, by stage (`make profile`).

Runs the `pivot_step` example (crates/hydrus_sim/examples/pivot_step.rs: the pivot mission's
grasp of the paper box, rotors at 80 % of hover, open loop) under callgrind twice, for
``SHORT`` and ``LONG`` steps, and divides the difference of each stage's inclusive instruction
count by the difference of steps: the set-up (grasp optimizer, world build) cancels, and the
counts do not move with the machine's load as wall-clock times do. The `mission_tick` example
(the default mission flown tick by tick) is counted the same way over the pivot's first 5 s, so
the controller's share of a tick stands next to the world's step. Prints markdown tables.

Needs valgrind (callgrind_annotate) and release builds of the examples (built here).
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


#: The mission's tick (the `mission_tick` example: the default pivot mission flown by hand,
#: one controller update and one world step a tick), counted between 7,000 and 12,000 ticks:
#: the pivot's first 5 s, the box carried in flight.
MISSION_SHORT, MISSION_LONG = 7000, 12000

MISSION_STAGES = {
    "world step (World::step)": "hydrus_sim::world::World::step",
    "controller update (MissionController)": "MissionController as hydrus_core::control::Contr",
    "  flight controller tick": "FlightController::tick",
    "    model refresh and gain redesign": "FlightController::update_model",
    "      LQI gain redesign (15 Hz)": "LqiDesigner::design",
    "  actuator watch's statics solve": "FlightController::equilibrium_thrust",
    "  fault monitor": "FaultMonitor::observe",
}


def _counts(
    example: str, lengths: tuple[int, int], extra: list[str]
) -> dict[int, list[tuple[int, str]]]:
    """callgrind's inclusive listing of `example` run for each of `lengths` (its first argument)."""
    subprocess.run(
        ["cargo", "build", "--locked", "--release", "-q", "-p", "hydrus_sim", "--example", example],
        cwd=ROOT,
        check=True,
    )  # fmt: skip
    exe = ROOT / "target" / "release" / "examples" / example
    counts = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in lengths:
            out = Path(tmp) / f"callgrind.{n}"
            subprocess.run(
                ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", str(exe), str(n),
                 *extra],
                capture_output=True,
                check=True,
            )  # fmt: skip
            counts[n] = _inclusive(out)
    return counts


def _table(
    counts: dict[int, list[tuple[int, str]]],
    lengths: tuple[int, int],
    stages: list[tuple[str, str]],
    reference: int,
    unit: str,
) -> list[str]:
    """Rows `| stage | instructions per unit | share of stages[reference] |`."""
    short, long = lengths
    per = {
        name: (_stage(counts[long], needle) - _stage(counts[short], needle)) / (long - short)
        for name, needle in stages
    }
    ref_name = stages[reference][0]
    ref = per[ref_name] or 1.0
    lines = [
        f"| stage | instructions per {unit} | share of {ref_name.split(' (')[0]} |",
        "|---|---:|---:|",
    ]
    lines += [
        f"| {name} | {value:,.0f} | {100 * value / ref:.0f} % |" for name, value in per.items()
    ]
    return lines


def profile() -> str:
    """The markdown tables of instructions per physics step and per mission tick by stage."""
    if shutil.which("valgrind") is None or shutil.which("callgrind_annotate") is None:
        return "valgrind (callgrind) is not installed: no profile"
    step = _counts("pivot_step", (SHORT, LONG), ["1"])
    mission = _counts("mission_tick", (MISSION_SHORT, MISSION_LONG), [])
    lines = [
        f"### Instructions per physics step of the grasped pivot scene (callgrind, "
        f"({LONG} − {SHORT}) steps)",
        "",
        *_table(step, (SHORT, LONG), STAGES, 1, "step"),
        "",
        "Inclusive counts: a stage holds what it calls (the solver's set-up runs some of its "
        "passes; memset is counted in whichever stage calls it as well).",
        "",
        f"### Instructions per tick of the default mission in the pivot (callgrind, "
        f"({MISSION_LONG} − {MISSION_SHORT}) ticks)",
        "",
        *_table(mission, (MISSION_SHORT, MISSION_LONG), list(MISSION_STAGES.items()), 0, "tick"),
        "",
        "The box carried in flight (no feet on the ground: fewer contacts than the grasped "
        "scene above). The controller's share of a tick is its row over the world's step.",
    ]
    return "\n".join(lines)


def main() -> int:
    print(profile())
    return 0


if __name__ == "__main__":
    sys.exit(main())
