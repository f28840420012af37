"""Interaction control (Sec. VI): joint impedance holding a squeeze, task-space admittance, and
the cooperative-transport experiment B."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hydrus_pivot as hp
from hydrus_pivot.experiments import admittance
from hydrus_pivot.experiments.common import grasp_shape, hover_start

BAR = 0.3  # kg


def hold_bar(
    squeeze: float,
    *,
    adm: dict | None = None,
    push: float = 0.0,
    push_time: tuple[float, float] = (2.0, 10.0),
    duration: float = 6.0,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    robot = hp.RobotParams.hydrus()
    q = grasp_shape(robot, 0.26)
    c, _, _ = hover_start(robot, q, 1.0)
    yaw = admittance._grasp_yaw(robot, q)
    rot = np.array(
        [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
    )
    cog = rot @ c.cog + np.array([0.0, 0.0, 1.0])
    sim = hp.Sim(
        robot,
        None,
        hp.SimParams(seed=seed),
        q0=q,
        robot_pose=[0, 0, 1.0, 0, 0, math.sin(yaw / 2), math.cos(yaw / 2)],
    )
    sim.set_rotor_state(c.hover_thrust)
    if push:
        sim.add_disturbance("payload", force=[push, 0, 0], start=push_time[0], end=push_time[1])
    w = BAR * robot.gravity / 2
    ref = [
        {
            "time": 0.0,
            "position": cog.tolist(),
            "yaw": c.cog_yaw + yaw,
            "joints": q,
            "ee_force": [[0, 0, -w], [0, 0, -w]],
            "squeeze": squeeze,
        }
    ]
    interaction = {
        "impedance": {"stiffness": (np.eye(3) * 20).tolist(), "damping": (np.eye(3) * 3).tolist()},
        "admittance": adm,
    }
    events = [{"time": 0.0, "kind": "attach_payload", "mass": BAR, "weld": False}]
    traj = sim.run_flight(duration, ref, hp.FlightParams.contact(), events, 10, interaction)
    traj["cog_start"] = cog
    return traj


@pytest.mark.parametrize("squeeze", [4.0, 9.0])  # 9 N needs 9.1 N·m at joint 2 of 10
def test_impedance_holds_the_commanded_squeeze(squeeze: float) -> None:
    traj = hold_bar(squeeze, duration=4.0)
    t = traj["time"]
    steady = t > 2.0
    # The bar is horizontal and the squeeze acts along it: the horizontal contact force on each
    # sphere is the squeeze (the vertical part carries the bar's weight by friction).
    horizontal = np.linalg.norm(traj["ee_force"][steady][:, :, :2], axis=-1).mean(axis=0)
    np.testing.assert_allclose(horizontal, squeeze, rtol=0.05)
    assert np.abs(traj["joint_torque"]).max() <= 10.0 + 1e-9
    assert traj["payload_attached"][-1] == 1.0


def test_impedance_beyond_the_effort_limit_saturates() -> None:
    traj = hold_bar(60.0, duration=3.0)
    steady = traj["time"] > 1.5
    tau = traj["joint_torque"][steady]
    assert np.abs(tau).max() <= 10.0 + 1e-9
    assert np.isclose(np.abs(tau).max(axis=0), 10.0).any(), "a joint sits at its limit"
    horizontal = np.linalg.norm(traj["ee_force"][steady][:, :, :2], axis=-1).mean()
    # The closed form of the saturated squeeze: opposite forces f along the sphere line give
    # joint j the torque f d_j (d_j: the line's distance from the joint); the joint with the
    # longest lever saturates first, so f = effort / max d_j (9.96 N here, not the 60 N asked).
    # The contact force also carries the bar's friction hold: within 10 %.
    robot = hp.RobotParams.hydrus()
    c = hp.RobotModel(robot).at(grasp_shape(robot, 0.26))
    p, joints = np.asarray(c.ee_positions)[:, :2], np.asarray(c.link_origins)[1:, :2]
    u = (p[1] - p[0]) / np.linalg.norm(p[1] - p[0])
    r = p[1] - joints
    levers = np.abs(r[:, 0] * u[1] - r[:, 1] * u[0])
    squeeze = robot.joint_effort / levers.max()
    assert 9.0 < squeeze < 11.0
    assert horizontal == pytest.approx(squeeze, rel=0.10), (horizontal, squeeze)


def test_admittance_without_spring_moves_at_force_over_damping() -> None:
    d, f = 20.0, 3.0
    adm = {"axes": [True, False], "stiffness": [0.0, 0.0], "damping": [d, 40.0]}
    traj = hold_bar(8.0, adm=adm, push=f, push_time=(1.0, 6.0), duration=6.0)
    t, x = traj["time"], traj["robot_position"][:, 0]
    sel = (t > 2.5) & (t < 6.0)
    velocity = np.polyfit(t[sel], x[sel], 1)[0]
    assert velocity == pytest.approx(f / d, rel=0.10)


def test_admittance_with_spring_settles_at_force_over_stiffness() -> None:
    k, f = 30.0, 3.0
    adm = {"axes": [True, False], "stiffness": [k, 0.0], "damping": [20.0, 40.0]}
    traj = hold_bar(8.0, adm=adm, push=f, push_time=(1.0, 20.0), duration=9.0)
    t, x = traj["time"], traj["robot_position"][:, 0]
    offset = x[t > 7.0].mean() - traj["cog_start"][0]
    assert offset == pytest.approx(f / k, rel=0.10)


def test_interaction_params_are_validated() -> None:
    sim = hp.Sim(hp.RobotParams.hydrus(), None, q0=[math.pi / 2] * 3, robot_pose=[0, 0, 1.0])
    ref = [{"time": 0.0, "position": [0, 0, 1], "yaw": 0.0, "joints": [math.pi / 2] * 3}]
    with pytest.raises(hp.InvalidParamsError, match=r"admittance\.damping"):
        sim.run_flight(1.0, ref, interaction={"admittance": {"damping": [0.0, 40.0]}})
    with pytest.raises(hp.InvalidParamsError, match=r"impedance\.stiffness"):
        sim.run_flight(
            1.0, ref, interaction={"impedance": {"stiffness": [[1.0]], "damping": [[1.0]]}}
        )


@pytest.mark.parametrize("seed", range(5))
def test_experiment_b_meets_its_goals(seed: int) -> None:
    r = admittance.run(seed=seed)
    adm, pos = r.metrics["modes"]["admittance"], r.metrics["modes"]["position"]
    assert adm["velocity_error_ratio"] <= 0.10
    assert adm["return_m"] <= 0.02
    assert pos["final_offset_m"] <= 0.02
    assert pos["return_m"] > 5 * adm["return_m"], "the position-only mode pushes back"
