"""Shared pieces of the experiments: the result type, hover set-up, metrics helpers."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypedDict

import numpy as np
import numpy.typing as npt

from .. import _core
from ..errors import InfeasibleError, InvalidParamsError

if TYPE_CHECKING:
    from ..planning import PivotPlan

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "GraspSummary",
    "RunResult",
    "hover_start",
    "in_phases",
    "max_tilt_deg",
    "phase_index",
    "settle_time",
]


def phase_index(name: str) -> int:
    """The number logged in ``ctrl_phase`` for the mission phase ``name`` (``_core.PHASES``).

    Raises:
        InvalidParamsError: If ``name`` is not a phase of the mission.
    """
    try:
        return _core.PHASES.index(name)
    except ValueError:
        raise InvalidParamsError(
            f"invalid phase {name!r}: one of {', '.join(_core.PHASES)}"
        ) from None


def in_phases(phase: npt.ArrayLike, *names: str) -> npt.NDArray[np.bool_]:
    """Mask of the samples of a logged ``ctrl_phase`` series that are in one of ``names``."""
    return np.isin(np.asarray(phase).astype(int), [phase_index(n) for n in names])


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
        from ..commands import write_json
        from ..rundir import run_dir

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


def max_tilt_deg(traj: dict[str, FloatArray], link: int = 1) -> float:
    """Largest tilt of link ``link``'s z axis from the vertical over the run, degrees."""
    q = traj["link_quaternion"][:, link]  # x, y, z, w
    x, y = q[:, 0], q[:, 1]
    cos_tilt = 1.0 - 2.0 * (x * x + y * y)
    return float(np.degrees(np.arccos(np.clip(cos_tilt, -1.0, 1.0))).max())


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


def grasp_shape(robot: _core.RobotParams, width: float, outer: float = 1.35) -> list[float]:
    """A symmetric shape (a, b, a) whose end-effector spheres are ``width + 2 r`` apart.

    The outer joints are fixed at ``outer`` rad and the middle one is solved by bisection, so
    the spheres touch both faces of an object ``width`` m wide. (The grasp optimizer chooses the
    best such shape for the pivot; a hovering, object-holding shape only needs one.)

    Raises:
        InfeasibleError: If no middle angle within the joint limits reaches the width.
    """
    if robot.n_links != 4 or not robot.has_end_effectors:
        raise InfeasibleError("grasp_shape handles the 4-link robot with end effectors")
    model = _core.RobotModel(robot)
    radius = float(robot.to_dict()["end_effector"]["sphere_radius"])

    def gap(b: float) -> float:
        p = model.at([outer, b, outer]).ee_positions
        assert p is not None
        return float(np.linalg.norm(p[0] - p[1])) - (width + 2 * radius)

    lo, hi = 0.2, robot.joint_max
    if gap(lo) * gap(hi) > 0:
        raise InfeasibleError(f"no shape with outer joints at {outer} rad reaches width {width} m")
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if gap(lo) * gap(mid) <= 0 else (mid, hi)
    return [outer, 0.5 * (lo + hi), outer]
