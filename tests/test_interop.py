"""The robot as URDF and MJCF: MuJoCo's own URDF compiler reads back every link's mass, centre
of mass and inertia, the link frames at a shape, and the rotor frames at which the model's hover
thrusts hold the robot still (an independent reader and independent kinematics)."""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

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


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, q)
    return out.reshape(3, 3)


def _lumped(m: mujoco.MjModel, link: int) -> tuple[float, np.ndarray, np.ndarray]:
    """Body ``link`` and the bodies fixed to it (no joint of their own), as MuJoCo read them,
    merged in the link's frame with the parallel-axis theorem: (mass, CoM, inertia about it)."""
    parts = [(link, np.eye(3), np.zeros(3))]
    for b in range(m.nbody):
        if m.body_parentid[b] == link and m.body_jntnum[b] == 0:
            parts.append((b, _quat_matrix(m.body_quat[b]), np.asarray(m.body_pos[b])))
    mass = sum(float(m.body_mass[b]) for b, _, _ in parts)
    com = sum(m.body_mass[b] * (r @ m.body_ipos[b] + p) for b, r, p in parts) / mass
    inertia = np.zeros((3, 3))
    for b, r, p in parts:
        ri = r @ _quat_matrix(m.body_iquat[b])
        d = r @ m.body_ipos[b] + p - com
        inertia += ri @ np.diag(m.body_inertia[b]) @ ri.T
        inertia += m.body_mass[b] * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


@pytest.mark.parametrize("n", list(ROBOTS))
def test_mujoco_reads_every_link_mass_and_inertia_from_the_urdf(n: int) -> None:
    robot = ROBOTS[n]
    m = _mujoco_of_urdf(robot_urdf(robot))
    bodies = hp.RobotModel(robot).link_bodies()
    total = 0.0
    for i, b in enumerate(bodies):
        mass, com, inertia = _lumped(m, _body(m, f"link{i + 1}"))
        assert mass == pytest.approx(b["mass"], rel=1e-12)
        np.testing.assert_allclose(com, b["com"], atol=1e-12)
        np.testing.assert_allclose(inertia, b["inertia"], rtol=1e-6, atol=1e-12)
        total += mass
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


# ----------------------------------------------------------------------------- URDF in


@pytest.mark.parametrize("n", list(ROBOTS))
def test_a_robot_read_from_its_urdf_is_the_robot(n: int, tmp_path: Path) -> None:
    robot = ROBOTS[n]
    assert hp.RobotParams.from_urdf(robot_urdf(robot)) == robot
    assert robot.to_urdf() == robot_urdf(robot) and robot.to_mjcf() == robot_mjcf(robot)
    path = tmp_path / "robot.urdf"
    path.write_text(robot_urdf(robot, q=_shape(robot, 1)))  # any shape: the joints start at 0
    assert hp.RobotParams.from_urdf(path) == robot
    bare = hp.RobotParams.hydrus(n_links=n, end_effectors=False)
    assert hp.RobotParams.from_urdf(robot_urdf(bare)) == bare


def _xyz(v: Any) -> str:
    return " ".join(repr(float(x)) for x in v)


def _lab_layout_urdf(robot: hp.RobotParams) -> str:
    """The robot as the lab's URDF lays it out, written here from the per-link table: each
    link a frame body with the battery, the rotor and the end effector as fixed children
    (each with its own mass), the frame's mass, CoM and inertia what is left of the table's
    lumped values; the children's own frames turned (rpy) so their inertias must be rotated."""
    d = robot.to_dict()
    root = ET.Element("robot", name="lab_layout")

    def inertial(link: ET.Element, mass: float, com: np.ndarray, tensor: np.ndarray) -> None:
        e = ET.SubElement(link, "inertial")
        ET.SubElement(e, "origin", xyz=_xyz(com), rpy="0 0 0")
        ET.SubElement(e, "mass", value=repr(mass))
        names = {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2), "iyy": (1, 1), "iyz": (1, 2),
                 "izz": (2, 2)}  # fmt: skip
        ET.SubElement(e, "inertia", {k: repr(float(tensor[a, b])) for k, (a, b) in names.items()})

    def child(
        parent: str, name: str, xyz: np.ndarray, rpy: tuple[float, float, float]
    ) -> ET.Element:
        link = ET.SubElement(root, "link", name=name)
        j = ET.SubElement(root, "joint", name=f"{name}_fixed", type="fixed")
        ET.SubElement(j, "parent", link=parent)
        ET.SubElement(j, "child", link=name)
        ET.SubElement(j, "origin", xyz=_xyz(xyz), rpy=_xyz(rpy))
        return link

    def rz_ry(rpy: tuple[float, float, float]) -> np.ndarray:
        r, p, y = rpy
        rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
        ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
        rzm = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
        return rzm @ ry @ rx

    def shift(mass: float, dvec: np.ndarray) -> np.ndarray:
        return mass * (dvec @ dvec * np.eye(3) - np.outer(dvec, dvec))

    for i, lk in enumerate(d["links"]):
        name = lk["name"]
        m, c = lk["mass"], np.asarray(lk["com"])
        ixx, iyy, izz, ixy, ixz, iyz = lk["inertia"]
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        # Two parts with their own inertia: the battery (a small box) and the rotor (a disc).
        battery = c + np.array([0.03, 0.01, -0.01])
        parts = [
            ("battery", 0.2 * m, battery, (0.3, -0.2, 0.5), np.diag([2e-5, 3e-5, 4e-5])),
            (
                "rotor",
                0.05 * m,
                np.asarray(lk["rotor"]),
                (0.0, 0.0, 0.7),
                np.diag([1e-5, 2e-5, 2e-5]),
            ),
        ]
        rest_mass = m - sum(p[1] for p in parts)
        rest_com = (m * c - sum(p[1] * p[2] for p in parts)) / rest_mass
        rest = inertia - shift(rest_mass, rest_com - c)
        for _, pm, pc, rpy, own in parts:
            r = rz_ry(rpy)
            rest -= r @ own @ r.T + shift(pm, pc - c)
        assert np.all(np.linalg.eigvalsh(rest) > 0), "the split leaves a physical frame body"
        link = ET.SubElement(root, "link", name=name)
        inertial(link, rest_mass, rest_com, rest)
        for part, pm, pc, rpy, own in parts:
            # The part's frame at its CoM, turned by rpy: its own inertia in its own axes.
            inertial(child(name, f"{name}_{part}", pc, rpy), pm, np.zeros(3), own)
        # The rotor frame (massless) and, on the end links, the end effectors.
        child(name, f"thrust{i + 1}", np.asarray(lk["rotor"]), (0.0, 0.0, 0.0))
        if i > 0:
            j = ET.SubElement(root, "joint", name=f"joint{i}", type="revolute")
            ET.SubElement(j, "parent", link=d["links"][i - 1]["name"])
            ET.SubElement(j, "child", link=name)
            ET.SubElement(j, "origin", xyz=f"{d['link_length']!r} 0 0", rpy="0 0 0")
            ET.SubElement(j, "axis", xyz="0 0 1")
            ET.SubElement(
                j,
                "limit",
                lower=repr(d["joint_min"]),
                upper=repr(d["joint_max"]),
                effort=repr(d["joint_effort"]),
                velocity=repr(d["joint_velocity"]),
            )
    ee = d["end_effector"]
    a, al, h, r, m = (
        ee["arm_length"],
        ee["arm_angle"],
        ee["height"],
        ee["sphere_radius"],
        ee["mass"],
    )
    ends = (
        (d["links"][0]["name"], -a * np.cos(al)),
        (d["links"][-1]["name"], d["link_length"] + a * np.cos(al)),
    )
    for k, (parent, x) in enumerate(ends):
        e = child(parent, f"end_effector{k + 1}", np.array([x, a * np.sin(al), h]), (0, 0, 0))
        inertial(e, m, np.zeros(3), 0.4 * m * r * r * np.eye(3))
        col = ET.SubElement(ET.SubElement(e, "collision"), "geometry")
        ET.SubElement(col, "sphere", radius=repr(r))
    return ET.tostring(root, encoding="unicode")


def test_the_labs_layout_lumps_to_the_labs_numbers() -> None:
    # HYDRUS_MASS reference values (docs/physics.md §2.2): total 3.9646 kg with the end effectors
    # (3.7246 kg bare); the lumped table must come back to 1e-9 and the hover thrusts with it.
    lab = hp.RobotParams.hydrus()
    read = hp.RobotParams.from_urdf(_lab_layout_urdf(lab))
    for got, want in zip(read.to_dict()["links"], lab.to_dict()["links"], strict=True):
        assert got["mass"] == pytest.approx(want["mass"], rel=1e-12)
        np.testing.assert_allclose(got["com"], want["com"], atol=1e-12)
        np.testing.assert_allclose(got["inertia"], want["inertia"], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(got["rotor"], want["rotor"], atol=1e-12)
    q = lab.default_shape()
    a, b = hp.RobotModel(read).at(q), hp.RobotModel(lab).at(q)
    assert a.total_mass == pytest.approx(3.9646, abs=5e-5)
    np.testing.assert_allclose(a.hover_thrust, b.hover_thrust, rtol=1e-9)
    np.testing.assert_allclose(a.inertia, b.inertia, rtol=1e-9, atol=1e-12)


def test_a_five_link_robot_described_only_in_urdf_pivots(tmp_path: Path) -> None:
    path = tmp_path / "five.urdf"
    path.write_text(robot_urdf(hp.RobotParams.hydrus(n_links=5)))
    out = tmp_path / "run"
    r = run_program("pivot", "--robot", str(path), "--box-mass", "0.5", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "SUCCESS" in r.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    assert len(metrics["inputs"]["robot"]["links"]) == 5
    assert hp.RobotParams.from_dict(metrics["inputs"]["robot"]) == hp.RobotParams.hydrus(n_links=5)


def _edit(urdf: str, old: str, new: str) -> str:
    assert old in urdf, old
    return urdf.replace(old, new, 1)


QUAD = robot_urdf(hp.RobotParams.hydrus())

#: The first joint's origin as robot_urdf writes it.
_J1 = 'xyz="0.6 0.0 0.0" rpy="0.0 0.0 0.0"'
_LOOP = (
    '<joint name="back" type="fixed"><parent link="link4" /><child link="link1" /></joint></robot>'
)
_BRANCH = (
    '<link name="spare" /><joint name="extra" type="revolute"><parent link="link2" />'
    '<child link="spare" /><axis xyz="0 0 1" />'
    '<limit lower="-1" upper="1" effort="1" velocity="1" /></joint></robot>'
)


def _without_inertial(urdf: str, link: str) -> str:
    """``urdf`` with the ``<inertial>`` of ``link`` removed."""
    start = urdf.index(f'<link name="{link}">')
    a = urdf.index("<inertial>", start)
    b = urdf.index("</inertial>", a) + len("</inertial>")
    return urdf[:a] + urdf[b:]


def _renamed(urdf: str, old: str, new: str) -> str:
    """``urdf`` with the link ``old`` renamed ``new`` (its element and the joints naming it)."""
    return _edit(urdf, f'<link name="{old}">', f'<link name="{new}">').replace(
        f'link="{old}"', f'link="{new}"'
    )


#: Bad URDF documents and the words the error must hold (the element and the attribute).
BAD_URDF = {
    "not-xml": ("<robot", "`urdf`"),
    "not-urdf": ("<mujoco/>", "`urdf`"),
    "zero-mass": (_edit(QUAD, '<mass value="1.04512" />', '<mass value="0" />'), "link 'link1'"),
    "negative-mass": (
        _edit(QUAD, '<mass value="0.69665" />', '<mass value="-1" />'),
        "link 'link2': inertial/mass",
    ),
    "nan-mass": (
        _edit(QUAD, '<mass value="0.69665" />', '<mass value="nan" />'),
        "link 'link2': inertial/mass",
    ),
    "nan-origin": (_edit(QUAD, _J1, _J1.replace("0.6", "nan")), "joint 'joint1': origin/xyz"),
    "tilted-axis": (
        _edit(QUAD, '<axis xyz="0 0 1" />', '<axis xyz="1 0 0" />'),
        "joint 'joint1': axis/xyz",
    ),
    "off-plane-joint": (
        _edit(QUAD, _J1, _J1.replace('0.0" rpy', '0.1" rpy')),
        "joint 'joint1': origin",
    ),
    "unequal-links": (_edit(QUAD, _J1, _J1.replace("0.6", "0.7")), "as long as"),
    "missing-rotor": (_renamed(QUAD, "thrust3", "propeller3"), "thrust3"),
    "unknown-link": (
        _edit(QUAD, '<child link="link2" />', '<child link="link9" />'),
        "joint 'joint1': child/link",
    ),
    "branch": (_edit(QUAD, "</robot>", _BRANCH), "link 'link2'"),
    "one-end-effector": (_renamed(QUAD, "end_effector2", "gripper2"), "end_effector"),
    "no-joints": ('<robot name="r"><link name="a" /></robot>', "chain"),
    "unequal-limits": (_edit(QUAD, 'effort="10.0"', 'effort="5.0"'), "joint 'joint2': limit"),
    "missing-inertial": (_without_inertial(QUAD, "link3"), "link 'link3': inertial/mass"),
    "loop": (_edit(QUAD, "</robot>", _LOOP), "joint 'back': child/link"),
    "grams": (
        _edit(QUAD, '<mass value="0.88773" />', '<mass value="887.73" />'),
        "links[2].mass",
    ),
    "negative-inertia": (
        _edit(QUAD, 'ixx="0.00304369943"', 'ixx="-0.003"'),
        "link 'link3': inertial/inertia",
    ),
    "unknown-rotor": (_renamed(QUAD, "thrust2", "thrust7"), "thrust"),
}


@pytest.mark.parametrize("case", list(BAD_URDF))
def test_a_bad_urdf_is_an_error_naming_the_element(case: str, tmp_path: Path) -> None:
    text, words = BAD_URDF[case]
    with pytest.raises(hp.InvalidParamsError) as e:
        hp.RobotParams.from_urdf(text)
    assert words in str(e.value), str(e.value)
    assert "\n" not in str(e.value)
    # From the command line: exit 2, one line naming --robot and the file.
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    r = run_program("model", "--robot", str(path))
    assert r.returncode == 2 and r.stderr.startswith(f"hydrus-pivot: error: --robot: {path}: ")
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr


@pytest.mark.parametrize("n", list(ROBOTS))
def test_pybullet_reads_the_urdf_to_the_same_masses_and_inertias(n: int, tmp_path: Path) -> None:
    # A second independent reader: Bullet's URDF importer, the inertias from the file, every
    # URDF link a body of its own. (Bullet's URDF_MERGE_FIXED_LINKS gave link 1 principal
    # moments of 0.024 kg m² where the parallel-axis theorem gives 0.042: not used.) Each link's
    # mass and principal moments are the robot's.
    import pybullet

    robot = ROBOTS[n]
    path = tmp_path / "robot.urdf"
    path.write_text(robot_urdf(robot))
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(
            str(path), flags=pybullet.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client
        )
        read: dict[str, tuple[float, np.ndarray]] = {}
        names = ["link1"] + [
            pybullet.getJointInfo(body, j, physicsClientId=client)[12].decode()
            for j in range(pybullet.getNumJoints(body, physicsClientId=client))
        ]
        for index, name in enumerate(names):
            info = pybullet.getDynamicsInfo(body, index - 1, physicsClientId=client)
            read[name] = (info[0], np.sort(info[2]))
    finally:
        pybullet.disconnect(client)
    d = robot.to_dict()
    for lk in d["links"]:
        ixx, iyy, izz, ixy, ixz, iyz = lk["inertia"]
        tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        mass, principal = read[lk["name"]]
        assert mass == pytest.approx(lk["mass"], rel=1e-12)
        np.testing.assert_allclose(principal, np.linalg.eigvalsh(tensor), rtol=1e-6)
    ee = d["end_effector"]
    for k in (1, 2):
        mass, principal = read[f"end_effector{k}"]
        assert mass == pytest.approx(ee["mass"], rel=1e-12)
        np.testing.assert_allclose(principal, 0.4 * ee["mass"] * ee["sphere_radius"] ** 2)
    assert all(read[f"thrust{k + 1}"][0] == 0.0 for k in range(n))  # massless frames
    total = sum(mass for mass, _ in read.values())
    total_model = hp.RobotModel(robot).at(robot.default_shape()).total_mass
    assert total == pytest.approx(total_model, rel=1e-9)


def test_the_pivot_with_the_labs_layout_flies_as_the_toml_robot() -> None:
    # The lumped URDF robot equals the table to rounding (1e-16 relative): the mission it flies
    # is the TOML robot's to rounding grown over 27 s of closed loop (measured: 7e-9 N, 2e-10°).
    from hydrus_pivot.experiments import pivot

    lab = hp.RobotParams.hydrus()
    read = hp.RobotParams.from_urdf(_lab_layout_urdf(lab))
    ra, rb = pivot.run(lab, seed=0), pivot.run(read, seed=0)
    a, b = ra.metrics, rb.metrics
    assert a["success"] and b["success"]
    assert b["final_box_angle_deg"] == pytest.approx(a["final_box_angle_deg"], abs=1e-6)
    assert b["max_force_error_n"] == pytest.approx(a["max_force_error_n"], abs=1e-5)
    assert ra.grasp is not None and rb.grasp is not None
    np.testing.assert_allclose(rb.grasp["q"], ra.grasp["q"], atol=1e-9)


def test_another_urdfs_frame_names_map_onto_the_convention(tmp_path: Path) -> None:
    robot = ROBOTS[6]
    text = robot_urdf(robot)
    for k in range(1, 7):
        text = _renamed(text, f"thrust{k}", f"prop_{k}_link")
    text = _renamed(_renamed(text, "end_effector1", "gripper_l"), "end_effector2", "gripper_r")
    names = {"rotor": "prop_{k}_link", "end_effectors": ["gripper_l", "gripper_r"]}
    assert hp.RobotParams.from_urdf(text, names=names) == robot
    with pytest.raises(hp.InvalidParamsError, match="thrust1"):
        hp.RobotParams.from_urdf(text)  # the lab's names are not there
    for bad, field in (
        ({"rotor": "prop"}, "names.rotor"),
        ({"end_effectors": ["a", "a"]}, "names.end_effectors"),
        ({"rotors": "x{k}"}, "names"),
    ):
        with pytest.raises(hp.InvalidParamsError, match=f"`{re.escape(field)}`"):
            hp.RobotParams.from_urdf(text, names=bad)
    # The same from the command line, the names in a TOML beside the URDF.
    urdf, toml = tmp_path / "hexa.urdf", tmp_path / "names.toml"
    urdf.write_text(text)
    toml.write_text('rotor = "prop_{k}_link"\nend_effectors = ["gripper_l", "gripper_r"]\n')
    r = run_program("model", "--robot", str(urdf), "--urdf-names", str(toml))
    assert r.returncode == 0 and "HYDRUS 6-link model (with end effectors)" in r.stdout, r.stderr
    r = run_program("model", "--robot", str(urdf))
    assert r.returncode == 2 and "thrust1" in r.stderr


@pytest.mark.parametrize("k", [0, 1, 2])
def test_the_mjcf_holds_the_masses_and_its_rotors_hold_the_hover(k: int) -> None:
    # MuJoCo's compiled to_mjcf(): each link body's mass and inertia are the model's lumped
    # ones, and the model's hover thrusts at MuJoCo's rotor sites, with the actuators' own drag
    # gear, leave no net force but the weight's and no roll or pitch moment.
    robot = ROBOTS[4]
    q = _shape(robot, k)
    m = mujoco.MjModel.from_xml_string(robot.to_mjcf(q))
    data = mujoco.MjData(m)
    mujoco.mj_kinematics(m, data)
    mujoco.mj_comPos(m, data)
    bodies = hp.RobotModel(robot).link_bodies()
    for i, b in enumerate(bodies):
        body = _body(m, f"link{i}")
        assert m.body_mass[body] == pytest.approx(b["mass"], rel=1e-12)
        rot = _quat_matrix(m.body_iquat[body])
        np.testing.assert_allclose(rot @ np.diag(m.body_inertia[body]) @ rot.T, b["inertia"],
                                   rtol=1e-6, atol=1e-12)  # fmt: skip
    root = _body(m, "link0")
    np.testing.assert_allclose(data.qpos[7 : 7 + len(q)], q, atol=1e-12)  # joints at q
    com, mass = data.subtree_com[root], float(m.body_subtreemass[root])
    c = hp.RobotModel(robot).at(q)
    force, torque = np.zeros(3), np.zeros(3)
    for i, f in enumerate(c.hover_thrust):
        site = int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"rotor{i}"))
        axis = data.site_xmat[site].reshape(3, 3)[:, 2]
        gear = m.actuator_gear[int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"rotor{i}"))]
        force += f * axis
        torque += np.cross(data.site_xpos[site] - com, f * axis) + f * gear[5] * axis
    weight = mass * robot.gravity
    np.testing.assert_allclose(force, [0.0, 0.0, weight], atol=1e-9 * weight)
    np.testing.assert_allclose(torque[:2], 0.0, atol=1e-9)
