"""The pivot force plan (paper Sec. V, eq. (7)-(11), Alg. 1) for a box other than the paper's.

At every box angle from 0 to 90 degrees a small QP finds the grasp force f_R that, with the
ground's force f_e, holds the box in equilibrium inside the ground's friction cone, keeping
f_R small and smooth. Change the box or the planner weights and look at the peak forces: the
robot must lift the peak and its end effectors must squeeze hard enough not to slip.

Usage: python examples/force_plan_other_box.py [OUT_DIR]
Writes OUT_DIR/plan.npz and OUT_DIR/plan.png and prints one summary line.
"""

from __future__ import annotations

import sys

import hydrus_pivot as hp
from hydrus_pivot import plots
from hydrus_pivot.rundir import script_out_dir


def main() -> None:
    out = script_out_dir(__doc__)
    out.mkdir(parents=True, exist_ok=True)

    # A shorter, thicker, lighter box on a grippier floor (lengths in m, mass in kg).
    box = hp.BoxParams(length=0.8, width=0.2, height=0.3, mass=0.8, mu=0.6, grasp_from_end=0.05)
    # The QP weights of eq. (11): reward on the friction residual, penalty on |f_R| and on its
    # change between steps.
    weights = hp.PlannerWeights(v_eps=1.0)
    plan = hp.plan_pivot(box, step_deg=1.0, weights=weights)
    plan.to_npz(out / "plan.npz")
    png = plots.plot_plan(plan, out / "plan.png")
    print(f"plot: {png}", file=sys.stderr)

    s = plan.summary()
    print(
        f"force_plan_other_box: box={box.length:.3f}x{box.width:.3f}x{box.height:.3f}m "
        f"mass_kg={box.mass:.3f} mu={box.mu:.3f} grasp_from_end_m={box.grasp_from_end:.3f} "
        f"steps={len(plan)} peak_grasp_force_n={s['peak_grasp_force_n']:.4f} "
        f"at_deg={s['peak_grasp_force_angle_deg']:.1f} peak_lift_n={s['peak_lift_force_n']:.4f} "
        f"box_weight_n={s['box_weight_n']:.4f} peak_squeeze_n={s['peak_squeeze_force_n']:.4f} "
        f"min_cone_margin_n={s['min_cone_margin_n']:.4f}"
    )


if __name__ == "__main__":
    main()
