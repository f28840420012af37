"""Matplotlib figures written as PNG (headless: the Agg backend, no window ever opens)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator

from . import figstyle
from ._core import PHASES
from .errors import InvalidParamsError, as_float_array, as_number
from .geometry import box_corners, end_effector_points, guard_circle, rotate
from .grasp import GraspResult
from .phases import phase_index
from .planning import PivotPlan
from .recording import BOX_COLOR, ROBOT_COLORS, thrust_to_pwm
from .result import RunResult

__all__ = [
    "grasp_figure",
    "pivot_figure",
    "plot_admittance",
    "plot_compensation",
    "plot_cooperative",
    "plot_grasp",
    "plot_hover",
    "plot_pivot",
    "plot_plan",
    "plot_scene_frames",
    "plot_tumble",
    "scene_frames_figure",
    "scene_segments",
]

FloatArray = npt.NDArray[np.float64]


def _save(fig: Figure, path: str | Path, dpi: int) -> Path:
    """Writes ``fig`` to ``path`` atomically and closes it (:func:`figstyle.save`)."""
    return figstyle.save(fig, path, dpi)


def _finish_time_panels(
    fig: Figure, axes: Sequence[Axes], title: str, path: str | Path, dpi: int = 110
) -> Path:
    """A stack of panels over time, finished: the title over the top panel, the shared time
    axis labelled under the bottom one, a grid and the legend beside every panel; written to
    ``path``."""
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(title)
    for ax in axes:
        ax.grid(alpha=0.3)
        figstyle.legend_outside(ax)
    return _save(fig, path, dpi=dpi)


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
    fig, axes = figstyle.subplots(3, 1, width=10.0, panel_height=3.0, sharex=True)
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
        figstyle.legend_outside(a)
    if np.isfinite(turn):
        axes[0].annotate(
            f"CoM over the pivot edge ({turn:.0f}°)",
            xy=(turn, mg * 0.5),
            xytext=(turn - 40, mg * 0.75),
            fontsize=8,
            arrowprops={"arrowstyle": "->", "color": "grey"},
        )
    return _save(fig, path, dpi=120)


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
    fig, axes = figstyle.subplots(3, 1, width=11.0, panel_height=2.8, sharex=True)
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
    axes[0].set_ylabel(r"position error $|p - p_{ref}|$ [cm]")
    axes[1].set_ylabel("height error [cm]")
    axes[2].set_ylabel("rotor thrust [N]")
    m = result.metrics["modes"]
    for ax in axes:
        _events(ax, events, labels)
    title = (
        "Contact-wrench compensation: drift after grasp "
        f"{m['compensated']['drift_attach_m'] * 100:.1f} cm vs "
        f"{m['uncompensated']['drift_attach_m'] * 100:.1f} cm without"
    )
    return _finish_time_panels(fig, axes, title, path)


def plot_hover(result: RunResult, cog: np.ndarray, path: str | Path) -> Path:
    """Hover: position error per axis, tilt and rotor thrust versus time."""
    traj = result.trajectories["hover"]
    t = traj["time"]
    d = (traj["robot_position"] - cog) * 100
    fig, axes = figstyle.subplots(3, 1, width=10.0, panel_height=2.6, sharex=True)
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
    m = result.metrics
    title = (
        f"Hover: RMS error {m['rms_error_m'] * 100:.2f} cm, max tilt {m['max_tilt_deg']:.1f} deg"
    )
    return _finish_time_panels(fig, axes, title, path)


def plot_admittance(result: RunResult, cog: np.ndarray, path: str | Path) -> Path:
    """Experiment B: position, velocity and measured force along x versus time, both modes."""
    inputs = result.inputs
    fig, axes = figstyle.subplots(3, 1, width=10.0, panel_height=2.6, sharex=True)
    colors = {"admittance": "C0", "position": "C3"}
    for mode, traj in result.trajectories.items():
        t = traj["time"]
        axes[0].plot(
            t, (traj["robot_position"][:, 0] - cog[0]) * 100, color=colors[mode], label=mode
        )
        axes[1].plot(t, traj["robot_velocity"][:, 0], color=colors[mode], label=mode)
        axes[2].plot(t, traj["ctrl_f_hat_x"], color=colors[mode], label=f"{mode}: measured $f_x$")
    v = inputs["force"] / inputs["damping"]
    for start, sign in inputs["pushes"]:
        end = start + inputs["push_duration"]
        for ax in axes:
            ax.axvspan(start, end, color="grey", alpha=0.15)
        axes[1].hlines(sign * v, start, end, colors="k", linestyles=":", label="$f / D_x$")
    axes[0].set_ylabel("x displacement [cm]")
    axes[1].set_ylabel("x velocity [m/s]")
    axes[2].set_ylabel("force on the robot, x [N]")
    axes[2].set_xlabel("time [s] (shaded: the human pushes the bar)")
    m = result.metrics["modes"]
    adm, pos = m["admittance"], m["position"]
    fig.suptitle(
        f"Admittance ($K_x$ = 0, $D_x$ = {inputs['damping']} N s/m): velocity error "
        f"{adm['velocity_error_ratio'] * 100:.0f} %, comes back at most "
        f"{adm['return_m'] * 100:.1f} cm after a push, ends {adm['end_offset_m'] * 100:.1f} cm "
        f"from its start\nposition control only: rests at most "
        f"{pos['final_offset_m'] * 100:.1f} cm from where a push began",
        fontsize=10,
    )
    for ax in axes:
        ax.grid(alpha=0.3)
        handles, labels = ax.get_legend_handles_labels()
        uniq = dict(zip(labels, handles, strict=True))
        ax.legend(
            uniq.values(),
            uniq.keys(),
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            borderaxespad=0.0,
            fontsize=figstyle.SMALL,
            frameon=False,
        )
    return _save(fig, path, dpi=110)


#: Shading of the mission phases in :func:`plot_pivot`: phase name -> (legend label, colour).
PHASE_COLORS = {
    "ground": ("on the ground (grasping)", "#ede0f5"),
    "takeoff": ("take-off", "#f2d7a6"),
    "hover": ("hover", "#d8e8c8"),
    "pivot": ("admittance pivoting", "#cfe0f5"),
    "release": ("release", "#f0c8c8"),
    "retreat": ("retreat", "#e6e6e6"),
    "done": ("done", "#f7f7f7"),
    "aborted": ("aborted", "#ff9a9a"),
    "lower": ("lowering (hold-back)", "#b9d3ee"),
    # The grasp from flight's four phases share one shade.
    **dict.fromkeys(("approach", "descend", "close", "verify"), ("grasp from flight", "#fbf3c4")),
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


#: Line style of each rotor in :func:`plot_pivot` (linestyle, marker): mirror-symmetric grasps
#: give rotors 1 and 4, and 2 and 3, nearly equal thrust, so colour alone would hide two lines.
ROTOR_STYLES = (("-", "o"), ("--", "s"), (":", "^"), ("-.", "D"), ((0, (5, 1, 1, 1)), "v"))


def _legend_above(
    ax: Axes, ncol: int, handles: list[Line2D] | None = None, title: str | None = None
) -> None:
    """The axis's legend in a row just above it, outside the data area."""
    if handles is None:
        handles = [h for h in ax.get_lines() if not str(h.get_label()).startswith("_")]
    ax.legend(
        handles=handles,
        loc="lower left",
        bbox_to_anchor=(0.0, 1.01, 1.0, 0.0),
        ncol=ncol,
        fontsize=7,
        title=title,
        title_fontsize=7,
        alignment="left",
        borderaxespad=0.0,
        frameon=False,
    )


def _overlapping_rotors(thrust: np.ndarray, tol: float = 0.02) -> str | None:
    """Names the rotor pairs whose thrusts lie on top of each other (mean |difference| below
    ``tol`` of the mean thrust), e.g. the mirror pairs of a symmetric grasp; None if none."""
    scale = float(np.mean(np.abs(thrust))) if thrust.size else 0.0
    pairs = []
    n = thrust.shape[1]
    for i in range(n):
        for j in range(i + 1, n):
            diff = float(np.mean(np.abs(thrust[:, i] - thrust[:, j])))
            if scale > 0 and diff < tol * scale:
                pairs.append(f"rotors {i + 1} & {j + 1} {diff:.2f} N")
    if not pairs:
        return None
    return "lines on top of each other (mean |difference|): " + ", ".join(pairs)


def pivot_figure(traj: dict[str, np.ndarray], title: str = "") -> Figure:
    """The figure of :func:`plot_pivot`, laid out but not saved (the caller closes it).

    Every legend is outside the axes: the phases' below the panels, each panel's just above it.
    Each rotor has its own colour, line style and marker (markers staggered between rotors), so
    rotors with equal thrust remain distinguishable. A run with the online pivot estimation
    has a fourth panel (d): the estimated pivot edge and the one the force plan uses, relative
    to the believed edge, and the estimated gravity moment.
    """

    t, phase = traj["time"], traj["ctrl_phase"]
    estimated = "ctrl_est_pivot_x" in traj and bool(np.isfinite(traj["ctrl_est_pivot_x"]).any())
    rows = 4 if estimated else 3
    fig, axes = plt.subplots(
        rows, 1, figsize=(10, 11 + 3 * (rows - 3)), sharex=True, layout="constrained"
    )
    ax = axes[0]
    _shade_phases(ax, t, phase, labels=True)
    phase_handles, phase_labels = ax.get_legend_handles_labels()
    thrust = traj["thrust"]
    every = max(len(t) // 14, 1)
    for i in range(thrust.shape[1]):
        ls, marker = ROTOR_STYLES[i % len(ROTOR_STYLES)]
        ax.plot(
            t,
            thrust[:, i],
            color=f"C{i}",
            ls=ls,
            lw=1.1,
            marker=marker,
            ms=5,
            mfc="none",
            markevery=(i * every // max(thrust.shape[1], 1), every),
            label=f"rotor {i + 1}",
        )
    ax.set_ylabel("(a) rotor thrust [N]")
    lo, hi = ax.get_ylim()
    ax2 = ax.twinx()
    ax2.set_ylim(float(thrust_to_pwm(max(lo, 0.0))), float(thrust_to_pwm(hi)))
    ax2.set_ylabel("PWM duty [%] (lab's curve, 25.2 V)")
    rotors = ax.get_lines()
    _legend_above(ax, ncol=len(rotors), handles=rotors, title=_overlapping_rotors(thrust))
    ax = axes[1]
    _shade_phases(ax, t, phase, labels=False)
    # The force on the box by the robot, as plan.png draws it: minus the force the FT sensors
    # measure on the end effectors.
    for axis, color in (("x", "C0"), ("z", "C3")):
        ax.plot(t, -traj[f"ctrl_f_hat_{axis}"], color=color, label=f"measured $f_{{R,{axis}}}$")
        ax.plot(
            t, -traj[f"ctrl_f_plan_{axis}"], "--", color=color, label=f"planned $f_{{R,{axis}}}$"
        )
    err = traj["ctrl_force_error"]
    ax.plot(t, err, color="k", lw=0.9, label=r"$|\hat f - f_d|$ (pivoting)")
    ax.set_ylabel("(b) force on the box by the robot [N]")
    _legend_above(ax, ncol=5)
    ax = axes[2]
    _shade_phases(ax, t, phase, labels=False)
    ax.plot(t, np.degrees(traj["box_angle"]), color="C2", label="box angle (true)")
    # The estimate is the grasp point's angle about the pivot: meaningless once released.
    held = np.where(
        phase.astype(int) <= phase_index("release"), np.degrees(traj["ctrl_theta_est"]), np.nan
    )
    ax.plot(t, held, "--", color="C1", label="estimated from the robot (until the release)")
    ax.set_ylabel("(c) box angle [deg]")
    _legend_above(ax, ncol=2)
    if estimated:
        _estimate_panel(axes[3], traj)
    axes[-1].set_xlabel("time [s]")
    for a in axes:
        a.grid(alpha=0.3)
    fig.legend(
        phase_handles,
        phase_labels,
        loc="outside lower center",
        ncol=len(phase_labels),
        fontsize=8,
        title="mission phase (shading)",
        title_fontsize=8,
        frameon=False,
    )
    if title:
        fig.suptitle(title)
    return fig


def _estimate_panel(ax: Axes, traj: dict[str, np.ndarray]) -> None:
    """Panel (d) of :func:`pivot_figure`: the estimated pivot edge (x, z) and the one the
    current force plan uses, in mm from the believed edge (the first plan's), while the box is
    held; the estimated gravity moment at θ = 0 on a second axis."""
    t, phase = traj["time"], traj["ctrl_phase"].astype(int)
    _shade_phases(ax, t, phase, labels=False)
    held = (phase >= phase_index("takeoff")) & (phase <= phase_index("release"))
    x0, z0 = traj["ctrl_pivot_x"][0], traj["ctrl_pivot_z"][0]
    for axis, ref, color in (("x", x0, "C0"), ("z", z0, "C3")):
        est = np.where(held, (traj[f"ctrl_est_pivot_{axis}"] - ref) * 1000, np.nan)
        plan = np.where(held, (traj[f"ctrl_pivot_{axis}"] - ref) * 1000, np.nan)
        ax.plot(t, est, color=color, lw=1.0, label=f"estimated pivot {axis}")
        ax.plot(t, plan, "--", color=color, lw=1.4, label=f"pivot {axis} of the force plan")
    ax.set_ylabel("(d) pivot edge − believed [mm]")
    lines = list(ax.get_lines())
    ax2 = ax.twinx()
    moment = np.where(held, traj["ctrl_est_moment"], np.nan)
    (m,) = ax2.plot(t, moment, color="C4", lw=1.0, label=r"estimated $m g x_g(0)$ [N m]")
    ax2.set_ylabel("estimated gravity moment [N m]")
    _legend_above(ax, ncol=5, handles=[*lines, m])


def plot_pivot(traj: dict[str, np.ndarray], path: str | Path, title: str = "") -> Path:
    """The paper's Fig. 7 for a run: (a) rotor thrust and PWM, (b) the force on the box by the
    robot (minus the end-effector force; the sign of :func:`plot_plan`) and its deviation from
    the planner's target, (c) box angle true and estimated; phases shaded.

    Args:
        traj: The mission trajectory (``Sim.run_mission`` output).
        path: Where to write the PNG.
        title: The figure's title.

    Returns:
        The path written.
    """
    fig = pivot_figure(traj, title)
    return _save(fig, path, dpi=110)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Start and end indices of the runs of True in a 1-D boolean array."""
    padded = np.r_[False, mask, False].astype(int)
    edges = np.flatnonzero(np.diff(padded))
    return list(zip(edges[::2], edges[1::2] - 1, strict=True))


def _fit_ylim(ax: Axes, y_all: np.ndarray, y_feasible: np.ndarray) -> tuple[float, float]:
    """Sets the axis's y range from the data: every feasible value and the infeasible ones up to
    their 1st and 99th percentiles (the rest, near singular configurations, are clipped to the
    frame); a log scale when positive values span more than a decade. Returns the limits."""
    finite = y_all[np.isfinite(y_all)]
    good = y_feasible[np.isfinite(y_feasible)]
    if finite.size == 0:
        return ax.get_ylim()
    lo, hi = (float(v) for v in np.percentile(finite, [1.0, 99.0]))
    if good.size:
        lo, hi = min(lo, float(good.min())), max(hi, float(good.max()))
    if lo > 0 and hi / lo > 10:
        ax.set_yscale("log")
        lo, hi = lo / 1.15, hi * 1.15
    else:
        pad = 0.06 * (hi - lo) + 0.02 * max(abs(lo), abs(hi), 1e-3)
        lo, hi = lo - pad, hi + pad
    ax.set_ylim(lo, hi)
    return lo, hi


#: The grasp score's terms as plotted by :func:`plot_grasp`: (key, sign, words, mathtext).
GRASP_TERMS = (
    ("term_var", 1.0, "thrust spread", r"$\lambda_{var}\,\mathrm{var}(F_T)/s_{var}$"),
    ("term_mt", -1.0, "control authority (a reward)", r"$-\lambda_{mt}\,mt_n(q)$"),
    ("term_sum", 1.0, "joint torque load", r"$\lambda_{sum}\,\tau^{\top}\tau/s_{sum}$"),
    ("term_tau", 1.0, "joint torque spread", r"$\lambda_{\tau}\,\mathrm{var}(\tau)/s_{\tau}$"),
)

#: Weight of each term in ``GraspResult.inputs["weights"]``.
_TERM_WEIGHTS = {
    "term_var": "thrust_var",
    "term_mt": "authority",
    "term_sum": "torque_sum",
    "term_tau": "torque_var",
}


def _branch_rank(dep_q: np.ndarray, grid_point: np.ndarray) -> np.ndarray:
    """Branch of each candidate: its rank by the dependent joint among the roots at its grid
    point (0 for the smaller root of D = 0, 1 for the larger)."""
    order = np.lexsort((dep_q, grid_point))
    rank = np.zeros(len(grid_point), dtype=int)
    for k in range(1, len(order)):
        if grid_point[order[k]] == grid_point[order[k - 1]]:
            rank[order[k]] = rank[order[k - 1]] + 1
    return rank


def grasp_figure(result: GraspResult) -> Figure:
    """The figure of :func:`plot_grasp`, laid out but not saved (the caller closes it)."""
    c = result.candidates
    w = result.inputs["weights"]
    feasible = np.asarray(c["feasible"])
    grid_point = np.asarray(c["grid_point"])
    free = result.free_joints
    q_deg = np.degrees(np.asarray(c["q"]))
    best = result.best_index
    lattice = len(result.grid_values[0]) ** len(free) if free else len(feasible)
    searched = len(np.unique(grid_point)) < lattice
    how = (
        f"{len(np.unique(grid_point))} of the {lattice} points of the "
        f"{result.inputs['resolution_deg']}° lattice, searched coarse to fine"
        if searched
        else f"every point of the {result.inputs['resolution_deg']}° grid"
    )
    title = (
        f"Grasp landscape ({'symmetric' if result.inputs['symmetric'] else 'asymmetric'}; "
        f"{how})\nbest q = ("
        + ", ".join(f"{v:.1f}" for v in result.q_best_deg)
        + f") deg, score J = {result.score_best:.4f} (lower is better)"
    )
    if len(free) == 2:
        gx, gy = (np.degrees(v) for v in result.grid_values)
        score = np.where(feasible, np.asarray(c["score"]), np.inf)
        best_at = np.full(len(gx) * len(gy), np.inf)
        np.minimum.at(best_at, grid_point, score)
        img = np.where(np.isfinite(best_at), best_at, np.nan).reshape(len(gx), len(gy))
        fig, ax = figstyle.subplots(1, 1, width=9.0, panel_height=6.5, extra_height=0.9)
        if searched:
            # The evaluated candidates only: a lattice image would be all gaps.
            cx, cy = q_deg[:, free[1]], q_deg[:, free[0]]
            ax.scatter(
                cx[~feasible], cy[~feasible], s=6, color="0.7", lw=0, label="infeasible candidate"
            )
            mesh = ax.scatter(
                cx[feasible], cy[feasible], s=14, c=np.asarray(c["score"])[feasible], lw=0
            )
            colour = "score J of a feasible candidate (lower is better)"
        else:
            ax.set_facecolor("0.85")
            mesh = ax.pcolormesh(gy, gx, img, shading="nearest", cmap="viridis")
            colour = "best feasible score J (lower is better; grey: none)"
        fig.colorbar(mesh, ax=ax, label=colour)
        ax.plot(q_deg[best, free[1]], q_deg[best, free[0]], "r*", ms=14, label="best")
        # Room around the lattice, so that a best point on its edge shows whole.
        pad = 0.04 * float(max(np.ptp(gx), np.ptp(gy), 1.0))
        ax.set_xlim(gy.min() - pad, gy.max() + pad)
        ax.set_ylim(gx.min() - pad, gx.max() + pad)
        ax.set_xlabel(f"q{free[1] + 1} [deg]")
        ax.set_ylabel(f"q{free[0] + 1} [deg]")
        fig.suptitle(title, fontsize=10)
        ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.01), ncol=3, fontsize=8, frameon=False)
        return fig
    x = q_deg[:, free[0]] if free else np.zeros(len(feasible))
    # Infeasible candidates carry no control authority (reported as 0): their reward, and so
    # their J, are not values of the landscape and are left out.
    has_authority = feasible | np.any(np.asarray(c["authority"]) > 0, axis=1)
    series = []
    for key, sign, words, tex in GRASP_TERMS:
        y = sign * w[_TERM_WEIGHTS[key]] * np.asarray(c[key], dtype=np.float64)
        series.append(
            (f"{words}\n{tex}", y if key != "term_mt" else np.where(has_authority, y, np.nan))
        )
    score = np.where(has_authority, np.asarray(c["score"], dtype=np.float64), np.nan)
    series.append(("total score $J$\n(sum of the above)", score))
    dep = result.dependent_joints[0]
    rank = _branch_rank(q_deg[:, dep], grid_point)
    points = np.unique(grid_point)
    any_feasible = np.zeros(points.max() + 1 if len(points) else 1, dtype=bool)
    np.logical_or.at(any_feasible, grid_point, feasible)
    axis_x = np.full(any_feasible.shape, np.nan)
    axis_x[grid_point] = x
    fig, axes = plt.subplots(len(series), 1, figsize=(8, 12), sharex=True, layout="constrained")
    dep_name = f"q{dep + 1}"
    which = ("smaller", "larger")
    for ax, (label, y) in zip(axes, series, strict=True):
        lo, hi = _fit_ylim(ax, y, y[feasible])
        shown = np.clip(y, lo, hi)
        for b in range(rank.max() + 1):
            sel = np.flatnonzero(rank == b)
            sel = sel[np.argsort(x[sel])]
            yy = np.where(feasible[sel], shown[sel], np.nan)
            root = which[b] if b < len(which) else f"root {b + 1}"
            ax.plot(
                x[sel],
                yy,
                "-",
                color=f"C{b}",
                lw=1.6,
                label=f"branch {b + 1}: the {root} {dep_name} solving D = 0, feasible",
            )
            ax.plot(x[sel], shown[sel], ":", color=f"C{b}", lw=0.8, alpha=0.6)
        for i0, i1 in _runs(~any_feasible[points]):
            half = float(result.inputs["resolution_deg"]) / 2
            ax.axvspan(axis_x[points[i0]] - half, axis_x[points[i1]] + half, color="0.88", lw=0)
        ax.plot(x[best], shown[best], "r*", ms=12, label="best candidate")
        ax.set_ylabel(label, fontsize=9)
        ax.grid(alpha=0.3)
    handles = axes[0].get_lines()
    extra = [
        Line2D([], [], ls=":", color="0.4", label="same branch, infeasible"),
        Patch(color="0.88", label="no feasible candidate"),
    ]
    fig.legend(
        handles=[h for h in handles if not h.get_label().startswith("_")] + extra,
        loc="outside lower center",
        ncol=2,
        fontsize=8,
        title=(
            f"Each free joint value has up to two configurations: the two roots {dep_name} of "
            f"the contact constraint D = 0\n(end-effector spheres {result.target_separation:.3f}"
            " m apart, touching both side faces of the box). Infeasible values beyond the "
            "axes are clipped to the frame;\ninfeasible candidates have no control authority, "
            "so neither it nor J is drawn for them."
        ),
        title_fontsize=8,
        frameon=False,
    )
    fig.suptitle(title, fontsize=10)
    axes[-1].set_xlabel(f"free joint q{free[0] + 1} [deg]" if free else "candidate")
    return fig


def plot_grasp(result: GraspResult, path: str | Path) -> Path:
    """The grasp landscape: score terms over the free joint(s), infeasible regions shaded.

    One free joint (the symmetric quad): each weighted term and the total J versus the free
    joint, one line per contact branch (the dependent joint has up to two roots of D = 0;
    branch 1 is the smaller root, branch 2 the larger), feasible candidates solid, infeasible
    ones dotted; grid values where no candidate is feasible are shaded. The y ranges fit the
    feasible values and most infeasible ones (a log scale where they span more than a decade);
    the few beyond, near singular configurations, are clipped to the frame. Infeasible
    candidates have no control authority (reported as 0), so that reward and J are drawn for
    feasible ones only. Two free joints
    (the asymmetric quad): a heat map of the best feasible J at each grid point (grey where
    none is feasible). Otherwise J versus the first free joint.

    Args:
        result: A :class:`~hydrus_pivot.grasp.GraspResult`.
        path: Where to write the PNG.

    Returns:
        The path written.
    """
    fig = grasp_figure(result)
    return _save(fig, path, dpi=120)


def plot_cooperative(trajs: list[dict[str, np.ndarray]], path: str | Path, title: str = "") -> Path:
    """Fig. 7 of a cooperative run, a row per robot: (a) rotor thrust, (b) the force on the box
    against the plan (x and z), (c) the box angle, true and as the robot estimates it.

    Args:
        trajs: Each robot's mission trajectory (``_core.fly_cooperative`` output).
        path: Where to write the PNG.
        title: The figure's title.

    Returns:
        The path written.
    """
    fig, axes = figstyle.subplots(
        len(trajs), 3, width=16.0, panel_height=3.2, squeeze=False, sharex=True
    )
    for r, (traj, row) in enumerate(zip(trajs, axes, strict=True)):
        t = traj["time"]
        for i in range(traj["thrust"].shape[1]):
            row[0].plot(t, traj["thrust"][:, i], lw=0.8, label=f"rotor {i + 1}")
        row[0].set_ylabel(f"robot {r}\nrotor thrust [N]")
        for name, color in (("x", "tab:blue"), ("z", "tab:red")):
            # The force the robot puts on the box is minus the force on its end effectors.
            measured, planned = -traj[f"ctrl_f_hat_{name}"], -traj[f"ctrl_f_plan_{name}"]
            row[1].plot(t, measured, color=color, lw=0.8, label=f"$f_{{R,{name}}}$")
            row[1].plot(t, planned, color=color, ls="--", lw=1.0, label=f"planned $f_{{R,{name}}}$")
        row[1].set_ylabel("force on the box\nby the robot [N]")
        row[2].plot(t, np.degrees(traj["box_angle"]), color="k", lw=1.0, label="true")
        # The estimate is the grasp point's angle about the pivot: meaningless once released.
        held = traj["ctrl_phase"].astype(int) <= phase_index("release")
        estimate = np.where(held, np.degrees(traj["ctrl_theta_est"]), np.nan)
        row[2].plot(t, estimate, color="tab:green", lw=0.8, label="estimated (until the release)")
        row[2].set_ylabel("box angle [deg]")
        for ax in row:
            ax.grid(alpha=0.3)
            figstyle.legend_outside(ax)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    for label, ax in zip("abc", axes[0], strict=True):
        ax.set_title(f"({label})", loc="left")
    if title:
        fig.suptitle(title)
    return _save(fig, path, dpi=100)


def _scene_shapes(n: int) -> dict[str, tuple[int, ...]]:
    """The columns of a trajectory that :func:`scene_segments` reads, and each one's shape
    after the time axis (``n`` links)."""
    return {
        "time": (),
        "link_position": (n, 3),
        "link_quaternion": (n, 4),
        "box_position": (3,),
        "box_quaternion": (4,),
    }


def _finite(field: str, a: FloatArray) -> None:
    """An :class:`InvalidParamsError` naming ``field`` and its first NaN or inf value."""
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        at = tuple(int(i) for i in bad[0])
        index = "[" + ", ".join(str(i) for i in at) + "]" if at else ""
        raise InvalidParamsError(f"invalid `{field}{index}` = {float(a[at])!r}: must be finite")


def _scene_arrays(
    trajs: Sequence[Mapping[str, Any]], robot: Mapping[str, Any], box: Mapping[str, Any]
) -> list[dict[str, FloatArray]]:
    """The checked scene columns of every trajectory (float64), or an InvalidParamsError."""
    if not isinstance(trajs, Sequence) or isinstance(trajs, str | bytes) or len(trajs) == 0:
        shown = trajs if isinstance(trajs, Sequence) else type(trajs).__name__
        raise InvalidParamsError(
            f"invalid `trajs` = {shown!r}: must be a non-empty list of trajectories"
        )
    for key in ("length", "width", "height"):
        value = box.get(key) if isinstance(box, Mapping) else None
        if not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
            raise InvalidParamsError(f"invalid `box[{key!r}]` = {value!r}: must be > 0, m")
    if not isinstance(robot, Mapping):
        raise InvalidParamsError(
            f"invalid `robot`: a {type(robot).__name__}, expected RobotParams.to_dict()"
        )
    for key in ("links", "link_length", "rotor_guard_radius"):
        if key not in robot:
            raise InvalidParamsError(f"invalid `robot`: missing {key!r} (RobotParams.to_dict())")
    n = len(robot["links"])
    shapes = _scene_shapes(n)
    out: list[dict[str, FloatArray]] = []
    length = None
    for r, traj in enumerate(trajs):
        if not isinstance(traj, Mapping):
            raise InvalidParamsError(
                f"invalid `trajs[{r}]`: a {type(traj).__name__}, expected a dict of arrays"
            )
        cols: dict[str, FloatArray] = {}
        for key, shape in (*shapes.items(), ("box_angle", ())):
            field = f"trajs[{r}][{key!r}]"
            if key not in traj:
                if key == "box_angle":
                    continue
                raise InvalidParamsError(f"invalid `trajs[{r}]`: missing column {key!r}")
            a = as_float_array(field, traj[key])
            if length is None:
                length = len(a) if a.ndim else 0
                if length == 0:
                    raise InvalidParamsError(f"invalid `{field}`: no samples")
            if a.shape != (length, *shape):
                want = ", ".join(["T", *(str(s) for s in shape)])
                raise InvalidParamsError(
                    f"invalid `{field}`: shape {a.shape}, expected ({want}) with T = {length} "
                    f"samples (as trajs[0]['time']) and {n} links"
                )
            _finite(field, a)
            cols[key] = a
        if r and not np.array_equal(cols["time"], out[0]["time"]):
            k = int(np.flatnonzero(cols["time"] != out[0]["time"])[0])
            raise InvalidParamsError(
                f"invalid `trajs[{r}]['time'][{k}]` = {float(cols['time'][k])!r}: differs from "
                f"trajs[0]['time'][{k}] = {float(out[0]['time'][k])!r} (the robots share one clock)"
            )
        out.append(cols)
    return out


def _segments(
    cols: list[dict[str, FloatArray]], robot: Mapping[str, Any], box: Mapping[str, Any], k: int
) -> dict[str, FloatArray]:
    """:func:`scene_segments` of checked columns at sample ``k``."""
    n, ll = len(robot["links"]), float(robot["link_length"])
    rd = dict(robot)
    local_guards = np.stack([guard_circle(rd, i) for i in range(n)])  # (n, S, 3)
    ee = end_effector_points(rd)
    beams, guards, spheres = [], [], []
    for c in cols:
        p, q = c["link_position"][k], c["link_quaternion"][k]  # (n, 3), (n, 4)
        start = p
        end = p + rotate(q, np.array([ll, 0.0, 0.0]))
        beams.append(np.stack([start, end], axis=1))
        guards.append(p[:, None, :] + rotate(q[:, None, :], local_guards))
        spheres.append(
            np.array([p[link] + rotate(q[link], local) for link, local in ee]).reshape(-1, 3)
        )
    b = cols[0]
    return {
        "beams": np.stack(beams),
        "guards": np.stack(guards),
        "spheres": np.stack(spheres),
        "box_corners": box_corners(dict(box), b["box_position"][k], b["box_quaternion"][k]),
    }


def scene_segments(
    trajs: Sequence[Mapping[str, Any]],
    robot: Mapping[str, Any],
    box: Mapping[str, Any],
    index: int,
) -> dict[str, FloatArray]:
    """The world coordinates (m) of what :func:`plot_scene_frames` draws at one sample, the
    shapes the Rerun recording logs (:func:`~hydrus_pivot.recording.record_cooperative`).

    Args:
        trajs: Each robot's trajectory (``_core.fly_cooperative(...)["robots"]``, or one
            ``Sim.run_mission`` trajectory in a list); reads ``time`` (T,), s,
            ``link_position`` (T, n, 3), m, and ``link_quaternion`` (T, n, 4) [x, y, z, w] of
            each link frame, ``box_position`` (T, 3), m, and ``box_quaternion`` (T, 4) of the
            box centre (the box drawn is trajs[0]'s), all in the world frame.
        robot: ``RobotParams.to_dict()`` (every robot's).
        box: ``BoxParams.to_dict()``.
        index: The sample (negative counts from the end).

    Returns:
        ``beams`` (R, n, 2, 3): each link's beam from its frame's origin to ``link_length``
        along its +x; ``guards`` (R, n, S, 3): each rotor guard, a closed circle of
        ``rotor_guard_radius`` about the rotor in the link's x-y plane (S =
        :data:`~hydrus_pivot.geometry.GUARD_SAMPLES`); ``spheres`` (R, 2, 3): the head and
        tail end-effector sphere centres ((R, 0, 3) without end effectors); ``box_corners``
        (8, 3), ordered as :func:`~hydrus_pivot.geometry.box_corners`.

    Raises:
        InvalidParamsError: Naming the field and value: no trajectories, a missing column, a
            wrong shape or length, a non-finite value, robots on different clocks, a bad box
            size or an index outside the run.
    """
    cols = _scene_arrays(trajs, robot, box)
    t = len(cols[0]["time"])
    if isinstance(index, bool) or not isinstance(index, int | np.integer) or not -t <= index < t:
        raise InvalidParamsError(f"invalid `index` = {index!r}: must be a sample in [-{t}, {t})")
    return _segments(cols, robot, box, int(index) % t)


#: The box's faces as corner indices of :func:`~hydrus_pivot.geometry.box_corners`.
_BOX_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))


def _rgb(c: Sequence[int]) -> tuple[float, float, float]:
    """An RGB colour of 0-255 components as matplotlib's 0-1."""
    return (c[0] / 255.0, c[1] / 255.0, c[2] / 255.0)


def _frame_indices(t: FloatArray, times: npt.ArrayLike | None) -> list[int]:
    """The recorded sample nearest to each requested time (default: 4 evenly over the run)."""
    t0, t1 = float(t[0]), float(t[-1])
    if times is None:
        wanted = np.linspace(t0, t1, 4)
    else:
        wanted = as_float_array("times", times)
        if wanted.ndim != 1 or wanted.size == 0:
            raise InvalidParamsError(
                f"invalid `times` = {times!r}: must be a non-empty list of times, s"
            )
        _finite("times", wanted)
        # 1 ns of slack: the recorded times are sums of float steps (2.0499999… for 2.05).
        outside = np.flatnonzero((wanted < t0 - 1e-9) | (wanted > t1 + 1e-9))
        if outside.size:
            k = int(outside[0])
            raise InvalidParamsError(
                f"invalid `times[{k}]` = {float(wanted[k])!r}: outside the run, [{t0:g}, {t1:g}] s"
            )
    return [int(np.argmin(np.abs(t - w))) for w in wanted]


def scene_frames_figure(
    trajs: Sequence[Mapping[str, Any]],
    robot: Mapping[str, Any],
    box: Mapping[str, Any],
    *,
    times: npt.ArrayLike | None = None,
    title: str | None = None,
    elev: float = 20.0,
    azim: float = -60.0,
    limits: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    size: tuple[float, float] = (4.6, 5.0),
) -> Figure:
    """The figure of :func:`plot_scene_frames`, laid out but not saved (the caller closes it).

    ``limits`` = (lower, upper) corners of the drawn world box, m (default: what the frames
    show, padded); ``size`` the width of one frame and the height, in.

    Raises:
        InvalidParamsError: As :func:`plot_scene_frames` (before any figure is made).
    """
    from mpl_toolkits.mplot3d import Axes3D
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    cols = _scene_arrays(trajs, robot, box)
    t = cols[0]["time"]
    frames = _frame_indices(t, times)
    elev, azim = as_number("elev", elev), as_number("azim", azim)
    if not (math.isfinite(elev) and math.isfinite(azim)):
        raise InvalidParamsError(f"invalid `elev`, `azim` = {elev!r}, {azim!r}: must be finite")
    scenes = [_segments(cols, robot, box, k) for k in frames]
    points = np.concatenate(
        [
            np.concatenate(
                [
                    s["beams"].reshape(-1, 3),
                    s["guards"].reshape(-1, 3),
                    s["spheres"].reshape(-1, 3),
                    s["box_corners"],
                    np.zeros((1, 3)),
                ]
            )
            for s in scenes
        ]
    )
    if limits is None:
        lo, hi = points.min(axis=0), points.max(axis=0)
        pad = 0.05 * float(np.max(hi - lo)) + 1e-3
        lo, hi = lo - pad, hi + pad
        lo[2] = min(lo[2], 0.0)
    else:
        lo, hi = (as_float_array("limits", v).reshape(3) for v in limits)
    colors = [_rgb(c) for c in ROBOT_COLORS]
    box_color = _rgb(BOX_COLOR)
    # A fixed layout: the constrained one does not see the 3-D axes' labels (it clips them).
    fig = plt.figure(figsize=(size[0] * len(frames), size[1]))
    fig.subplots_adjust(left=0.0, right=0.97, bottom=0.1, top=0.9, wspace=0.12)
    for f, (k, scene) in enumerate(zip(frames, scenes, strict=True)):
        ax = fig.add_subplot(1, len(frames), f + 1, projection="3d")
        assert isinstance(ax, Axes3D)
        ground = [
            [(lo[0], lo[1], 0.0), (hi[0], lo[1], 0.0), (hi[0], hi[1], 0.0), (lo[0], hi[1], 0.0)]
        ]
        ax.add_collection3d(Poly3DCollection(ground, facecolor="0.6", alpha=0.25, edgecolor="none"))
        corners = scene["box_corners"]
        faces = [[tuple(corners[i]) for i in face] for face in _BOX_FACES]
        ax.add_collection3d(
            Poly3DCollection(
                faces,
                facecolor=box_color,
                alpha=0.35,
                edgecolor="0.35",
                linewidths=0.6,
            )
        )
        for r in range(len(cols)):
            color = colors[r % len(colors)]
            for beam in scene["beams"][r]:
                ax.plot(
                    beam[:, 0], beam[:, 1], beam[:, 2], color=color, lw=3.5, solid_capstyle="round"
                )
            for ring in scene["guards"][r]:
                ax.plot(ring[:, 0], ring[:, 1], ring[:, 2], color=color, lw=0.9)
            s = scene["spheres"][r]
            if len(s):
                ax.scatter(
                    s[:, 0],
                    s[:, 1],
                    s[:, 2],
                    s=36,
                    color="0.95",
                    edgecolors=[color],
                    linewidths=1.2,
                    depthshade=False,
                )
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(float(v) for v in hi - lo), zoom=0.88)
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("x [m]", fontsize=8)
        ax.set_ylabel("y [m]", fontsize=8)
        ax.set_zlabel("z [m]", fontsize=8)
        ax.tick_params(labelsize=7)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(nbins=4, steps=[1, 2, 2.5, 5, 10]))
        label = f"t = {t[k]:.2f} s"
        if "box_angle" in cols[0]:
            deg = round(math.degrees(float(cols[0]["box_angle"][k])), 1) + 0.0  # no "-0.0"
            label += f", box {deg:.1f}°"
        ax.set_title(label, fontsize=10)
    handles: list[Artist] = [
        Line2D([], [], color=colors[r % len(colors)], lw=3.5, label=f"robot {r}")
        for r in range(len(cols))
    ]
    handles.append(Patch(facecolor=box_color, alpha=0.5, label="box"))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title)
    return fig


def scene_image(
    traj: Mapping[str, Any],
    robot: Mapping[str, Any],
    box: Mapping[str, Any],
    limits: tuple[npt.ArrayLike, npt.ArrayLike],
    *,
    dpi: int = 100,
) -> npt.NDArray[np.uint8]:
    """The scene at the last sample of ``traj`` (the columns of :func:`scene_segments`), drawn
    as :func:`plot_scene_frames` draws a frame within fixed ``limits`` (lower and upper world
    corners, m), as an RGB image: a ``(height, width, 3)`` uint8 array (460 × 500 pixels at
    ``dpi`` 100). The frames of a video, e.g. ``render_mode="rgb_array"`` of the Gymnasium env.
    """
    last = {k: np.asarray(traj[k])[-1:] for k in (*_scene_shapes(0), "box_angle") if k in traj}
    t = float(last["time"][0])
    fig = scene_frames_figure([last], robot, box, times=[t], limits=limits)
    try:
        fig.set_dpi(dpi)
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())  # type: ignore[attr-defined]
        return np.ascontiguousarray(rgba[..., :3])
    finally:
        plt.close(fig)


def plot_scene_frames(
    trajs: Sequence[Mapping[str, Any]],
    robot: Mapping[str, Any],
    box: Mapping[str, Any],
    path: str | Path,
    *,
    times: npt.ArrayLike | None = None,
    title: str | None = None,
    elev: float = 20.0,
    azim: float = -60.0,
) -> Path:
    """Frames of the run's 3-D scene, one subplot each in a row: the scene the Rerun recording
    shows (:func:`~hydrus_pivot.recording.record_cooperative`), drawn from the same arrays.

    Each frame (the recorded sample nearest to the requested time) shows the ground (grey, z =
    0), the box (a translucent cuboid), every robot in its recording colour
    (:data:`~hydrus_pivot.recording.ROBOT_COLORS`): its link beams as thick lines, its rotor
    guards as circles and its end-effector sphere centres as dots; the subplot's title gives
    the sample's time, s, and the box angle, degrees (when the trajectory has ``box_angle``,
    rad). Every frame has the same limits, with equal scales on x, y and z. The coordinates are
    those of :func:`scene_segments`.

    Args:
        trajs: Each robot's trajectory (see :func:`scene_segments` for the columns read).
        robot: ``RobotParams.to_dict()`` (every robot's).
        box: ``BoxParams.to_dict()``.
        path: Where to write the PNG; written atomically (a temporary file, then renamed).
        times: Simulated times of the frames, s, within the run (default: 4 frames, the first
            and last samples and two evenly between).
        title: The figure's title.
        elev: Camera elevation, degrees.
        azim: Camera azimuth, degrees.

    Returns:
        The path written.

    Raises:
        InvalidParamsError: As :func:`scene_segments`, for a time outside the run (naming it
            and the run's span) and for a non-finite camera angle.
    """
    fig = scene_frames_figure(trajs, robot, box, times=times, title=title, elev=elev, azim=azim)
    return _save(fig, path, dpi=110)


def plot_lift(
    result: RunResult, events: Mapping[str, float], lift_height: float, path: str | Path
) -> Path:
    """The lift: the box's lowest corner above the ground against the goal, the grasp's slip in
    the box and the rotor thrust versus time, the rise and the hold marked."""
    from ._core import BoxParams, RobotParams
    from .geometry import box_lowest
    from .metrics import grasp_in_box

    traj = result.trajectories["lift"]
    m, inputs = result.metrics, result.inputs
    box = BoxParams.from_dict(inputs["box"])
    robot = RobotParams.from_dict(inputs["robot"])
    t = traj["time"]
    fig, axes = figstyle.subplots(3, 1, sharex=True)
    axes[0].plot(t, box_lowest(traj, box) * 100, color=_rgb(BOX_COLOR), label="lowest corner")
    goal = (lift_height - m["clearance_tolerance_m"]) * 100
    axes[0].axhline(goal, color="k", ls=":", lw=1.0, label="goal (lowest allowed)")
    axes[0].axhline(lift_height * 100, color="0.5", ls="--", lw=0.8, label="lift height")
    axes[0].set_ylabel(figstyle.label("box clearance", "cm"))
    in_box = grasp_in_box(traj, robot)
    axes[1].plot(t, np.linalg.norm(in_box - in_box[0], axis=1) * 1000, color="C2", label="slip")
    axes[1].set_ylabel(figstyle.label("grasp slip", "mm"))
    for i in range(traj["thrust"].shape[1]):
        axes[2].plot(t, traj["thrust"][:, i], lw=0.9, label=f"rotor {i + 1}")
    axes[2].axhline(robot.thrust_max, color="k", ls=":", lw=0.8, label="thrust limit")
    axes[2].set_ylabel(figstyle.label("rotor thrust", "N"))
    axes[2].set_xlabel(figstyle.label("time", "s"))
    verdict = "success" if m["success"] else "failed"
    axes[0].set_title(
        f"Lift of the {box.mass:g} kg box: lowest corner {m['min_clearance_m'] * 100:.1f} cm "
        f"over the hold, slip {m['grasp_slip_m'] * 1000:.1f} mm ({verdict})"
    )
    for ax in axes:
        _events(ax, list(events.values()), list(events))
        ax.grid(alpha=0.3)
        figstyle.legend_outside(ax)
    return figstyle.save(fig, path)


def plot_grasp_approach(
    result: RunResult, plan: Mapping[str, Any], clearance: FloatArray, path: str | Path
) -> Path:
    """The grasp from flight: joint angles against the plan, the contact forces (each sphere,
    the other robot parts on the box), the squeeze against the plan's, and the clearance of
    the parts other than the spheres to the box (planned, and ``clearance`` measured from the
    world's poses at every sample, m)."""
    traj = result.trajectories["mission"]
    t = traj["time"]
    m = result.metrics
    fig, axes = figstyle.subplots(4, 1, width=11.0, panel_height=2.5, sharex=True)
    for j in range(traj["joint_angle"].shape[1]):
        (line,) = axes[0].plot(t, np.degrees(traj["joint_angle"][:, j]), label=f"joint {j + 1}")
        axes[0].plot(
            plan["time"],
            np.degrees(plan["joints"][:, j]),
            "--",
            color=line.get_color(),
            lw=0.8,
            label=f"joint {j + 1}: plan",
        )
    axes[0].set_ylabel("joint angle [deg]")
    f = np.linalg.norm(traj["ee_force"], axis=-1)
    axes[1].plot(t, f[:, 0], label="head sphere")
    axes[1].plot(t, f[:, 1], label="tail sphere")
    axes[1].plot(t, np.linalg.norm(traj["robot_box_force"], axis=1), label="other parts on the box")
    axes[1].plot(t, traj["robot_ground_force"][:, 2], lw=0.8, label="ground on the robot (z)")
    axes[1].set_ylabel("contact force [N]")
    normals = np.asarray(plan["face_normals"])
    squeeze = (traj["ee_force"][:, 0] @ normals[0] + traj["ee_force"][:, 1] @ normals[1]) / 2
    axes[2].plot(t, squeeze, label="measured (mean normal force)")
    axes[2].plot(t, traj["ctrl_squeeze_cmd"], "--", label="command")
    plan_squeeze = float(result.plan.squeeze_force[0]) if result.plan is not None else np.nan
    axes[2].axhline(plan_squeeze, color="k", lw=0.8, ls=":", label="plan")
    axes[2].set_ylabel("squeeze [N]")
    axes[3].plot(t, np.minimum(clearance, 1.0) * 100, label="measured (world poses)")
    axes[3].plot(
        plan["clearance_time"],
        np.minimum(plan["clearance"], 1.0) * 100,
        "--",
        label="planned (from the start of the approach)",
    )
    margin = result.inputs["approach"]["margin"]
    axes[3].axhline(margin * 100, color="C3", lw=0.8, ls=":", label="margin")
    axes[3].set_ylabel("clearance [cm]")
    ok = "closed" if m["grasp_closed"] else "not closed"
    title = (
        f"Grasp from flight: {ok} in {m['grasp_attempts']} attempt(s), box moved "
        f"{m['box_disturbance_m'] * 1000:.1f} mm"
    )
    return _finish_time_panels(fig, axes, title, path)


def plot_tumble(
    result: RunResult,
    plan: Mapping[str, Any],
    path: str | Path,
) -> Path:
    """A tumble sequence in the style of the paper's Fig. 7, over the whole flight: the box
    angle (true, estimated, commanded; the plan's CoG-over-edge and release angles), the
    contact force on the box against the plan (x, z), the force error with each tumble's
    largest, and the box centre along x against the sequence planner's prediction; the
    mission phases shaded, the switch from e₀ to e₁ marked."""
    traj = result.trajectories["mission"]
    t = traj["time"]
    m = result.metrics
    ok = "success" if m["success"] else "not a success"
    fig, axes = figstyle.subplots(4, 1, width=11.0, panel_height=2.5, sharex=True)
    for k, ax in enumerate(axes):
        _shade_phases(ax, t, traj["ctrl_phase"], labels=k == 0)
    true = np.degrees(traj["box_angle"])
    # box_angle is the long axis's elevation (0-90°); past the switch the tumble's angle is
    # 180° minus it until the box lies again.
    axes[0].plot(t, np.degrees(traj["ctrl_theta_est"]), label="θ̂ (estimated)")
    axes[0].plot(t, np.degrees(traj["ctrl_theta_cmd"]), "--", lw=0.8, label="θ_cmd")
    axes[0].plot(t, true, ":", color="k", lw=0.8, label="box axis elevation (true)")
    for a, name in ((plan["top_angle"], "CoG over e₁"), (plan["release_angle"], "release")):
        axes[0].axhline(math.degrees(a), color="0.4", lw=0.6, ls="-.", label=name)
    axes[0].set_ylabel("box angle [deg]")
    f_box = -np.c_[traj["ctrl_f_hat_x"], traj["ctrl_f_hat_z"]]
    f_plan = -np.c_[traj["ctrl_f_d_x"], traj["ctrl_f_d_z"]]
    for j, axis in enumerate("xz"):
        (line,) = axes[1].plot(t, f_box[:, j], lw=0.9, label=f"f_R,{axis} measured")
        axes[1].plot(
            t, f_plan[:, j], "--", color=line.get_color(), lw=0.9, label=f"f_R,{axis} plan"
        )
    axes[1].set_ylabel("force on the box [N]")
    axes[2].plot(t, traj["ctrl_force_error"], lw=0.8, color="C3", label="|f̂ − f_d|")
    for k, row in enumerate(m["tumbles"]):
        axes[2].axvspan(
            *row["switch_s"], color="k", alpha=0.15, lw=0, label="switch" if k == 0 else None
        )
        axes[2].annotate(
            f"tumble {k + 1}: {row['max_force_error_n']:.2f} N "
            f"({row['max_force_error_off_switch_n']:.2f} N off the switch)",
            (row["start_s"], 0.95),
            xycoords=("data", "axes fraction"),
            va="top",
            fontsize=7,
        )
    axes[2].set_ylabel("force error [N]")
    axes[3].plot(t, traj["box_position"][:, 0], label="box centre x")
    seq = result.inputs["sequence"]
    for k, step in enumerate(seq["steps"]):
        axes[3].axhline(
            step["after"]["x"], color="0.3", lw=0.7, ls="--", label="predicted" if k == 0 else None
        )
    axes[3].set_ylabel("x [m]")
    title = (
        f"Tumbling: {m['tumbles_done']} tumble(s), box moved {m['box_displacement_m']:.2f} m "
        f"(off the prediction by {m['final_position_error_m'] * 100:.1f} cm): {ok}"
    )
    return _finish_time_panels(fig, axes, title, path)
