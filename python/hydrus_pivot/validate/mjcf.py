"""The MuJoCo model (MJCF) of a hydrus_pivot world, read from the world itself.

:func:`world_mjcf` builds a :class:`~hydrus_pivot._core.Sim` with the given arguments and
writes what it holds, so that no copy of a number can drift from the rapier world:

- **bodies:** one per link (a free joint on link 1, hinges about z between the links, each
  hinge's ``ref`` the initial joint angle, so MuJoCo's joint coordinate *is* the joint angle),
  the box on a free joint, the ground as a plane at the top face of the world's ground slab;
- **mass properties:** the lumped link bodies of the robot model
  (:meth:`~hydrus_pivot._core.RobotModel.link_bodies`, the values the rapier bodies are built
  from); the box from ``BoxParams.mass`` with its inertia computed by MuJoCo from the shape;
- **contact geometry:** every collider of the world (:meth:`~hydrus_pivot._core.Sim.colliders`),
  with its pose in its body, copied as a geom (rapier's y-axis cylinders turned to MuJoCo's
  z-axis ones);
- **friction:** rapier multiplies the two colliders' coefficients; MuJoCo takes the larger one,
  so every pair that can touch (ground–box, ground–robot, box–robot; never robot–robot) is an
  explicit ``<pair>`` with the product as its sliding friction (``condim`` 3: no torsional or
  rolling friction, as in rapier);
- **contact softness:** rapier's contact spring (``contact_frequency`` f, ``contact_damping_ratio``
  ζ) as ``solref`` = (1/(2π f), ζ), but MuJoCo clamps the time constant to at least two time
  steps (2 ms at 1 kHz, against 0.8 ms for 200 Hz), so its contacts are softer; ``solimp``
  (0.95, 0.99, 1 mm) and ``impratio`` 10 make its soft friction cone close to a hard one;
- **actuators:** one motor per rotor at the rotor point (force along the link's z, drag moment
  σ_i m_f_rate per newton about it, the rotor lag as MuJoCo's exact first-order filter with
  ``rotor_time_constant``, the command limited to [0, ``thrust_max``]), and one position servo per
  joint (``servo_kp``, ``servo_kd``, torque limited to ``joint_effort``). The controls are the
  thrust commands, N, then the joint targets, rad.

What it does not hold: rotor downwash and ground effect (MuJoCo has neither), the sensors, and
the lower thrust limit of an armed rotor (a command in (0, ``thrust_min``) is not raised to it;
a command of 0 is a rotor off in both).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import _core

__all__ = ["CONTACT", "ContactSettings", "world_mjcf"]


class ContactSettings:
    """MuJoCo's contact parameters of the generated model (see the module docs).

    Attributes:
        solimp: Constraint impedance (d0, d_width, width m): the fraction of the contact force
            MuJoCo lets through at zero and at ``width`` penetration.
        impratio: Frictional to normal impedance ratio of the elliptic cones (> 1 stiffens
            friction against the slow creep of soft friction).
        min_timeconst_steps: MuJoCo's lower limit of ``solref``'s time constant, in time steps.
    """

    solimp = (0.95, 0.99, 0.001)
    impratio = 10.0
    min_timeconst_steps = 2.0


#: The settings :func:`world_mjcf` uses.
CONTACT = ContactSettings()


def _mj_quat(xyzw: npt.ArrayLike) -> list[float]:
    """``[x, y, z, w]`` → MuJoCo's ``[w, x, y, z]``."""
    q = np.asarray(xyzw, dtype=np.float64)
    return [float(q[3]), float(q[0]), float(q[1]), float(q[2])]


def _qmul(a: npt.ArrayLike, b: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Hamilton product of ``[x, y, z, w]`` quaternions."""
    x1, y1, z1, w1 = np.asarray(a, dtype=np.float64)
    x2, y2, z2, w2 = np.asarray(b, dtype=np.float64)
    return np.array(
        [
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        ]
    )


def _qconj(q: npt.ArrayLike) -> npt.NDArray[np.float64]:
    x, y, z, w = np.asarray(q, dtype=np.float64)
    return np.array([-x, -y, -z, w])


def _rotate(q: npt.ArrayLike, v: npt.ArrayLike) -> npt.NDArray[np.float64]:
    qa, va = np.asarray(q, dtype=np.float64), np.asarray(v, dtype=np.float64)
    u, w = qa[:3], qa[3]
    t = 2.0 * np.cross(u, va)
    out: npt.NDArray[np.float64] = va + w * t + np.cross(u, t)
    return out


def _vec(v: npt.ArrayLike) -> str:
    return " ".join(repr(float(x)) for x in np.asarray(v, dtype=np.float64).ravel())


# A rotation by -90° about x: takes MuJoCo's cylinder axis (z) to rapier's (y).
_Z_TO_Y = np.array([-math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4)])


def _geom(c: dict[str, Any], name: str) -> str:
    """One collider as a MuJoCo geom (massless, colliding only through explicit pairs)."""
    pos, quat = np.asarray(c["position"]), np.asarray(c["quaternion"])
    common = f'name="{name}" contype="0" conaffinity="0" mass="0"'
    if c["shape"] == "ball":
        return f'<geom {common} type="sphere" pos="{_vec(pos)}" size="{c["radius"]!r}"/>'
    if c["shape"] == "capsule":
        a, b = (pos + _rotate(quat, p) for p in c["segment"])
        return (
            f'<geom {common} type="capsule" fromto="{_vec(a)} {_vec(b)}" size="{c["radius"]!r}"/>'
        )
    if c["shape"] == "cylinder":
        q = _qmul(quat, _Z_TO_Y)
        return (
            f'<geom {common} type="cylinder" pos="{_vec(pos)}" quat="{_vec(_mj_quat(q))}" '
            f'size="{c["radius"]!r} {c["half_height"]!r}"/>'
        )
    return (
        f'<geom {common} type="box" pos="{_vec(pos)}" quat="{_vec(_mj_quat(quat))}" '
        f'size="{_vec(c["half_extents"])}"/>'
    )


def world_mjcf(
    robot: _core.RobotParams | None = None,
    box: _core.BoxParams | None = None,
    sim: _core.SimParams | None = None,
    *,
    q: npt.ArrayLike | None = None,
    robot_pose: npt.ArrayLike | None = None,
    box_pose: npt.ArrayLike | None = None,
    include_robot: bool = True,
) -> str:
    """The MJCF of the world ``Sim(robot, box, sim, q0=q, robot_pose=..., box_pose=...)``.

    Args:
        robot: The robot (default ``RobotParams.hydrus()``).
        box: The box, or None for a world without one.
        sim: Simulation parameters: time step, contact softness, friction of the robot's
            parts, rotor lag, servo gains (default ``SimParams()``).
        q: Initial joint angles, rad (default the robot's rest shape).
        robot_pose: Root pose, (3,) or (7,) ``[x, y, z, qx, qy, qz, qw]`` (default standing at
            the origin).
        box_pose: Box centre pose, as ``Sim``'s (default flat with its pivot edge at the origin).
        include_robot: False leaves the robot out (checks of the box alone); the world is still
            built with it, where ``robot_pose`` puts it.

    Returns:
        The MJCF text. Controls: n thrust commands (N), then n − 1 joint targets (rad).

    Raises:
        InvalidParamsError: For anything :class:`~hydrus_pivot._core.Sim` refuses.
    """
    robot = robot or _core.RobotParams.hydrus()
    sim = sim or _core.SimParams()
    world = _core.Sim(robot, box, sim, q0=q, robot_pose=robot_pose, box_pose=box_pose)
    state = world.state()
    colliders = world.colliders()
    ground = colliders[0]
    top = float(np.asarray(ground["position"])[2] + np.asarray(ground["half_extents"])[2])
    box_c = next((c for c in colliders if c["body"] == "box"), None)
    parts = [c for c in colliders if isinstance(c["body"], int)] if include_robot else []
    gravity = robot.gravity
    timeconst = max(
        1.0 / (2 * math.pi * sim.contact_frequency), CONTACT.min_timeconst_steps * sim.dt
    )
    solref = f"{timeconst!r} {sim.contact_damping_ratio!r}"
    solimp = _vec(CONTACT.solimp)

    pairs: list[str] = []

    def pair(a: str, b: str, mu: float) -> None:
        pairs.append(
            f'<pair geom1="{a}" geom2="{b}" condim="3" friction="{mu!r} {mu!r} 0 0 0" '
            f'solref="{solref}" solimp="{solimp}"/>'
        )

    body_xml = ""
    if box is not None and box_c is not None:
        pose = state["box_position"], state["box_quaternion"]
        body_xml += (
            f'<body name="box" pos="{_vec(pose[0])}" quat="{_vec(_mj_quat(pose[1]))}">'
            f'<freejoint name="box"/>'
            f'<geom name="box" type="box" size="{_vec(box_c["half_extents"])}" '
            f'mass="{box.mass!r}" contype="0" conaffinity="0"/></body>'
        )
        pair("ground", "box", ground["friction"] * box_c["friction"])
    actuators = ""
    if include_robot:
        n = robot.n_links
        bodies = _core.RobotModel(robot).link_bodies()
        lp, lq = state["link_position"], state["link_quaternion"]
        d = robot.to_dict()
        chain = ""
        for i in reversed(range(n)):
            b = bodies[i]
            m = np.asarray(b["inertia"])
            full = _vec([m[0, 0], m[1, 1], m[2, 2], m[0, 1], m[0, 2], m[1, 2]])
            if i == 0:
                pos, quat, joint = lp[0], lq[0], '<freejoint name="root"/>'
            else:
                inv = _qconj(lq[i - 1])
                pos = _rotate(inv, lp[i] - lp[i - 1])
                quat = _qmul(inv, lq[i])
                qi = float(state["joint_angle"][i - 1])
                joint = f'<joint name="j{i - 1}" type="hinge" axis="0 0 1" ref="{qi!r}"/>'
            geoms = []
            for k, c in enumerate(c for c in parts if c["body"] == i):
                name = f"l{i}_{'ee' if c['end_effector'] else k}"
                geoms.append(_geom(c, name))
                pair("ground", name, ground["friction"] * c["friction"])
                if box_c is not None:
                    pair("box", name, box_c["friction"] * c["friction"])
            rotor = d["links"][i]["rotor"]
            chain = (
                f'<body name="link{i}" pos="{_vec(pos)}" quat="{_vec(_mj_quat(quat))}">{joint}'
                f'<inertial pos="{_vec(b["com"])}" mass="{b["mass"]!r}" fullinertia="{full}"/>'
                f'{"".join(geoms)}<site name="rotor{i}" pos="{_vec(rotor)}"/>{chain}</body>'
            )
        body_xml += chain
        model = _core.RobotModel(robot)
        drag = model.at(list(state["joint_angle"])).allocation[2]
        tau = sim.rotor_time_constant
        dyn = f'dyntype="filterexact" dynprm="{tau!r}"' if tau > 0 else ""
        for i in range(n):
            actuators += (
                f'<general name="rotor{i}" site="rotor{i}" gear="0 0 1 0 0 {float(drag[i])!r}" '
                f'{dyn} ctrllimited="true" ctrlrange="0 {robot.thrust_max!r}"/>'
            )
        for j in range(n - 1):
            actuators += (
                f'<position name="servo{j}" joint="j{j}" kp="{sim.servo_kp!r}" '
                f'kv="{sim.servo_kd!r}" forcelimited="true" '
                f'forcerange="{-robot.joint_effort!r} {robot.joint_effort!r}"/>'
            )
    return (
        f'<mujoco model="hydrus_pivot"><compiler angle="radian"/>'
        f'<option timestep="{sim.dt!r}" gravity="0 0 {-gravity!r}" cone="elliptic" '
        f'impratio="{CONTACT.impratio!r}" integrator="Euler"/>'
        f'<worldbody><geom name="ground" type="plane" pos="0 0 {top!r}" size="0 0 1" '
        f'contype="0" conaffinity="0"/>{body_xml}</worldbody>'
        f"<contact>{''.join(pairs)}</contact>"
        + (f"<actuator>{actuators}</actuator>" if actuators else "")
        + "</mujoco>"
    )
