"""Flight control: the Riccati solver against SciPy, the LQI, hover, transformation and the
paper's compensation experiment (Sec. VII-A)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

import hydrus_pivot as hp
from hydrus_pivot import _core
from hydrus_pivot.experiments import compensation, hover

HALF_PI = math.pi / 2


def scipy_gain(a, b, q, r):  # type: ignore[no-untyped-def]
    p = solve_continuous_are(a, b, q, r)
    return p, np.linalg.solve(r, b.T @ p)


@pytest.mark.parametrize(
    "q", [[HALF_PI] * 3, [0.785, 1.571, 0.785], [1.2, 0.6, 1.2], [1.0, 1.3, 0.4]]
)
def test_lqi_gains_equal_scipy(q: list[float]) -> None:
    model = hp.RobotModel(hp.RobotParams.hydrus())
    d = _core.lqi_design(model, q)
    p, k = scipy_gain(d["a"], d["b"], d["q"], d["r"])
    np.testing.assert_allclose(d["k"], k, rtol=1e-6, atol=1e-9 * np.abs(k).max())
    np.testing.assert_allclose(d["p"], p, rtol=1e-6, atol=1e-9 * np.abs(p).max())
    assert d["residual"] <= 1e-9
    eig = np.linalg.eigvals(d["a"] - d["b"] @ d["k"])
    assert eig.real.max() < 0 and d["abscissa"] == pytest.approx(eig.real.max(), rel=1e-6)


def test_random_stabilisable_systems_match_scipy() -> None:
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(40):
        n, m = int(rng.integers(2, 13)), int(rng.integers(1, 5))
        a = rng.normal(size=(n, n))
        b = rng.normal(size=(n, m))
        c = rng.normal(size=(n, n))
        q = c.T @ c + 1e-3 * np.eye(n)
        r0 = rng.normal(size=(m, m))
        r = r0 @ r0.T + 0.5 * np.eye(m)
        sol = _core.solve_care(a, b, q, r)
        _, k = scipy_gain(a, b, q, r)
        assert sol["residual"] <= 1e-9
        worst = max(worst, float(np.abs(sol["k"] - k).max() / np.abs(k).max()))
        # Warm start from a nearby system's gain converges to the same answer.
        warm = _core.solve_care(a, b, q, r, warm_start=sol["k"] * (1 + 1e-3))
        np.testing.assert_allclose(warm["k"], sol["k"], rtol=1e-9, atol=1e-12 * np.abs(k).max())
    assert worst < 1e-6


def test_non_stabilisable_system_is_an_error() -> None:
    a = np.diag([1.0, -1.0])
    b = np.array([[0.0], [1.0]])
    with pytest.raises(hp.InfeasibleError, match="CARE"):
        _core.solve_care(a, b, np.eye(2), np.eye(1))
    with pytest.raises(hp.InvalidParamsError, match="b"):
        _core.solve_care(a, np.zeros((3, 1)), np.eye(2), np.eye(1))


def test_singular_shape_cannot_be_designed() -> None:
    model = hp.RobotModel(hp.RobotParams.hydrus())
    with pytest.raises(hp.InfeasibleError, match="stabilisable"):
        _core.lqi_design(model, [0.0, 0.0, 0.0])


@pytest.mark.parametrize("seed", [0, 1])
def test_closed_loop_hover_with_noise(seed: int) -> None:
    r = hover.run(duration=10.0, seed=seed)
    assert r.metrics["rms_error_m"] < 0.02
    assert r.metrics["saturated_samples"] == 0
    assert r.metrics["gain_updates"] >= 140  # 15 Hz over 10 s


def test_in_flight_transformation_stays_close() -> None:
    r = hover.run(duration=10.0, transform_to=[1.2, 0.6, 1.2], transform_start=2.0)
    assert r.metrics["max_error_m"] < 0.10
    assert r.metrics["max_tilt_deg"] < 10.0
    joints = r.trajectories["hover"]["joint_angle"][-1]
    np.testing.assert_allclose(joints, [1.2, 0.6, 1.2], atol=0.01)


@pytest.mark.parametrize("seed", range(5))
def test_experiment_a_reproduces_the_paper(seed: int) -> None:
    r = compensation.run(seed=seed)
    comp, unc = r.metrics["modes"]["compensated"], r.metrics["modes"]["uncompensated"]
    for event in ("attach", "release"):
        assert comp[f"drift_{event}_m"] <= unc[f"drift_{event}_m"] / 3
        assert comp[f"drift_{event}_m"] <= 0.03
    assert r.metrics["goal_met"]


def test_exact_wrench_compensation_leaves_the_steady_state_unchanged() -> None:
    """A constant 3 N pull down on each end effector from t = 4 s, which the compensated
    controller is told exactly: after the transient of the 20 ms rotor lag, the position is
    back in the noise band and the integrators hold their pre-step values (no wind-up)."""
    robot = hp.RobotParams.hydrus()
    model = hp.RobotModel(robot)
    q = [HALF_PI] * 3
    c = model.at(q)
    sim = hp.Sim(robot, None, hp.SimParams(seed=3), q0=q, robot_pose=[0, 0, 1.0])
    sim.set_rotor_state(c.hover_thrust)
    cog = (c.cog + np.array([0.0, 0.0, 1.0])).tolist()
    ee_local = []
    for link, k in ((0, 0), (robot.n_links - 1, 1)):
        yaw = c.link_yaws[link]
        rot = np.array(
            [[math.cos(yaw), math.sin(yaw), 0], [-math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
        )
        ee_local.append(rot @ (c.ee_positions[k] - c.link_origins[link]))
        sim.add_disturbance(link, force=[0, 0, -3.0], point=ee_local[-1], start=4.0)
    pull = [[0.0, 0.0, -3.0], [0.0, 0.0, -3.0]]
    ref = [
        {"time": 0.0, "position": cog, "yaw": c.cog_yaw, "joints": q},
        {"time": 4.0, "position": cog, "yaw": c.cog_yaw, "joints": q, "ee_force": pull},
    ]
    traj = sim.run_flight(10.0, ref, hp.FlightParams(compensation=True))
    t = traj["time"]
    err = np.linalg.norm(traj["robot_position"] - cog, axis=1)
    before = err[(t > 2.0) & (t < 4.0)]
    steady = err[t >= 7.0]
    assert steady.max() < max(3 * before.max(), 0.005)
    assert err[t >= 4.0].max() < 0.03  # the lag transient itself stays small
    for name in ("ctrl_int_z", "ctrl_int_roll", "ctrl_int_pitch"):
        v = traj[name]
        assert abs(v[t >= 9.0].mean() - v[(t > 3.0) & (t < 4.0)].mean()) < 0.01, name


def test_flight_params_validate_by_name() -> None:
    with pytest.raises(hp.InvalidParamsError, match="gain_rate"):
        hp.FlightParams(gain_rate=0.0)
    with pytest.raises(hp.InvalidParamsError, match=r"lqi.roll_pitch\[1\]"):
        hp.FlightParams(lqi={"roll_pitch": [400.0, -1.0, 40.0]})
    with pytest.raises(hp.InvalidParamsError, match="gain_rat"):
        hp.FlightParams(gain_rat=15.0)
    p = hp.FlightParams(compensation=False)
    assert p.compensation is False and p.replace(compensation=True).compensation is True


def test_run_flight_rejects_bad_references() -> None:
    robot = hp.RobotParams.hydrus()
    sim = hp.Sim(robot, None, q0=[HALF_PI] * 3, robot_pose=[0, 0, 1.0])
    with pytest.raises(hp.InvalidParamsError, match="joints"):
        sim.run_flight(1.0, [{"time": 0.0, "position": [0, 0, 1], "yaw": 0.0, "joints": [1.0]}])
    with pytest.raises(hp.InvalidParamsError, match="time"):
        sim.run_flight(
            1.0,
            [
                {"time": 1.0, "position": [0, 0, 1], "yaw": 0.0, "joints": [1.0] * 3},
                {"time": 0.5, "position": [0, 0, 1], "yaw": 0.0, "joints": [1.0] * 3},
            ],
        )
    with pytest.raises(hp.InvalidParamsError, match="kind"):
        sim.run_flight(
            1.0,
            [{"time": 0.0, "position": [0, 0, 1], "yaw": 0.0, "joints": [1.0] * 3}],
            events=[{"time": 0.5, "kind": "explode"}],
        )
    assert sim.steps == 0
