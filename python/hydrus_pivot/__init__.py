"""hydrus_pivot: simulator, planner and controller for aerial pivoting with HYDRUS.

A transformable multilink drone (4 links, 3 yaw joints, 4 rotors) grasps the far end of a long
box lying on the ground and turns it upright about its other edge (Shi et al., ICRA 2020).

Units are SI throughout (m, kg, s, N, rad); the world frame is z up; see docs/architecture.md §3.
"""

from __future__ import annotations

from . import _gym_hook, errors
from ._core import (
    ApproachParams,
    BoxParams,
    Configuration,
    FlightParams,
    InteractionParams,
    MissionParams,
    RobotModel,
    RobotParams,
    Sim,
    SimParams,
    TumbleParams,
    __version__,
)
from .errors import HydrusError, InfeasibleError, InvalidParamsError
from .geometry import box_pose_on_edge
from .grasp import GraspResult, GraspWeights, optimize_grasp
from .planning import PivotPlan, PlannerWeights, plan_pivot

__all__ = [
    "ApproachParams",
    "BoxParams",
    "Configuration",
    "FlightParams",
    "GraspResult",
    "GraspWeights",
    "HydrusError",
    "InfeasibleError",
    "InteractionParams",
    "InvalidParamsError",
    "MissionParams",
    "PivotPlan",
    "PlannerWeights",
    "RobotModel",
    "RobotParams",
    "Sim",
    "SimParams",
    "TumbleParams",
    "__version__",
    "box_pose_on_edge",
    "errors",
    "optimize_grasp",
    "plan_pivot",
]

_gym_hook.install()
