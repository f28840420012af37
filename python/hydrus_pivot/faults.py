"""Faults by name, severity and onset: the specs the campaign factors ``fault.kind``,
``fault.severity`` and ``fault.onset`` stand for (docs/physics.md §15).

Each kind has three severities: ``mild``, ``realistic`` (what the literature and the lab report
for the hardware: a 100 ms motion-capture dropout, +20 ms latency, a 0.5 N FT bias, 5 N spikes,
one rotor at 80 %) and ``severe``. The onsets are times of the default pivot mission: ``hover``
(4 s, before the pivot), ``early_pivot`` (7 s, θ ≈ 10°) and ``late_pivot`` (17 s, θ ≈ 65°); a
number is a time in seconds.
"""

from __future__ import annotations

import math
from typing import Any

from .errors import InvalidParamsError

__all__ = ["LEVELS", "ONSETS", "SEVERITIES", "fault_spec"]

#: Onset times of the default pivot mission, s.
ONSETS: dict[str, float] = {"hover": 4.0, "early_pivot": 7.0, "late_pivot": 17.0}

#: The severities, mildest first.
LEVELS = ("mild", "realistic", "severe")


def _levels(values: tuple[float, float, float], make: Any) -> dict[str, dict[str, Any]]:
    """One kind's settings at each of :data:`LEVELS` from its three values."""
    return {level: make(v) for level, v in zip(LEVELS, values, strict=True)}


#: Each kind's settings at each severity (:data:`LEVELS`).
SEVERITIES: dict[str, dict[str, dict[str, Any]]] = {
    "rotor": _levels((0.9, 0.8, 0.6), lambda k: {"rotor": 1, "efficiency": k}),
    "motor_lag": _levels((0.05, 0.1, 0.2), lambda k: {"rotor": 1, "time_constant": k}),
    "mocap_dropout": _levels((0.05, 0.1, 0.3), lambda k: {"duration": k}),
    "mocap_latency": _levels((0.01, 0.02, 0.05), lambda k: {"latency": k}),
    "mocap_outlier": _levels((0.02, 0.05, 0.1), lambda k: {"jump": k, "rate": 2.0}),
    "ft_bias": _levels((0.2, 0.5, 1.0), lambda k: {"sensor": 0, "force": [k, 0.0, 0.0]}),
    "ft_drift": _levels((0.02, 0.05, 0.1), lambda k: {"sensor": 0, "rate": [k, 0.0, 0.0]}),
    "ft_spike": _levels((2.0, 5.0, 10.0), lambda k: {"sensor": 0, "magnitude": k, "rate": 2.0}),
    "ft_saturation": _levels((12.0, 8.0, 5.0), lambda k: {"sensor": 0, "limit": k}),
    "ft_dropout": _levels((0.05, 0.1, 0.3), lambda k: {"sensor": 0, "duration": k}),
    "gyro_bias": _levels((0.005, 0.01, 0.03), lambda k: {"bias": [k, 0.0, 0.0]}),
    "encoder_bias": _levels((0.005, 0.01, 0.03), lambda k: {"joint": 1, "bias": k}),
    "servo_stall": _levels((0.5, 2.0, 1e5), lambda k: {"joint": 1, "duration": k}),
    "servo_compliance": _levels((0.7, 0.5, 0.2), lambda k: {"joint": 1, "factor": k}),
    "command_latency": _levels((0.005, 0.01, 0.03), lambda k: {"latency": k}),
    # Gusts of σ (peaks about 2–3 σ) on a mean wind across the box, 10 m length scale.
    "wind": _levels((0.5, 1.0, 2.0), lambda k: {"mean": [0.0, 1.0, 0.0], "gust": k, "scale": 10.0}),
}


def fault_spec(
    kind: str, severity: str = "realistic", onset: str | float = "early_pivot"
) -> dict[str, Any]:
    """The fault spec (``Sim.add_faults``) of ``kind`` at ``severity`` from ``onset``.

    Raises:
        InvalidParamsError: For an unknown kind, severity or onset (naming it and the choices).
    """
    if kind not in SEVERITIES:
        raise InvalidParamsError(f"invalid fault kind {kind!r}: one of {', '.join(SEVERITIES)}")
    levels = SEVERITIES[kind]
    if severity not in levels:
        raise InvalidParamsError(f"invalid fault severity {severity!r}: one of {', '.join(levels)}")
    if isinstance(onset, str):
        if onset not in ONSETS:
            raise InvalidParamsError(
                f"invalid fault onset {onset!r}: one of {', '.join(ONSETS)} or s"
            )
        start = ONSETS[onset]
    elif isinstance(onset, bool) or not isinstance(onset, (int, float)) or not math.isfinite(onset):
        raise InvalidParamsError(f"invalid fault onset {onset!r}: a name or a time in s")
    else:
        start = float(onset)
    return {"kind": kind, "start": start, **levels[severity]}
