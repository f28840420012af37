"""Pivot a heavier, grippier box than the paper's, end to end (paper Sec. VII-C).

The mission plans the grasp force over the pivot, picks the grasp configuration, places the
robot at the box's far end and flies take-off, hover, pivot, release and retreat in the
simulator. Change the box below (or the mission keywords of ``pivot.run``) and run again.

Usage: python examples/pivot_changed_box.py [OUT_DIR]
Writes OUT_DIR/run (metrics.json, trajectory.npz, plan.npz, grasp.json, *.png, run.rrd) and
prints one summary line.
"""

from __future__ import annotations

import sys

import hydrus_pivot as hp
from hydrus_pivot.experiments import pivot
from hydrus_pivot.rundir import script_out_dir


def main() -> None:
    out = script_out_dir(__doc__)

    # The paper's box is 1.08 x 0.26 x 0.26 m, 1.06 kg, mu = 0.5 on the ground. Make it 25 %
    # heavier and put it on a grippier floor. Every field of BoxParams can be replaced.
    box = hp.BoxParams.paper().replace(mass=1.3, mu=0.6)

    # Same seed, same trajectory (bit-identical). downwash_gain=0 switches the rotor wake on
    # the box off; compensation=False / admittance=False are the paper's ablations.
    result = pivot.run(box=box, seed=0)
    run_dir = result.save(out / "run")
    print(f"run folder: {run_dir}", file=sys.stderr)

    m = result.metrics
    print(
        f"pivot_changed_box: box_mass_kg={box.mass:.2f} mu={box.mu:.2f} "
        f"success={m['success']} final_angle_deg={m['final_box_angle_deg']:.2f} "
        f"max_force_error_n={m['max_force_error_n']:.3f} "
        f"pivot_slip_mm={1e3 * m['pivot_slip_m']:.3f} max_thrust_n={m['max_thrust_n']:.2f}"
    )


if __name__ == "__main__":
    main()
