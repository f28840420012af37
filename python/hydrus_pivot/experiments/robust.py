"""The robustness ablation: pivoting a box that is not what the robot believes.

The cases are the acceptance of the robust pivot (docs/physics.md §8.7): the true box is the
paper's, the robot believes another one (length, mass, μ, where its pivot edge lies), or an
unplanned push acts on the box mid-pivot. Each case is flown by five controllers:

========== ==================================================================================
name        controller
========== ==================================================================================
position    position control only (no admittance, no estimation)
paper_xz    the paper's world x/z admittance, no estimation (the mission before the estimator)
polar       the polar (pivot-frame) admittance, no estimation
polar_est   the polar admittance with the online pivot estimation
default     the world x/z admittance with the online pivot estimation (the mission's default)
========== ==================================================================================

:func:`run` flies one (case, controller, noise seed); it is a campaign experiment, so the whole
table is one campaign (``hydrus-pivot sweep --preset robust-ablation``, or :func:`ablation_spec`
with :func:`~hydrus_pivot.campaign.run_campaign`). :func:`draw_ablation` draws the figure and
:func:`ablation_table` the markdown tables from its ``results.parquet``.

Every controller flies the same sensor noise for a given ``noise_seed``: the campaign's own run
seed (derived from the whole row, controller included) is not used, so that the controllers are
compared on the same noise.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..campaign import CampaignSpec, run_campaign
from ..campaign.command import add_workers
from ..commands import Command, Context, Flags, Report, add_number
from ..errors import InvalidParamsError
from . import pivot
from .common import RunResult

__all__ = [
    "ACCEPTANCE",
    "CASES",
    "COMMAND",
    "CONTROLLERS",
    "GOALS",
    "ablation_spec",
    "ablation_table",
    "acceptance",
    "draw_ablation",
    "run",
]

#: The push of the acceptance: 2 N on the box, 3 s, from t = 10 s (the pivot runs from 5 s
#: to about 23 s, so θ goes from about 25° to 40° while it lasts).
PUSH_START_S = 10.0
PUSH_DURATION_S = 3.0
PUSH_FORCE_N = 2.0


def _push(direction: tuple[float, float, float]) -> list[dict[str, Any]]:
    return [
        {
            "body": "box",
            "force": [PUSH_FORCE_N * c for c in direction],
            "start": PUSH_START_S,
            "end": PUSH_START_S + PUSH_DURATION_S,
        }
    ]


def _case_kwargs(case: str) -> dict[str, Any]:
    """The ``pivot.run`` keywords of a case (the true box is always the paper's)."""
    box = _core.BoxParams.paper()
    table: dict[str, dict[str, Any]] = {
        "exact": {},
        "length+3cm": {"box_model": box.replace(length=box.length + 0.03)},
        "length-3cm": {"box_model": box.replace(length=box.length - 0.03)},
        "pivot+3cm": {"believed_pivot_offset": 0.03},
        "mass+20%": {"box_model": box.replace(mass=box.mass * 1.2)},
        "mass-20%": {"box_model": box.replace(mass=box.mass * 0.8)},
        "mu0.4": {"box": box.replace(mu=0.4), "box_model": box.replace(mu=0.5)},
        "mu0.8": {"box": box.replace(mu=0.8), "box_model": box.replace(mu=0.5)},
        "push_x": {"disturbances": _push((1.0, 0.0, 0.0))},
        "push_y": {"disturbances": _push((0.0, 1.0, 0.0))},
    }
    return table[case]


#: The cases, name -> what differs from the exact model. ``push_x`` is the acceptance's push
#: (along the box's axis, towards its far end: the case measured before the estimator);
#: ``push_y`` pushes across the pivot plane instead, beyond the acceptance.
CASES: dict[str, str] = {
    "exact": "exact model",
    "length+3cm": "believed length +3 cm",
    "length-3cm": "believed length −3 cm",
    "pivot+3cm": "pivot edge 3 cm off along x",
    "mass+20%": "believed mass +20 %",
    "mass-20%": "believed mass −20 %",
    "mu0.4": "true μ 0.4, believed 0.5",
    "mu0.8": "true μ 0.8, believed 0.5",
    "push_x": "2 N push along +x, 3 s mid-pivot",
    "push_y": "2 N push across (+y), 3 s mid-pivot",
}

#: The cases of the acceptance (every case but ``push_y``).
ACCEPTANCE: tuple[str, ...] = tuple(c for c in CASES if c != "push_y")

#: The controllers, name -> (admittance on, ``MissionParams`` overrides).
CONTROLLERS: dict[str, tuple[bool, dict[str, Any]]] = {
    "position": (False, {"estimation": False}),
    "paper_xz": (True, {"admittance_frame": "world_xz", "estimation": False}),
    "polar": (True, {"admittance_frame": "pivot_polar", "estimation": False}),
    "polar_est": (True, {"admittance_frame": "pivot_polar", "estimation": True}),
    "default": (True, {}),
}


def run(
    *,
    case: str = "exact",
    controller: str = "default",
    noise_seed: int = 0,
    seed: int = 0,
    **kwargs: Any,
) -> RunResult:
    """Flies one case with one controller (:data:`CASES`, :data:`CONTROLLERS`).

    Args:
        case: The model error or disturbance.
        controller: The controller.
        noise_seed: The simulation seed (sensor noise), the same for every controller.
        seed: The campaign's run seed; not used (see the module's docstring).
        **kwargs: Further ``pivot.run`` keywords (``max_duration``, ``downwash_gain``, ...).

    Raises:
        InvalidParamsError: For an unknown case or controller, naming it.
    """
    del seed
    if case not in CASES:
        raise InvalidParamsError(f"invalid `case` = {case!r}: one of {', '.join(CASES)}")
    if controller not in CONTROLLERS:
        raise InvalidParamsError(
            f"invalid `controller` = {controller!r}: one of {', '.join(CONTROLLERS)}"
        )
    admittance, mission = CONTROLLERS[controller]
    kw: dict[str, Any] = {**_case_kwargs(case), **kwargs}
    kw["mission"] = {**mission, **kw.get("mission", {})}
    return pivot.run(admittance=admittance, seed=int(noise_seed), **kw)


def ablation_spec(
    seeds: int = 3,
    cases: Sequence[str] | None = None,
    controllers: Sequence[str] | None = None,
) -> Any:
    """The ablation as a campaign: case × controller × noise seed 0..``seeds``−1.

    Returns:
        A :class:`~hydrus_pivot.campaign.CampaignSpec`.
    """

    return CampaignSpec(
        name="robust-ablation",
        experiment="robust",
        grid={
            "case": list(cases or CASES),
            "controller": list(controllers or CONTROLLERS),
            "noise_seed": list(range(seeds)),
        },
    )


def _rows(results: str | Path | Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    if isinstance(results, (str, Path)):
        import pyarrow.parquet as pq

        path = Path(results)
        return list(pq.read_table(path / "results.parquet" if path.is_dir() else path).to_pylist())
    return list(results)


def _ranges(
    rows: Sequence[Mapping[str, Any]], metric: str, scale: float = 1.0
) -> dict[tuple[str, str], tuple[float, float]]:
    out: dict[tuple[str, str], list[float]] = {}
    for r in rows:
        v = r.get(metric)
        if isinstance(v, (int, float)) and np.isfinite(v):
            out.setdefault((str(r["case"]), str(r["controller"])), []).append(scale * float(v))
    return {k: (min(v), max(v)) for k, v in out.items()}


#: The metrics of :func:`ablation_table`: (column, label, scale, format).
_TABLES = (
    ("max_force_error_n", "maximum force-tracking error while pivoting, N", 1.0, "{:.2f}"),
    ("max_theta_error_deg", "largest θ̂ error while pivoting, °", 1.0, "{:.2f}"),
    ("pivot_slip_m", "pivot-edge slip, mm", 1e3, "{:.2f}"),
)


def ablation_table(results: str | Path | Sequence[Mapping[str, Any]]) -> str:
    """Markdown tables (force error, θ̂ error, pivot slip; the range over the seeds) and the
    success count of every cell, from a campaign folder, a Parquet file or rows."""
    rows = _rows(results)
    cases = [c for c in CASES if any(r["case"] == c for r in rows)]
    ctrls = [c for c in CONTROLLERS if any(r["controller"] == c for r in rows)]
    parts = []
    for metric, label, scale, fmt in _TABLES:
        rng = _ranges(rows, metric, scale)
        lines = [f"{label}:", "", "| case | " + " | ".join(ctrls) + " |"]
        lines.append("|---|" + "---|" * len(ctrls))
        for c in cases:
            cells = []
            for k in ctrls:
                lo, hi = rng.get((c, k), (float("nan"), float("nan")))
                cells.append(f"{fmt.format(lo)}–{fmt.format(hi)}")
            lines.append(f"| {CASES[c]} | " + " | ".join(cells) + " |")
        parts.append("\n".join(lines))
    ok = ["success (and no saturation), runs:", "", "| case | " + " | ".join(ctrls) + " |"]
    ok.append("|---|" + "---|" * len(ctrls))
    for c in cases:
        cells = []
        for k in ctrls:
            cell = [r for r in rows if r["case"] == c and r["controller"] == k]
            good = sum(1 for r in cell if r.get("success") and not r.get("saturated"))
            cells.append(f"{good}/{len(cell)}")
        ok.append(f"| {CASES[c]} | " + " | ".join(cells) + " |")
    parts.append("\n".join(ok))
    return "\n\n".join(parts) + "\n"


def draw_ablation(results: str | Path | Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Draws the ablation figure: per case, each controller's maximum force-tracking error
    (bar: the worst seed, tick: the best) against the 1 N goal, and the largest θ̂ error against
    the 0.5° goal. Returns the PNG's path."""
    import matplotlib.pyplot as plt

    from .. import figstyle

    rows = _rows(results)
    cases = [c for c in CASES if any(r["case"] == c for r in rows)]
    ctrls = [c for c in CONTROLLERS if any(r["controller"] == c for r in rows)]
    fig, axs = plt.subplots(2, 1, figsize=(12, 7.5), layout="constrained", sharex=True)
    width = 0.8 / max(len(ctrls), 1)
    x = np.arange(len(cases))
    panels = (
        ("max_force_error_n", "max force error [N]", 1.0, "goal 1 N"),
        ("max_theta_error_deg", "max θ̂ error [°]", 0.5, "goal 0.5°"),
    )
    for ax, (metric, ylabel, goal, goal_label) in zip(axs, panels, strict=True):
        rng = _ranges(rows, metric)
        for i, k in enumerate(ctrls):
            lo = np.array([rng.get((c, k), (np.nan, np.nan))[0] for c in cases])
            hi = np.array([rng.get((c, k), (np.nan, np.nan))[1] for c in cases])
            xs = x - 0.4 + width * (i + 0.5)
            ax.bar(xs, hi, width, label=k)
            ax.plot(xs, lo, "_", color="k", markersize=6)
        ax.axhline(goal, color="r", linestyle="--", linewidth=1, label=goal_label)
        ax.set_ylabel(ylabel)
        ax.grid(axis="y", alpha=0.3)
    axs[0].legend(ncol=len(ctrls) + 1, loc="upper right", fontsize="small")
    axs[0].set_title("The box is not what the robot believes (bar: worst seed, −: best seed)")
    axs[1].set_xticks(x, [CASES[c] for c in cases], rotation=25, ha="right", fontsize="small")
    return figstyle.save(fig, path)


#: The acceptance's goals for the default controller: (metric, limit, scale, label).
GOALS: tuple[tuple[str, float, float, str], ...] = (
    ("max_force_error_n", 1.0, 1.0, "max force error [N]"),
    ("max_theta_error_deg", 0.5, 1.0, "max theta error [deg]"),
    ("pivot_slip_m", 1.0, 1e3, "pivot slip [mm]"),
)


def acceptance(
    results: str | Path | Sequence[Mapping[str, Any]], controller: str = "default"
) -> dict[str, Any]:
    """The acceptance check of ``controller`` over the :data:`ACCEPTANCE` cases in ``results``:
    every run succeeded without saturation, and the worst value of each :data:`GOALS` metric
    is within its limit.

    Returns:
        ``{"runs", "succeeded", "worst": {metric: (value, limit, case)}, "met"}`` (values in
        the units of the labels).
    """
    rows = [r for r in _rows(results) if r["controller"] == controller and r["case"] in ACCEPTANCE]
    good = sum(1 for r in rows if r.get("success") and not r.get("saturated"))
    worst: dict[str, tuple[float, float, str]] = {}
    for metric, limit, scale, _ in GOALS:
        vals = [
            (scale * float(r[metric]), str(r["case"]))
            for r in rows
            if isinstance(r.get(metric), (int, float))
        ]
        v, case = max(vals, default=(float("nan"), ""))
        worst[metric] = (v, limit, case)
    met = bool(rows) and good == len(rows) and all(v <= lim for v, lim, _ in worst.values())
    return {"runs": len(rows), "succeeded": good, "worst": worst, "met": met}


def _arguments(p: argparse.ArgumentParser) -> None:

    add_number(p, "--seeds", "noise seeds per cell (0..N-1)", lo=1, hi=100, integer=True, default=3)
    add_workers(p)
    p.add_argument(
        "--case",
        action="append",
        choices=list(CASES),
        help="a case to fly (repeatable; default: all)",
    )
    p.add_argument(
        "--controller",
        action="append",
        choices=list(CONTROLLERS),
        help="a controller to fly (repeatable; default: all)",
    )


def _run(args: argparse.Namespace, ctx: Context) -> Any:
    """the robust-pivoting ablation: model errors and pushes, five controllers

    Flies every case of a box that is not what the robot believes (length ±3 cm, pivot edge
    3 cm off, mass ±20 %, μ 0.4/0.8 against a believed 0.5, a 2 N push along +x and one
    across) with five controllers (position only, the paper's x/z admittance, the polar
    admittance, each admittance with the online pivot estimation) on --seeds noise seeds, as
    a campaign on every core. Writes the campaign folder (results.parquet, report.png, ...)
    with ablation.png (force and θ̂ errors per case and controller) and ablation.md (the
    tables). Exit code 3 when the default controller misses the acceptance (every run
    succeeds unsaturated; force error <= 1 N, θ̂ error <= 0.5°, pivot slip <= 1 mm). An
    interrupted ablation continues with `hydrus-pivot sweep --resume --out DIR`.
    """

    spec = ablation_spec(args.seeds, args.case, args.controller)
    result = run_campaign(spec, ctx.out, workers=args.workers, keep_runs="failed")
    draw_ablation(ctx.out, ctx.out / "ablation.png")
    (ctx.out / "ablation.md").write_text(ablation_table(ctx.out), encoding="utf-8")
    return result


def _summary(result: Any, args: argparse.Namespace, ctx: Context) -> Report:
    s = result.summary
    rows: list[tuple[str, str]] = [
        ("runs", f"{s['done']} of {s['rows']} ({s['success_rate']:.1%} succeeded)")
    ]
    check = acceptance(ctx.out)
    if check["runs"]:
        rows.append(("default: succeeded", f"{check['succeeded']}/{check['runs']}"))
        for metric, _, _, label in GOALS:
            v, limit, case = check["worst"][metric]
            rows.append((f"default: {label}", f"{v:.3g} (goal <= {limit:g}; worst: {case})"))
        rows.append(("acceptance", "met" if check["met"] else "NOT met"))
    return Report(
        "Robust pivoting ablation: the box is not what the robot believes",
        rows,
        notes=[
            f"wrote {ctx.out}/ ablation.png, ablation.md, results.parquet, report.png",
        ],
        exit_code=0 if check["met"] or not check["runs"] else 3,
    )


COMMAND: Command[Any] = Command("robust", Flags.OUT, _arguments, _run, _summary)
