"""The simulator's Python API: shapes, determinism, errors, GIL release, disturbances."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

import hydrus_pivot as hp

Q0 = [math.pi / 2] * 3


def air_sim(**kw: object) -> hp.Sim:
    return hp.Sim(hp.RobotParams.hydrus(), None, hp.SimParams(**kw), q0=Q0, robot_pose=[0, 0, 5.0])


def test_open_loop_returns_documented_arrays() -> None:
    sim = air_sim(noise=False)
    traj = sim.run_open_loop(np.zeros((50, 4)), Q0)
    assert traj["time"].shape == (50,)
    np.testing.assert_allclose(traj["time"], np.arange(1, 51) * 1e-3)
    expected = {
        "link_position": (50, 4, 3),
        "link_quaternion": (50, 4, 4),
        "joint_angle": (50, 3),
        "thrust": (50, 4),
        "ee_force": (50, 2, 3),
        "ft_head": (50, 6),
        "imu_accel": (50, 3),
    }
    for key, shape in expected.items():
        assert traj[key].shape == shape and traj[key].dtype == np.float64
    assert "box_angle" not in traj, "no box in this world"
    # Free fall: the accelerometer reads zero specific force (after the first step).
    np.testing.assert_allclose(traj["imu_accel"][2:], 0.0, atol=1e-6)
    assert sim.steps == 50 and sim.time == pytest.approx(0.05)
    np.testing.assert_allclose(np.linalg.norm(traj["link_quaternion"], axis=-1), 1.0)


def test_same_seed_same_bits_different_seed_different_noise() -> None:
    def run(seed: int) -> dict[str, np.ndarray]:
        return air_sim(seed=seed).run_open_loop(np.full((200, 4), 5.0), Q0)

    a, b, c = run(3), run(3), run(4)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert not np.array_equal(a["mocap_position"], c["mocap_position"])
    np.testing.assert_array_equal(a["link_position"], c["link_position"])


def test_box_on_its_edge_and_state_snapshot() -> None:
    box = hp.BoxParams.paper()
    pose = hp.box_pose_on_edge(box, math.radians(30))
    sim = hp.Sim(hp.RobotParams.hydrus(), box, q0=Q0, robot_pose=[-5, 0, 0.19], box_pose=pose)
    s = sim.state()
    assert s["box_angle"] == pytest.approx(math.radians(30), abs=1e-12)
    assert s["link_position"].shape == (4, 3)
    # The pivot edge touches the ground at the origin.
    np.testing.assert_allclose(s["box_position"], pose[:3])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"thrust_cmd": np.zeros((10, 3)), "joint_target": Q0}, "thrust_cmd"),
        ({"thrust_cmd": np.full((10, 4), np.nan), "joint_target": Q0}, "thrust_cmd"),
        ({"thrust_cmd": np.zeros((10, 4)), "joint_target": np.zeros((9, 3))}, "joint_target"),
        ({"thrust_cmd": np.zeros((10, 4)), "joint_target": [1.0, 2.0]}, "joint_target"),
    ],
)
def test_bad_commands_name_themselves_and_run_nothing(kwargs: dict, field: str) -> None:
    sim = air_sim()
    with pytest.raises(hp.InvalidParamsError, match=field):
        sim.run_open_loop(**kwargs)
    assert sim.steps == 0


def test_bad_construction_is_rejected() -> None:
    robot, box = hp.RobotParams.hydrus(), hp.BoxParams.paper()
    with pytest.raises(hp.InvalidParamsError, match="dt"):
        hp.SimParams(dt=0.0)
    with pytest.raises(hp.InvalidParamsError, match="dtt"):
        hp.SimParams(dtt=0.001)
    with pytest.raises(hp.InvalidParamsError, match="aero_rate"):
        hp.SimParams(aero_rate=-200.0)
    with pytest.raises(hp.InvalidParamsError, match="overlap"):
        hp.Sim(robot, box, q0=Q0, robot_pose=[0.2, -0.3, 0.19])
    with pytest.raises(hp.InvalidParamsError, match="robot_pose"):
        hp.Sim(robot, None, q0=Q0, robot_pose=[0, 0, 1, 0, 0, 0, 2.0])
    with pytest.raises(hp.InvalidParamsError, match="q0"):
        hp.Sim(robot, None, q0=[1.0, 1.0])


def test_sim_params_round_trip_and_replace() -> None:
    p = hp.SimParams(seed=5, downwash_gain=0.5)
    assert p.seed == 5 and p.downwash_gain == 0.5 and p.dt == 0.001
    assert hp.SimParams(**p.to_dict()) == p
    assert p.replace(noise=False).noise is False


def test_long_runs_release_the_gil() -> None:
    sim = air_sim(noise=False)
    ticks = 0
    stop = threading.Event()

    def count() -> None:
        nonlocal ticks
        while not stop.is_set():
            ticks += 1
            time.sleep(0)

    worker = threading.Thread(target=count)
    worker.start()
    time.sleep(0.01)
    before = ticks
    sim.run_open_loop(np.zeros((20000, 4)), Q0)
    during = ticks - before
    stop.set()
    worker.join()
    assert during > 100, f"the counter thread ran {during} times during a 20 s simulation"


def test_disturbance_pushes_a_link() -> None:
    sim = air_sim(noise=False)
    sim.add_disturbance(1, force=[10.0, 0, 0], start=0.0, end=0.1)
    traj = sim.run_open_loop(np.zeros((100, 4)), Q0)
    # Impulse 1 N·s on a ~4 kg robot: Δv_x = 1 / M.
    m = hp.RobotModel(hp.RobotParams.hydrus()).at(Q0).total_mass
    assert traj["robot_velocity"][-1, 0] == pytest.approx(1.0 / m, rel=1e-3)
    with pytest.raises(hp.InvalidParamsError, match="body"):
        sim.add_disturbance("wall", force=[1, 0, 0])
