"""Shared pieces of the experiments: hover set-up and metrics helpers; the result type, the
phases and the grasp shape are re-exported from where they live
(:mod:`hydrus_pivot.result`, :mod:`hydrus_pivot.phases`, :mod:`hydrus_pivot.geometry`)."""

from __future__ import annotations

import argparse
import inspect
import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .. import _core
from ..commands import Report
from ..errors import InfeasibleError
from ..geometry import grasp_shape
from ..metrics import max_tilt_deg
from ..phases import in_phases, phase_index
from ..progress import progress_bar
from ..result import GraspSummary, RunResult

if TYPE_CHECKING:
    from pathlib import Path

    from ..commands import Context

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "GraspSummary",
    "RunResult",
    "fly_mission",
    "grasp_shape",
    "hover_start",
    "in_phases",
    "max_tilt_deg",
    "phase_index",
    "plot_on_save",
    "run_report",
    "run_with_flags",
    "saved",
    "settle_time",
]


def fly_mission(
    world: _core.Sim,
    label: str,
    max_duration: float,
    plan: _core.PivotPlan,
    q: npt.ArrayLike,
    mission: dict[str, Any] | None = None,
    flight: _core.FlightParams | None = None,
    **kwargs: Any,
) -> tuple[dict[str, Any], float]:
    """``world.run_mission`` with a progress bar named ``label``: the trajectory and the wall
    time it took, s (``kwargs`` are :meth:`Sim.run_mission`'s keywords)."""
    t0 = time.perf_counter()
    with progress_bar(label) as progress:
        traj = world.run_mission(
            max_duration, plan, q, mission, flight, progress=progress, **kwargs
        )
    return traj, time.perf_counter() - t0


def hover_start(
    robot: _core.RobotParams, q: list[float], height: float
) -> tuple[_core.Configuration, list[float], FloatArray]:
    """The model at ``q``, the root pose putting it at ``height`` (root frame origin, no yaw),
    and the CoG position there (world). The CoG frame's yaw in the world is ``c.cog_yaw``:
    references must use it as the yaw target."""
    c = _core.RobotModel(robot).at(q)
    if not c.is_feasible:
        raise InfeasibleError(f"cannot hover at q = {list(q)}: {c.infeasible_reason}")
    pose = [0.0, 0.0, float(height)]
    return c, pose, c.cog + np.array(pose)


def settle_time(t: FloatArray, err: FloatArray, t0: float, window: float, band: float) -> float:
    """Time after ``t0`` until ``err`` stays within ``band`` for the rest of the window, s.

    ``inf`` (``null`` in ``metrics.json``) when it is still outside the band at the window's end:
    it never settled.
    """
    m = (t >= t0) & (t < t0 + window)
    tt, ee = t[m], err[m]
    outside = np.nonzero(ee > band)[0]
    if len(outside) == 0:
        return 0.0
    last = outside[-1]
    if last == len(ee) - 1:
        return math.inf
    return float(tt[last + 1]) - float(t0)


def plot_on_save(result: RunResult, name: str, figure: str, *args: Any) -> None:
    """Registers the PNG ``name`` of ``result``, drawn when it is saved by
    ``hydrus_pivot.plots.<figure>(result, *args, path)`` (matplotlib is imported only then)."""

    def draw(path: Any) -> None:
        from .. import plots

        getattr(plots, figure)(result, *args, path)

    result.artifacts[name] = draw


def saved(result: RunResult, ctx: Context) -> RunResult:
    """``result`` after writing it to the command's run folder (``--out``, ``--overwrite``)."""
    result.save(ctx.out, overwrite=ctx.overwrite)
    return result


def run_report(
    title: str,
    rows: list[tuple[str, str]],
    out: Path,
    *,
    success: bool,
    notes: list[str] | None = None,
) -> Report:
    """The report of a command that flew a mission into the run folder ``out``: the files it
    holds, how to open its recording ``run.rrd``, then ``notes``; exit code 3 when the mission
    ran but failed its goal."""
    files = ", ".join(sorted(p.name for p in out.iterdir())) if out.is_dir() else ""
    return Report(
        title,
        rows,
        notes=[f"wrote {out}/ {files}", f"open the recording with: rerun {out}/run.rrd"]
        + (notes or []),
        exit_code=0 if success else 3,
    )


def run_with_flags(
    fn: Callable[..., RunResult],
    args: argparse.Namespace,
    ctx: Context,
    *positional: Any,
    **given: Any,
) -> RunResult:
    """Runs an experiment's ``fn(*positional, ...)`` from its command's flags and saves the
    run folder (:func:`saved`).

    Each keyword parameter of ``fn`` takes, unless ``given`` names it: ``seed`` the context's
    seed, ``noise`` the opposite of ``--no-noise``, and any other the flag of the same name
    (``--box-mass`` for ``box_mass``) where the command has one; the rest keep ``fn``'s
    defaults.
    """
    flags = vars(args)
    kwargs = dict(given)
    for name, param in inspect.signature(fn).parameters.items():
        if name in kwargs or param.kind is not inspect.Parameter.KEYWORD_ONLY:
            continue
        if name == "seed":
            kwargs[name] = ctx.seed
        elif name == "noise" and "no_noise" in flags:
            kwargs[name] = not flags["no_noise"]
        elif name in flags:
            kwargs[name] = flags[name]
    return saved(fn(*positional, **kwargs), ctx)
