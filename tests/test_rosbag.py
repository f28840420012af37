"""A run as a ROS 2 bag, read back by an independent decoder: the MCAP container by the ``mcap``
reader, every message by ``rosbags``' CDR deserializer against its own copy of ROS 2 Humble's
message types (not the definitions the writer embeds), each topic's count equal to the
trajectory's samples and every decoded value equal to the trajectory's."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_typestore

from conftest import run_program
from hydrus_pivot.errors import OutputError
from hydrus_pivot.experiments import RunResult, pivot
from hydrus_pivot.interop import robot_urdf
from hydrus_pivot.rosbag import write_mcap

TYPES = get_typestore(Stores.ROS2_HUMBLE)


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    result: RunResult = pivot.run(seed=0)
    return result.save(tmp_path_factory.mktemp("bag") / "run")


def _read(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """{topic: [(log time ns, decoded message)]} of an MCAP file of ROS 2 messages."""
    out: dict[str, list[tuple[int, Any]]] = defaultdict(list)
    with path.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            assert schema is not None and schema.encoding == "ros2msg"
            assert channel.message_encoding == "cdr"
            decoded = TYPES.deserialize_cdr(message.data, schema.name)
            out[channel.topic].append((message.log_time, decoded))
    return out


def test_every_topic_decodes_to_the_trajectory(run_folder: Path) -> None:
    bag = _read(write_mcap(run_folder))
    with np.load(run_folder / "trajectory.npz") as z:
        traj = {k.split("/", 1)[1]: z[k] for k in z.files if k.startswith("mission/")}
    t = traj["time"]
    samples = len(t)
    per_sample = [
        "/tf",
        "/joint_states",
        "/end_effector/head",
        "/end_effector/tail",
        "/ft/head",
        "/ft/tail",
        "/ground_wrench",
        "/rotor_thrust",
        "/phase",
    ]
    assert sorted(bag) == sorted([*per_sample, "/robot_description"])
    for topic in per_sample:
        assert len(bag[topic]) == samples, topic
        stamps = np.array([ns for ns, _ in bag[topic]]) * 1e-9
        np.testing.assert_allclose(stamps, t, atol=1e-9)
    # Poses: every link and the box, world frame.
    n = traj["link_position"].shape[1]
    for k, (_, msg) in enumerate(bag["/tf"]):
        names = [tr.child_frame_id for tr in msg.transforms]
        assert names == [*(f"link{i + 1}" for i in range(n)), "box"]
        p = np.array([[tr.transform.translation.x, tr.transform.translation.y,
                       tr.transform.translation.z] for tr in msg.transforms])  # fmt: skip
        q = np.array([[tr.transform.rotation.x, tr.transform.rotation.y, tr.transform.rotation.z,
                       tr.transform.rotation.w] for tr in msg.transforms])  # fmt: skip
        np.testing.assert_allclose(p[:n], traj["link_position"][k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(q[:n], traj["link_quaternion"][k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(p[n], traj["box_position"][k], rtol=0, atol=1e-12)
        assert msg.transforms[0].header.frame_id == "world"
    angles = np.array([m.position for _, m in bag["/joint_states"]])
    torque = np.array([m.effort for _, m in bag["/joint_states"]])
    np.testing.assert_allclose(angles, traj["joint_angle"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(torque, traj["joint_torque"], rtol=0, atol=1e-12)
    assert list(bag["/joint_states"][0][1].name) == ["joint1", "joint2", "joint3"]
    for e, end in enumerate(("head", "tail")):
        f = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]
                      for _, m in bag[f"/end_effector/{end}"]])  # fmt: skip
        np.testing.assert_allclose(f, traj["ee_force"][:, e], rtol=0, atol=1e-12)
        w = [m.wrench for _, m in bag[f"/ft/{end}"]]
        ft = np.array([[v.force.x, v.force.y, v.force.z, v.torque.x, v.torque.y, v.torque.z]
                       for v in w])  # fmt: skip
        np.testing.assert_allclose(ft, traj[f"ft_{end}"], rtol=0, atol=1e-12)
    thrust = np.array([m.data for _, m in bag["/rotor_thrust"]])
    np.testing.assert_allclose(thrust, traj["thrust"], rtol=0, atol=1e-12)
    phases = [m.data for _, m in bag["/phase"]]
    assert phases[0] == "ground" and "pivot" in phases and phases[-1] == "done"
    # The robot description: the URDF of the run's robot at its first shape, once.
    (_, description), = bag["/robot_description"]  # fmt: skip
    robot = json.loads((run_folder / "metrics.json").read_text())["inputs"]["robot"]
    import hydrus_pivot as hp

    urdf = robot_urdf(hp.RobotParams.from_dict(robot), list(traj["joint_angle"][0]))
    assert description.data == urdf


def test_export_command_writes_the_bag_and_refuses_what_is_no_run(
    run_folder: Path, tmp_path: Path
) -> None:
    out = tmp_path / "x.mcap"
    r = run_program("export", str(run_folder), "--mcap", "--output", str(out))
    assert r.returncode == 0, r.stderr
    assert f"wrote {out}" in r.stdout and len(_read(out)["/tf"]) > 100
    empty = tmp_path / "empty"
    empty.mkdir()
    r = run_program("export", str(empty), "--mcap")
    assert r.returncode == 2 and "not a run folder" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (empty / "run.mcap").exists()
    with pytest.raises(OutputError, match="not a run folder"):
        write_mcap(empty)


def test_a_cooperative_run_has_each_robot_under_its_own_prefix(tmp_path: Path) -> None:
    from hydrus_pivot.experiments import cooperative

    folder = cooperative.run(mode="air").save(tmp_path / "coop")
    bag = _read(write_mcap(folder))
    assert {"/robot_0/tf", "/robot_1/tf", "/robot_0/phase", "/robot_1/joint_states"} <= set(bag)
    assert not any(topic.startswith("/tf") for topic in bag)


def test_a_run_with_mcap_writes_the_bag_beside_the_folder(tmp_path: Path) -> None:
    out = tmp_path / "hover"
    r = run_program("hover", "--duration", "1.5", "--mcap", "--out", str(out))
    assert r.returncode == 0, r.stderr
    with np.load(out / "trajectory.npz") as z:
        samples = len(z["hover/time"])
    bag = _read(out / "run.mcap")
    assert len(bag["/tf"]) == len(bag["/joint_states"]) == samples
    assert "/phase" not in bag  # a hover has no mission phase
