"""The robot as URDF and MJCF: MuJoCo's own URDF compiler reads back every link's mass, centre
of mass and inertia, the link frames at a shape, and the rotor frames at which the model's hover
thrusts hold the robot still (an independent reader and independent kinematics)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

import hydrus_pivot as hp
from conftest import run_program
from hydrus_pivot.interop import robot_mjcf, robot_urdf

ROBOTS = {n: hp.RobotParams.hydrus(n_links=n) for n in (4, 6, 8)}


def _mujoco_of_urdf(urdf: str) -> mujoco.MjModel:
    """MuJoCo's model of a URDF, keeping every link a body of its own (no fusing of the static
    root or the fixed frames) and the masses as written (no lower bounds)."""
    root = ET.fromstring(urdf)
    ET.SubElement(ET.SubElement(root, "mujoco"), "compiler").attrib.update(
        fusestatic="false", discardvisual="true", boundmass="0", boundinertia="0"
    )
    return mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))


def _body(m: mujoco.MjModel, name: str) -> int:
    return int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name))


def _shape(robot: hp.RobotParams, k: int) -> list[float]:
    """Three shapes per robot: the rest shape and two others within the joint limits."""
    q = np.asarray(robot.default_shape(), dtype=float)
    return list(q * (1.0, 0.7, 1.25)[k])


@pytest.mark.parametrize("n", list(ROBOTS))
def test_mujoco_reads_every_link_mass_and_inertia_from_the_urdf(n: int) -> None:
    robot = ROBOTS[n]
    m = _mujoco_of_urdf(robot_urdf(robot))
    bodies = hp.RobotModel(robot).link_bodies()
    total = 0.0
    for i, b in enumerate(bodies):
        k = _body(m, f"link{i + 1}")
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, m.body_iquat[k])
        rot = rot.reshape(3, 3)
        inertia = rot @ np.diag(m.body_inertia[k]) @ rot.T
        assert m.body_mass[k] == pytest.approx(b["mass"], rel=1e-12)
        np.testing.assert_allclose(m.body_ipos[k], b["com"], atol=1e-12)
        np.testing.assert_allclose(inertia, b["inertia"], rtol=1e-6, atol=1e-12)
        total += float(m.body_mass[k])
    # The frames carry no mass: the total is the robot's.
    assert float(m.body_mass.sum()) == pytest.approx(total, rel=1e-12)
    assert total == pytest.approx(hp.RobotModel(robot).at(robot.default_shape()).total_mass)


@pytest.mark.parametrize("k", [0, 1, 2])
@pytest.mark.parametrize("n", list(ROBOTS))
def test_the_urdf_joints_give_the_link_frames_and_the_hover_thrusts_hold_it(n: int, k: int) -> None:
    robot = ROBOTS[n]
    q = _shape(robot, k)
    m = _mujoco_of_urdf(robot_urdf(robot))
    data = mujoco.MjData(m)
    data.qpos[:] = q  # the URDF's joints, in chain order
    mujoco.mj_kinematics(m, data)
    mujoco.mj_comPos(m, data)
    c = hp.RobotModel(robot).at(q)
    root = _body(m, "link1")
    r0 = data.xmat[root].reshape(3, 3)
    p0 = data.xpos[root]
    # Link origins and yaws against the model's (the root frame is link 1's).
    for i in range(n):
        b = _body(m, f"link{i + 1}")
        np.testing.assert_allclose(r0.T @ (data.xpos[b] - p0), c.link_origins[i], atol=1e-12)
        rel = r0.T @ data.xmat[b].reshape(3, 3)
        dyaw = np.arctan2(rel[1, 0], rel[0, 0]) - c.link_yaws[i]
        assert abs(np.angle(np.exp(1j * dyaw))) < 1e-12, (i, dyaw)  # equal modulo 2π
    # The model's hover thrusts, applied along each rotor frame's z at the rotor frames MuJoCo
    # places, with the drag moments σ_i m_f f_i: no net torque about MuJoCo's centre of mass and
    # a total equal to the weight.
    com = data.subtree_com[root]
    mg = float(m.body_mass.sum()) * robot.gravity
    force, torque = np.zeros(3), np.zeros(3)
    d = robot.to_dict()
    for i, f in enumerate(c.hover_thrust):
        b = _body(m, f"thrust{i + 1}")
        axis = data.xmat[b].reshape(3, 3)[:, 2]
        force += f * axis
        torque += np.cross(data.xpos[b] - com, f * axis)
        torque += d["links"][i]["rotor_direction"] * d["m_f_rate"] * f * axis
    np.testing.assert_allclose(force, [0.0, 0.0, mg], rtol=0, atol=1e-9 * mg)
    np.testing.assert_allclose(torque[:2], 0.0, atol=1e-9)


def test_the_urdf_names_the_rotor_directions_and_the_end_effectors() -> None:
    robot = ROBOTS[4]
    root = ET.fromstring(robot_urdf(robot))
    directions = [
        float(root.find(f"link[@name='thrust{i + 1}']/hydrus_rotor").get("direction"))  # type: ignore[union-attr]
        for i in range(4)
    ]
    assert directions == [lk["rotor_direction"] for lk in robot.to_dict()["links"]]
    assert {e.get("name") for e in root.iter("link")} >= {"end_effector1", "end_effector2"}
    limits = [j.find("limit") for j in root.iter("joint") if j.get("type") == "revolute"]
    assert len(limits) == 3
    d = robot.to_dict()
    for lim in limits:
        assert lim is not None and float(lim.get("effort", "nan")) == d["joint_effort"]
        assert float(lim.get("lower", "nan")) == d["joint_min"]
    # Without end effectors there are no end-effector frames.
    bare = ET.fromstring(robot_urdf(hp.RobotParams.hydrus(end_effectors=False)))
    assert not [e for e in bare.iter("link") if "end_effector" in str(e.get("name"))]


def test_a_shape_the_world_refuses_is_an_error_naming_q() -> None:
    with pytest.raises(hp.InvalidParamsError, match="q"):
        robot_urdf(ROBOTS[4], q=[0.0, 1.0])


def test_model_writes_the_urdf_and_the_mjcf(tmp_path: Path) -> None:
    urdf, mjcf = tmp_path / "robot.urdf", tmp_path / "robot.xml"
    r = run_program("model", "--urdf", str(urdf), "--mjcf", str(mjcf))
    assert r.returncode == 0, r.stderr
    assert urdf.read_text() == robot_urdf(hp.RobotParams.hydrus())
    model = mujoco.MjModel.from_xml_string(mjcf.read_text())
    total = hp.RobotModel(hp.RobotParams.hydrus()).at(hp.RobotParams.hydrus().default_shape())
    assert float(model.body_mass.sum()) == pytest.approx(total.total_mass, rel=1e-12)
    assert mjcf.read_text() == robot_mjcf(hp.RobotParams.hydrus())
    # A folder that does not exist: exit 2 naming the flag, and nothing written.
    r = run_program(
        "model", "--mjcf", str(tmp_path / "m.xml"), "--urdf", str(tmp_path / "no" / "r")
    )
    assert r.returncode == 2 and "--urdf" in r.stderr and len(r.stderr.splitlines()) == 1
    assert not (tmp_path / "m.xml").exists()
