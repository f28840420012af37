"""What an experiment returns (:class:`RunResult`) and how it writes its run folder."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypedDict

import numpy as np
import numpy.typing as npt

from .jsonio import write_json
from .planning import PivotPlan
from .rundir import run_dir

__all__ = ["GraspSummary", "RunResult"]

FloatArray = npt.NDArray[np.float64]


class GraspSummary(TypedDict):
    """The grasp configuration a mission flew with, as chosen by the grasp optimizer.

    Attributes:
        q: Joint angles, rad.
        q_deg: The same, degrees.
        bare_hover_thrust_n: Rotor thrusts of the robot alone hovering in that shape (no box),
            N. The thrusts under the box's load are the optimizer's
            ``best["loaded_hover_thrust_n"]``.
        method: How it was chosen (optimizer settings).
        optimizer: :meth:`GraspResult.summary() <hydrus_pivot.grasp.GraspResult.summary>`.
    """

    q: FloatArray
    q_deg: list[float]
    bare_hover_thrust_n: list[float]
    method: str
    optimizer: dict[str, Any]


@dataclass
class RunResult:
    """What an experiment returns.

    Attributes:
        name: Experiment name (the CLI subcommand).
        metrics: JSON-ready metrics (SI units unless the key ends in ``_deg``). A metric that
            has no finite value (e.g. a settling time when it never settled) is NaN or inf
            here and ``null`` in ``metrics.json``; each experiment documents what that means.
        trajectories: Per run mode, the recorded arrays (``Sim.run_flight`` output).
        inputs: Every input the experiment was run with (JSON-ready).
        artifacts: Extra files to write on save: name -> callable(path).
        grasp: The grasp configuration flown (experiments that grasp by the optimizer).
        plan: The force plan followed (the pivot mission).
        after_save: Called with the run folder once :meth:`save` has written it (e.g. the
            pivot's ``spawn``: stream the recording to a viewer, the run already on disk).
    """

    name: str
    metrics: dict[str, Any]
    trajectories: dict[str, dict[str, FloatArray]]
    inputs: dict[str, Any] = field(default_factory=dict)
    artifacts: dict[str, Any] = field(default_factory=dict)
    grasp: GraspSummary | None = None
    plan: PivotPlan | None = None
    after_save: list[Callable[[Path], None]] = field(default_factory=list)

    def save(self, out: str | Path, *, overwrite: bool = False) -> Path:
        """Writes ``metrics.json`` (strict JSON), ``trajectory.npz`` and the artifacts (plots).

        The files appear in ``out`` only once all are written
        (:func:`~hydrus_pivot.rundir.run_dir`).

        Args:
            out: The run folder; created if missing.
            overwrite: Write into an existing folder that holds files, replacing only the
                files of this run (every other file stays).

        Returns:
            ``out``.

        Raises:
            OutputError: If ``out`` holds files and ``overwrite`` is false, or cannot be
                written; nothing is written then.
        """
        out = Path(out)
        with run_dir(out, overwrite=overwrite) as tmp:
            write_json(tmp / "metrics.json", {**self.metrics, "inputs": self.inputs})
            flat = {
                f"{mode}/{key}": value
                for mode, traj in self.trajectories.items()
                for key, value in traj.items()
            }
            np.savez_compressed(tmp / "trajectory.npz", allow_pickle=False, **flat)
            for name, write in self.artifacts.items():
                write(tmp / name)
        for hook in self.after_save:
            hook(out)
        return out
