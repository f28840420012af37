"""The reward of ``HydrusPivot-v0``, shaped from the pivoting task.

Per env step of length ``dt`` (s), with the true state ``s`` of :func:`truth_layout
<hydrus_pivot.envs.spaces.truth_layout>` after the step and ``s⁻`` before it::

    r = w_progress · (θ − θ⁻) / θ_end                        progress of the true box angle
      − w_force · dt · min(e_f / 2 N, 5)                      force tracking against the plan
      − w_cone · dt · (1 − clip(m / (μ f_n), −1, 1)) / 2      friction-cone margin at the pivot
      − w_slip · |Δ pivot edge (x, y)| / 1 cm                 the box sliding on the ground
      − w_tilt · dt · (tilt / tilt_abort)²                    the robot tilting
      + w_success   on success,   − w_failure   on a failure

``e_f`` is ``|f̂ − f_d|`` against the plan at θ̂ (``plan_force_error``: the paper's 2 N bound
scales it), ``m = μ f_n − |f_t|`` the ground contact's friction-cone margin (``cone_margin``),
``tilt`` the baselink's tilt. The force and cone terms count only while the robot carries the
box (take-off, hover, pivot). A baseline episode (the model-based controller) earns about
``w_progress + w_success`` minus its small tracking costs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InvalidParamsError

__all__ = ["RewardWeights", "step_reward"]


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (see the module docs), each ≥ 0."""

    progress: float = 10.0
    """Reward for taking the box from flat to the end angle."""
    force: float = 1.0
    """Force-tracking penalty rate, per second at 2 N error."""
    cone: float = 1.0
    """Friction-cone penalty rate, per second at the cone's edge."""
    slip: float = 1.0
    """Penalty per centimetre the pivot edge slides."""
    tilt: float = 1.0
    """Tilt penalty rate, per second at the abort tilt."""
    success: float = 10.0
    """Bonus on success."""
    failure: float = 10.0
    """Penalty on a failure (abort, slide, goal missed)."""

    def __post_init__(self) -> None:

        for name, value in vars(self).items():
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise InvalidParamsError(
                    f"invalid `reward.{name}` = {value!r}: must be a finite number >= 0"
                )


def step_reward(
    w: RewardWeights,
    *,
    dt: float,
    theta: float,
    theta_before: float,
    theta_end: float,
    carrying: bool,
    force_error: float,
    cone_margin: float,
    normal_force: float,
    mu: float,
    slide: float,
    tilt: float,
    tilt_abort: float,
    success: bool,
    failure: bool,
) -> float:
    """The reward of one env step (arguments in SI units, angles in rad; see the module docs)."""
    r = w.progress * (theta - theta_before) / theta_end
    if carrying:
        if math.isfinite(force_error):
            r -= w.force * dt * min(force_error / 2.0, 5.0)
        if normal_force > 1e-6 and mu > 0:
            ratio = max(-1.0, min(1.0, cone_margin / (mu * normal_force)))
            r -= w.cone * dt * (1.0 - ratio) / 2.0
    r -= w.slip * slide / 0.01
    r -= w.tilt * dt * (tilt / tilt_abort) ** 2
    if success:
        r += w.success
    if failure:
        r -= w.failure
    return float(r)
