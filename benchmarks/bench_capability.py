"""The capability envelope of the quad over the default grid of box shapes (18 shapes: lengths
0.6-2.0 m, square cross-sections 0.15-0.40 m, μ 0.3-1.0), in worker processes, and one shape."""

from __future__ import annotations

import os
import sys
import time

import hydrus_pivot as hp
from hydrus_pivot import capability

from common import Timing, table, timeit


def main() -> str:
    robot = hp.RobotParams.hydrus()
    rows: list[Timing] = [
        timeit("limits(), the paper box shape", lambda: capability.limits(robot), repeats=5)
    ]
    t0 = time.perf_counter()
    env = capability.envelope(robot)
    wall = time.perf_counter() - t0
    rows.append(Timing(f"envelope(), {len(env)} shapes", wall, wall, 1))
    paper = capability.limits(robot)
    lifts = [r.lift_kg for r in env]
    pivots = [r.pivot_kg for r in env]
    notes = (
        f"\n\nOn {os.cpu_count()} cores. Paper box shape: lift {paper.lift_kg:.2f} kg "
        f"({paper.lift_binding}), pivot {paper.pivot_kg:.2f} kg ({paper.pivot_binding}), "
        f"ratio {paper.ratio:.2f}. Over the grid: lift {min(lifts):.2f}-{max(lifts):.2f} kg, "
        f"pivot {min(pivots):.2f}-{max(pivots):.2f} kg."
    )
    return table("Capability envelope (quad)", rows, unit="ms") + notes


if __name__ == "__main__":
    print(main())
    sys.exit(0)
