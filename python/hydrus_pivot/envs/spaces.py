"""Observation and action spaces of ``HydrusPivot-v0``.

The observation is the robot's own estimates, laid out by
:meth:`hydrus_pivot._core.PivotStepper.observation_layout` (see :data:`OBSERVATION_BOUNDS` for
each entry's unit and bounds); the true state is never part of it. The actions are normalised
to [-1, 1] and scaled here:

* ``"residual"``: ``[dx, dz, dfx, dfz]`` times :data:`RESIDUAL_SCALE` — an offset of the CoG
  position set point (the admittance's ``p_d``) in world x and z (m) and of the planned force on
  the box ``f_R`` in world x and z (N), while the robot carries the box (take-off, hover, pivot).
  Zero is the model-based controller unchanged.
* ``"setpoint"``: ``[x, y, z, yaw, q_1 … q_{n−1}]`` mapped affinely onto
  :data:`SETPOINT_BOUNDS` (CoG position, world, m; CoG-frame yaw, rad) and the robot's joint
  range (rad): the flight controller tracks it, with the mission's planned force and squeeze,
  while the robot carries the box; the mission's own ground phase, release and retreat run as
  they are.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from .. import _core

__all__ = [
    "OBSERVATION_BOUNDS",
    "RESIDUAL_SCALE",
    "SETPOINT_BOUNDS",
    "action_space",
    "observation_layout",
    "observation_space",
    "setpoint_bounds",
    "truth_layout",
]

#: Scale of the normalised residual action: x and z position offset (m), then x and z force
#: offset (N). A full action moves the set point by 10 cm (three times the 3 cm pivot-edge error
#: of a believed box 3 cm too long, which the admittance absorbs) and the force target by 5 N
#: (2.5 times the paper's 2 N force-tracking bound): enough to correct such errors, and enough
#: that uniform noise of this size makes the mission fail (a box sliding, a missed angle).
RESIDUAL_SCALE: tuple[float, float, float, float] = (0.1, 0.1, 5.0, 5.0)

#: Set-point action range: CoG x, y, z (world, m) and yaw (rad); the joints use the robot's
#: joint limits. The box's pivot edge starts at the origin and the box is about 1 m long.
SETPOINT_BOUNDS: dict[str, tuple[float, float]] = {
    "x": (-1.5, 1.5),
    "y": (-1.0, 1.0),
    "z": (0.0, 2.5),
    "yaw": (-math.pi, math.pi),
}

#: Bounds of each observation entry (every component of it), in its unit: generous physical
#: limits (observations are clipped to them). ``joint_angle`` uses the robot's limits.
OBSERVATION_BOUNDS: dict[str, tuple[float, float]] = {
    "time": (0.0, 1.0e4),  # s
    "mocap_position": (-20.0, 20.0),  # m
    "mocap_quaternion": (-1.0, 1.0),
    "mocap_velocity": (-20.0, 20.0),  # m/s
    "mocap_angular_velocity": (-50.0, 50.0),  # rad/s
    "imu_gyro": (-50.0, 50.0),  # rad/s
    "imu_accel": (-200.0, 200.0),  # m/s²
    "ft_head": (-500.0, 500.0),  # N
    "ft_tail": (-500.0, 500.0),  # N
    "force_estimate": (-500.0, 500.0),  # N
    "theta_est": (-math.pi, math.pi),  # rad
    "theta_cmd": (-math.pi, math.pi),  # rad
    "plan_force": (-500.0, 500.0),  # N
    "plan_point": (-5.0, 5.0),  # m
    "plan_squeeze": (0.0, 500.0),  # N
    "phase": (0.0, 1.0),  # one-hot over hydrus_pivot._core.PHASES
}


def observation_layout(robot: _core.RobotParams) -> list[tuple[str, int]]:
    """The observation's entries (name, width) in order for ``robot``."""
    return _core.PivotStepper.observation_layout(robot.n_links)


def truth_layout(robot: _core.RobotParams) -> list[tuple[str, int]]:
    """The true state's entries (name, width) in order for ``robot`` (the ``info`` keys)."""
    return _core.PivotStepper.truth_layout(robot.n_links)


def _bounds(name: str, robot: _core.RobotParams) -> tuple[float, float]:
    if name == "joint_angle":
        # The encoders read the true angle to their resolution: a little margin past the limits.
        return robot.joint_min - 0.1, robot.joint_max + 0.1
    return OBSERVATION_BOUNDS[name]


def observation_space(robot: _core.RobotParams, mode: str = "flat") -> spaces.Space[Any]:
    """The observation space: a flat float32 ``Box`` or (``mode="dict"``) a ``Dict`` of them."""
    layout = observation_layout(robot)
    if mode == "dict":
        return spaces.Dict(
            {
                name: spaces.Box(*_bounds(name, robot), shape=(w,), dtype=np.float32)
                for name, w in layout
            }
        )
    lo = np.concatenate([np.full(w, _bounds(k, robot)[0]) for k, w in layout])
    hi = np.concatenate([np.full(w, _bounds(k, robot)[1]) for k, w in layout])
    return spaces.Box(lo.astype(np.float32), hi.astype(np.float32), dtype=np.float32)


def action_space(robot: _core.RobotParams, mode: str) -> spaces.Box:
    """The normalised action space of ``mode`` (``"residual"`` or ``"setpoint"``)."""
    width = 4 if mode == "residual" else 4 + robot.n_links - 1
    return spaces.Box(-1.0, 1.0, shape=(width,), dtype=np.float32)


def setpoint_bounds(robot: _core.RobotParams) -> tuple[npt.NDArray[np.float64], ...]:
    """Lower and upper ends of the set-point action, ``[x, y, z, yaw, q…]`` (m, rad)."""
    nj = robot.n_links - 1
    lo = [SETPOINT_BOUNDS[k][0] for k in ("x", "y", "z", "yaw")] + [robot.joint_min] * nj
    hi = [SETPOINT_BOUNDS[k][1] for k in ("x", "y", "z", "yaw")] + [robot.joint_max] * nj
    return np.array(lo), np.array(hi)
