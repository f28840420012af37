"""Geometry helpers: the x-z pivot plane, quaternions in [x, y, z, w] order."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from . import _core

__all__ = ["box_pose_on_edge", "grasp_placement", "rotate"]

FloatArray = npt.NDArray[np.float64]


def rotate(q: npt.ArrayLike, v: npt.ArrayLike) -> FloatArray:
    """Rotates vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4) in ``[x, y, z, w]`` order.

    Shapes broadcast against each other (one quaternion for many vectors or the reverse);
    ``v + 2w (u × v) + 2 u × (u × v)`` with ``u`` the vector part, so ``q`` must be normalised.
    """
    qa = np.asarray(q, dtype=np.float64)
    va = np.asarray(v, dtype=np.float64)
    u, w = qa[..., :3], qa[..., 3:4]
    t = 2.0 * np.cross(u, va)
    out: FloatArray = va + w * t + np.cross(u, t)
    return out


def box_pose_on_edge(
    box: _core.BoxParams, theta: float, pivot: tuple[float, float] = (0.0, 0.0)
) -> npt.NDArray[np.float64]:
    """Pose of a box resting on its pivot edge at angle θ: ``[x, y, z, qx, qy, qz, qw]``.

    Args:
        box: The box.
        theta: Box angle θ, rad (0 lying flat, π/2 upright); the far end is lifted.
        pivot: World (x, y) of the pivot edge's midpoint, m.

    Returns:
        The centre position, m, and orientation (a rotation by -θ about y), shape (7,).
    """
    c, s = math.cos(theta), math.sin(theta)
    a, b = box.length / 2, box.height / 2
    centre = [pivot[0] + a * c - b * s, pivot[1], a * s + b * c]
    return np.array([*centre, 0.0, -math.sin(theta / 2), 0.0, math.cos(theta / 2)])


def grasp_placement(
    model: _core.RobotModel, q: npt.ArrayLike, box: _core.BoxParams, theta: float = 0.0
) -> npt.NDArray[np.float64]:
    """Root pose that puts the two end-effector spheres on the box's side faces at the grasp.

    The sphere midpoint goes to the grasp point p_R(θ) (mid-thickness, ``grasp_from_end`` from
    the far end, box pivoting about the origin), the line between the spheres along world y
    (head sphere on +y when that keeps the robot's CoG beyond the far end, +x), the robot level.

    Args:
        model: The robot model (with end effectors).
        q: Joint angles, rad.
        box: The box.
        theta: Box angle, rad.

    Returns:
        ``[x, y, z, qx, qy, qz, qw]`` of the root (link 1) frame.

    Raises:
        InvalidParamsError: If the robot has no end effectors.
    """
    return _core.grasp_placement(model, q, box, theta)
