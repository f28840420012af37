"""Experiment A (paper Sec. VII-A): contact-wrench compensation when a payload is grasped.

The robot hovers at 1 m; at 5 s a bar of ``payload_mass`` appears between its end effectors and
at 15 s it is released. The run is made twice, with and without telling the flight controller
the bar's weight (the compensation of Sec. III-B). Without it only the integrators react and
the robot drops and then jumps; with it the position barely moves.

Usage: python examples/experiment_a_compensation.py [OUT_DIR]
Writes OUT_DIR/run (metrics.json, trajectory.npz, compensation.png) and prints one summary line.
"""

from __future__ import annotations

import sys

from hydrus_pivot.experiments import compensation
from hydrus_pivot.rundir import script_out_dir


def main() -> None:
    out = script_out_dir(__doc__)

    # Try a heavier payload, another hover height (height=...) or other event times
    # (attach_time=..., release_time=...).
    payload_mass = 0.5  # kg
    result = compensation.run(payload_mass=payload_mass, seed=0)
    run_dir = result.save(out / "run")
    print(f"run folder: {run_dir}", file=sys.stderr)

    modes = result.metrics["modes"]
    comp, unc = modes["compensated"], modes["uncompensated"]
    print(
        f"experiment_a: payload_kg={payload_mass:.2f} goal_met={result.metrics['goal_met']} "
        f"drift_attach_mm comp={1e3 * comp['drift_attach_m']:.1f} "
        f"uncomp={1e3 * unc['drift_attach_m']:.1f} "
        f"drift_release_mm comp={1e3 * comp['drift_release_m']:.1f} "
        f"uncomp={1e3 * unc['drift_release_m']:.1f}"
    )


if __name__ == "__main__":
    main()
