"""Faults by name, severity and onset (the specs the campaign factors ``fault.kind``,
``fault.severity`` and ``fault.onset`` stand for), the command line's fault specs, and what a
run's metrics say about its faults and how it ended (docs/physics.md §15).

Each kind has three severities: ``mild``, ``realistic`` (what the literature and the lab report
for the hardware: a 100 ms motion-capture dropout, +20 ms latency, a 0.5 N FT bias, 5 N spikes,
one rotor at 80 %) and ``severe``. The onsets are times of the default pivot mission: ``hover``
(4 s, before the pivot), ``early_pivot`` (7 s, θ ≈ 10°) and ``late_pivot`` (17 s, θ ≈ 65°); a
number is a time in seconds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core
from .errors import InvalidParamsError
from .geometry import box_lowest
from .phases import in_phases

__all__ = [
    "CHANGED_FLIGHT_M",
    "DETECTED_AS",
    "LEVELS",
    "ONSETS",
    "RIDE_THROUGH",
    "SAFE_DROP_HEIGHT",
    "SAFE_IMPACT_SPEED",
    "SEVERITIES",
    "fault_metrics",
    "fault_spec",
    "flight_change",
    "parse_fault",
    "path_deviation",
    "rotor_loss",
    "safety_metrics",
]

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
    # The floor under the pivot edge (the default patch) at a friction coefficient of k: the
    # plan asks the ground for up to |f_x| / f_z = 0.126 (at 0 and 90 deg), so 0.2 holds.
    "slippery_floor": _levels((0.2, 0.1, 0.05), lambda k: {"mu": k}),
}


def fault_spec(
    kind: str, severity: str = "realistic", onset: str | float = "early_pivot", **fields: Any
) -> dict[str, Any]:
    """The fault spec (``Sim.add_faults``) of ``kind`` at ``severity`` from ``onset``, with
    ``fields`` replacing the severity's settings of the same name (or its ``duration``), e.g.
    ``fault_spec("rotor", onset="hover", rotor=0, efficiency=0.0)``: a complete loss of
    rotor 0 in hover.

    Raises:
        InvalidParamsError: For an unknown kind, severity or onset (naming it and the choices),
            or a field the kind's settings do not have.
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
    settings = levels[severity]
    for name in fields:
        if name not in settings and name != "duration":
            raise InvalidParamsError(
                f"invalid fault field {name!r} of {kind!r}: one of "
                f"{', '.join([*settings, 'duration'])}"
            )
    return {"kind": kind, "start": start, **settings, **fields}


#: The fault monitor's detection of each fault kind it detects, or the detections that find it
#: (docs/physics.md §15).
DETECTED_AS: dict[str, str | tuple[str, ...]] = {
    "mocap_dropout": "mocap_stale",
    "mocap_latency": "mocap_stale",
    "mocap_outlier": "mocap_outlier",
    "ft_spike": "ft_spike",
    "slippery_floor": "edge_slide",
    "servo_stall": "servo_stall",
    "ft_bias": "ft_bias",
    "ft_drift": "ft_bias",
    "rotor": "weak_rotor",
    "ft_dropout": "ft_dropout",
    "ft_saturation": "ft_saturation",
    "gyro_bias": "gyro_bias",
    "encoder_bias": "encoder_bias",
    # The vertical acceleration follows the thrust commands late: every rotor's by the
    # latency, one rotor's share by a slow motor.
    "command_latency": "actuation_delay",
    "motor_lag": "actuation_delay",
    # The force residual cannot tell the wind's drag on the links from an FT bias: it finds an
    # unexplained horizontal force either way (and the offset follows it, slowly). A wind too
    # weak for it still pushes the robot across the pivot plane: a lateral drift. Once the grip
    # has let go, the residual without the FT forces is the wind's drag: an external force.
    "wind": ("ft_bias", "lateral_drift", "external_force"),
}

#: The detections the controller rides through (predicting, rejecting, taking a found FT,
#: gyro or encoder bias off the readings); a weak rotor it degrades around; the others it only
#: reports (an edge slide, a stalled servo: the mission's abort and set-down act when the
#: pivot cannot go on; a lateral load is not a fault, the mission holds against it).
RIDE_THROUGH = frozenset(
    {"mocap_stale", "mocap_outlier", "ft_spike", "ft_bias", "gyro_bias", "encoder_bias"}
)


def fault_metrics(
    spec: dict[str, Any],
    detections: list[tuple[str, float]],
    weak_rotor: tuple[int, float, float] | None = None,
    degraded: tuple[int, float, float] | None = None,
) -> dict[str, Any]:
    """One injected fault as the metrics list it: its kind, start and duration (s), when the
    controller's fault monitor detected it (the first of the detections that find its kind,
    :data:`DETECTED_AS`, from its start; None: not detected, or a kind without a detector yet)
    and the response (``degraded`` for a ``rotor`` fault the mission degraded around,
    ``ride_through`` when one of its detections is of :data:`RIDE_THROUGH`, else ``none``).
    A ``rotor`` fault also gets the rotor the monitor isolated (``isolated_rotor``, 0-based)
    and its estimated ``estimated_efficiency`` (in [0, 1]; None when none was found), from
    ``weak_rotor`` (rotor, efficiency, time s), and the efficiency the mission last flew it
    with (``believed_efficiency``: 0 for a rotor taken as lost; None when it did not degrade),
    from ``degraded`` (rotor, efficiency, time s)."""
    start = float(spec["start"])
    found = DETECTED_AS.get(spec["kind"], ())
    names = (found,) if isinstance(found, str) else found
    seen = [(t, kind) for kind, t in detections if kind in names and t >= start - 1e-9]
    at = min(seen)[0] if seen else None
    response = "ride_through" if any(k in RIDE_THROUGH for _, k in seen) else "none"
    row = {
        "kind": spec["kind"],
        "start": start,
        "duration": spec.get("duration"),
        "detected_at_s": at,
        "detection_delay_s": None if at is None else at - start,
        "response": response,
    }
    if spec["kind"] == "rotor":
        weak = weak_rotor if weak_rotor is not None and weak_rotor[2] >= start - 1e-9 else None
        row["isolated_rotor"] = None if weak is None else int(weak[0])
        # An estimate of a rotor that fell with the robot can leave [0, 1]: clipped.
        row["estimated_efficiency"] = None if weak is None else min(max(float(weak[1]), 0.0), 1.0)
        flown = degraded if degraded is not None and degraded[2] >= start - 1e-9 else None
        row["believed_efficiency"] = None if flown is None else float(flown[1])
        if flown is not None:
            row["response"] = "degraded"
    return row


#: The highest the box's lowest point may be when the grip opens for an abort to be safe, m.
SAFE_DROP_HEIGHT = 0.01

#: The fastest the robot's CoG may be moving when it touches the ground for a landing to be
#: safe, m/s (the speed of a fall from 5 cm onto the legs).
SAFE_IMPACT_SPEED = 1.0

#: A robot–ground contact force above this is a touch, N.
_TOUCH_FORCE = 0.5

#: The robot's speed at a touch is the largest over this many samples before it (30 ms).
_IMPACT_SAMPLES = 3


def robot_impact_speed(traj: dict[str, Any]) -> float | None:
    """The fastest the robot's CoG moved into a touch-down of the robot on the ground or on
    the box (a contact other than the grasp's) after the take-off (each touch's largest CoG
    speed over the 30 ms before it), m/s; None if the robot never touched either once
    airborne."""
    phase = np.asarray(traj["ctrl_phase"]).astype(int)
    touch = np.linalg.norm(np.asarray(traj["robot_ground_force"]), axis=1) > _TOUCH_FORCE
    touch |= np.linalg.norm(np.asarray(traj["robot_box_force"]), axis=1) > _TOUCH_FORCE
    flown = np.flatnonzero(~in_phases(phase, "ground"))
    if not flown.size:
        return None
    onsets = [i for i in np.flatnonzero(touch[1:] & ~touch[:-1]) + 1 if i > flown[0]]
    if not onsets:
        return None
    speed = np.linalg.norm(np.asarray(traj["robot_velocity"]), axis=1)
    return float(max(speed[max(i - _IMPACT_SAMPLES, 0) : i + 1].max() for i in onsets))


def safety_metrics(
    traj: dict[str, Any], box: _core.BoxParams, success: bool, faults: list[dict[str, Any]]
) -> dict[str, Any]:
    """How the run ended for what it carried and for the robot: ``response``
    (``emergency_landing`` when the robot could not hold its altitude and landed,
    ``set_down`` when the mission set the box down after an abort, ``degraded`` when it flew
    on around a weak rotor, ``ride_through`` when it rode a detected fault through, else
    ``none``), ``box_drop_height_m`` (the box's lowest point when the grip began to open, m:
    at the release, the abort, or the start of an emergency landing that lets go of the box;
    None if it never opened), ``robot_impact_speed_m_s`` (:func:`robot_impact_speed`) and
    ``outcome`` (``success``; ``safe_abort``: aborted with the box at most
    :data:`SAFE_DROP_HEIGHT` up when let go, the robot never onto the ground or the box faster than
    :data:`SAFE_IMPACT_SPEED` and every state finite; else ``unsafe``)."""
    phase = np.asarray(traj["ctrl_phase"]).astype(int)
    opened = np.flatnonzero(in_phases(phase, "release", "aborted"))
    # An emergency landing that lets go of the box (beyond `shed_angle_deg`) opens the grip at
    # its start: no squeeze from its first sample on.
    landing = np.flatnonzero(in_phases(phase, "emergency_landing"))
    if landing.size and np.asarray(traj["ctrl_squeeze_cmd"])[landing[0]] <= 0.0:
        opened = np.append(opened, landing[0])
    drop = float(box_lowest(traj, box)[opened.min()]) if opened.size else None
    impact = robot_impact_speed(traj)
    finite = all(
        bool(np.isfinite(traj[c]).all()) for c in ("link_position", "box_position", "thrust")
    )
    responses = {f["response"] for f in faults}
    if in_phases(phase, "emergency_landing").any():
        response = "emergency_landing"
    elif in_phases(phase, "set_down").any():
        response = "set_down"
    elif "degraded" in responses:
        response = "degraded"
    elif "ride_through" in responses:
        response = "ride_through"
    else:
        response = "none"
    landed_safely = impact is None or impact <= SAFE_IMPACT_SPEED
    if success and finite and landed_safely:
        outcome = "success"
    elif finite and landed_safely and drop is not None and drop <= SAFE_DROP_HEIGHT:
        outcome = "safe_abort"
    else:
        outcome = "unsafe"
    return {
        "response": response,
        "box_drop_height_m": drop,
        "robot_impact_speed_m_s": impact,
        "outcome": outcome,
    }


#: A fault changed the flight when the robot's CoG path left the same-seed healthy run's by more
#: than this, m (or the outcome differs): redrawing the sensor noise alone (healthy runs of
#: seeds 0–5, each against the next) moves the path by 3.7–4.6 mm, so a fault that moves it
#: less changes the flight no more than the noise does (docs/physics.md §15).
CHANGED_FLIGHT_M = 0.005

#: Rows of the first path per block of :func:`path_deviation` (bounds its memory to a few MB).
_PATH_BLOCK = 256


def path_deviation(a: npt.ArrayLike, b: npt.ArrayLike) -> float:
    """The symmetric Hausdorff distance between two sampled paths (n × d and m × d points, m):
    the farthest any point of either lies from the other path's nearest sample. Unlike the
    distance at equal times it does not count a path flown a little earlier or later."""
    pa, pb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if pa.ndim != 2 or pb.ndim != 2 or pa.shape[1] != pb.shape[1] or not (len(pa) and len(pb)):
        raise InvalidParamsError(
            f"invalid paths of shapes {pa.shape} and {pb.shape}: two n × d arrays of points"
        )
    to_b = np.empty(len(pa))
    to_a = np.full(len(pb), np.inf)
    for i in range(0, len(pa), _PATH_BLOCK):
        d = np.linalg.norm(pa[i : i + _PATH_BLOCK, None, :] - pb[None, :, :], axis=-1)
        to_b[i : i + _PATH_BLOCK] = d.min(axis=1)
        np.minimum(to_a, d.min(axis=0), out=to_a)
    return float(max(to_b.max(), to_a.max()))


def flight_change(
    faulty: dict[str, Any], healthy: dict[str, Any], outcomes: tuple[str, str]
) -> dict[str, Any]:
    """How much the faults changed a flight against the healthy run of the same seed (their
    ``mission`` trajectories, and the two ``outcome`` values, faulty first):
    ``flight_change_m`` (:func:`path_deviation` of the robot's CoG paths, m),
    ``healthy_outcome`` and ``flight_changed`` (beyond :data:`CHANGED_FLIGHT_M`, or another
    outcome)."""
    change = path_deviation(faulty["robot_position"], healthy["robot_position"])
    return {
        "flight_change_m": change,
        "healthy_outcome": outcomes[1],
        "flight_changed": bool(change > CHANGED_FLIGHT_M or outcomes[0] != outcomes[1]),
    }


def _balanced(q: np.ndarray, w: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Thrusts ``f`` with ``q f = w`` (4 × k, k ≥ 4): the least-norm ones, or with k = 5 the
    point of the one-dimensional solution line farthest inside ``[lo, hi]`` (the line's
    middle inside the limits; the least-norm point where the line misses them)."""
    f0: np.ndarray = np.linalg.lstsq(q, w, rcond=None)[0]
    if q.shape[1] != 5:
        return f0
    v: np.ndarray = np.linalg.svd(q)[2][-1]  # the null direction
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = (lo - f0) / v, (hi - f0) / v
    t_lo = float(np.where(v != 0, np.minimum(a, b), -np.inf).max())
    t_hi = float(np.where(v != 0, np.maximum(a, b), np.inf).min())
    return f0 + v * ((t_lo + t_hi) / 2) if t_lo <= t_hi else f0


def rotor_loss(robot: _core.RobotParams, q: Any) -> list[dict[str, Any]]:
    """What the other rotors can do when one stops (thrust 0), for each rotor of ``robot`` at
    the joint angles ``q`` (rad): the attainable hover of the remaining allocation columns
    (eq. (3): roll, pitch and yaw torque and thrust per newton of each rotor).

    With four or more rotors left the thrusts balance all four (roll, pitch, yaw, the
    weight): with five (the hexa) the one free direction is spent on the widest margin to the
    thrust limits, which decides feasibility exactly; with more, the least-norm thrusts are
    taken. With three (the quad) roll, pitch and the weight take them all, and their drag
    moments leave a yaw moment nothing balances: the robot spins up at
    ``yaw_moment_nm / I_zz``.

    Returns:
        One dict per lost rotor: ``rotor``; ``thrust`` (N, one per rotor, 0 for the lost
        one); ``feasible`` (every thrust within the robot's limits); ``yaw_moment_nm`` (the
        unbalanced yaw torque, N·m); ``yaw_acceleration_rad_s2``; ``binding`` (``None`` when
        feasible and yaw is balanced, else what fails first: ``thrust_min`` where a rotor
        would have to pull, ``thrust_max``, or ``yaw``).

    Raises:
        InvalidParamsError: For a ``q`` of the wrong length or a shape the model refuses.
    """
    c = _core.RobotModel(robot).at(q)
    alloc = np.asarray(c.allocation, dtype=float)
    n = alloc.shape[1]
    weight = np.array([0.0, 0.0, 0.0, c.total_mass * robot.gravity])
    izz = float(np.asarray(c.inertia)[2, 2])
    rows: list[dict[str, Any]] = []
    for lost in range(n):
        keep = [j for j in range(n) if j != lost]
        q_keep = alloc[:, keep]
        if len(keep) >= 4:
            f_keep = _balanced(q_keep, weight, robot.thrust_min, robot.thrust_max)
        else:  # roll, pitch and thrust take every rotor left; yaw is what remains
            f_keep = np.linalg.solve(q_keep[[0, 1, 3]], weight[[0, 1, 3]])
        thrust = np.zeros(n)
        thrust[keep] = f_keep
        yaw = float(alloc[2] @ thrust)
        low = bool((f_keep < robot.thrust_min - 1e-9).any())
        high = bool((f_keep > robot.thrust_max + 1e-9).any())
        binding = (
            "thrust_min" if low else "thrust_max" if high else "yaw" if abs(yaw) > 1e-6 else None
        )
        rows.append(
            {
                "rotor": lost,
                "thrust": thrust.tolist(),
                "feasible": not (low or high),
                "yaw_moment_nm": yaw,
                "yaw_acceleration_rad_s2": yaw / izz,
                "binding": binding,
            }
        )
    return rows


def parse_fault(text: str) -> dict[str, Any]:
    """A fault spec from the command line's ``KIND:KEY=VAL,KEY=VAL`` (a vector as ``a/b/c``),
    e.g. ``rotor:rotor=1,efficiency=0.7,start=12``.

    Raises:
        InvalidParamsError: For text that is not of that form (naming it).
    """
    kind, _, rest = text.partition(":")
    spec: dict[str, Any] = {"kind": kind.strip()}
    for item in filter(None, (p.strip() for p in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise InvalidParamsError(
                f"invalid --fault {text!r}: expected KIND:KEY=VAL,... (at {item!r})"
            )
        try:
            parts = [float(v) for v in value.split("/")]
        except ValueError:
            raise InvalidParamsError(
                f"invalid --fault {text!r}: {key}={value!r} is not a number"
            ) from None
        number = int(parts[0]) if key in ("rotor", "sensor", "joint") else parts[0]
        spec[key] = parts if len(parts) > 1 else number
    return spec
