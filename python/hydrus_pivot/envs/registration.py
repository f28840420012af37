"""Registration of ``HydrusPivot-v0`` with Gymnasium.

:func:`register_envs` runs on ``import hydrus_pivot`` (at once when Gymnasium is imported, else
on Gymnasium's import: ``hydrus_pivot._gym_hook``) and on ``import hydrus_pivot.envs``; it is
idempotent. Gymnasium 1.x has no plugin entry point, so without importing ``hydrus_pivot`` the
id is ``gymnasium.make("hydrus_pivot:HydrusPivot-v0")``.
"""

from __future__ import annotations

import gymnasium as gym

__all__ = ["ENV_ID", "register_envs"]

#: The environment's id.
ENV_ID = "HydrusPivot-v0"


def register_envs() -> None:
    """Registers ``HydrusPivot-v0`` (single, and the native vector env as its vector entry
    point) unless it is registered already."""
    if ENV_ID in gym.registry:
        return
    gym.register(
        id=ENV_ID,
        entry_point="hydrus_pivot.envs.pivot_env:HydrusPivotEnv",
        vector_entry_point="hydrus_pivot.envs.vector:HydrusPivotVectorEnv",
        disable_env_checker=False,
    )
