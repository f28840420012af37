"""Gymnasium environments for learning aerial pivoting (``pip install hydrus-pivot[rl]``).

``HydrusPivot-v0`` (:class:`HydrusPivotEnv`): the pivot mission with a learned residual on the
model-based controller (``action_mode="residual"``, the default) or learned set points
(``"setpoint"``); 100 Hz control over the 1 kHz simulation, one Rust call per env step.
:class:`HydrusPivotVectorEnv` steps N worlds in one Rust call. ``import hydrus_pivot`` registers
the id (on Gymnasium's import when that comes later), as does importing this package.
"""

from __future__ import annotations

try:
    import gymnasium as _gymnasium  # noqa: F401
except ImportError as e:  # the optional dependency: say how to get it
    raise ImportError("hydrus_pivot.envs needs gymnasium: pip install 'hydrus-pivot[rl]'") from e

from .pivot_env import HydrusPivotEnv, Task, task_for
from .randomisation import FACTORS
from .registration import ENV_ID, register_envs
from .reward import RewardWeights
from .rollout import rollout
from .spaces import RESIDUAL_SCALE, SETPOINT_BOUNDS
from .vector import HydrusPivotVectorEnv

__all__ = [
    "ENV_ID",
    "FACTORS",
    "RESIDUAL_SCALE",
    "SETPOINT_BOUNDS",
    "HydrusPivotEnv",
    "HydrusPivotVectorEnv",
    "RewardWeights",
    "Task",
    "register_envs",
    "rollout",
    "task_for",
]

register_envs()
