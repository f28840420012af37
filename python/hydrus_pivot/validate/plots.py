"""The validation report's plots: one PNG per check that has one, drawn from its series."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from .base import Check
from .closed_form import angle_between

__all__ = [
    "plot_aero",
    "plot_flight",
    "plot_grasp",
    "plot_sliding",
    "plot_statics",
    "plot_tipping",
]

FloatArray = npt.NDArray[np.float64]


def _axes(n: int = 1, width: float = 6.0) -> tuple[Any, Any]:
    from .. import figstyle

    fig, ax = figstyle.subplots(1, n, width=max(width * n, 7.0), panel_height=4.0, squeeze=False)
    return fig, ax[0]


def _finish(fig: Any, ax: Any, path: Any, xlabel: str, ylabel: str, title: str) -> None:
    """Labels, grid and legend of a one-panel check plot, then writes it."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path)


def _ran(values: Any) -> bool:
    """Whether an engine's series holds a value (MuJoCo's is None or NaN when it did not run)."""
    if values is None:
        return False
    a = np.asarray(values, dtype=np.float64)
    return bool(a.size and np.isfinite(a).any())


def _save(fig: Any, path: Any) -> None:
    from .. import figstyle

    figstyle.save(fig, path)


def plot_statics(c: Check, path: Any) -> None:
    """Check 1: the holding force against θ, closed form and both engines."""
    s = c.series
    fig, (ax,) = _axes()
    for comp, colour in (("x", "C0"), ("z", "C1")):
        ax.plot(
            s["theta"],
            s[f"closed_{comp}"],
            "-",
            color=colour,
            label=f"f_R,{comp} closed form (7)–(8)",
        )
        ax.plot(
            s["theta"],
            s[f"ours_{comp}"],
            "o",
            color=colour,
            mfc="none",
            label=f"f_R,{comp} hydrus_pivot",
        )
        if _ran(s[f"mujoco_{comp}"]):
            ax.plot(s["theta"], s[f"mujoco_{comp}"], "x", color=colour, label=f"f_R,{comp} MuJoCo")
    _finish(fig, ax, path, "box angle θ [deg]", "holding force [N]", "Box held on its pivot edge")


def plot_sliding(c: Check, path: Any) -> None:
    """Check 2: the pivot's drift against μ over the friction-cone bound."""
    s = c.series
    fig, (ax,) = _axes()
    for k, cv in enumerate(s["curves"]):
        for engine, style, name in (("ours", "o-", "hydrus_pivot"), ("mujoco", "x--", "MuJoCo")):
            if _ran(cv[engine]):
                drift_mm = np.maximum(np.array(cv[engine]) * 1e3, 1e-6)
                label = f"θ = {cv['theta']}° {name}"
                ax.semilogy(s["factors"], drift_mm, style, color=f"C{k}", label=label)
    ax.axvline(1.0, color="k", lw=0.8, label="friction-cone bound")
    ax.axhline(s["threshold"] * 1e3, color="grey", ls=":", lw=0.8, label="slides above")
    _finish(
        fig,
        ax,
        path,
        "μ / (|f_e,x| / f_e,z)",
        "pivot drift [mm]",
        "Onset of sliding at the pivot edge",
    )


def plot_tipping(c: Check, path: Any) -> None:
    """Check 3: the box angle against time, the rigid-edge ODE and both engines."""
    fig, (ax,) = _axes()
    for k, cv in enumerate(c.series["curves"]):
        upto = cv["t_closed"] <= cv["t_hit"]  # the fixed-edge ODE ends at the impact
        ax.plot(
            cv["t_closed"][upto],
            np.degrees(cv["closed"][upto]),
            "-",
            color=f"C{k}",
            label=f"from {cv['theta0']}°: rigid edge ODE",
        )
        ax.plot(
            cv["t"][::10],
            np.degrees(cv["ours"][::10]),
            "o",
            mfc="none",
            color=f"C{k}",
            label="hydrus_pivot",
        )
        if _ran(cv["mujoco"]):
            ax.plot(
                cv["t"][5::10], np.degrees(cv["mujoco"][5::10]), "x", color=f"C{k}", label="MuJoCo"
            )
    ax.axhline(90, color="k", lw=0.8)
    ax.text(0.01, 90.3, "upright: the end face lands (the engines go on past the ODE)", fontsize=7)
    _finish(fig, ax, path, "time [s]", "box angle θ [deg]", "Box released on its edge")


def plot_flight(c: Check, path: Any) -> None:
    """Check 4: CoM displacement, root attitude change and joint angles in both engines."""
    fig, axes = _axes(3, width=4.5)
    ours, mjr = c.series["ours"], c.series.get("mujoco")
    if mjr is not None and not _ran(mjr.get("t")):
        mjr = None
    for k, lab in enumerate("xyz"):
        axes[0].plot(
            ours["t"],
            ours["com"][:, k] - ours["com"][0, k],
            color=f"C{k}",
            label=f"{lab} hydrus_pivot",
        )
        if mjr is not None:
            axes[0].plot(
                mjr["t"],
                mjr["com"][:, k] - mjr["com"][0, k],
                "--",
                color=f"C{k}",
                label=f"{lab} MuJoCo",
            )
    axes[0].set_ylabel("CoM displacement [m]")
    q0 = ours["quat"][0]
    axes[1].plot(
        ours["t"], np.degrees(angle_between(ours["quat"], q0[None, :])), label="hydrus_pivot"
    )
    if mjr is not None:
        axes[1].plot(
            mjr["t"], np.degrees(angle_between(mjr["quat"], q0[None, :])), "--", label="MuJoCo"
        )
    axes[1].set_ylabel("root attitude change [deg]")
    for j in range(ours["q"].shape[1]):
        axes[2].plot(ours["t"], np.degrees(ours["q"][:, j]), color=f"C{j}", label=f"q{j + 1}")
        if mjr is not None:
            axes[2].plot(mjr["t"], np.degrees(mjr["q"][:, j]), "--", color=f"C{j}")
    axes[2].set_ylabel("joint angle [deg]" + (" (dashed: MuJoCo)" if mjr is not None else ""))
    for ax in axes:
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Free flight, open loop")
    _save(fig, path)


def plot_aero(c: Check, path: Any) -> None:
    """Check 7: the ground-effect factor against the rotor height."""
    s = c.series
    fig, (ax,) = _axes()
    ax.plot(s["curve_h"], s["curve"], "-", label="Cheeseman–Bennett (clipped)")
    ax.plot(s["h"], s["ours"], "o", mfc="none", label="hydrus_pivot")
    _finish(fig, ax, path, "rotor height h [m]", "thrust factor T_IGE / T_OGE", "Ground effect")


def plot_grasp(c: Check, path: Any) -> None:
    """Check 6: the box's drop against the load over 2 μ_ee f_n."""
    s = c.series
    fig, (ax,) = _axes()
    ax.semilogy(
        s["factors"], np.maximum(np.array(s["ours"]) * 1e3, 1e-4), "o-", label="hydrus_pivot"
    )
    if _ran(s.get("mujoco")):
        ax.semilogy(
            s["factors"], np.maximum(np.array(s["mujoco"]) * 1e3, 1e-4), "x--", label="MuJoCo"
        )
    ax.axvline(1.0, color="k", lw=0.8, label="W = 2 μ_ee f_n")
    _finish(
        fig, ax, path, "load W / (2 μ_ee f_n)", "box drop after the load [mm]", "Grasp by friction"
    )
