"""Matplotlib figures written as PNG (headless: the Agg backend, no window ever opens)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

if TYPE_CHECKING:
    from .planning import PivotPlan

__all__ = ["plot_plan"]


def plot_plan(plan: PivotPlan, path: str | Path) -> Path:
    """The force plan versus box angle: grasp and ground forces, ε and both cone margins.

    Args:
        plan: A :class:`~hydrus_pivot.planning.PivotPlan`.
        path: Where to write the PNG.

    Returns:
        The path written.
    """
    deg = plan.angle_deg
    box = plan.inputs["box"]
    mg = float(box["mass"]) * float(plan.inputs["gravity"])
    summary = plan.summary()
    fig, axes = plt.subplots(3, 1, figsize=(8, 9.5), sharex=True, constrained_layout=True)
    ax = axes[0]
    ax.plot(deg, plan.grasp_force[:, 0], label=r"$f_{R,x}$ grasp (horizontal)", color="C0")
    ax.plot(deg, plan.grasp_force[:, 1], label=r"$f_{R,z}$ grasp (lift)", color="C1")
    ax.plot(
        deg,
        np.hypot(plan.grasp_force[:, 0], plan.grasp_force[:, 1]),
        "--",
        label=r"$|f_R|$",
        color="C1",
        alpha=0.6,
    )
    ax.axhline(mg, color="k", lw=0.8, ls=":", label=f"box weight {mg:.2f} N")
    ax.set_ylabel("force on the box by the robot [N]")
    ax.set_title(
        f"Pivot force plan: box {box['length']}x{box['width']}x{box['height']} m, "
        f"{box['mass']} kg, μ = {plan.inputs['mu']}"
    )
    ax = axes[1]
    ax.plot(deg, plan.ground_force[:, 0], label=r"$f_{e,x}$ ground (friction)", color="C2")
    ax.plot(deg, plan.ground_force[:, 1], label=r"$f_{e,z}$ ground (normal)", color="C3")
    ax.set_ylabel("force on the box by the ground [N]")
    ax = axes[2]
    ax.plot(deg, plan.friction_residual, label=r"friction residual $\varepsilon$", color="C4")
    ax.plot(deg, plan.cone_margin[:, 0], ":", label=r"$-f_{e,x} + \mu f_{e,z}$", color="C5")
    ax.plot(deg, plan.cone_margin[:, 1], "--", label=r"$f_{e,x} + \mu f_{e,z}$", color="C6")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_ylabel("friction-cone margin [N]")
    ax.set_xlabel(r"box angle $\theta$ [deg]")
    turn = summary["com_over_pivot_angle_deg"]
    for a in axes:
        if np.isfinite(turn):
            a.axvline(turn, color="grey", lw=0.8, ls="--")
        a.grid(alpha=0.3)
        a.legend(loc="best", fontsize=8)
    if np.isfinite(turn):
        axes[0].annotate(
            f"CoM over the pivot edge ({turn:.0f}°)",
            xy=(turn, mg * 0.5),
            xytext=(turn - 40, mg * 0.75),
            fontsize=8,
            arrowprops={"arrowstyle": "->", "color": "grey"},
        )
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
