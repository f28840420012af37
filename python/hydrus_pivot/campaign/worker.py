"""One row, run where a backend puts it (a local worker process or a Ray worker).

:func:`execute` takes a :class:`Task` (plain data: it crosses process and machine boundaries)
and returns the row's result columns. It never raises for a failing run: an
:class:`~hydrus_pivot.errors.InfeasibleError`, any other exception (a Rust panic included) or a
non-finite trajectory becomes ``status`` and ``error``.
"""

from __future__ import annotations

import math
import os
import signal
import time
import traceback
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from ..errors import InfeasibleError
from ..jsonio import write_json
from ..recording import use_recording_id
from ..rundir import run_dir
from .factors import Experiment, build_kwargs, experiment_function, experiment_name

__all__ = [
    "FAILURE_REASONS",
    "PIVOT_SLIDE_M",
    "STATUSES",
    "Task",
    "execute",
    "failure_reason",
    "init_worker",
]

#: ``status`` of a row: the mission succeeded, ran and failed, had no plan or grasp
#: (``InfeasibleError``), raised anything else or produced NaN, or its worker process died twice.
STATUSES = ("success", "failure", "infeasible", "error", "crashed")

#: ``failure_reason`` of a row that did not succeed (None for a success).
FAILURE_REASONS = (
    "thrust saturation",
    "grasp slip",
    "pivot slide",
    "infeasible plan",
    "tilt",
    "phase timeout",
    "rotor lost",
    "cannot hold altitude",
    "goal not reached",
    "error",
    "worker died",
)

#: Travel of the pivot edge on the ground above which a failed pivot counts as a slide, m.
PIVOT_SLIDE_M = 0.05


class Task(TypedDict):
    """What a worker needs to run one row (picklable plain data).

    Attributes:
        experiment: What the row runs: a registered experiment's name or the function itself
            (pickled by reference: the worker imports its module).
        values: The fixed overrides and the row's factor values (no ``replicate``).
        seed: The row's run seed.
        row: The row's index.
        row_id: The row's key.
        keep: Whether to write the run folder: ``"none"``, ``"failed"`` or ``"all"``.
        runs_dir: Where the run folders go (``<out>/runs``).
        recording_id: The Rerun recording id of the row's ``run.rrd``.
        threads: Threads of the compiled code's parallel loops (the grasp optimizer) in this
            worker: the cores divided among the workers, so that they do not oversubscribe.
    """

    experiment: Experiment
    values: dict[str, Any]
    seed: int
    row: int
    row_id: str
    keep: str
    runs_dir: str
    recording_id: str
    threads: int


def init_worker() -> None:
    """Set-up of a local worker process: Ctrl-C is the parent's to handle (it stops the
    workers), and the runs draw no progress bars of their own."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ["HYDRUS_PIVOT_PROGRESS"] = "0"


def _scalar_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    """Scalar metrics (numbers, bools, text, None); a dict of scalars flattens to
    ``key.sub`` columns; arrays and lists are left out."""
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        if isinstance(value, dict):
            for sub, v in value.items():
                if _is_scalar(v):
                    out[f"{key}.{sub}"] = _plain(v)
        elif _is_scalar(value):
            out[key] = _plain(value)
    return out


def _is_scalar(v: Any) -> bool:
    return v is None or isinstance(v, (bool, int, float, str, np.bool_, np.integer, np.floating))


def _plain(v: Any) -> Any:
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.floating):
        return float(v)
    return v


def failure_reason(status: str, metrics: dict[str, Any]) -> str | None:
    """Why a row failed, one of :data:`FAILURE_REASONS` (None for a success).

    The mission's abort reason comes first (thrust saturating, grasp lost, tilt, timeout, a
    rotor lost, a robot that cannot hold its altitude);
    without one, a grasp that slid > 2 cm on the box is a grasp slip, a pivot edge that slid
    more than :data:`PIVOT_SLIDE_M` a pivot slide, anything else the goal not reached.
    """
    if status == "success":
        return None
    if status == "infeasible":
        return "infeasible plan"
    if status == "error":
        return "error"
    if status == "crashed":
        return "worker died"
    abort = metrics.get("abort_reason")
    by_abort = {
        "thrust saturating": "thrust saturation",
        "grasp lost": "grasp slip",
        "tilt too large": "tilt",
        "phase timeout": "phase timeout",
        "rotor lost": "rotor lost",
        "cannot hold altitude": "cannot hold altitude",
    }
    if abort in by_abort:
        return by_abort[abort]
    if metrics.get("grasp_lost"):
        return "grasp slip"
    slide = metrics.get("pivot_slip_m")
    if isinstance(slide, float) and math.isfinite(slide) and slide > PIVOT_SLIDE_M:
        return "pivot slide"
    return "goal not reached"


#: Trajectory columns that are NaN by design while what they describe does not exist.
_NAN_BY_DESIGN = ("ground_point",)


def _nonfinite(result: Any) -> str | None:
    """The first trajectory array holding NaN or inf, as ``mode/key`` (None if all finite).

    The controller's own signals (``ctrl_*``) are left out: they are NaN by design where they
    do not apply (the force error outside the pivot); so is ``ground_point``, NaN while the box
    touches no ground (a box knocked or tossed into the air).
    """
    for mode, traj in getattr(result, "trajectories", {}).items():
        for key, value in traj.items():
            if key.startswith("ctrl_") or key in _NAN_BY_DESIGN:
                continue
            if isinstance(value, np.ndarray) and value.dtype.kind == "f":
                if not np.isfinite(value).all():
                    return f"{mode}/{key}"
    return None


def execute(task: Task) -> dict[str, Any]:
    """Runs one row; returns ``status``, ``failure_reason``, ``error``, ``wall_s`` (the run's
    wall time, s) and the run's scalar metrics. Never raises for a failing run.

    With ``keep`` the run folder is written to ``runs_dir/row-<index>`` (``metrics.json``,
    ``run.rrd`` with the row's own recording id, plots), or ``error.json`` for a run that
    raised.
    """

    os.environ["HYDRUS_PIVOT_PROGRESS"] = "0"
    # Read once, when the thread pool of the compiled code starts (at this process's first run).
    os.environ["RAYON_NUM_THREADS"] = str(task["threads"])
    t0 = time.perf_counter()
    result: Any = None
    metrics: dict[str, Any] = {}
    error: str | None = None
    try:
        kwargs = build_kwargs(task["experiment"], task["values"])
        result = experiment_function(task["experiment"])(**kwargs, seed=task["seed"])
        raw = result if isinstance(result, dict) else result.metrics
        metrics = _scalar_metrics(raw)
        bad = _nonfinite(result)
        if bad is not None:
            status, error = "error", f"non-finite values (NaN or inf) in the trajectory {bad}"
        else:
            ok = raw.get("success", raw.get("goal_met", True))
            status = "success" if ok else "failure"
    except InfeasibleError as e:
        status, error = "infeasible", str(e)
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as e:  # any failure of the run (a Rust panic too) is a result
        status = "error"
        error = f"{type(e).__name__}: {e}".strip() or type(e).__name__
        tb = traceback.extract_tb(e.__traceback__)
        if tb:
            error += f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})"
    wall = time.perf_counter() - t0
    row: dict[str, Any] = {
        "status": status,
        "failure_reason": failure_reason(status, metrics),
        "error": error,
        "wall_s": wall,
        **metrics,
    }
    keep = task["keep"] == "all" or (task["keep"] == "failed" and status != "success")
    if keep:
        out = Path(task["runs_dir"]) / f"row-{task['row']:05d}"
        try:
            with use_recording_id(task["recording_id"]):
                if result is not None and hasattr(result, "save"):
                    result.save(out, overwrite=True)
                else:
                    with run_dir(out, overwrite=True) as tmp:
                        named = {**task, "experiment": experiment_name(task["experiment"])}
                        write_json(tmp / "error.json", {**row, "task": named})
        except Exception as e:  # the row's result stands; the folder is what failed
            note = f"the run folder {out} was not written: {type(e).__name__}: {e}"
            row["error"] = f"{row['error']}; {note}" if row["error"] else note
    return row
