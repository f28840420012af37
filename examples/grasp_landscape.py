"""The grasp configuration optimizer (paper Sec. IV, eq. (3)-(6)) and its landscape plot.

Plans the pivot's grasp force for the paper's box, then scores every mirror-symmetric joint
vector q = (a, b, a) whose end-effector spheres touch both side faces: thrust variance, control
authority and joint torques under the plan's worst load. Change the weights, the grid
resolution or ``symmetric=False`` (the asymmetric search, a heat map) and compare.

Usage: python examples/grasp_landscape.py [OUT_DIR]
Writes OUT_DIR/grasp_landscape.png and OUT_DIR/grasp.json and prints one summary line.
"""

from __future__ import annotations

import json
import sys

import hydrus_pivot as hp
from hydrus_pivot import plots
from hydrus_pivot.rundir import script_out_dir


def main() -> None:
    out = script_out_dir(__doc__)
    out.mkdir(parents=True, exist_ok=True)

    robot = hp.RobotParams.hydrus()  # the lab's quad with the two end effectors
    box = hp.BoxParams.paper()
    plan = hp.plan_pivot(box)
    # The score weights (all 1 by default); e.g. authority=3.0 favours control authority.
    weights = hp.GraspWeights(thrust_var=1.0, authority=1.0, torque_sum=1.0, torque_var=1.0)
    result = hp.optimize_grasp(robot, box, plan, weights=weights, resolution_deg=0.5)

    png = plots.plot_grasp(result, out / "grasp_landscape.png")
    (out / "grasp.json").write_text(json.dumps(result.summary(), indent=2) + "\n")
    print(f"plot: {png}", file=sys.stderr)

    best = result.best()
    q = ", ".join(f"{v:.2f}" for v in result.q_best_deg)
    thrust = best["hover_thrust_n"]
    print(
        f"grasp_landscape: q_best_deg=({q}) feasible={result.counts()['feasible']}/{len(result)} "
        f"score={result.score_best:.4f} thrust_n=[{min(thrust):.2f}, {max(thrust):.2f}] "
        f"max_joint_torque_nm={max(abs(t) for t in best['joint_torque_nm']):.3f}"
    )


if __name__ == "__main__":
    main()
