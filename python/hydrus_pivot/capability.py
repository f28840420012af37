"""What HYDRUS can lift and what it can pivot: the capability envelope.

For one box shape (length, width, height, box-ground μ; the mass is searched) the largest box
mass the robot can

- **lift**: grasped at its centre of mass (two point contacts carry no moment about the line
  between them, so a lifted box balances only on a line through its CoM; the sphere midpoint
  at (L/2, H/2)), held clear of the ground in static hover: the hover thrusts within the
  limits less the optimizer's 1 N margin, joint torques within the effort limit, the
  end-effector friction cones holding with the mission's squeeze (3 × the friction minimum),
  the allocation well conditioned;
- **pivot**: the force plan (7)-(11) over 0-90° with the same squeeze, and a grasp
  configuration feasible at every plan step (the pivot mission's rule);

each found by bisection on the mass to 10 g, with the constraint that binds at the limit
(``rotor thrust``, ``joint torque``, ``grasp friction``, ``ground friction``, ``allocation``,
``geometry``; ``none`` when feasible up to 50 kg). The grasp optimizer chooses the
configuration of every check (:func:`hydrus_pivot.optimize_grasp`, scalable search beyond 4
links). Masses in kg, lengths in m.

:func:`limits` analyses one shape, :func:`envelope` a grid of shapes in parallel worker
processes, :func:`write_envelope` writes ``capability.json``, ``capability.parquet`` and the
plots.
"""

from __future__ import annotations

import math
import multiprocessing
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import _core
from .errors import InfeasibleError, InvalidParamsError, as_number, expect_type
from .jsonio import write_json
from .progress import progress_bar
from .rundir import run_dir

__all__ = [
    "BINDINGS",
    "DEFAULT_GRID",
    "Limits",
    "envelope",
    "lift_grasp",
    "lift_statics",
    "limits",
    "write_envelope",
]

BINDINGS = (
    "rotor thrust",
    "joint torque",
    "grasp friction",
    "ground friction",
    "allocation",
    "geometry",
    "none",
)
"""Every binding reason."""

DEFAULT_GRID: dict[str, tuple[float, ...]] = {
    "length": (0.6, 0.8, 1.08, 1.4, 1.7, 2.0),
    "section": (0.15, 0.26, 0.40),
    "mu": (0.3, 0.5, 1.0),
}
"""The default shape grid: box length (m), square cross-section width = height (m), μ."""


@dataclass(frozen=True)
class Limits:
    """The lift and pivot limits of one box shape.

    Attributes:
        box: The box (its mass is the one given, not a limit).
        lift_kg: Largest mass lifted, kg (0: none).
        lift_binding: What binds beyond it (one of :data:`BINDINGS`).
        pivot_kg: Largest mass pivoted, kg.
        pivot_binding: What binds beyond it.
        ratio: ``pivot_kg / lift_kg`` (inf when nothing is lifted, NaN when neither).
        lift_q: The lift configuration at the limit, rad (None: none feasible).
        pivot_q: The pivot configuration at the limit, rad.
        raw: Everything the analysis returned (every mass checked, with its reason).
    """

    box: _core.BoxParams
    lift_kg: float
    lift_binding: str
    pivot_kg: float
    pivot_binding: str
    ratio: float
    lift_q: list[float] | None
    pivot_q: list[float] | None
    raw: dict[str, Any]

    def row(self) -> dict[str, Any]:
        """One flat, JSON-ready row (the Parquet table's columns)."""
        b = self.box
        return {
            "length_m": b.length,
            "width_m": b.width,
            "height_m": b.height,
            "mu": b.mu,
            "lift_kg": self.lift_kg,
            "lift_binding": self.lift_binding,
            "pivot_kg": self.pivot_kg,
            "pivot_binding": self.pivot_binding,
            "ratio": self.ratio,
            "lift_q_deg": None if self.lift_q is None else np.degrees(self.lift_q).tolist(),
            "pivot_q_deg": None if self.pivot_q is None else np.degrees(self.pivot_q).tolist(),
        }


def _q(v: Any) -> list[float] | None:
    return None if v is None else [float(x) for x in v]


def limits(
    robot: _core.RobotParams | None = None,
    box: _core.BoxParams | None = None,
    *,
    squeeze_safety: float = 3.0,
    resolution_deg: float = 0.5,
    thrust_margin: float = 1.0,
    mass_tolerance: float = 0.01,
) -> Limits:
    """The lift and pivot mass limits of one box shape (its mass is ignored).

    Args:
        robot: Robot parameters (default: the HYDRUS quad with end effectors).
        box: The box shape and μ (default: the paper's).
        squeeze_safety: Squeeze over the friction minimum, for both tasks (the mission's 3).
        resolution_deg: The grasp optimizer's resolution, degrees.
        thrust_margin: Every rotor within [thrust_min + margin, thrust_max - margin], N.
        mass_tolerance: Width of the final bisection bracket, kg.

    Raises:
        InvalidParamsError: For bad inputs, naming the field.
    """
    robot = robot or _core.RobotParams.hydrus()
    box = box or _core.BoxParams.paper()
    expect_type("robot", robot, _core.RobotParams)
    expect_type("box", box, _core.BoxParams)
    if not robot.has_end_effectors:
        raise InvalidParamsError("invalid `robot.end_effector` = None: grasping needs them")
    with progress_bar("capability", unit="mass") as progress:
        raw = _core.capability(
            _core.RobotModel(robot),
            box,
            as_number("squeeze_safety", squeeze_safety),
            as_number("resolution_deg", resolution_deg),
            as_number("thrust_margin", thrust_margin),
            None,
            as_number("mass_tolerance", mass_tolerance),
            progress,
        )
    return _limits_from(box, raw)


def _limits_from(box: _core.BoxParams, raw: dict[str, Any]) -> Limits:
    lift, pivot = raw["lift"], raw["pivot"]
    return Limits(
        box=box,
        lift_kg=float(lift["mass"]),
        lift_binding=str(lift["binding"]),
        pivot_kg=float(pivot["mass"]),
        pivot_binding=str(pivot["binding"]),
        ratio=float(raw["ratio"]),
        lift_q=_q(lift["q"]),
        pivot_q=_q(pivot["q"]),
        raw=raw,
    )


def lift_statics(
    robot: _core.RobotParams,
    box: _core.BoxParams,
    q: Sequence[float],
    *,
    squeeze_safety: float = 3.0,
    thrust_margin: float = 1.0,
) -> dict[str, Any]:
    """The statics of lifting ``box`` (at its mass, grasped at its CoM) in configuration ``q``.

    Returns:
        ``hover_thrust`` (n,) N, ``joint_torque`` (n-1,) N·m, ``ee_force`` (2, 3) N (the box on
        the head and tail spheres, root frame), ``ee_position`` (2, 3) m and ``cog`` (3,) m in
        the root frame, ``squeeze`` N, ``friction_use`` (largest tangential / (μ_ee normal)),
        ``singular_ratio`` (σ_min/σ_max of Q), ``violation`` (None or one of
        :data:`BINDINGS`), ``grasp_reason`` (the optimizer's check) and ``grasp_from_end`` m.
    """
    return dict(
        _core.lift_statics(
            _core.RobotModel(robot),
            box,
            np.asarray(q, dtype=np.float64),
            as_number("squeeze_safety", squeeze_safety),
            as_number("thrust_margin", thrust_margin),
        )
    )


def lift_grasp(
    robot: _core.RobotParams, box: _core.BoxParams, *, squeeze_safety: float = 3.0
) -> list[float]:
    """The lift configuration the analysis chooses for ``box`` at its mass, rad.

    Raises:
        InfeasibleError: When the box cannot be lifted, naming the binding reason.
    """
    raw = _core.lift_check(
        _core.RobotModel(robot), box, as_number("squeeze_safety", squeeze_safety)
    )
    if raw["violation"] is not None:
        raise InfeasibleError(
            f"cannot lift the {box.mass} kg box: {raw['violation']} ({raw['message']})"
        )
    return [float(x) for x in raw["q"]]


def _shape_limits(args: tuple[dict[str, Any], dict[str, Any], dict[str, Any]]) -> dict[str, Any]:
    """One shape's raw limits in a worker (plain data: the parameter classes do not pickle)."""
    robot, box, kw = args
    os.environ["HYDRUS_PIVOT_PROGRESS"] = "0"
    lim = limits(_core.RobotParams.from_dict(robot), _core.BoxParams.from_dict(box), **kw)
    return lim.raw


def envelope(
    robot: _core.RobotParams | None = None,
    *,
    lengths: Sequence[float] = DEFAULT_GRID["length"],
    sections: Sequence[float] = DEFAULT_GRID["section"],
    mus: Sequence[float] = DEFAULT_GRID["mu"],
    workers: int | None = None,
    **kw: Any,
) -> list[Limits]:
    """The limits over a grid of box shapes (square cross-sections), in worker processes.

    Args:
        robot: Robot parameters (default: the HYDRUS quad).
        lengths: Box lengths, m.
        sections: Cross-section sides (width = height), m.
        mus: Box-ground friction coefficients.
        workers: Worker processes (default: the CPU count).
        **kw: Options of :func:`limits`.

    Returns:
        One :class:`Limits` per shape, ordered by section, then μ, then length.
    """
    robot = robot or _core.RobotParams.hydrus()
    base = _core.BoxParams.paper()
    shapes = [
        base.replace(length=float(ln), width=float(s), height=float(s), mu=float(m))
        for s in sections
        for m in mus
        for ln in lengths
    ]
    jobs = [(robot.to_dict(), b.to_dict(), kw) for b in shapes]
    n = workers or os.cpu_count() or 1
    out: list[Limits] = []
    with progress_bar("capability envelope", unit="shape") as progress:
        if n <= 1:
            for i, job in enumerate(jobs):
                out.append(_limits_from(shapes[i], _shape_limits(job)))
                if progress:
                    progress(i + 1, len(jobs))
        else:
            # Spawned, not forked: a fork of a process whose Rust thread pool is running can
            # deadlock in the child.
            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=n, mp_context=ctx) as pool:
                for i, raw in enumerate(pool.map(_shape_limits, jobs)):
                    out.append(_limits_from(shapes[i], raw))
                    if progress:
                        progress(i + 1, len(jobs))
    return out


MARKERS = {
    "rotor thrust": "o",
    "joint torque": "s",
    "grasp friction": "^",
    "ground friction": "v",
    "allocation": "D",
    "geometry": "x",
    "none": "*",
}
"""Marker style of each binding reason in the plots."""


def plot_envelope(rows: list[Limits], path: Path, title: str) -> None:
    """Max mass against box length (lift and pivot, one panel per cross-section) and the
    pivot/lift ratio; the binding reason as the marker.

    A capacity of zero (the box cannot be lifted or pivoted at all) is a marker on the axis,
    never the end of a line: the line joins computed capacities only. The lift does not depend
    on the ground friction μ and is drawn once; μ values whose pivot capacities are the same
    share one line (their label lists them)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.lines import Line2D

    from . import figstyle

    sections = sorted({r.box.width for r in rows})
    mus = sorted({r.box.mu for r in rows})
    styles = ["-", "--", ":", "-."]
    fig, axes = figstyle.subplots(
        2,
        len(sections),
        width=max(4.2 * len(sections) + 2.6, 10.0),
        panel_height=3.4,
        squeeze=False,
        sharex="col",
    )

    def curve(
        ax: Any, x: list[float], y: list[float], ls: str, color: str, binding: list[str], name: str
    ) -> None:
        y_line = [v if v > 0 else np.nan for v in y]
        ax.plot(x, y_line, ls, color=color, lw=1.2, label=name)
        for xi, yi, b in zip(x, y, binding, strict=True):
            ax.plot(xi, yi, MARKERS[b], color=color, ms=6, mfc="none")

    for j, s in enumerate(sections):
        ax, axr = axes[0, j], axes[1, j]
        series = {
            mu: sorted(
                (r for r in rows if r.box.width == s and r.box.mu == mu), key=lambda r: r.box.length
            )
            for mu in mus
        }
        first = series[mus[0]]
        x = [r.box.length for r in first]
        lift = [r.lift_kg for r in first]
        curve(ax, x, lift, "-", "C0", [r.lift_binding for r in first], "lift (any μ)")
        groups: dict[tuple[float, ...], list[float]] = {}
        for mu, sel in series.items():
            groups.setdefault(tuple(r.pivot_kg for r in sel), []).append(mu)
        for k, (_, group) in enumerate(groups.items()):
            sel = series[group[0]]
            ls = styles[k % len(styles)]
            mu_label = ", ".join(f"{m:g}" for m in group)
            binding = [r.pivot_binding for r in sel]
            curve(ax, x, [r.pivot_kg for r in sel], ls, "C3", binding, f"pivot, μ = {mu_label}")
            ratio = [r.ratio if math.isfinite(r.ratio) and r.ratio > 0 else np.nan for r in sel]
            axr.plot(x, ratio, ls, color="k", marker=".", label=f"μ = {mu_label}")
        ax.axhline(1.2, color="0.5", lw=0.8)
        ax.text(x[0], 1.22, "paper's payload bound 1.2 kg", fontsize=7, color="0.4")
        ax.set_title(f"cross-section {s} × {s} m", fontsize=9)
        ax.set_ylabel("max box mass [kg]")
        axr.set_ylabel("pivot / lift (where both > 0)")
        for a in (ax, axr):
            a.set_xlabel("box length [m]")
            a.grid(alpha=0.3)
            a.tick_params(labelbottom=True)
            figstyle.legend_outside(a)
    handles = [
        Line2D([], [], ls="", marker=m, color="0.2", mfc="none", label=f"binds: {b}")
        for b, m in MARKERS.items()
        if any(b in (r.lift_binding, r.pivot_binding) for r in rows)
    ]
    fig.legend(
        handles=handles,
        loc="outside right upper",
        fontsize=8,
        frameon=False,
        title="marker: what binds",
        title_fontsize=8,
    )
    fig.suptitle(title, fontsize=10)
    figstyle.save(fig, path)


def write_envelope(
    rows: list[Limits],
    out: Path,
    robot: _core.RobotParams,
    *,
    overwrite: bool = False,
    wall_s: float = float("nan"),
) -> Path:
    """Writes ``capability.json`` (every row and the inputs), ``capability.parquet`` (one row
    per shape) and ``capability.png`` into run folder ``out`` (complete or not at all)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = [r.row() for r in rows]
    with run_dir(out, overwrite=overwrite) as tmp:
        write_json(
            tmp / "capability.json",
            {
                "robot": robot.to_dict(),
                "n_links": robot.n_links,
                "wall_time_s": wall_s,
                "shapes": table,
            },
        )
        pq.write_table(pa.Table.from_pylist(table), tmp / "capability.parquet")
        plot_envelope(
            rows, tmp / "capability.png", f"HYDRUS {robot.n_links}-link: what it can lift and pivot"
        )
    return Path(out)
