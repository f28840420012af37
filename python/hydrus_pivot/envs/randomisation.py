"""Domain randomisation of ``HydrusPivot-v0``: ranges, their checks, and the draw per episode.

Each factor is a ``(lo, hi)`` range drawn uniformly at every reset from the env's seeded
``np_random`` (``reset(seed=…)`` seeds it); a factor left out keeps its nominal value. The
factors (:data:`FACTORS`):

* ``box_mass`` (kg), ``box_length``, ``box_width``, ``box_height`` (m), ``box_mu`` (box–ground
  friction): the true box, inside :meth:`BoxParams.ranges`;
* ``downwash_gain``: the rotor downwash on the box, inside :meth:`SimParams.ranges`;
* ``noise_scale``: every sensor-noise standard deviation of :class:`SimParams` times this (0:
  ideal sensors);
* ``belief_length_error`` (m): the box the planner and the controller believe is this much
  longer than the true one (the assumed pivot edge is off by it);
* ``push_force`` (N) and ``push_time`` (s): a horizontal push of that magnitude in a random
  direction on the box, at that mission time, for :data:`PUSH_DURATION` s.

A new box (true or believed) is planned and its grasp optimised anew (about 0.3 s); the same box
again reuses the cached plan and grasp.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _core
from ..errors import InvalidParamsError

__all__ = ["FACTORS", "PUSH_DURATION", "Episode", "check_ranges", "draw"]

#: Duration of a push, s.
PUSH_DURATION = 0.5

_BOX_FIELDS = {
    "box_mass": "mass",
    "box_length": "length",
    "box_width": "width",
    "box_height": "height",
    "box_mu": "mu",
}

#: Every factor with its unit.
FACTORS: dict[str, str] = {
    "box_mass": "kg",
    "box_length": "m",
    "box_width": "m",
    "box_height": "m",
    "box_mu": "",
    "downwash_gain": "",
    "noise_scale": "",
    "belief_length_error": "m",
    "push_force": "N",
    "push_time": "s",
}

_NOISE_FIELDS = (
    "mocap_position_noise",
    "mocap_attitude_noise",
    "mocap_velocity_noise",
    "mocap_angular_velocity_noise",
    "gyro_noise",
    "accel_noise",
    "ft_force_noise",
    "ft_torque_noise",
)


def _limits(name: str) -> tuple[float, float]:
    """The physical range a factor's values must stay in."""
    if name in _BOX_FIELDS:
        lo, hi, _ = _core.BoxParams.ranges()[_BOX_FIELDS[name]]
        return lo, hi
    if name == "downwash_gain":
        lo, hi, _ = _core.SimParams.ranges()["downwash_gain"]
        return lo, hi
    if name == "belief_length_error":
        return -0.5, 0.5
    return 0.0, math.inf


def check_ranges(ranges: Mapping[str, Any] | None, where: str = "randomize") -> dict[str, Any]:
    """``ranges`` checked: known factors, each ``(lo, hi)`` finite with lo ≤ hi inside the
    factor's physical range; an :class:`InvalidParamsError` naming ``where.factor`` otherwise."""
    out: dict[str, tuple[float, float]] = {}
    for name, value in (ranges or {}).items():
        if name not in FACTORS:
            known = ", ".join(FACTORS)
            raise InvalidParamsError(f"invalid `{where}.{name}`: unknown factor (known: {known})")
        try:
            lo, hi = (float(v) for v in value)
        except (TypeError, ValueError):
            raise InvalidParamsError(
                f"invalid `{where}.{name}` = {value!r}: must be a (lo, hi) pair of numbers"
            ) from None
        low, high = _limits(name)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise InvalidParamsError(
                f"invalid `{where}.{name}` = {value!r}: must be finite with lo <= hi"
            )
        if lo < low or hi > high:
            raise InvalidParamsError(
                f"invalid `{where}.{name}` = {value!r}: must lie within [{low}, {high}]"
                + (f" {FACTORS[name]}" if FACTORS[name] else "")
            )
        out[name] = (lo, hi)
    return out


@dataclass
class Episode:
    """What one episode flies: the true box, the believed box, the sim parameters and pushes."""

    box: _core.BoxParams
    box_model: _core.BoxParams | None
    sim: _core.SimParams
    pushes: list[dict[str, Any]] = field(default_factory=list)
    factors: dict[str, float] = field(default_factory=dict)
    """The drawn value of every randomised factor."""


def draw(
    ranges: Mapping[str, tuple[float, float]],
    rng: np.random.Generator,
    box: _core.BoxParams,
    sim: _core.SimParams,
) -> Episode:
    """One draw of every factor in ``ranges`` (checked) around the nominal ``box`` and ``sim``."""
    values = {name: float(rng.uniform(lo, hi)) for name, (lo, hi) in ranges.items()}
    changes = {_BOX_FIELDS[k]: v for k, v in values.items() if k in _BOX_FIELDS}
    true_box = box.replace(**changes) if changes else box
    sim_changes: dict[str, Any] = {}
    if "downwash_gain" in values:
        sim_changes["downwash_gain"] = values["downwash_gain"]
    if "noise_scale" in values:
        d = sim.to_dict()
        sim_changes.update({k: d[k] * values["noise_scale"] for k in _NOISE_FIELDS})
    new_sim = sim.replace(**sim_changes) if sim_changes else sim
    box_model = None
    if values.get("belief_length_error", 0.0) != 0.0:
        box_model = true_box.replace(length=true_box.length + values["belief_length_error"])
    pushes = []
    if values.get("push_force", 0.0) > 0.0:
        angle = float(rng.uniform(0.0, 2.0 * math.pi))
        f = values["push_force"]
        start = values.get("push_time", 10.0)
        pushes.append(
            {
                "body": "box",
                "force": [f * math.cos(angle), f * math.sin(angle), 0.0],
                "start": start,
                "end": start + PUSH_DURATION,
            }
        )
    return Episode(true_box, box_model, new_sim, pushes, values)
