"""One episode of an environment under a policy: what a baseline, an evaluation and a test all
do with ``HydrusPivot-v0``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym

__all__ = ["rollout"]


def rollout(env: gym.Env[Any, Any], seed: int, policy: Callable[[], Any]) -> tuple[float, bool]:
    """Runs one episode from ``env.reset(seed=seed)`` until it terminates or is truncated.

    Args:
        env: The environment (``HydrusPivot-v0`` or any whose final ``info`` has ``success``).
        seed: The reset seed.
        policy: Called once per step for the action (it may ignore the observation: the
            baseline's zero residual, a random sample).

    Returns:
        The episode's return (the sum of its rewards, 1) and whether it succeeded (the final
        ``info["success"]``).
    """
    env.reset(seed=seed)
    total = 0.0
    while True:
        _, reward, terminated, truncated, info = env.step(policy())
        total += float(reward)
        if terminated or truncated:
            return total, bool(info["success"])
