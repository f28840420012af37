"""Experiment B (paper Sec. VI-B, VII-B): admittance control with K_x = 0, a "human" pushes.

The robot hovers holding a light bar (a free body held by the squeeze's friction). A scripted
force of ``force`` N pushes the bar along +x for 3 s, later along -x. With the admittance the
robot moves at v = f / D_x and stays where it is left; with the position controller alone it
pushes back and returns.

Usage: python examples/experiment_b_admittance.py [OUT_DIR]
Writes OUT_DIR/run (metrics.json, trajectory.npz, admittance.png) and prints one summary line.
"""

from __future__ import annotations

import sys

from hydrus_pivot.experiments import admittance
from hydrus_pivot.rundir import script_out_dir


def main() -> None:
    out = script_out_dir(__doc__)

    force = 3.0  # N, the push
    damping = 20.0  # N s/m, the admittance damping D_x: the expected speed is force / damping
    result = admittance.run(force=force, damping=damping, seed=0)
    run_dir = result.save(out / "run")
    print(f"run folder: {run_dir}", file=sys.stderr)

    adm = result.metrics["modes"]["admittance"]
    pos = result.metrics["modes"]["position"]
    print(
        f"experiment_b: force_n={force:.2f} damping_nspm={damping:.2f} "
        f"goal_met={result.metrics['goal_met']} "
        f"velocity_mps={adm['steady_velocity_mps']:.4f} "
        f"expected_mps={adm['expected_velocity_mps']:.4f} "
        f"return_mm={1e3 * adm['return_m']:.1f} "
        f"position_only_return_mm={1e3 * pos['return_m']:.1f}"
    )


if __name__ == "__main__":
    main()
