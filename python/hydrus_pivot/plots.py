"""Matplotlib figures written as PNG (headless: the Agg backend, no window ever opens)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes

from ._core import PHASES
from .experiments.common import RunResult, phase_index

if TYPE_CHECKING:
    from .grasp import GraspResult
    from .planning import PivotPlan

__all__ = [
    "plot_admittance",
    "plot_compensation",
    "plot_grasp",
    "plot_hover",
    "plot_pivot",
    "plot_plan",
]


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


def _events(ax: Axes, times: list[float], labels: list[str]) -> None:
    for t, label in zip(times, labels, strict=True):
        ax.axvline(t, color="k", lw=0.8, ls="--")
        ax.annotate(
            label,
            xy=(t, 1.0),
            xycoords=("data", "axes fraction"),
            fontsize=8,
            xytext=(3, -12),
            textcoords="offset points",
        )


def plot_compensation(result: RunResult, cog: np.ndarray, path: str | Path) -> Path:
    """Experiment A: position error and rotor thrust versus time, both modes, events marked."""
    inputs = result.inputs
    events = [inputs["attach_time"], inputs["release_time"]]
    labels = [f"grasp {inputs['payload_mass']} kg bar", "release"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True, constrained_layout=True)
    colors = {"compensated": "C0", "uncompensated": "C3"}
    for mode, traj in result.trajectories.items():
        t = traj["time"]
        d = traj["robot_position"] - cog
        axes[0].plot(t, np.linalg.norm(d, axis=1) * 100, color=colors[mode], label=mode)
        axes[1].plot(t, d[:, 2] * 100, color=colors[mode], label=f"{mode}: z")
    for i, style in enumerate(["-", "--", "-.", ":"]):
        for mode, traj in result.trajectories.items():
            if i < traj["thrust"].shape[1]:
                axes[2].plot(
                    traj["time"],
                    traj["thrust"][:, i],
                    style,
                    color=colors[mode],
                    lw=0.9,
                    label=f"{mode}: rotor {i + 1}",
                )
    axes[0].set_ylabel("position error |p - p_ref| [cm]")
    axes[1].set_ylabel("height error [cm]")
    axes[2].set_ylabel("rotor thrust [N]")
    axes[2].set_xlabel("time [s]")
    m = result.metrics["modes"]
    axes[0].set_title(
        "Contact-wrench compensation: drift after grasp "
        f"{m['compensated']['drift_attach_m'] * 100:.1f} cm vs "
        f"{m['uncompensated']['drift_attach_m'] * 100:.1f} cm without"
    )
    for ax in axes:
        _events(ax, events, labels)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2, loc="upper right")
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_hover(result: RunResult, cog: np.ndarray, path: str | Path) -> Path:
    """Hover: position error per axis, tilt and rotor thrust versus time."""
    traj = result.trajectories["hover"]
    t = traj["time"]
    d = (traj["robot_position"] - cog) * 100
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True, constrained_layout=True)
    for k, name in enumerate("xyz"):
        axes[0].plot(t, d[:, k], label=name)
    axes[0].set_ylabel("CoG position error [cm]")
    if traj.get("joint_angle") is not None:
        for j in range(traj["joint_angle"].shape[1]):
            axes[1].plot(t, np.degrees(traj["joint_angle"][:, j]), label=f"joint {j + 1}")
    axes[1].set_ylabel("joint angle [deg]")
    for i in range(traj["thrust"].shape[1]):
        axes[2].plot(t, traj["thrust"][:, i], label=f"rotor {i + 1}")
    axes[2].set_ylabel("rotor thrust [N]")
    axes[2].set_xlabel("time [s]")
    m = result.metrics
    axes[0].set_title(
        f"Hover: RMS error {m['rms_error_m'] * 100:.2f} cm, max tilt {m['max_tilt_deg']:.1f} deg"
    )
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_admittance(result: RunResult, cog: np.ndarray, path: str | Path) -> Path:
    """Experiment B: position, velocity and measured force along x versus time, both modes."""
    inputs = result.inputs
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True, constrained_layout=True)
    colors = {"admittance": "C0", "position": "C3"}
    for mode, traj in result.trajectories.items():
        t = traj["time"]
        axes[0].plot(
            t, (traj["robot_position"][:, 0] - cog[0]) * 100, color=colors[mode], label=mode
        )
        axes[1].plot(t, traj["robot_velocity"][:, 0], color=colors[mode], label=mode)
        axes[2].plot(t, traj["ctrl_f_hat_x"], color=colors[mode], label=f"{mode}: measured f_x")
    v = inputs["force"] / inputs["damping"]
    for start, sign in inputs["pushes"]:
        end = start + inputs["push_duration"]
        for ax in axes:
            ax.axvspan(start, end, color="grey", alpha=0.15)
        axes[1].hlines(sign * v, start, end, colors="k", linestyles=":", label="f / D_x")
    axes[0].set_ylabel("x displacement [cm]")
    axes[1].set_ylabel("x velocity [m/s]")
    axes[2].set_ylabel("force on the robot, x [N]")
    axes[2].set_xlabel("time [s] (shaded: the human pushes the bar)")
    m = result.metrics["modes"]
    axes[0].set_title(
        f"Admittance (K_x = 0, D_x = {inputs['damping']} N s/m): velocity error "
        f"{m['admittance']['velocity_error_ratio'] * 100:.0f} %, return "
        f"{m['admittance']['return_m'] * 100:.1f} cm; position-only ends "
        f"{m['position']['final_offset_m'] * 100:.1f} cm from its start"
    )
    for ax in axes:
        ax.grid(alpha=0.3)
        handles, labels = ax.get_legend_handles_labels()
        uniq = dict(zip(labels, handles, strict=True))
        ax.legend(uniq.values(), uniq.keys(), fontsize=7, loc="upper right")
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


#: Shading of the mission phases in :func:`plot_pivot`: phase name -> (legend label, colour).
PHASE_COLORS = {
    "takeoff": ("take-off", "#f2d7a6"),
    "hover": ("hover", "#d8e8c8"),
    "pivot": ("admittance pivoting", "#cfe0f5"),
    "release": ("release", "#f0c8c8"),
    "retreat": ("retreat", "#e6e6e6"),
    "aborted": ("aborted", "#ff9a9a"),
}


def _shade_phases(ax: Axes, t: np.ndarray, phase: np.ndarray, labels: bool) -> None:
    p = phase.astype(int)
    edges = np.nonzero(np.diff(p))[0]
    starts = np.r_[0, edges + 1]
    ends = np.r_[edges, len(p) - 1]
    seen = set()
    for a, b in zip(starts, ends, strict=True):
        key = PHASES[p[a]]
        if key in PHASE_COLORS:
            name, color = PHASE_COLORS[key]
            label = name if labels and name not in seen else None
            seen.add(name)
            ax.axvspan(t[a], t[b], color=color, alpha=0.6, lw=0, label=label)


def plot_pivot(traj: dict[str, np.ndarray], path: str | Path, title: str = "") -> Path:
    """The paper's Fig. 7 for a run: (a) rotor thrust and PWM, (b) end-effector force and its
    deviation from the planner's target, (c) box angle true and estimated; phases shaded."""
    from .recording import thrust_to_pwm

    t, phase = traj["time"], traj["ctrl_phase"]
    fig, axes = plt.subplots(3, 1, figsize=(10, 10), sharex=True, constrained_layout=True)
    ax = axes[0]
    _shade_phases(ax, t, phase, labels=True)
    for i in range(traj["thrust"].shape[1]):
        ax.plot(t, traj["thrust"][:, i], lw=1.0, label=f"rotor {i + 1}")
    ax.set_ylabel("(a) rotor thrust [N]")
    lo, hi = ax.get_ylim()
    ax2 = ax.twinx()
    ax2.set_ylim(float(thrust_to_pwm(max(lo, 0.0))), float(thrust_to_pwm(hi)))
    ax2.set_ylabel("PWM duty [%] (lab's curve, 25.2 V)")
    ax.legend(fontsize=7, ncol=4, loc="upper left")
    ax = axes[1]
    _shade_phases(ax, t, phase, labels=False)
    for axis, color in (("x", "C0"), ("z", "C3")):
        ax.plot(t, traj[f"ctrl_f_hat_{axis}"], color=color, label=f"measured f_{axis}")
        ax.plot(t, traj[f"ctrl_f_plan_{axis}"], "--", color=color, label=f"planned f_{axis}")
    err = traj["ctrl_force_error"]
    ax.plot(t, err, color="k", lw=0.9, label="|f̂ − f_d| (pivoting)")
    ax.set_ylabel("(b) force on the end effectors [N]")
    ax.legend(fontsize=7, ncol=3, loc="lower left")
    ax = axes[2]
    _shade_phases(ax, t, phase, labels=False)
    ax.plot(t, np.degrees(traj["box_angle"]), color="C2", label="box angle (true)")
    # The estimate is the grasp point's angle about the pivot: meaningless once released.
    held = np.where(
        phase.astype(int) <= phase_index("release"), np.degrees(traj["ctrl_theta_est"]), np.nan
    )
    ax.plot(t, held, "--", color="C1", label="estimated from the robot (until the release)")
    ax.set_ylabel("(c) box angle [deg]")
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=7, loc="upper left")
    for a in axes:
        a.grid(alpha=0.3)
    if title:
        axes[0].set_title(title)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Start and end indices of the runs of True in a 1-D boolean array."""
    padded = np.r_[False, mask, False].astype(int)
    edges = np.flatnonzero(np.diff(padded))
    return list(zip(edges[::2], edges[1::2] - 1, strict=True))


def plot_grasp(result: GraspResult, path: str | Path) -> Path:
    """The grasp landscape: score terms over the free joint(s), infeasible regions shaded.

    One free joint (the symmetric quad): each weighted term and the total J versus the free
    joint, one line per contact branch (the dependent joint has up to two roots), feasible
    candidates solid, infeasible ones faint; grid values where no candidate is feasible are
    shaded. Two free joints (the asymmetric quad): a heat map of the best feasible J at each
    grid point (grey where none is feasible). Otherwise J versus the first free joint.

    Args:
        result: A :class:`~hydrus_pivot.grasp.GraspResult`.
        path: Where to write the PNG.

    Returns:
        The path written.
    """
    c = result.candidates
    w = result.inputs["weights"]
    feasible = np.asarray(c["feasible"])
    grid_point = np.asarray(c["grid_point"])
    free = result.free_joints
    q_deg = np.degrees(np.asarray(c["q"]))
    best = result.best_index
    title = (
        f"Grasp landscape ({'symmetric' if result.inputs['symmetric'] else 'asymmetric'}, "
        f"{result.inputs['resolution_deg']}°): best q = "
        + ", ".join(f"{v:.1f}" for v in result.q_best_deg)
        + f" deg, J = {result.score_best:.4f}"
    )
    path = Path(path)
    if len(free) == 2:
        gx, gy = (np.degrees(v) for v in result.grid_values)
        score = np.where(feasible, np.asarray(c["score"]), np.inf)
        best_at = np.full(len(gx) * len(gy), np.inf)
        np.minimum.at(best_at, grid_point, score)
        img = np.where(np.isfinite(best_at), best_at, np.nan).reshape(len(gx), len(gy))
        fig, ax = plt.subplots(figsize=(7.5, 6), constrained_layout=True)
        ax.set_facecolor("0.85")
        mesh = ax.pcolormesh(gy, gx, img, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label="best feasible score J (lower is better)")
        ax.plot(q_deg[best, free[1]], q_deg[best, free[0]], "r*", ms=14, label="best")
        ax.set_xlabel(f"q{free[1] + 1} [deg]")
        ax.set_ylabel(f"q{free[0] + 1} [deg]")
        ax.set_title(title, fontsize=9)
        ax.legend(loc="upper left", fontsize=8)
        fig.savefig(path, dpi=120)
        plt.close(fig)
        return path
    x = q_deg[:, free[0]] if free else np.zeros(len(feasible))
    series = [
        ("λ_var var(F_T)/s_var", w["thrust_var"] * np.asarray(c["term_var"])),
        ("−λ_mt mt_n(q)", -w["authority"] * np.asarray(c["term_mt"])),
        ("λ_sum τᵀτ/s_sum", w["torque_sum"] * np.asarray(c["term_sum"])),
        ("λ_τ var(τ)/s_τ", w["torque_var"] * np.asarray(c["term_tau"])),
        ("total J", np.asarray(c["score"])),
    ]
    # Branch of each candidate: its rank among the roots at the same grid point.
    dep = result.dependent_joints[0]
    order = np.lexsort((q_deg[:, dep], grid_point))
    rank = np.zeros(len(grid_point), dtype=int)
    for k in range(1, len(order)):
        if grid_point[order[k]] == grid_point[order[k - 1]]:
            rank[order[k]] = rank[order[k - 1]] + 1
    points = np.unique(grid_point)
    any_feasible = np.zeros(points.max() + 1 if len(points) else 1, dtype=bool)
    np.logical_or.at(any_feasible, grid_point, feasible)
    axis_x = np.full(any_feasible.shape, np.nan)
    axis_x[grid_point] = x
    fig, axes = plt.subplots(len(series), 1, figsize=(8, 11), sharex=True, constrained_layout=True)
    for ax, (label, y) in zip(axes, series, strict=True):
        for b in range(rank.max() + 1):
            sel = np.flatnonzero(rank == b)
            sel = sel[np.argsort(x[sel])]
            yy = np.where(feasible[sel], y[sel], np.nan)
            ax.plot(x[sel], yy, "-", color=f"C{b}", lw=1.5, label=f"branch {b + 1} feasible")
            ax.plot(x[sel], y[sel], ":", color=f"C{b}", lw=0.8, alpha=0.5)
        for i0, i1 in _runs(~any_feasible[points]):
            half = float(result.inputs["resolution_deg"]) / 2
            lo, hi = axis_x[points[i0]] - half, axis_x[points[i1]] + half
            ax.axvspan(lo, hi, color="0.85", lw=0)
        ax.plot(x[best], y[best], "r*", ms=12)
        good = y[feasible & np.isfinite(y)]
        if good.size:
            # Scale to the feasible values; infeasible ones can be far off (near singularity).
            lo, hi = float(good.min()), float(good.max())
            pad = 0.5 * (hi - lo) + 0.05 * max(abs(lo), abs(hi), 1e-3)
            ax.set_ylim(lo - pad, hi + pad)
        ax.set_ylabel(label, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=7)
    axes[0].set_title(title + "\n(shaded: no feasible candidate; dotted: infeasible)", fontsize=9)
    axes[-1].set_xlabel(f"free joint q{free[0] + 1} [deg]" if free else "candidate")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
