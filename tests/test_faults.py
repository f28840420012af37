"""Fault injection (docs/physics.md §15): each fault changes what it names and nothing else,
faults are deterministic, bad specs are refused naming the field, and the pivot mission takes
them."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import hydrus_pivot as hp
from hydrus_pivot import _core
from hydrus_pivot.experiments import pivot
from hydrus_pivot.task import prepare_task

STEPS = 600  # 0.6 s of 1 ms steps
START = 0.3  # every fault starts here, s

#: The trajectory columns the physics writes (the state), and those the sensors write.
PHYSICS = ("link_position", "link_quaternion", "joint_angle", "box_position", "ee_force")
SENSORS = ("mocap_position", "imu_gyro", "encoder", "ft_head", "ft_tail")


@pytest.fixture(scope="module")
def scene() -> tuple[_core.RobotParams, _core.BoxParams, np.ndarray, np.ndarray]:
    robot, box = _core.RobotParams.hydrus(), _core.BoxParams.paper()
    task = prepare_task(robot, box)
    return robot, box, task.q, task.pose


def _run(scene: Any, faults: list[dict[str, Any]], seed: int = 0) -> dict[str, np.ndarray]:
    """The grasped pivot scene open loop: the rotors at 80 % of hover, the joints held."""
    robot, box, q, pose = scene
    hover = np.asarray(_core.RobotModel(robot).at(q).hover_thrust)
    world = _core.Sim(robot, box, _core.SimParams(seed=seed), q0=q, robot_pose=pose)
    world.set_rotor_state(0.8 * hover)
    world.add_faults(faults)
    thrust = np.tile(0.8 * hover, (STEPS, 1))
    thrust[STEPS // 2 :] *= 1.05  # a change the command latency must delay
    return world.run_open_loop(thrust, q)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.array_equal(a.view(np.uint64), b.view(np.uint64)))


@pytest.fixture(scope="module")
def healthy(scene: Any) -> dict[str, np.ndarray]:
    return _run(scene, [])


#: Each sensor fault and the one sensor column it changes.
SENSOR_FAULTS = {
    "mocap_dropout": ({"kind": "mocap_dropout", "duration": 0.1}, "mocap_position"),
    "mocap_latency": ({"kind": "mocap_latency", "latency": 0.02}, "mocap_position"),
    "mocap_outlier": ({"kind": "mocap_outlier", "jump": 0.05, "rate": 50.0}, "mocap_position"),
    "ft_bias": ({"kind": "ft_bias", "sensor": 0, "force": [0.5, 0.0, 0.0]}, "ft_head"),
    "ft_drift": ({"kind": "ft_drift", "sensor": 1, "rate": [0.0, 0.2, 0.0]}, "ft_tail"),
    "ft_spike": ({"kind": "ft_spike", "sensor": 0, "magnitude": 5.0, "rate": 20.0}, "ft_head"),
    "ft_saturation": ({"kind": "ft_saturation", "sensor": 1, "limit": 0.1}, "ft_tail"),
    "ft_dropout": ({"kind": "ft_dropout", "sensor": 0}, "ft_head"),
    "gyro_bias": ({"kind": "gyro_bias", "bias": [0.01, 0.0, 0.0]}, "imu_gyro"),
    "encoder_bias": ({"kind": "encoder_bias", "joint": 1, "bias": 0.02}, "encoder"),
}


@pytest.mark.parametrize("name", list(SENSOR_FAULTS))
def test_a_sensor_fault_changes_its_reading_and_nothing_the_physics_writes(
    scene: Any, healthy: dict[str, np.ndarray], name: str
) -> None:
    spec, column = SENSOR_FAULTS[name]
    faulty = _run(scene, [{**spec, "start": START}])
    for c in PHYSICS:  # open loop: no controller reacts, so the state is the healthy one
        assert _same(faulty[c], healthy[c]), c
    before = healthy["time"] < START - 1e-9
    for c in SENSORS:
        assert _same(faulty[c][before], healthy[c][before]), c
        if c != column:
            assert _same(faulty[c], healthy[c]), f"{name} changed {c}"
    assert not _same(faulty[column], healthy[column]), f"{name} left {column} alone"


def test_the_sensor_faults_do_what_they_say(scene: Any, healthy: dict[str, np.ndarray]) -> None:
    t = healthy["time"]
    on = (t >= START) & (t < START + 0.1)
    held = _run(scene, [{"kind": "mocap_dropout", "start": START, "duration": 0.1}])
    assert np.ptp(held["mocap_position"][on], axis=0).max() == 0.0  # the last sample, held
    bias = _run(scene, [{"kind": "ft_bias", "sensor": 0, "force": [0.5, 0, 0], "start": START}])
    after = t >= START
    np.testing.assert_allclose(
        bias["ft_head"][after, 0] - healthy["ft_head"][after, 0], 0.5, rtol=0, atol=1e-12
    )
    sat = _run(scene, [{"kind": "ft_saturation", "sensor": 1, "limit": 0.1, "start": START}])
    assert np.abs(sat["ft_tail"][after, :3]).max() <= 0.1 + 1e-12
    assert np.abs(healthy["ft_tail"][after, :3]).max() > 0.1  # the limit bites
    late = _run(scene, [{"kind": "mocap_latency", "latency": 0.02, "start": 0.0}])
    # 100 Hz samples 20 ms late: the sample at t is the healthy one of t - 20 ms.
    k = np.searchsorted(t, 0.4)
    j = np.searchsorted(t, 0.38)
    np.testing.assert_array_equal(late["mocap_position"][k], healthy["mocap_position"][j])


def test_a_weak_rotor_changes_the_thrust_of_that_rotor_from_its_start(
    scene: Any, healthy: dict[str, np.ndarray]
) -> None:
    faulty = _run(scene, [{"kind": "rotor", "rotor": 1, "efficiency": 0.7, "start": START}])
    t = healthy["time"]
    before = t < START - 1e-9
    for c in (*PHYSICS, *SENSORS, "thrust"):
        assert _same(faulty[c][before], healthy[c][before]), c
    k = np.searchsorted(t, START + 1e-9)  # the first step that starts at START or later
    ratio = faulty["thrust"][k, 1] / healthy["thrust"][k, 1]
    assert ratio == pytest.approx(0.7, rel=1e-9)
    assert _same(faulty["thrust"][k, [0, 2, 3]], healthy["thrust"][k, [0, 2, 3]])


def test_actuator_faults_change_the_actuators(scene: Any, healthy: dict[str, np.ndarray]) -> None:
    t = healthy["time"]
    after = t >= START + 0.05
    stuck = _run(scene, [{"kind": "rotor_stuck", "rotor": 2, "thrust": 3.0, "start": START}])
    # The ground effect scales what the motor gives: the motor's share is the stuck thrust.
    factor = stuck["ground_effect"][after, 2]
    np.testing.assert_allclose(stuck["thrust"][after, 2] / factor, 3.0, rtol=1e-12)
    stall = _run(scene, [{"kind": "servo_stall", "joint": 0, "start": START}])
    assert not _same(stall["joint_torque"], healthy["joint_torque"])
    late = _run(scene, [{"kind": "command_latency", "latency": 0.05, "start": 0.0}])
    change = STEPS // 2  # the command steps up at this step; it reaches the rotors 50 ms late
    rise = np.flatnonzero(np.diff(late["thrust_cmd"][:, 0]) > 0)
    assert rise.size and rise[0] + 1 == change  # the recorded command is the controller's
    applied = np.flatnonzero(np.diff(late["thrust"][:, 0]) > 1e-3)
    healthy_applied = np.flatnonzero(np.diff(healthy["thrust"][:, 0]) > 1e-3)
    assert applied[0] - healthy_applied[0] == 50


def test_faults_are_deterministic_and_seeded(scene: Any) -> None:
    spikes = [
        {"kind": "ft_spike", "sensor": 0, "magnitude": 5.0, "rate": 30.0, "start": START},
        {"kind": "mocap_outlier", "jump": 0.05, "rate": 30.0, "start": START},
    ]
    a, b = _run(scene, spikes), _run(scene, spikes)
    for c in a:
        assert _same(a[c], b[c]), c
    other = _run(scene, spikes, seed=1)
    assert not _same(a["ft_head"], other["ft_head"])


@pytest.mark.parametrize(
    ("spec", "field"),
    [
        ({"kind": "laser", "start": 1.0}, "faults[0].kind"),
        ({"kind": "rotor", "rotor": 1, "efficiency": 1.5, "start": 1.0}, "faults[0].efficiency"),
        ({"kind": "mocap_dropout", "start": 1.0, "duration": -1.0}, "faults[0].duration"),
        ({"kind": "rotor", "rotor": 1, "efficiency": float("nan"), "start": 1.0}, "efficiency"),
        ({"kind": "ft_bias", "sensor": 2, "force": [0, 0, 0], "start": 1.0}, "faults[0].sensor"),
        ({"kind": "gyro_bias", "bias": [0, 0, 0], "start": 1.0, "gain": 2}, "faults[0].gain"),
        ({"kind": "slippery_floor", "mu": 5.0, "start": 1.0}, "faults[0].mu"),
        ({"kind": "slippery_floor", "mu": 0.1, "half_x": 0.0, "start": 1.0}, "faults[0].half_x"),
    ],
)
def test_bad_fault_specs_are_refused_naming_the_field(
    scene: Any, spec: dict[str, Any], field: str
) -> None:
    robot, box, q, pose = scene
    world = _core.Sim(robot, box, q0=q, robot_pose=pose)
    good = {"kind": "mocap_dropout", "start": 0.5}
    with pytest.raises(hp.InvalidParamsError, match=field.replace("[", r"\[").replace("]", r"\]")):
        world.add_faults([spec] if field.startswith("faults[0]") else [spec, good])
    with pytest.raises(hp.InvalidParamsError, match=r"faults\[1\]"):
        world.add_faults([good, spec])


def test_nothing_is_half_added_when_a_spec_is_bad(
    scene: Any, healthy: dict[str, np.ndarray]
) -> None:
    robot, box, q, pose = scene
    hover = np.asarray(_core.RobotModel(robot).at(q).hover_thrust)
    world = _core.Sim(robot, box, _core.SimParams(seed=0), q0=q, robot_pose=pose)
    world.set_rotor_state(0.8 * hover)
    bad = {"kind": "rotor", "rotor": 9, "efficiency": 0.5, "start": 0.0}
    with pytest.raises(hp.InvalidParamsError):
        world.add_faults([{"kind": "ft_bias", "sensor": 0, "force": [9, 9, 9], "start": 0}, bad])
    thrust = np.tile(0.8 * hover, (STEPS, 1))
    thrust[STEPS // 2 :] *= 1.05
    clean = world.run_open_loop(thrust, q)
    assert _same(clean["ft_head"], healthy["ft_head"])


def test_the_pivot_mission_takes_faults_and_lists_them() -> None:
    fault = {"kind": "rotor", "rotor": 1, "efficiency": 0.8, "start": 12.0}
    r = pivot.run(seed=0, faults=[fault])
    (row,) = r.metrics["faults"]
    delay = row.pop("detection_delay_s")
    efficiency = row.pop("estimated_efficiency")
    believed = row.pop("believed_efficiency")
    assert row == {
        "kind": "rotor",
        "start": 12.0,
        "duration": None,
        "detected_at_s": pytest.approx(12.0 + delay),
        "response": "degraded",  # detected (the force residual) and flown around
        "isolated_rotor": 1,  # the thrust shares name it
    }
    assert 0.0 < delay < 2.0 and efficiency == pytest.approx(0.8, abs=0.06)
    assert believed == pytest.approx(efficiency, abs=0.02)
    healthy = pivot.run(seed=0)
    thrust, clean = r.trajectories["mission"]["thrust"], healthy.trajectories["mission"]["thrust"]
    n = min(len(thrust), len(clean))
    t = r.trajectories["mission"]["time"][:n]
    before = t < 12.0
    assert _same(thrust[:n][before], clean[:n][before])
    assert not _same(thrust[:n], clean[:n])


def test_the_cli_fault_flag_parses_kind_and_settings() -> None:
    spec = pivot.parse_fault("ft_bias:sensor=0,force=0.5/0/0,start=8,duration=3")
    assert spec == {
        "kind": "ft_bias",
        "sensor": 0,
        "force": [0.5, 0.0, 0.0],
        "start": 8.0,
        "duration": 3.0,
    }
    with pytest.raises(hp.InvalidParamsError, match="not a number"):
        pivot.parse_fault("rotor:efficiency=high")


def test_a_bad_fault_flag_exits_two_naming_it(run_cli: Any, tmp_path: Any) -> None:
    out = tmp_path / "run"
    r = run_cli("pivot", "--fault", "rotor:efficiency=high", "--out", str(out))
    assert r.code == 2 and "--fault" in r.err and "not a number" in r.err
    r = run_cli("pivot", "--fault", "rotor:rotor=1,efficiency=1.5,start=3", "--out", str(out))
    assert r.code == 2 and "faults[0].efficiency" in r.err, (r.code, r.err)
    assert not out.exists()


def test_the_cli_summary_says_how_a_faulted_run_ended(run_cli: Any, tmp_path: Any) -> None:
    # A lost inner rotor mid-pivot: found, flown around, the box set down and the robot landed;
    # the summary's rows say so, with the numbers of metrics.json.
    import json

    out = tmp_path / "run"
    r = run_cli("pivot", "--fault", "rotor:rotor=1,efficiency=0,start=12", "--out", str(out))
    m = json.loads((out / "metrics.json").read_text())
    (f,) = m["faults"]
    assert f"from 12.0 s, detected after {f['detection_delay_s']:.2f} s, degraded" in r.out
    speed = f"{m['robot_impact_speed_m_s']:.2f} m/s"
    assert f"outcome             {m['outcome']} ({m['response']})" in r.out and speed in r.out
    healthy = run_cli("pivot", "--out", str(tmp_path / "healthy"))
    assert "outcome" not in healthy.out and "fault " not in healthy.out


#: Each detected kind, the fault that shows it and the longest detection delay allowed, s.
DETECTED = {
    "mocap_dropout": ({"kind": "mocap_dropout", "start": 12.0, "duration": 0.1}, 0.025),
    "mocap_latency": ({"kind": "mocap_latency", "latency": 0.02, "start": 8.0}, 0.025),
    "mocap_outlier": ({"kind": "mocap_outlier", "jump": 0.05, "rate": 2.0, "start": 8.0}, 5.0),
    "ft_spike": (
        {"kind": "ft_spike", "sensor": 0, "magnitude": 5.0, "rate": 2.0, "start": 8.0},
        5.0,
    ),
    # The 1 s filter reaches the 3 mrad/s gate in about 0.36 s, then held 0.5 s.
    "gyro_bias": ({"kind": "gyro_bias", "bias": [0.0, 0.01, 0.0], "start": 8.0}, 1.5),
    # A step of the reading the rate does not explain: found on its tick.
    "encoder_bias": ({"kind": "encoder_bias", "joint": 1, "bias": 0.01, "start": 8.0}, 0.002),
}

#: Faults the monitor finds and only reports: the fault, the longest delay allowed, s.
REPORTED = {
    # The 3 s correlation window takes about 2 s to lean to the new delay, then held 1 s.
    "command_latency": ({"kind": "command_latency", "latency": 0.01, "start": 8.0}, 5.0),
    "motor_lag": ({"kind": "motor_lag", "rotor": 1, "time_constant": 0.2, "start": 8.0}, 8.0),
}


@pytest.mark.parametrize("name", list(REPORTED))
def test_a_delayed_actuation_is_found_and_reported(name: str) -> None:
    spec, delay = REPORTED[name]
    m = pivot.run(seed=0, faults=[spec]).metrics
    (f,) = m["faults"]
    assert f["detected_at_s"] is not None and 0.0 < f["detection_delay_s"] <= delay, f
    assert f["response"] == "none" and m["success"]
    assert {d["kind"] for d in m["detections"]} == {"actuation_delay"}, m["detections"]


def test_a_slow_motor_from_late_in_the_pivot_is_found_in_the_free_flight_after_it() -> None:
    # 0.2 s from 17 s (the faults preset's severe level, late onset): the pivot ends about 5 s
    # later, before the correlation has leaned to the delay; the watch pauses while the grip
    # opens and goes on from its sums in the retreat. A healthy release read as a delay when
    # the watch was fed through it (every healthy seed 0-23, 0.1-1.0 s into the release).
    spec = {"kind": "motor_lag", "rotor": 1, "time_constant": 0.2, "start": 17.0}
    m = pivot.run(seed=0, faults=[spec]).metrics
    (f,) = m["faults"]
    times = m["phase_times_s"]
    assert f["detected_at_s"] is not None, f
    assert times["retreat"] < f["detected_at_s"] < times["done"], (f, times)
    assert m["success"] and f["response"] == "none"
    assert pivot.run(seed=0).metrics["detections"] == []


def test_a_latency_that_shakes_the_robot_is_named_before_its_grasp_slips() -> None:
    # 30 ms from late in the pivot: the yaw oscillates, growing, and the grasp slips about
    # 0.9 s after the onset, before the vertical correlation's 3 s window has turned; the body
    # rates' oscillation watch names it first (held 0.3 s once the growth is beyond its gates).
    spec = {"kind": "command_latency", "latency": 0.03, "start": 17.0}
    m = pivot.run(seed=0, faults=[spec]).metrics
    (f,) = m["faults"]
    assert f["detected_at_s"] is not None and 0.3 < f["detection_delay_s"] < 0.8, f
    slips = [d["time_s"] for d in m["detections"] if d["kind"] in ("edge_slide", "servo_stall")]
    assert m["abort_reason"] == "grasp lost" and m["outcome"] == "safe_abort", m["abort_reason"]
    assert f["detected_at_s"] < m["phase_times_s"]["aborted"], (f, m["phase_times_s"])
    assert slips and f["detected_at_s"] < max(slips), (f, m["detections"])


@pytest.mark.parametrize("name", list(DETECTED))
def test_the_monitor_detects_and_rides_through(name: str) -> None:
    spec, delay = DETECTED[name]
    m = pivot.run(seed=0, faults=[spec]).metrics
    (f,) = m["faults"]
    assert f["detected_at_s"] is not None and 0.0 <= f["detection_delay_s"] <= delay, f
    assert f["response"] == "ride_through"
    assert m["success"] and m["max_force_error_n"] <= 1.5


def test_a_found_encoder_bias_is_taken_off_the_readings() -> None:
    # The 0.03 rad bias of the campaign's severe level from 8 s: the encoder reads it (the
    # recording keeps the raw reading) but the controller flies the healthy run's joints to
    # within one count (2 pi / 8192 rad) of the 13-bit encoder.
    healthy = pivot.run(seed=0).trajectories["mission"]
    spec = {"kind": "encoder_bias", "joint": 1, "bias": 0.03, "start": 8.0}
    biased = pivot.run(seed=0, faults=[spec]).trajectories["mission"]
    n = min(len(healthy["time"]), len(biased["time"]))
    late = healthy["time"][:n] >= 8.1
    raw = biased["encoder"][:n][late] - healthy["encoder"][:n][late]
    assert np.abs(raw[:, 1] - 0.03).max() < 2 * np.pi / 8192
    drift = np.abs(biased["joint_angle"][:n] - healthy["joint_angle"][:n]).max()
    assert drift <= 2 * np.pi / 8192, drift


def test_a_healthy_mission_detects_nothing() -> None:
    r = pivot.run(seed=0)
    assert r.trajectories["mission"] is not None
    assert r.metrics["faults"] == [] and r.metrics["detections"] == []


def test_a_stale_sample_is_predicted_through_a_dropout() -> None:
    # Without the monitor the estimate would freeze at the last sample while the robot moves:
    # the mission's recorded CoG estimate keeps moving through the 300 ms dropout.
    r = pivot.run(seed=0, faults=[{"kind": "mocap_dropout", "start": 12.0, "duration": 0.3}])
    traj = r.trajectories["mission"]
    t, est = traj["time"], traj["ctrl_est_x"]
    during = (t > 12.05) & (t < 12.3)
    assert np.ptp(est[during]) > 1e-4
    assert np.ptp(traj["mocap_position"][during][:, 0]) == 0.0  # the sensor held its sample


@pytest.mark.parametrize(("timeout", "angle"), [(8.0, 0.0), (16.0, 90.0)])
def test_an_abort_with_the_box_up_sets_it_down_before_the_grip_opens(
    timeout: float, angle: float
) -> None:
    # A phase timeout mid-pivot: before the tipping angle (76.5° for the paper box) the plan
    # runs back and lays the box down; past it, it runs on and stands the box up.
    r = pivot.run(seed=0, mission={"phase_timeout": timeout})
    m = r.metrics
    assert m["abort_reason"] == "phase timeout" and not m["success"]
    assert m["response"] == "set_down" and m["outcome"] == "safe_abort"
    assert m["box_drop_height_m"] <= 0.01  # resting on the ground when the grip opened
    assert m["final_box_angle_deg"] == pytest.approx(angle, abs=2.0)
    phases = list(m["phase_times_s"])
    assert phases[-2:] == ["set_down", "aborted"]


def test_a_healthy_pivot_is_a_success_and_lets_go_of_a_standing_box() -> None:
    m = pivot.run(seed=0).metrics
    assert m["outcome"] == "success" and m["response"] == "none"
    assert m["box_drop_height_m"] <= 0.01


def test_a_campaign_varies_the_fault_by_kind_and_severity(tmp_path: Any) -> None:
    from hydrus_pivot.campaign import CampaignSpec, preset, run_campaign

    spec = CampaignSpec.from_toml_str(
        """
name = "faults-small"
experiment = "pivot"
seed = 0
[grid]
"fault.kind" = ["mocap_dropout", "rotor"]
"fault.severity" = ["realistic"]
"fault.onset" = ["early_pivot"]
"""
    )
    result = run_campaign(spec, out=tmp_path / "c", workers=1)
    rows = {r["fault.kind"]: r for r in result.rows}
    assert rows["mocap_dropout"]["response"] == "ride_through"
    assert rows["rotor"]["response"] == "degraded"
    assert all(r["outcome"] in ("success", "safe_abort") for r in result.rows)
    from hydrus_pivot.faults import SEVERITIES, fault_spec

    full = preset("faults")
    assert set(full.grid["fault.kind"]) == set(SEVERITIES)  # every kind, 17
    assert len(full.rows()) == 17 * 3 * 3 * 3  # kinds x severities x onsets x replicates

    assert fault_spec("rotor", "realistic", "hover") == {
        "kind": "rotor",
        "start": 4.0,
        "rotor": 1,
        "efficiency": 0.8,
    }
    with pytest.raises(hp.InvalidParamsError, match="severity"):
        fault_spec("rotor", "awful")


def test_a_wind_across_is_found_as_a_lateral_drift_before_the_force_residual() -> None:
    # Wind of 1 m/s across the box with gusts of 0.5 m/s from the hover: its drag on the links
    # pushes the robot across the pivot plane, which the FT sensors do not carry. The drift
    # watch (the low-passed CoG error across beyond 1 cm for 0.5 s) finds it before the force
    # residual's FT-bias finding, which the response rides through as before.
    from hydrus_pivot.faults import fault_spec

    for seed in (0, 1):
        m = pivot.run(seed=seed, faults=[fault_spec("wind", "mild", "hover")]).metrics
        kinds = [d["kind"] for d in m["detections"]]
        assert kinds[0] == "lateral_drift" and "ft_bias" in kinds, (seed, kinds)
        (f,) = m["faults"]
        assert f["detected_at_s"] == m["detections"][0]["time_s"], (f, m["detections"])
        assert f["response"] == "ride_through", f


def test_a_wind_after_the_release_is_found_as_an_external_force() -> None:
    # Wind of 1 m/s across with gusts of 1 m/s from late in the pivot: in the carry's last
    # 5 s its drag stays under the force residual's and the drift watch's gates (seeds 0, 2),
    # but once the grip has let go the force residual without the FT forces is the drag itself
    # (0.29-0.30 N, a healthy free flight's within 0.032 N): found a settle (2 s) and a hold
    # (0.5 s) into the retreat, and it is the fault's detection.
    from hydrus_pivot.faults import fault_spec

    for seed in (0, 2):
        m = pivot.run(seed=seed, faults=[fault_spec("wind", "realistic", "late_pivot")]).metrics
        found = [d["time_s"] for d in m["detections"] if d["kind"] == "external_force"]
        assert found, (seed, m["detections"])
        retreat = m["phase_times_s"]["retreat"]
        assert retreat + 2.5 - 0.02 <= found[0] <= retreat + 2.5 + 0.2, (found, retreat)
        (f,) = m["faults"]
        assert f["detected_at_s"] == found[0], (f, m["detections"])


def test_the_path_deviation_is_the_symmetric_hausdorff_distance() -> None:
    from scipy.spatial.distance import directed_hausdorff

    from hydrus_pivot.faults import path_deviation

    # Closed forms: a line and its copy 3 cm up; the same arc flown later (fewer samples at
    # its start) lies on itself; a detour of 2 cm is its height.
    s = np.linspace(0.0, 1.0, 501)
    line = np.stack([s, 0 * s, 0 * s], axis=1)
    assert path_deviation(line, line + np.array([0.0, 0.0, 0.03])) == pytest.approx(0.03, abs=1e-12)
    arc = np.stack([np.cos(s), 0 * s, np.sin(s)], axis=1)
    assert path_deviation(arc[40:], arc) == pytest.approx(np.linalg.norm(arc[40] - arc[0]))
    bump = line.copy()
    bump[250, 2] = 0.02
    assert path_deviation(bump, line) == pytest.approx(0.02, abs=1e-12)
    # SciPy as the oracle on random paths of different lengths (more than one block).
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(700, 3)), rng.normal(size=(333, 3))
    want = max(directed_hausdorff(a, b)[0], directed_hausdorff(b, a)[0])
    assert path_deviation(a, b) == pytest.approx(want, rel=1e-12)
    with pytest.raises(hp.InvalidParamsError, match="paths"):
        path_deviation(a, b[:, :2])


def test_the_healthy_twin_says_whether_a_fault_changed_the_flight() -> None:
    from hydrus_pivot.faults import CHANGED_FLIGHT_M, fault_spec

    # The threshold's premise: redrawing the sensor noise moves a healthy path by less.
    runs = [pivot.run(seed=s).trajectories["mission"]["robot_position"] for s in (0, 1)]
    from hydrus_pivot.faults import path_deviation

    noise = path_deviation(*runs)
    assert 0.5 * CHANGED_FLIGHT_M < noise < CHANGED_FLIGHT_M, noise
    # An FT limit the readings never reach changes nothing, bit for bit; a rotor at 60 % does,
    # and is detected.
    clip = fault_spec("ft_saturation", "mild", "hover")
    m = pivot.run(seed=0, faults=[clip], healthy_twin=True).metrics
    assert m["flight_change_m"] == 0.0 and not m["flight_changed"], m["flight_change_m"]
    assert m["faults_undetected"] == 0 and m["healthy_outcome"] == "success"
    weak = fault_spec("rotor", "severe", "hover")
    m = pivot.run(seed=0, faults=[weak], healthy_twin=True).metrics
    assert m["flight_changed"] and m["flight_change_m"] > CHANGED_FLIGHT_M, m["flight_change_m"]
    assert m["faults"][0]["detected_at_s"] is not None and m["faults_undetected"] == 0
    # Without the twin nothing is claimed.
    m = pivot.run(seed=0, faults=[weak]).metrics
    assert m["flight_change_m"] is None and m["faults_undetected"] is None


def test_a_steady_wind_pushes_the_box_with_its_quadratic_drag(scene: Any) -> None:
    # The robot far away, the box alone on the ground in 3 m/s across it: the ground's
    # friction holds it against ½ ρ C_d A v² with A = length × height seen along y.
    robot, box, q, _ = scene
    far = [-5.0, 0.0, robot.leg_length, 0.0, 0.0, 0.0, 1.0]
    world = _core.Sim(robot, box, _core.SimParams(seed=0, noise=False), q0=q, robot_pose=far)
    world.add_faults([{"kind": "wind", "mean": [0.0, 3.0, 0.0], "gust": 0.0, "start": 0.0}])
    traj = world.run_open_loop(np.zeros((400, 4)), q)
    expected = 0.5 * 1.225 * 1.05 * box.length * box.height * 3.0**2
    friction_y = traj["ground_force"][-100:, 1].mean()
    assert friction_y == pytest.approx(-expected, rel=1e-3)
    assert np.abs(traj["box_position"][-1] - traj["box_position"][0]).max() < 1e-4  # held


def test_gusts_are_seeded_and_have_their_standard_deviation() -> None:
    robot, box = _core.RobotParams.hydrus(), _core.BoxParams.paper()
    far = [-5.0, 0.0, robot.leg_length, 0.0, 0.0, 0.0, 1.0]
    q = [np.pi / 2] * 3

    def friction(seed: int) -> np.ndarray:
        world = _core.Sim(robot, box, _core.SimParams(seed=seed, noise=False), q0=q, robot_pose=far)
        world.add_faults(
            [{"kind": "wind", "mean": [0.0, 0.0, 0.0], "gust": 2.0, "scale": 1.0, "start": 0.0}]
        )
        return world.run_open_loop(np.zeros((3000, 4)), q)["ground_force"][:, :2]

    a, b, c = friction(0), friction(0), friction(1)
    assert _same(a, b) and not _same(a, c)
    # Zero-mean gusts: the friction they call for averages out but is not zero.
    assert np.abs(a).max() > 0.1


def test_the_gym_env_randomises_faults_per_episode_from_its_seed() -> None:
    from hydrus_pivot.envs import HydrusPivotEnv

    env = HydrusPivotEnv(fault_kinds=["mocap_dropout", "rotor"], fault_severity="severe")
    _, info = env.reset(seed=3)
    again = HydrusPivotEnv(fault_kinds=["mocap_dropout", "rotor"], fault_severity="severe")
    _, info_again = again.reset(seed=3)
    assert info["faults"] == info_again["faults"] and len(info["faults"]) == 1
    (fault,) = info["faults"]
    assert fault["kind"] in ("mocap_dropout", "rotor") and 4.0 <= fault["start"] <= 17.0
    # An explicit fault for one episode, on top of the randomised one.
    _, info = env.reset(
        seed=3, options={"faults": [{"kind": "rotor", "rotor": 0, "efficiency": 0.6, "start": 0.0}]}
    )
    assert info["faults"][0]["efficiency"] == 0.6 and len(info["faults"]) == 2
    with pytest.raises(hp.InvalidParamsError, match="fault kind"):
        HydrusPivotEnv(fault_kinds=["laser"])


def _pushed_box(patch: dict[str, Any] | None, push: float, steps: int = 1500) -> np.ndarray:
    """The box alone on the floor (the robot far away), pushed along x by ``push`` N at its
    centre from 0.2 s on, on a floor with the slippery ``patch`` fault from 0.1 s: its x
    position over time."""
    robot, box = _core.RobotParams.hydrus(), _core.BoxParams.paper()
    far = [-5.0, 0.0, robot.leg_length, 0.0, 0.0, 0.0, 1.0]
    q = [np.pi / 2] * 3
    world = _core.Sim(robot, box, _core.SimParams(seed=0, noise=False), q0=q, robot_pose=far)
    if patch is not None:
        world.add_faults([{"kind": "slippery_floor", "start": 0.1, **patch}])
    world.add_disturbance("box", force=[push, 0.0, 0.0], start=0.2)
    return world.run_open_loop(np.zeros((steps, 4)), q)["box_position"][:, 0]


def test_a_slippery_patch_lets_the_box_slide_with_its_friction() -> None:
    # A push of 0.2 m g: held by the floor's μ = 0.5, it slides on a patch of μ = 0.1 under the
    # box with a = F / m − μ g (Coulomb), x = a t² / 2 over the 1.3 s of the push.
    box = _core.BoxParams.paper()
    g = _core.RobotParams.hydrus().gravity
    push = 0.2 * box.mass * g
    under = {"mu": 0.1, "x": box.length / 2, "half_x": 1.0, "half_y": 1.0}
    held = _pushed_box(None, push)
    slid = _pushed_box(under, push)
    elsewhere = _pushed_box({**under, "x": 5.0}, push)
    assert abs(held[-1] - held[0]) < 1e-4 and abs(elsewhere[-1] - elsewhere[0]) < 1e-4
    a = push / box.mass - 0.1 * g
    t = 1.5 - 0.2
    assert slid[-1] - slid[0] == pytest.approx(a * t**2 / 2, rel=0.03)
    # Before its start the patch is floor like any other: the same bits.
    assert _same(slid[:100], held[:100])


def test_a_sliding_pivot_edge_is_detected_and_the_box_set_down() -> None:
    # μ = 0.05 under the pivot edge from the hover: the plan asks the ground for up to
    # |f_x| / f_z = 0.126, so the edge slides; the estimator's circle about a fixed edge no
    # longer fits the grasp point.
    from hydrus_pivot.faults import fault_spec

    m = pivot.run(seed=0, faults=[fault_spec("slippery_floor", "severe", "hover")]).metrics
    (f,) = m["faults"]
    assert f["detected_at_s"] is not None and f["detection_delay_s"] <= 5.0, f
    assert m["pivot_slip_m"] > 0.05 and m["outcome"] in ("success", "safe_abort"), m["outcome"]
    # μ = 0.2 holds the plan's forces: nothing slides and nothing is detected.
    m = pivot.run(seed=0, faults=[fault_spec("slippery_floor", "mild", "hover")]).metrics
    assert m["success"] and m["detections"] == [] and m["pivot_slip_m"] < 1e-3
    # μ = 0.1 lets the edge creep 2.3 mm in the hover and the pivot's first degrees, then it
    # holds; the fit follows the creep (its residual that of a fixed edge) but puts the edge
    # 15 mm below the floor (a healthy fit stays within 4.5 mm of it, seeds 0-59).
    m = pivot.run(seed=0, faults=[fault_spec("slippery_floor", "realistic", "hover")]).metrics
    (f,) = m["faults"]
    assert 1e-3 < m["pivot_slip_m"] < 5e-3 and m["success"], m["pivot_slip_m"]
    assert f["detected_at_s"] is not None and f["detection_delay_s"] <= 6.0, f


def test_a_stalled_servo_is_detected_from_its_torque_residual() -> None:
    # The middle servo holds its angle from mid-pivot: the torque the impedance commands to it
    # and the torque its joint carries at the measured shape and FT forces part by 4 N m.
    from hydrus_pivot.faults import fault_spec

    m = pivot.run(seed=0, faults=[fault_spec("servo_stall", "realistic", "early_pivot")]).metrics
    (f,) = m["faults"]
    assert f["detected_at_s"] is not None and f["detection_delay_s"] <= 0.2, f
    assert f["response"] == "none" and m["outcome"] in ("success", "safe_abort")
    # A softer servo (half its gains) is no stall.
    m = pivot.run(seed=0, faults=[fault_spec("servo_compliance", "realistic", "early_pivot")])
    assert m.metrics["detections"] == [] and m.metrics["success"]


@pytest.mark.parametrize("rotor", [0, 2, 3])
def test_a_weak_rotor_is_isolated_with_its_efficiency(rotor: int) -> None:
    # A square allocation (n = 4): in steady flight the others make up none of a weak rotor's
    # missing thrust, so the largest missing share names it.
    from hydrus_pivot.faults import fault_spec

    spec = fault_spec("rotor", "realistic", "early_pivot") | {"rotor": rotor}
    (f,) = pivot.run(seed=0, faults=[spec]).metrics["faults"]
    assert f["isolated_rotor"] == rotor, f
    assert f["estimated_efficiency"] == pytest.approx(0.8, abs=0.06), f


@pytest.mark.parametrize(
    ("kind", "detected_as"),
    [("ft_bias", "ft_bias"), ("ft_drift", "ft_bias"), ("rotor", "weak_rotor")],
)
def test_the_force_residual_finds_a_biased_sensor_and_a_weak_rotor(
    kind: str, detected_as: str
) -> None:
    # Newton's law on the robot: mass x specific force = thrust (with the ground effect) + the
    # FT forces. A 0.5 N bias, a 0.05 N/s drift and a rotor at 80 % break it; nothing else is
    # flagged by the same residual. A bias's part across the pivot plane reads as a lateral
    # load on the grasp (the FT force's own watch) until the residual finds the bias.
    from hydrus_pivot.faults import fault_spec

    m = pivot.run(seed=0, faults=[fault_spec(kind, "realistic", "early_pivot")]).metrics
    (f,) = m["faults"]
    assert f["detected_at_s"] is not None and f["detection_delay_s"] <= 4.0, f
    kinds = {d["kind"] for d in m["detections"]}
    assert kinds - {"lateral_load"} == {detected_as}, m["detections"]
    lateral = [d["time_s"] for d in m["detections"] if d["kind"] == "lateral_load"]
    assert all(t < f["detected_at_s"] for t in lateral), m["detections"]


def test_a_complete_rotor_loss_has_the_numbers_of_its_attainable_wrench() -> None:
    # The quad at the mission's grasp shape: without one rotor the other three must take
    # roll, pitch and the weight exactly (Newton and Euler about the CoG, from the rotor
    # points and not the allocation), and their drag moments leave a yaw torque.
    from hydrus_pivot.faults import rotor_loss

    robot = hp.RobotParams.hydrus()
    task = prepare_task(robot, hp.BoxParams.paper())
    c = hp.RobotModel(robot).at(task.q)
    points = np.asarray(c.rotor_positions)
    d = robot.to_dict()
    drag = np.array([lk["rotor_direction"] for lk in d["links"]]) * d["m_f_rate"]
    rows = rotor_loss(robot, task.q)
    for r in rows:
        f = np.asarray(r["thrust"])
        assert f[r["rotor"]] == 0.0
        assert f.sum() == pytest.approx(c.total_mass * robot.gravity, rel=1e-9)
        assert abs(f @ points[:, 1]) < 1e-9 and abs(f @ points[:, 0]) < 1e-9
        assert r["yaw_moment_nm"] == pytest.approx(f @ drag, abs=1e-12)
    # The outer rotors' partners would have to pull: no hover; the inner ones leave a spin.
    assert [r["binding"] for r in rows] == ["thrust_min", "yaw", "yaw", "thrust_min"]
    assert all(0.3 < abs(r["yaw_moment_nm"]) < 1.2 for r in rows)
    # Six rotors balance yaw too wherever the five left can, within their limits.
    hexa = hp.RobotParams.hydrus(6, True)
    for r in rotor_loss(hexa, hexa.default_shape()):
        left = np.delete(np.asarray(r["thrust"]), r["rotor"])
        assert abs(r["yaw_moment_nm"]) < 1e-9
        if r["feasible"]:
            assert left.min() >= hexa.thrust_min - 1e-9 and left.max() <= hexa.thrust_max + 1e-9
    assert any(r["feasible"] for r in rotor_loss(hexa, hexa.default_shape()))


@pytest.mark.parametrize("kind", ["ft_dropout", "ft_saturation"])
def test_a_frozen_or_clipped_ft_reading_is_detected(kind: str) -> None:
    # A live reading never repeats to the bit; a held one does, and a clipped one holds its
    # largest force component at the limit (5 N, under the 7 N the squeeze reaches).
    from hydrus_pivot.faults import fault_spec

    m = pivot.run(seed=0, faults=[fault_spec(kind, "severe", "early_pivot")]).metrics
    (f,) = m["faults"]
    assert f["detected_at_s"] is not None and f["detection_delay_s"] <= 0.05, f
    assert kind in {d["kind"] for d in m["detections"]}


def _first_touch_after(traj: dict[str, Any], t0: float) -> int:
    """The sample at which the robot first touches the ground after ``t0``."""
    touch = np.linalg.norm(np.asarray(traj["robot_ground_force"]), axis=1) > 0.5
    return int(np.flatnonzero(touch & (np.asarray(traj["time"]) > t0))[0])


@pytest.mark.parametrize(("n_links", "rotor"), [(4, 0), (4, 1), (6, 2)])
def test_a_rotor_lost_in_hover_keeps_attitude_by_reallocation_or_lands_no_harder_than_a_fall(
    n_links: int, rotor: int
) -> None:
    # Which of the two the physics allows, rotor_loss says at the grasp shape: without an
    # inner rotor of the quad the other three balance roll, pitch and the weight (yaw is
    # left); without an outer one a partner would have to pull; the hexa's five balance all
    # four without rotor 2. Either way the robot comes down with the box on the ground.
    from hydrus_pivot.faults import SAFE_IMPACT_SPEED, fault_spec, rotor_loss

    robot = hp.RobotParams.hydrus(n_links, True)
    task = prepare_task(robot, hp.BoxParams.paper())
    holds = rotor_loss(robot, task.q)[rotor]["binding"] in (None, "yaw")
    assert holds == (rotor != 0)
    spec = fault_spec("rotor", onset="hover", rotor=rotor, efficiency=0.0)
    run = pivot.run(robot=robot, seed=0, faults=[spec])
    m, traj = run.metrics, next(iter(run.trajectories.values()))
    (f,) = m["faults"]
    assert f["isolated_rotor"] == rotor and f["detection_delay_s"] < 0.25, f
    if n_links == 4:
        # The quad's square allocation names the lost rotor's share exactly (the fast
        # residual held 0.1 s); the hexa's six shares do not, and it aborts on saturation.
        assert f["believed_efficiency"] == 0.0 and f["detection_delay_s"] < 0.15, f
        assert m["response"] == "emergency_landing", m["response"]
    assert m["response"] in ("emergency_landing", "set_down") and m["box_drop_height_m"] <= 0.01
    t = np.asarray(traj["time"])
    start, touch = int(np.searchsorted(t, spec["start"])), _first_touch_after(traj, spec["start"])
    tilt = np.hypot(traj["ctrl_roll"], traj["ctrl_pitch"])[start : touch + 1]
    speed = m["robot_impact_speed_m_s"]
    if holds:
        assert np.degrees(tilt.max()) < 5.0, np.degrees(tilt.max())
        assert speed <= SAFE_IMPACT_SPEED and m["outcome"] == "safe_abort", m
    else:
        # No attitude to keep: no harder than a free fall from where it hovered onto its legs.
        z = np.asarray(traj["robot_position"])[:, 2]
        fall = np.sqrt(2 * robot.gravity * (z[start] - z[0]))
        assert 0.0 < speed < fall, (speed, fall)
        assert m["outcome"] == ("safe_abort" if speed <= SAFE_IMPACT_SPEED else "unsafe")


def test_an_impact_is_the_fall_onto_the_ground_or_the_box() -> None:
    # A robot that stands on its legs, flies, and drops from 9 cm onto the box lying under it
    # (a contact other than the grasp's: `robot_box_force`), then steps onto the ground at
    # 0.3 m/s: its impact speed is the free fall's sqrt(2 g h), the faster of the two touches.
    from hydrus_pivot.faults import robot_impact_speed
    from hydrus_pivot.phases import phase_index

    g, h, dt = 9.81, 0.09, 0.01
    t = np.arange(0.0, 4.0, dt)
    fall = np.sqrt(2 * h / g)  # s
    v = np.zeros((t.size, 3))
    falling = (t >= 2.0) & (t < 2.0 + fall)
    v[falling, 2] = -g * (t[falling] - 2.0)
    v[(t >= 3.0) & (t < 3.1), 2] = -0.3
    ground, box = np.zeros((t.size, 3)), np.zeros((t.size, 3))
    ground[t < 0.5, 2] = 30.0  # on its legs before the take-off: not an impact
    box[t >= 2.0 + fall, 2] = 30.0
    ground[t >= 3.1, 2] = 30.0
    phase = np.where(t < 0.5, phase_index("ground"), phase_index("emergency_landing"))
    traj = {"ctrl_phase": phase, "robot_ground_force": ground, "robot_box_force": box}
    traj["robot_velocity"] = v
    assert robot_impact_speed(traj) == pytest.approx(np.sqrt(2 * g * h), rel=0.1)
    traj["robot_box_force"] = np.zeros_like(box)  # only the step onto the ground
    assert robot_impact_speed(traj) == pytest.approx(0.3)


@pytest.mark.parametrize("rotor", [1, 2])
def test_a_rotor_lost_late_in_the_pivot_lets_go_of_the_standing_box_and_lands_alone(
    rotor: int,
) -> None:
    # An inner rotor lost at 17 s (θ ≈ 65°, beyond shed_angle_deg = 50°): running the box back
    # to the ground would take 13 s the three rotors cannot carry it for; the mission lets go at
    # once (the box's edge on the ground, its lowest point within 1 cm of it) and lands alone,
    # no faster than the safe 1 m/s onto the ground or the box that fell under it. Rotor 2's
    # share reads its loss only until the others saturate: judged by the lowest reading since
    # the finding it is re-allocated in time. Holding on (shed_angle_deg = 90) the robot goes
    # down with the box as it falls and lands faster than that.
    from hydrus_pivot.faults import SAFE_DROP_HEIGHT, SAFE_IMPACT_SPEED, fault_spec
    from hydrus_pivot.phases import in_phases

    spec = fault_spec("rotor", onset="late_pivot", rotor=rotor, efficiency=0.0)
    run = pivot.run(seed=0, faults=[spec])
    m, traj = run.metrics, run.trajectories["mission"]
    assert m["response"] == "emergency_landing" and m["outcome"] == "safe_abort", m
    assert m["robot_impact_speed_m_s"] <= SAFE_IMPACT_SPEED, m["robot_impact_speed_m_s"]
    assert abs(m["box_drop_height_m"]) <= SAFE_DROP_HEIGHT, m["box_drop_height_m"]
    landing = in_phases(np.asarray(traj["ctrl_phase"]).astype(int), "emergency_landing")
    assert landing.any() and np.all(np.asarray(traj["ctrl_squeeze_cmd"])[landing] == 0.0)
    assert not in_phases(np.asarray(traj["ctrl_phase"]).astype(int), "set_down").any()
    held = pivot.run(seed=0, faults=[spec], mission={"shed_angle_deg": 90.0}).metrics
    assert held["robot_impact_speed_m_s"] > SAFE_IMPACT_SPEED, held["robot_impact_speed_m_s"]
    assert held["outcome"] == "unsafe"


def test_a_weak_rotor_is_flown_around_with_its_efficiency_and_a_slower_pivot() -> None:
    # Rotor 1 at 80 % from the early pivot: told its efficiency, the controller commands it
    # 1/0.8 of its share, and the pivot runs at 0.8 of its rate once the response began.
    from hydrus_pivot.faults import fault_spec

    spec = fault_spec("rotor", "realistic", "early_pivot")
    m, healthy = pivot.run(seed=0, faults=[spec]).metrics, pivot.run(seed=0).metrics
    (f,) = m["faults"]
    assert f["response"] == "degraded" and m["response"] == "degraded", f
    assert m["outcome"] == "success" and m["max_force_error_n"] <= 1.0, m["max_force_error_n"]
    assert f["believed_efficiency"] == pytest.approx(0.8, abs=0.06), f

    def pivot_time(x: dict[str, Any]) -> float:
        return float(x["phase_times_s"]["release"] - x["phase_times_s"]["pivot"])

    ratio = pivot_time(m) / pivot_time(healthy)
    assert 1.1 < ratio <= 1.0 / 0.8 + 0.02, ratio


@pytest.mark.parametrize(
    ("kind", "severity", "lag"),
    [("ft_bias", "severe", 0.15), ("ft_drift", "realistic", 0.05 * 10.0)],
)
def test_a_found_ft_bias_is_taken_off_the_readings(kind: str, severity: str, lag: float) -> None:
    # A 1 N bias (or 0.05 N/s of drift) on one sensor along x: once the force residual finds
    # it, the offset follows the residual's horizontal part (10 s time constant) and the pivot
    # reaches its end as a healthy one does (without the offset these ran into the phase
    # timeout: the biased force held the box short of the end angle). The force error stays
    # within the healthy run's plus what the offset has not taken yet: little of a step, and
    # of a ramp its rate times the time constant.
    from hydrus_pivot.faults import fault_spec

    m = pivot.run(seed=0, faults=[fault_spec(kind, severity, "hover")]).metrics
    healthy = pivot.run(seed=0).metrics
    (f,) = m["faults"]
    assert f["detected_at_s"] is not None and f["response"] == "ride_through", f
    assert m["outcome"] == "success" and m["response"] == "ride_through", m["outcome"]
    assert m["max_force_error_n"] <= healthy["max_force_error_n"] + lag, m["max_force_error_n"]


def test_a_fault_spec_takes_the_settings_it_has_and_refuses_others() -> None:
    from hydrus_pivot.campaign import preset
    from hydrus_pivot.errors import InvalidParamsError
    from hydrus_pivot.faults import ONSETS, fault_spec

    spec = fault_spec("rotor", onset="hover", rotor=0, efficiency=0.0)
    assert spec == {"kind": "rotor", "start": ONSETS["hover"], "rotor": 0, "efficiency": 0.0}
    assert fault_spec("mocap_dropout", duration=0.2)["duration"] == 0.2
    with pytest.raises(InvalidParamsError, match=r"'jump'.*'rotor'"):
        fault_spec("rotor", jump=0.1)
    grid = preset("rotor-loss").grid
    assert grid["fault.rotor"] == [0, 1, 2, 3] and grid["fault.efficiency"] == [0.0]
