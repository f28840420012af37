"""One physics step of the pivot scene: hydrus_pivot versus MuJoCo and PyBullet.

The scene: HYDRUS (4 links, 3 revolute joints, lumped masses from the model), standing on its
five feet with the paper's box lying flat at its far end between the two end-effector spheres
(touching its side faces; the servos hold the grasp shape), rotors on at 80 % of hover, joint
servos (PD, ±10 N·m), dt = 1 ms. The MuJoCo scene is ``hydrus_pivot.validate.world_mjcf`` of
the same world (masses, inertias, collision shapes, friction pairs, rotor lag, servos: read from
the world itself, the model the validation report checks); the PyBullet scene is built here from
the same numbers. Rotor thrusts act along each link's z at the rotor, with the drag moment.
hydrus_pivot's step also includes what the peers do not: downwash on the box, ground effect,
sensors with noise and recording (and, against PyBullet, the rotor lag).
MuJoCo runs inside ``mujoco.rollout`` (C loop); PyBullet needs a Python call per step (as its
users do).

Each simulator runs ``ROUNDS`` rounds of ``STEPS`` steps from the same warmed-up state, the
rounds of the three interleaved so that a slow phase of a shared machine hits them alike; the
table gives the median and the best round, the ratios come from the medians.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable

import mujoco
import numpy as np

import hydrus_pivot as hp
from hydrus_pivot.experiments.common import grasp_shape
from hydrus_pivot.geometry import grasp_placement
from hydrus_pivot.validate import world_mjcf

from common import Timing, table

STEPS = 5000
ROUNDS = 7
WARMUP = 200


def scene() -> tuple[hp.RobotParams, hp.BoxParams, list[float], np.ndarray, np.ndarray]:
    robot, box = hp.RobotParams.hydrus(), hp.BoxParams.paper()
    model = hp.RobotModel(robot)
    q = grasp_shape(robot, box.width)
    pose = grasp_placement(model, q, box)
    thrust = 0.8 * model.at(q).hover_thrust
    return robot, box, q, pose, thrust


def time_hydrus(robot, box, q, pose, thrust) -> Callable[[], float]:  # type: ignore[no-untyped-def]
    """A round: a fresh Sim, WARMUP steps untimed, then STEPS timed; seconds per step."""
    cmd = np.tile(thrust, (STEPS, 1))

    def round_() -> float:
        sim = hp.Sim(robot, box, hp.SimParams(), q0=q, robot_pose=pose)
        sim.set_rotor_state(thrust)
        sim.run_open_loop(cmd[:WARMUP], q)
        t0 = time.perf_counter()
        sim.run_open_loop(cmd, q)
        return (time.perf_counter() - t0) / STEPS

    return round_


def mujoco_scene(robot, box, q, pose, thrust) -> tuple[mujoco.MjModel, mujoco.MjData]:  # type: ignore[no-untyped-def]
    """The scene in MuJoCo (``world_mjcf`` of the same world), the rotors spun up as
    ``set_rotor_state`` does and the controls set (thrusts, then the servos' joint targets)."""
    m = mujoco.MjModel.from_xml_string(world_mjcf(robot, box, hp.SimParams(), q=q, robot_pose=pose))
    d = mujoco.MjData(m)
    d.act[: robot.n_links] = thrust
    d.ctrl[:] = np.r_[thrust, q]
    mujoco.mj_forward(m, d)
    return m, d


def time_mujoco(robot, box, q, pose, thrust) -> Callable[[], float]:  # type: ignore[no-untyped-def]
    """A round: STEPS steps of ``rollout`` from the state after WARMUP steps; s per step."""
    from mujoco import rollout

    m, d = mujoco_scene(robot, box, q, pose, thrust)
    ctrl = np.tile(d.ctrl, (STEPS, 1))
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state, spec)
    warm, _ = rollout.rollout(m, d, state, ctrl[:WARMUP])
    start = warm[0, -1]

    def round_() -> float:
        t0 = time.perf_counter()
        rollout.rollout(m, d, start, ctrl)
        return (time.perf_counter() - t0) / STEPS

    return round_


def urdf(robot: hp.RobotParams, q: list[float]) -> str:
    """The robot as URDF for PyBullet (full inertias, the same collision shapes; URDF has no
    capsule, so links are cylinders)."""
    bodies = hp.RobotModel(robot).link_bodies()
    d = robot.to_dict()
    ee = d["end_effector"]
    n, ll = robot.n_links, robot.link_length
    parts = ['<robot name="hydrus">']
    for i in range(n):
        b = bodies[i]
        m = b["inertia"]
        rotor = d["links"][i]["rotor"]
        geo = [
            f'<collision><origin xyz="{ll / 2} 0 0" rpy="0 {math.pi / 2} 0"/>'
            f'<geometry><cylinder radius="0.015" length="{ll - 0.03}"/></geometry></collision>',
            f'<collision><origin xyz="{rotor[0]} {rotor[1]} {rotor[2]}"/>'
            f'<geometry><cylinder radius="0.2" length="0.02"/></geometry></collision>',
        ]
        feet = [0.04116 if i == 0 else 0.0] + ([ll - 0.04116] if i == n - 1 else [])
        geo += [
            f'<collision><origin xyz="{x} 0 {-d["leg_length"] + 0.01}"/>'
            f'<geometry><sphere radius="0.01"/></geometry></collision>'
            for x in feet
        ]
        if i in (0, n - 1):
            c, s = math.cos(ee["arm_angle"]), math.sin(ee["arm_angle"])
            x = -ee["arm_length"] * c if i == 0 else ll + ee["arm_length"] * c
            geo.append(
                f'<collision><origin xyz="{x} {ee["arm_length"] * s} {ee["height"]}"/>'
                f'<geometry><sphere radius="{ee["sphere_radius"]}"/></geometry></collision>'
            )
        com = " ".join(map(str, b["com"]))
        parts.append(
            f'<link name="l{i}"><inertial><origin xyz="{com}"/><mass value="{b["mass"]}"/>'
            f'<inertia ixx="{m[0, 0]}" iyy="{m[1, 1]}" izz="{m[2, 2]}" ixy="{m[0, 1]}" '
            f'ixz="{m[0, 2]}" iyz="{m[1, 2]}"/></inertial>{"".join(geo)}</link>'
        )
        if i > 0:
            parts.append(
                f'<joint name="j{i - 1}" type="revolute"><parent link="l{i - 1}"/>'
                f'<child link="l{i}"/><origin xyz="{ll} 0 0" rpy="0 0 {q[i - 1]}"/>'
                f'<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="10"/>'
                f"</joint>"
            )
    parts.append("</robot>")
    return "".join(parts)


def time_pybullet(robot, box, q, pose, thrust) -> Callable[[], float] | None:  # type: ignore[no-untyped-def]
    """A round: STEPS steps from the state saved after WARMUP steps; s per step. None without
    PyBullet."""
    try:
        import pybullet as p
    except ImportError:
        return None
    import os
    import tempfile

    p.connect(p.DIRECT)  # closed at exit: the rounds run interleaved with the others
    p.setGravity(0, 0, -9.80665)
    p.setTimeStep(0.001)
    plane = p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE))
    p.changeDynamics(plane, -1, lateralFriction=box.mu)
    half = [box.length / 2, box.width / 2, box.height / 2]
    box_id = p.createMultiBody(
        box.mass, p.createCollisionShape(p.GEOM_BOX, halfExtents=half), -1, [half[0], 0, half[2]]
    )
    p.changeDynamics(box_id, -1, lateralFriction=1.0)
    with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as f:
        f.write(urdf(robot, q))
    try:
        robot_id = p.loadURDF(
            f.name, pose[:3].tolist(), pose[3:].tolist(), flags=p.URDF_USE_INERTIA_FROM_FILE
        )
    finally:
        os.unlink(f.name)
    n = robot.n_links
    for j in range(n - 1):
        p.setJointMotorControl2(robot_id, j, p.VELOCITY_CONTROL, force=0)
    for link in (-1, n - 2):
        p.changeDynamics(robot_id, link, lateralFriction=1.0)
    for i in range(n):
        for j in range(i + 1, n):
            p.setCollisionFilterPair(robot_id, robot_id, i - 1, j - 1, 0)
    links = list(range(-1, n - 1))
    drag = [robot.m_f_rate * lk["rotor_direction"] for lk in robot.to_dict()["links"]]

    def step() -> None:
        for i, link in enumerate(links):
            p.applyExternalForce(robot_id, link, [0, 0, thrust[i]], [0.3, 0, 0.013], p.LINK_FRAME)
            p.applyExternalTorque(robot_id, link, [0, 0, drag[i] * thrust[i]], p.LINK_FRAME)
        for k, (angle, rate, *_rest) in enumerate(p.getJointStates(robot_id, range(n - 1))):
            tau = max(-10.0, min(10.0, 40.0 * (0.0 - angle) - 5.0 * rate))
            p.setJointMotorControl2(robot_id, k, p.TORQUE_CONTROL, force=tau)
        p.stepSimulation()

    for _ in range(WARMUP):
        step()
    start = p.saveState()

    def round_() -> float:
        p.restoreState(start)
        t0 = time.perf_counter()
        for _ in range(STEPS):
            step()
        return (time.perf_counter() - t0) / STEPS

    return round_


def main() -> str:
    args = scene()
    runners = [
        ("hydrus_pivot Sim (rapier3d-f64, full step)", time_hydrus(*args)),
        ("MuJoCo (rollout, C loop)", time_mujoco(*args)),
    ]
    pb = time_pybullet(*args)
    if pb is not None:
        runners.append(("PyBullet (stepSimulation per step)", pb))
    samples: list[list[float]] = [[] for _ in runners]
    for _ in range(ROUNDS):
        for k, (_, run) in enumerate(runners):
            samples[k].append(run())
    rows = [
        Timing(name, statistics.median(t), min(t), ROUNDS)
        for (name, _), t in zip(runners, samples, strict=True)
    ]
    sim10 = rows[0].median_s * 10_000
    return (
        table("One physics step of the grasped pivot scene (dt = 1 ms)", rows, unit="us")
        + f"\n\n{ROUNDS} interleaved rounds of {STEPS} steps each. A 10 s open-loop run "
        f"(10 000 steps) of hydrus_pivot at the median: {sim10 * 1e3:.0f} ms."
    )


if __name__ == "__main__":
    print(main())
