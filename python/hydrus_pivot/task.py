"""The task a box is flown with: the force plan for the box the robot believes and the grasp
the optimizer chooses on the true box, where the robot stands to take it. One preparation for
the pivot mission (:func:`hydrus_pivot.experiments.pivot.run`), the Gymnasium environment and
each robot's shape in the cooperative mission."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from . import _core
from .geometry import grasp_placement
from .grasp import GraspResult, optimize_grasp
from .planning import PivotPlan, plan_pivot

__all__ = ["GRASP_LOAD_CASE", "SQUEEZE_SAFETY", "Task", "prepare_task"]

FloatArray = npt.NDArray[np.float64]

#: The plan steps the mission's grasp must carry: every one (``hydrus-pivot optimize`` defaults
#: to the same, so that it answers the configuration the mission flies).
GRASP_LOAD_CASE: Literal["all", "worst"] = "all"

#: Safety factor of the squeeze over |f_R| / (2 μ_ee) every mission plans with (dimensionless).
#: The planner's own default 1.5 leaves the grasp slipping under flight transients in
#: simulation; 3 holds it. The default of every command's ``--squeeze-safety``.
SQUEEZE_SAFETY = 3.0


@dataclass(frozen=True)
class Task:
    """The plan and grasp a box is flown with.

    Attributes:
        plan: The force plan (for the believed box).
        grasp: The optimizer's answer on the true box (every candidate).
        q: The chosen joint angles, rad, (n-1,).
        pose: The root frame's pose at the grasp on the true box, ``[x, y, z, qx, qy, qz, qw]``
            (m, quaternion).
    """

    plan: PivotPlan
    grasp: GraspResult
    q: FloatArray
    pose: FloatArray


def prepare_task(
    robot: _core.RobotParams,
    box: _core.BoxParams,
    box_model: _core.BoxParams | None = None,
    squeeze_safety: float = SQUEEZE_SAFETY,
) -> Task:
    """Plans the pivot for ``box_model`` (the box the robot believes; default the true box)
    and chooses the grasp on the true ``box`` that carries every plan step
    (:data:`GRASP_LOAD_CASE`), with the robot standing where the grasp puts it.

    Raises:
        InvalidParamsError: For a bad input.
        InfeasibleError: When no force plan exists or no grasp configuration carries it.
    """
    plan = plan_pivot(box_model or box, robot=robot, squeeze_safety=squeeze_safety)
    grasp = optimize_grasp(robot, box, plan, load_case=GRASP_LOAD_CASE)
    q = np.asarray(grasp.q_best, dtype=np.float64)
    pose = np.asarray(grasp_placement(_core.RobotModel(robot), q, box), dtype=np.float64)
    return Task(plan, grasp, q, pose)
