"""Geometry helpers: the x-z pivot plane, quaternions in [x, y, z, w] order, and the scene's
shapes in their body frames (link beams, rotor guards, end-effector spheres, box corners) that
the Rerun recording and the scene frames both draw."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core
from .errors import InfeasibleError, InvalidParamsError

__all__ = [
    "GUARD_SAMPLES",
    "box_corners",
    "box_lowest",
    "box_pose_on_edge",
    "end_effector_points",
    "grasp_placement",
    "grasp_shape",
    "grasp_skew",
    "guard_circle",
    "rotate",
]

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


#: Points on a drawn rotor guard circle (the first and last coincide, closing it).
GUARD_SAMPLES = 49


def end_effector_points(robot: dict[str, Any]) -> list[tuple[int, FloatArray]]:
    """The end-effector sphere centres in their links' frames: ``[(0, head), (n - 1, tail)]``.

    The head sphere sits on link 1 at ``(-a cos α, a sin α, h)``, the tail sphere on link n at
    ``(L + a cos α, a sin α, h)`` (``a`` arm length, ``α`` arm angle, ``h`` height, ``L`` link
    length; m, rad). To the world: ``link_position + rotate(link_quaternion, point)``.

    Args:
        robot: ``RobotParams.to_dict()``.

    Returns:
        (link index, local point (3,), m) for the head, then the tail; empty if the robot has
        no end effectors.
    """
    ee = robot.get("end_effector")
    if ee is None:
        return []
    n, ll = len(robot["links"]), robot["link_length"]
    c, s = math.cos(ee["arm_angle"]), math.sin(ee["arm_angle"])
    return [
        (0, np.array([-ee["arm_length"] * c, ee["arm_length"] * s, ee["height"]])),
        (n - 1, np.array([ll + ee["arm_length"] * c, ee["arm_length"] * s, ee["height"]])),
    ]


def grasp_skew(traj: dict[str, Any], robot: dict[str, Any], k: int) -> float:
    """How far apart along the box the two sphere centres sit at sample ``k`` of a recorded run,
    from the world's link and box poses, m (0: the grasp line square to the box).

    Measured along ``ẑ × ŷ_box``: the side faces the spheres hold are the box's ±y faces, so
    this is the horizontal direction along them, for a box lying flat (its long axis) and one
    standing on its end alike.

    Args:
        traj: ``Sim.run_mission``'s trajectory (``link_position``, ``link_quaternion``,
            ``box_quaternion``).
        robot: ``RobotParams.to_dict()`` (with end effectors).
        k: The sample.
    """
    points = end_effector_points(robot)
    if not points:
        raise InvalidParamsError("robot.end_effector: None (a grasp needs end effectors)")
    lp, lq = traj["link_position"][k], traj["link_quaternion"][k]
    centres = [lp[i] + rotate(lq[i], p) for i, p in points]
    y_box = rotate(traj["box_quaternion"][k], np.array([0.0, 1.0, 0.0]))
    along = np.cross([0.0, 0.0, 1.0], y_box)
    along /= max(float(np.linalg.norm(along)), 1e-12)
    return abs(float(np.dot(centres[0] - centres[1], along)))


def guard_circle(robot: dict[str, Any], link: int, samples: int = GUARD_SAMPLES) -> FloatArray:
    """Link ``link``'s rotor guard in its frame: a circle of ``rotor_guard_radius`` about the
    rotor (``links[link]["rotor"]``) in the link's x-y plane, (samples, 3), m; closed (the last
    point is the first)."""
    rotor = np.asarray(robot["links"][link]["rotor"], dtype=np.float64)
    guard = robot["rotor_guard_radius"]
    ring = np.linspace(0, 2 * math.pi, samples)
    circle: FloatArray = np.c_[
        rotor[0] + guard * np.cos(ring), rotor[1] + guard * np.sin(ring), np.full(samples, rotor[2])
    ]
    return circle


def box_corners(
    box: dict[str, Any], position: npt.ArrayLike, quaternion: npt.ArrayLike
) -> FloatArray:
    """The 8 corners of the box (a cuboid length × width × height centred at ``position``,
    rotated by ``quaternion``, [x, y, z, w]) in the world, m, (8, 3).

    Corner ``k`` has the signs ``(±x, ±y, ±z)`` of bits 2, 1, 0 of ``k`` (a set bit: +), e.g.
    corner 0 is ``(-, -, -)``, corner 7 ``(+, +, +)``.
    """
    half = np.array([box["length"], box["width"], box["height"]], dtype=np.float64) / 2
    signs = np.array([[(k >> 2) & 1, (k >> 1) & 1, k & 1] for k in range(8)], dtype=np.float64)
    local = (2 * signs - 1) * half
    out: FloatArray = np.asarray(position, dtype=np.float64) + rotate(quaternion, local)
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


def grasp_shape(robot: _core.RobotParams, width: float, outer: float = 1.35) -> list[float]:
    """A symmetric shape (a, b, a) whose end-effector spheres are ``width + 2 r`` apart.

    The outer joints are fixed at ``outer`` rad and the middle one is solved by bisection, so
    the spheres touch both faces of an object ``width`` m wide. (The grasp optimizer chooses the
    best such shape for the pivot; a hovering, object-holding shape only needs one.)

    Raises:
        InfeasibleError: If no middle angle within the joint limits reaches the width.
    """
    if robot.n_links != 4 or not robot.has_end_effectors:
        raise InfeasibleError("grasp_shape handles the 4-link robot with end effectors")
    model = _core.RobotModel(robot)
    radius = float(robot.to_dict()["end_effector"]["sphere_radius"])

    def gap(b: float) -> float:
        p = model.at([outer, b, outer]).ee_positions
        assert p is not None
        return float(np.linalg.norm(p[0] - p[1])) - (width + 2 * radius)

    lo, hi = 0.2, robot.joint_max
    if gap(lo) * gap(hi) > 0:
        raise InfeasibleError(f"no shape with outer joints at {outer} rad reaches width {width} m")
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if gap(lo) * gap(mid) <= 0 else (mid, hi)
    return [outer, 0.5 * (lo + hi), outer]


def box_lowest(traj: dict[str, Any], box: dict[str, Any] | Any) -> FloatArray:
    """Height of the box's lowest corner above the ground at every sample of a trajectory
    (``box_position``, ``box_quaternion``), m; ``box`` is ``BoxParams`` or its dict."""
    d = box if isinstance(box, dict) else box.to_dict()
    half = np.array([d["length"], d["width"], d["height"]]) / 2
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    pos, quat = np.asarray(traj["box_position"]), np.asarray(traj["box_quaternion"])
    z = [pos[:, 2] + rotate(quat, np.broadcast_to(c, pos.shape))[:, 2] for c in signs * half]
    lowest: FloatArray = np.min(z, axis=0)
    return lowest
