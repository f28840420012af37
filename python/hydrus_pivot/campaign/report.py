"""The campaign's plots, drawn from ``results.parquet`` (``hydrus-pivot sweep-report DIR``).

- ``map_<a>__<b>.png`` for each pair of grid factors (numeric, two levels or more): the success
  rate over the two factors as a heat map (each cell: every row with those two levels, over the
  other factors and the replicates), the most common failure reason of the cell marked by its
  letter (:data:`REASON_MARKS`), next to the largest ``max_force_error_n`` of the cell;
- ``line_<a>.png`` for each grid factor: the success rate and the largest force error against
  its levels (over every other factor), the one-factor sweep;
- ``report.png``: the first pair's maps (or the first line plot) beside the count of each
  failure reason.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import OutputError
from .factors import experiment_name
from .results import RESULTS, SPEC, read_rows
from .spec import CampaignSpec

__all__ = ["REASON_MARKS", "Report", "draw_report", "success_map"]

#: The letter marking a failure reason in a success-map cell.
REASON_MARKS = {
    "thrust saturation": "S",
    "grasp slip": "G",
    "pivot slide": "P",
    "infeasible plan": "I",
    "tilt": "T",
    "phase timeout": "O",
    "goal not reached": "N",
    "error": "E",
    "worker died": "X",
}

FloatArray = npt.NDArray[np.float64]


@dataclass
class Map:
    """A success map over two grid factors.

    Attributes:
        x: The factor along the horizontal axis and its levels.
        y: The factor along the vertical axis and its levels.
        success_rate: Share of successful rows per cell, ``[iy, ix]`` (NaN: no row).
        max_force_error_n: Largest ``max_force_error_n`` of the cell, N (NaN: none).
        reason: Most common failure reason per cell (None: no failure).
        count: Rows per cell.
    """

    x: tuple[str, list[Any]]
    y: tuple[str, list[Any]]
    success_rate: FloatArray
    max_force_error_n: FloatArray
    reason: list[list[str | None]]
    count: npt.NDArray[np.int64]


@dataclass
class Report:
    """What :func:`draw_report` drew.

    Attributes:
        maps: ``(x factor, y factor)`` -> :class:`Map`.
        files: The PNG files written.
    """

    maps: dict[tuple[str, str], Map] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)


def _numeric(levels: list[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in levels)


def _axes_factors(spec: CampaignSpec) -> list[str]:
    return [k for k, v in spec.grid.items() if len(v) >= 2]


def _cells(
    rows: list[dict[str, Any]], x: str, xs: list[Any], y: str, ys: list[Any] | None
) -> dict[tuple[int, int], list[dict[str, Any]]]:
    ix = {json_key(v): i for i, v in enumerate(xs)}
    iy = {json_key(v): i for i, v in enumerate(ys)} if ys is not None else None
    cells: dict[tuple[int, int], list[dict[str, Any]]] = {}
    for r in rows:
        i = ix.get(json_key(r.get(x)))
        j = 0 if iy is None else iy.get(json_key(r.get(y)))
        if i is not None and j is not None:
            cells.setdefault((j, i), []).append(r)
    return cells


def json_key(v: Any) -> Any:
    """A level as a hashable key (numbers as floats, lists as tuples)."""
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    if isinstance(v, (int, float)):
        return float(v)
    if isinstance(v, (list, tuple)):
        return tuple(json_key(x) for x in v)
    return str(v)


def _stats(cell: list[dict[str, Any]]) -> tuple[float, float, str | None]:
    rate = sum(r["status"] == "success" for r in cell) / len(cell)
    errs = [
        float(r["max_force_error_n"])
        for r in cell
        if isinstance(r.get("max_force_error_n"), (int, float))
        and math.isfinite(float(r["max_force_error_n"]))
    ]
    reasons = Counter(r["failure_reason"] for r in cell if r.get("failure_reason"))
    reason = reasons.most_common(1)[0][0] if reasons else None
    return rate, max(errs) if errs else math.nan, reason


def success_map(rows: list[dict[str, Any]], x: str, xs: list[Any], y: str, ys: list[Any]) -> Map:
    """The success map of ``rows`` over factors ``x`` (levels ``xs``) and ``y`` (``ys``)."""
    rate = np.full((len(ys), len(xs)), np.nan)
    force = np.full((len(ys), len(xs)), np.nan)
    count = np.zeros((len(ys), len(xs)), dtype=np.int64)
    reason: list[list[str | None]] = [[None] * len(xs) for _ in ys]
    for (j, i), cell in _cells(rows, x, xs, y, ys).items():
        rate[j, i], force[j, i], reason[j][i] = _stats(cell)
        count[j, i] = len(cell)
    return Map((x, list(xs)), (y, list(ys)), rate, force, reason, count)


def _label(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


#: The unit of a factor, by the last part of its name (``box.mass`` -> kg); a name not here
#: is a pure number (μ, a gain, a seed).
_UNITS = {
    "mass": "kg",
    "length": "m",
    "width": "m",
    "height": "m",
    "pivot_offset": "m",
    "grasp_from_end": "m",
    "duration": "s",
    "force": "N",
    "step_deg": "deg",
}


def _factor_label(name: str) -> str:
    """The axis label of a factor: its name and its unit (``box.mass [kg]``)."""
    last = name.rsplit(".", 1)[-1]
    unit = _UNITS.get(last) or ("deg" if last.endswith("_deg") else None)
    return f"{name} [{unit}]" if unit else name


def _is_seed(name: str) -> bool:
    """A factor whose values are labels, not a scale: neighbours are unrelated runs."""
    return "seed" in name.rsplit(".", 1)[-1] or name == "replicate"


#: Columns beyond which a map's cells print smaller and its x labels stand upright.
_MANY_COLUMNS = 8


def _draw_map(axs: Any, m: Map, fig: Any) -> None:
    x, xs = m.x
    y, ys = m.y
    many = len(xs) > _MANY_COLUMNS
    ax = axs[0]
    im = ax.imshow(m.success_rate, origin="lower", cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
    fig.colorbar(im, ax=ax, label="success rate")
    for j in range(len(ys)):
        for i in range(len(xs)):
            if m.count[j, i] == 0:
                continue
            text = f"{m.success_rate[j, i]:.0%}"
            if m.reason[j][i]:
                text += f"\n{REASON_MARKS.get(str(m.reason[j][i]), '?')}"
            ax.text(i, j, text, ha="center", va="center", fontsize=6 if many else 9)
    ax.set_title("success rate (letter: most common failure)")
    ax2 = axs[1]
    im2 = ax2.imshow(m.max_force_error_n, origin="lower", cmap="viridis", aspect="auto")
    fig.colorbar(im2, ax=ax2, label="max force error [N]")
    ax2.set_title("largest max |f̂ − f_d| while pivoting")
    if np.isnan(m.max_force_error_n).all():
        ax2.text(
            0.5,
            0.5,
            "no force error (no pivot flown)",
            ha="center",
            va="center",
            transform=ax2.transAxes,
        )
    for a in axs:
        # Labels end under their column (anchored at their right end).
        a.set_xticks(
            range(len(xs)),
            [_label(v) for v in xs],
            rotation=90 if many else 45,
            ha="center" if many else "right",
            rotation_mode="default" if many else "anchor",
        )
        a.set_yticks(range(len(ys)), [_label(v) for v in ys])
        a.set_xlabel(_factor_label(x))
        a.set_ylabel(_factor_label(y))


def _title(title: str, reasons: set[str]) -> str:
    """The title followed by the letters of the failure reasons that occur."""
    legend = ", ".join(f"{REASON_MARKS[r]} {r}" for r in REASON_MARKS if r in reasons)
    return f"{title} — {legend}" if legend else title


def _draw_line(ax: Any, rows: list[dict[str, Any]], x: str, xs: list[Any]) -> None:
    cells = _cells(rows, x, xs, "", None)
    stats = [
        _stats(cells[(0, i)]) if (0, i) in cells else (math.nan, math.nan, None)
        for i in range(len(xs))
    ]
    from matplotlib.ticker import MaxNLocator

    pos = xs if _numeric(xs) else list(range(len(xs)))
    # Seeds are labels: no line from one to the next (it would draw a trend that is not there).
    joined = "-" if _numeric(xs) and not _is_seed(x) else ""
    rate = [100.0 * s[0] for s in stats]
    ax.plot(pos, rate, "o" + joined, color="tab:green", label="success rate")
    ax.set_ylim(-5.0, 105.0)
    ax.set_ylabel("success rate [%]")
    ax.set_xlabel(_factor_label(x))
    if not _numeric(xs) or _is_seed(x):
        ax.set_xticks(pos, [_label(v) for v in xs])
    elif all(float(v).is_integer() for v in xs):
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.grid(alpha=0.3)
    forces = [s[1] for s in stats]
    lines = ax.get_lines()
    if not all(math.isnan(f) for f in forces):
        twin = ax.twinx()
        twin.plot(
            pos, forces, "s" + (joined and "--"), color="tab:blue", label="largest max force error"
        )
        twin.set_ylabel("max force error [N]")
        lines += twin.get_lines()
    # Above the axes, outside the data.
    ax.legend(
        lines,
        [str(line.get_label()) for line in lines],
        loc="lower left",
        bbox_to_anchor=(0.0, 1.02),
        ncol=2,
        fontsize=8,
        frameon=False,
        borderaxespad=0.0,
    )


def _draw_reasons(ax: Any, rows: list[dict[str, Any]]) -> None:
    reasons = Counter(str(r["failure_reason"]) for r in rows if r.get("failure_reason"))
    names = [r for r in REASON_MARKS if r in reasons]
    ax.barh(names, [reasons[r] for r in names], color="tab:red")
    ax.set_xlabel("rows")
    n = len(rows)
    ok = sum(r["status"] == "success" for r in rows)
    ax.set_title(f"failure reasons ({n - ok} of {n} rows failed)")
    ax.invert_yaxis()


def draw_report(out: str | Path) -> Report:
    """Draws the plots of the campaign folder ``out`` from its ``results.parquet`` and
    ``spec.toml``; returns the maps and the files.

    Raises:
        OutputError: If ``out`` holds no campaign results.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .. import figstyle

    out = Path(out)
    if not (out / RESULTS).is_file() or not (out / SPEC).is_file():
        raise OutputError(f"cannot draw the report of {out}: it holds no {RESULTS} and {SPEC}")
    spec = CampaignSpec.from_toml(out / SPEC)
    rows = read_rows(out / RESULTS)
    report = Report()
    factors = _axes_factors(spec)
    title = f"{spec.name}: {experiment_name(spec.experiment)}, {len(rows)} runs"
    reasons = {str(r["failure_reason"]) for r in rows if r.get("failure_reason")}
    for a_i, a in enumerate(factors):
        for b in factors[a_i + 1 :]:
            m = success_map(rows, a, spec.grid[a], b, spec.grid[b])
            report.maps[(a, b)] = m
            width = max(12.0, 0.55 * len(m.x[1]) * 2 + 4)
            fig, axs = plt.subplots(1, 2, figsize=(width, 4.8), layout="constrained")
            _draw_map(axs, m, fig)
            fig.suptitle(_title(title, reasons), fontsize=9)
            path = out / f"map_{a}__{b}.png"
            figstyle.save(fig, path)
            report.files.append(path)
    for a in factors:
        fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
        _draw_line(ax, rows, a, spec.grid[a])
        fig.suptitle(f"{title}: over {a}", fontsize=9)
        path = out / f"line_{a}.png"
        figstyle.save(fig, path)
        report.files.append(path)
    # The failure-reason panel only when some row failed (an empty one says nothing).
    failed = any(r.get("failure_reason") for r in rows)
    if report.maps:
        fig, axs = plt.subplots(
            1,
            3 if failed else 2,
            figsize=(17 if failed else 12, 4.8),
            layout="constrained",
            gridspec_kw={"width_ratios": [1.2, 1.2, 0.8] if failed else [1.0, 1.0]},
        )
        _draw_map(axs[:2], next(iter(report.maps.values())), fig)
        if failed:
            _draw_reasons(axs[2], rows)
    else:
        fig, axs = plt.subplots(
            1,
            2 if failed else 1,
            figsize=(12 if failed else 8, 4.5),
            layout="constrained",
            squeeze=False,
        )
        axs = axs[0]
        if factors:
            _draw_line(axs[0], rows, factors[0], spec.grid[factors[0]])
        else:
            statuses = Counter(str(r["status"]) for r in rows)
            axs[0].bar(list(statuses), list(statuses.values()))
            axs[0].set_ylabel("rows")
        if failed:
            _draw_reasons(axs[1], rows)
    every = "" if failed else ", every row succeeded"
    fig.suptitle(_title(title, reasons) + every, fontsize=10)
    path = out / "report.png"
    figstyle.save(fig, path)
    report.files.append(path)
    return report
