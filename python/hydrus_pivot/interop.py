"""The robot and its world for other tools: URDF (ROS, PyBullet, MuJoCo, Gazebo, Isaac read it)
and MJCF (MuJoCo).

:func:`robot_urdf` writes the robot as a URDF, read from the same sources as the simulator so
that no number can drift from it: each link's own mass, centre of mass and inertia
(``RobotParams.links``), the end effectors as child links carrying their mass (the solid sphere
the model lumps), the world's colliders (:meth:`~hydrus_pivot._core.Sim.colliders`) as collision
and visual geometry, the joints at the model's link length.
``RobotParams.from_urdf`` reads it back (and any URDF of the same convention, lumping fixed
parts), so ``RobotParams.from_urdf(robot_urdf(r)) == r``.

The convention (docs/architecture.md §13):

- links ``link1`` … ``linkN`` in a chain, ``link1`` the root (URDF has no floating base: a tool
  adds its own), joined by revolute joints ``joint1`` … ``joint{N-1}`` about their z axes, the
  joint angle 0 the links in line, with the robot's joint limits, effort and velocity;
- the rotors as massless fixed child frames ``thrust1`` … ``thrustN`` (the lab's names; an
  explicit zero inertial, as some readers give a link without one a mass of 1) at the rotor
  points, each with a ``<hydrus_rotor direction="±1"/>`` element (the spin direction σ_i
  of the drag moment; URDF readers ignore elements they do not know);
- the end-effector sphere centres as fixed child links ``end_effector1`` (on the head link)
  and ``end_effector2`` (on the tail link), each with the end effector's mass as a solid sphere
  and the sphere as its collision shape;
- collision shapes: spheres and cylinders as such (rapier's cylinders run along y, URDF's along
  z: they are turned), boxes as boxes, and each capsule (URDF has none) as a cylinder with a
  sphere at each end.

:func:`robot_mjcf` is the MuJoCo model of the world the validation report compares against
(:func:`hydrus_pivot.validate.world_mjcf`), with the robot alone or with a box.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core
from .errors import InvalidParamsError

__all__ = ["robot_mjcf", "robot_urdf"]

FloatArray = npt.NDArray[np.float64]


def _rotation(q: npt.ArrayLike) -> FloatArray:
    """The rotation matrix of a unit quaternion ``[x, y, z, w]``."""
    x, y, z, w = np.asarray(q, dtype=np.float64)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _rpy(r: FloatArray) -> FloatArray:
    """URDF's fixed-axis roll, pitch, yaw of a rotation matrix (R = Rz(y) Ry(p) Rx(r)), rad."""
    pitch = math.asin(max(-1.0, min(1.0, -float(r[2, 0]))))
    if abs(math.cos(pitch)) > 1e-12:
        roll = math.atan2(float(r[2, 1]), float(r[2, 2]))
        yaw = math.atan2(float(r[1, 0]), float(r[0, 0]))
    else:  # gimbal lock: the yaw absorbs the roll
        roll, yaw = 0.0, math.atan2(-float(r[0, 1]), float(r[1, 1]))
    return np.array([roll, pitch, yaw])


def _num(v: npt.ArrayLike) -> str:
    return " ".join(repr(float(x)) for x in np.asarray(v, dtype=np.float64).ravel())


def _origin(parent: ET.Element, xyz: npt.ArrayLike, rot: FloatArray | None = None) -> None:
    rpy = np.zeros(3) if rot is None else _rpy(rot)
    ET.SubElement(parent, "origin", xyz=_num(xyz), rpy=_num(rpy))


def _shape(link: ET.Element, kind: str, xyz: FloatArray, rot: FloatArray, **size: str) -> None:
    """One shape as both the collision and the visual geometry of ``link``."""
    for tag in ("collision", "visual"):
        e = ET.SubElement(link, tag)
        _origin(e, xyz, rot)
        ET.SubElement(ET.SubElement(e, "geometry"), kind, size)


#: Takes URDF's cylinder axis (z) to rapier's (y): a rotation by −90° about x.
_Z_TO_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def _collider(link: ET.Element, c: dict[str, Any]) -> None:
    pos, rot = np.asarray(c["position"], dtype=np.float64), _rotation(c["quaternion"])
    if c["shape"] == "ball":
        _shape(link, "sphere", pos, np.eye(3), radius=repr(float(c["radius"])))
    elif c["shape"] == "cylinder":
        size = {"radius": repr(float(c["radius"])), "length": repr(2 * float(c["half_height"]))}
        _shape(link, "cylinder", pos, rot @ _Z_TO_Y, **size)
    elif c["shape"] == "capsule":
        a, b = (pos + rot @ np.asarray(p, dtype=np.float64) for p in c["segment"])
        axis = b - a
        length = float(np.linalg.norm(axis))
        radius = repr(float(c["radius"]))
        if length > 0:
            z = axis / length
            x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross(z, [1.0, 0.0, 0.0])
            x /= np.linalg.norm(x)
            frame = np.column_stack([x, np.cross(z, x), z])
            _shape(link, "cylinder", (a + b) / 2, frame, radius=radius, length=repr(length))
        for end in (a, b):
            _shape(link, "sphere", end, np.eye(3), radius=radius)
    else:
        _shape(link, "box", pos, rot, size=_num(2 * np.asarray(c["half_extents"])))


def _inertial(link: ET.Element, mass: float, com: npt.ArrayLike, tensor: tuple[float, ...]) -> None:
    """``<inertial>``: ``mass`` kg at ``com`` (link frame, m), ``tensor`` (ixx, ixy, ixz, iyy,
    iyz, izz) about it in the link's axes, kg·m²."""
    inertial = ET.SubElement(link, "inertial")
    _origin(inertial, com)
    ET.SubElement(inertial, "mass", value=repr(float(mass)))
    names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    ET.SubElement(
        inertial, "inertia", {k: repr(float(v)) for k, v in zip(names, tensor, strict=True)}
    )


def _frame(robot_el: ET.Element, name: str, parent: str, xyz: npt.ArrayLike) -> ET.Element:
    """A massless frame ``name`` fixed to ``parent`` at ``xyz`` (parent frame, m)."""
    frame = ET.SubElement(robot_el, "link", name=name)
    joint = ET.SubElement(robot_el, "joint", name=f"{name}_joint", type="fixed")
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=name)
    _origin(joint, xyz)
    return frame


def robot_urdf(robot: _core.RobotParams | None = None, q: npt.ArrayLike | None = None) -> str:
    """The robot as a URDF document (the convention of the module docs); the inverse of
    ``RobotParams.from_urdf`` (what URDF does not hold, such as the thrust limits, is not in it).

    Args:
        robot: The robot (default ``RobotParams.hydrus()``).
        q: A shape the world must accept, rad, shape (n-1,) (default the robot's rest shape).
            The URDF does not depend on it: its joint angles start at 0 and a reader sets them
            (the colliders are read in their links' frames).

    Returns:
        The URDF text (SI units: m, kg, kg·m², rad, N·m, rad/s).

    Raises:
        InvalidParamsError: For a ``q`` the world refuses (wrong length, non-finite, links
            overlapping).
    """
    robot = robot or _core.RobotParams.hydrus()
    d = robot.to_dict()
    n = robot.n_links
    colliders = _core.Sim(robot, None, _core.SimParams(noise=False), q0=q).colliders()
    root = ET.Element("robot", name=f"hydrus_{n}_link")
    for i, link_d in enumerate(d["links"]):
        link = ET.SubElement(root, "link", name=str(link_d["name"]))
        ixx, iyy, izz, ixy, ixz, iyz = link_d["inertia"]
        _inertial(link, link_d["mass"], link_d["com"], (ixx, ixy, ixz, iyy, iyz, izz))
        for c in colliders:
            if c["body"] == i and not c["end_effector"]:
                _collider(link, c)
    names = [str(link_d["name"]) for link_d in d["links"]]
    for i in range(1, n):
        joint = ET.SubElement(root, "joint", name=f"joint{i}", type="revolute")
        ET.SubElement(joint, "parent", link=names[i - 1])
        ET.SubElement(joint, "child", link=names[i])
        # The child's frame at joint angle 0: the link length along x, no rotation (the
        # model's chain; tests/test_interop.py checks the frames against MuJoCo's kinematics).
        _origin(joint, [d["link_length"], 0.0, 0.0])
        ET.SubElement(joint, "axis", xyz="0 0 1")
        ET.SubElement(
            joint,
            "limit",
            lower=repr(float(d["joint_min"])),
            upper=repr(float(d["joint_max"])),
            effort=repr(float(d["joint_effort"])),
            velocity=repr(float(d["joint_velocity"])),
        )
    for i, link_d in enumerate(d["links"]):
        frame = _frame(root, f"thrust{i + 1}", names[i], link_d["rotor"])
        # Massless, said explicitly: some readers (Bullet) give a link without one a mass of 1.
        _inertial(frame, 0.0, [0.0, 0.0, 0.0], (0.0,) * 6)
        ET.SubElement(frame, "hydrus_rotor", direction=repr(float(link_d["rotor_direction"])))
    ee = d.get("end_effector")
    if ee is not None:
        # Each end effector: its mass as a solid sphere at the sphere centre (as the model lumps
        # it), the sphere as its collision shape.
        a, al, h = ee["arm_length"], ee["arm_angle"], ee["height"]
        centres = [
            (names[0], [-a * math.cos(al), a * math.sin(al), h]),
            (names[-1], [d["link_length"] + a * math.cos(al), a * math.sin(al), h]),
        ]
        r, m = float(ee["sphere_radius"]), float(ee["mass"])
        for k, (parent, centre) in enumerate(centres):
            frame = _frame(root, f"end_effector{k + 1}", parent, centre)
            j = 0.4 * m * r * r
            _inertial(frame, m, [0.0, 0.0, 0.0], (j, 0.0, 0.0, j, 0.0, j))
            _shape(frame, "sphere", np.zeros(3), np.eye(3), radius=repr(r))
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def robot_mjcf(
    robot: _core.RobotParams | None = None,
    q: npt.ArrayLike | None = None,
    box: _core.BoxParams | None = None,
    sim: _core.SimParams | None = None,
) -> str:
    """The MuJoCo model (MJCF) of the robot at shape ``q`` standing at the origin, with ``box``
    if given: the model the validation report runs (:func:`hydrus_pivot.validate.world_mjcf`:
    lumped link bodies, every collider as a geom, the rotors as motors on their sites, the
    joints as position servos; controls n thrusts, N, then n − 1 joint targets, rad).

    Raises:
        InvalidParamsError: For anything :class:`~hydrus_pivot._core.Sim` refuses.
    """
    from .validate.mjcf import world_mjcf

    if box is not None and not isinstance(box, _core.BoxParams):
        raise InvalidParamsError(f"invalid `box` = {box!r}: expected BoxParams or None")
    return world_mjcf(robot, box, sim, q=q)
