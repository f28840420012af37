"""Tumbling (docs/physics.md §16): the plan's statics against closed forms in numpy, the sequence
planner, the refusals naming the field or the phase, and one flown tumble from the command
line (noise and downwash on) landing where the sequence planner puts it."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import hydrus_pivot as hp
from hydrus_pivot import _core
from hydrus_pivot.errors import InfeasibleError, InvalidParamsError
from hydrus_pivot.experiments import tumble
from hydrus_pivot.geometry import grasp_skew, rotate
from hydrus_pivot.phases import phase_index


@pytest.fixture(scope="module")
def paper_plan() -> dict[str, Any]:
    return tumble.plan()


def test_the_plan_holds_the_closed_form_moment_about_each_edge(paper_plan: dict[str, Any]) -> None:
    box = _core.BoxParams.paper()
    mg = box.mass * _core.RobotParams.hydrus().gravity
    p = paper_plan
    theta, edge = p["angle"], p["edge"]
    # CoG over e₀ and e₁.
    assert p["tip_angle"] == pytest.approx(math.atan2(box.length, box.height), abs=1e-12)
    assert p["top_angle"] == pytest.approx(math.pi - math.atan2(box.length, box.height), abs=1e-12)
    sign = np.where(edge == 0, -1.0, 1.0)
    moment = mg * (box.length / 2 * np.cos(theta) + sign * box.height / 2 * np.sin(theta))
    np.testing.assert_allclose(p["edge_moment"], moment, atol=1e-9)
    e_x = np.where(edge == 0, 0.0, -box.height)
    r = p["grasp_point"] - np.c_[e_x, np.zeros_like(e_x)]
    f = p["grasp_force"]
    np.testing.assert_allclose(r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0], moment, atol=1e-8)
    # The ground closes the force balance and stays in its cone.
    g = p["ground_force"]
    np.testing.assert_allclose(f + g, np.broadcast_to([0.0, mg], f.shape), atol=1e-9)
    assert np.all(np.abs(g[:, 0]) <= box.mu * g[:, 1] + 1e-9)
    regimes = [r for i, r in enumerate(p["regime"]) if i == 0 or r != p["regime"][i - 1]]
    assert regimes == ["lift", "hold_back", "push", "hold_back"]
    assert int(np.sum(np.isclose(theta, math.pi / 2, atol=1e-12))) == 2
    assert np.all(p["squeeze_force"] >= _core.TumbleParams().min_squeeze - 1e-12)


def test_the_drop_is_the_free_fall_from_the_release(paper_plan: dict[str, Any]) -> None:
    box = _core.BoxParams.paper()
    p = paper_plan
    th = p["release_angle"]
    assert p["top_angle"] < th < math.pi and not p["lands_grasped"]
    z = box.length / 2 * math.sin(th) - box.height / 2 * math.cos(th)
    dz = z - box.height / 2
    g = _core.RobotParams.hydrus().gravity
    w = math.sqrt(6 * g * dz / (box.length**2 + box.height**2))
    assert p["drop"]["com_drop"] == pytest.approx(dz, rel=1e-9)
    assert p["drop"]["angular_speed"] == pytest.approx(w, rel=1e-9)
    # The release is the last clear sample.
    c = p["clearance"]
    margin = _core.TumbleParams().release_margin
    assert np.all(c[c[:, 0] <= th + 1e-12, 1] >= margin)
    assert c[np.argmin(np.abs(c[:, 0] - th)) + 1, 1] < margin


def test_the_sequence_planner_and_its_refusals() -> None:
    box = _core.BoxParams.paper()
    s = _core.plan_tumble_sequence(box, distance=3.0)
    assert (s["tumbles"], s["stand_up"]) == (2, False)
    assert s["final_pose"]["x"] == pytest.approx(box.length / 2 - 2 * 1.34)
    assert s["displacement"] == pytest.approx(2.68) and s["goal_error"] == pytest.approx(0.32)
    s = _core.plan_tumble_sequence(box, (0.0, 1.0, math.pi / 2), tumbles=1)
    assert s["final_pose"]["y"] == pytest.approx(1.0 - 1.34)
    for kw, field in [
        ({}, "tumbles"),
        ({"tumbles": 1, "distance": 1.0}, "tumbles"),
        ({"distance": -1.0}, "distance"),
        ({"distance": float("nan")}, "distance"),
        ({"tumbles": 51}, "tumbles"),
    ]:
        with pytest.raises(InvalidParamsError, match=field):
            _core.plan_tumble_sequence(box, **kw)


def test_a_tumble_the_robot_cannot_fly_is_refused_before_take_off() -> None:
    with pytest.raises(InfeasibleError, match=r"tumble over phase.*release_margin"):
        tumble.run(tumble={"release_margin": 0.2})
    # A box 0.65 m tall stands on its end face with its CoG over e1 only at 90 + atan(H/L)
    # = 121 deg: the robot's parts reach the box before that, and a release there falls back.
    tall = hp.BoxParams(height=0.65)
    over_e1 = 90.0 + math.degrees(math.atan(tall.height / tall.length))
    with pytest.raises(InfeasibleError, match=rf"tumble over phase.*e₁ at {over_e1:.1f}°"):
        tumble.run(box=tall)
    with pytest.raises(InfeasibleError, match=r"tumble release.*max_drop_rate"):
        tumble.plan(tumble={"max_drop_rate": 1.0})
    with pytest.raises(InvalidParamsError, match="tilt_limit_deg"):
        hp.TumbleParams(tilt_limit_deg=0.5)
    with pytest.raises(InvalidParamsError, match="tumbles"):
        tumble.run(tumbles=1, distance=1.0)


def test_one_tumble_from_the_command_line_lands_where_the_sequence_planner_puts_it(
    run_cli: Any, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    r = run_cli("tumble", "--tumbles", "1", "--out", str(out), "--seed", "1")
    assert r.code == 0, r.out + r.err
    for name in ("metrics.json", "run.rrd", "tumble.png", "frames.png", "trajectory.npz"):
        assert (out / name).is_file(), name
    m = json.loads((out / "metrics.json").read_text())
    m = m.get("metrics", m)
    assert m["success"] and m["tumbles_done"] == 1 and len(m["tumbles"]) == 1
    # L + H = 1.34 m; noise and downwash on: within 2 cm, turned by less than a degree.
    assert m["box_displacement_m"] == pytest.approx(1.34, abs=0.02)
    assert m["final_position_error_m"] < 0.02 and m["final_yaw_error_deg"] < 1.0
    assert m["max_edge_slip_m"] < 0.005
    assert m["max_force_error_off_switch_n"] < 1.0
    # The box lands at the free fall's speed from the release angle.
    assert m["max_drop_angular_speed_rad_s"] == pytest.approx(
        m["planned_drop_angular_speed_rad_s"], rel=0.05
    )
    assert not m["lift_feasible"] and m["energy_j"] > 0
    assert "Tumble" in r.out and "success" in r.out
    bad = run_cli("tumble", "--tumbles", "-1", "--out", str(tmp_path / "bad"))
    assert bad.code != 0 and "tumbles" in bad.err


def test_a_distance_between_tumbles_ends_with_a_stand_up(run_cli: Any, tmp_path: Path) -> None:
    # 2.1 m: one tumble (1.34 m) and a stand-up ((L + H) / 2 = 0.67 m) come closest (2.01 m).
    out = tmp_path / "run"
    r = run_cli("tumble", "--distance", "2.1", "--out", str(out))
    assert r.code == 0, r.out + r.err
    m = json.loads((out / "metrics.json").read_text())
    m = m.get("metrics", m)
    assert m["tumbles_done"] == 1 and m["stand_up_done"] and m["success"]
    assert m["predicted_displacement_m"] == pytest.approx(2.01)
    assert m["final_position_error_m"] < 0.03 and m["final_yaw_error_deg"] < 2.0
    traj = np.load(out / "trajectory.npz")
    angle = traj[next(k for k in traj.files if k.endswith("box_angle"))]
    # Standing on its end face at the end: the long axis vertical.
    assert abs(abs(math.degrees(angle[-1])) - 90.0) < 2.0


def test_two_tumbles_leave_the_box_where_the_sequence_planner_puts_it() -> None:
    r = tumble.run(tumbles=2, seed=0)
    m = r.metrics
    seq = r.inputs["sequence"]
    assert m["success"] and m["tumbles_done"] == 2 and len(r.trajectories["mission"]["time"]) > 0
    end = r.trajectories["mission"]["box_position"][-1]
    assert math.hypot(end[0] - seq["final_pose"]["x"], end[1] - seq["final_pose"]["y"]) < 0.05
    assert m["box_displacement_m"] == pytest.approx(2 * 1.34, abs=0.05)
    assert m["final_yaw_error_deg"] < 3.0 and m["max_edge_slip_m"] < 0.005
    assert 0.0 <= m["max_corner_lift_m"] < 0.01
    # Every tumble within 1 N of its planned force, the switch at 90° included (the seat puts
    # the box on its end face before the force changes branch).
    assert all(t["max_force_error_n"] < 1.0 for t in m["tumbles"]), m["tumbles"]
    # Where each switch began the box stood on its end face: its long axis vertical within
    # 0.25°, from the simulated box (not the robot's θ̂, which the second tumble's grasp from
    # flight biases by about 0.5°).
    traj = r.trajectories["mission"]
    q = np.asarray(traj["box_quaternion"])
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    axis_z = 2.0 * (x * z - w * y)  # the world z of the box's long axis
    for t in m["tumbles"]:
        k = int(np.searchsorted(traj["time"], t["switch_s"][0]))
        assert abs(abs(axis_z[k]) - 1.0) < 1.0 - math.cos(math.radians(0.25)), t["switch_s"]
    # The energy per metre is the induced power's integral over the displacement.
    assert m["energy_per_metre_j_m"] == pytest.approx(m["energy_j"] / m["box_displacement_m"])


def test_a_box_the_quad_cannot_lift_tumbles_twice_on_square_grasps_and_a_fitted_edge() -> None:
    """The 1.4 kg box (1.8× the quad's lift limit), seed 0: the grasp from flight between the
    tumbles closes square to the box, so the box does not turn about a corner of its edge; the
    arc fit re-anchors the edge where the box really stands (it lands 1.2-1.5 cm short of where
    the plan puts it), so each switch begins with the box on its face and stays within 1 N."""
    robot = _core.RobotParams.hydrus()
    box = _core.BoxParams.paper().replace(mass=1.4)
    r = tumble.run(box=box, tumbles=2, seed=0)
    m = r.metrics
    assert m["success"] and m["tumbles_done"] == 2, m
    assert all(t["max_force_error_n"] < 1.0 for t in m["tumbles"]), m["tumbles"]
    traj = r.trajectories["mission"]
    t = np.asarray(traj["time"])
    # The regrasp's spheres along the box, from the world's poses (1.1-1.7 mm over seeds 0-11;
    # 3.3-5.1 mm before the closing squared them).
    verified = np.nonzero(np.asarray(traj["ctrl_phase"]) == phase_index("verify"))[0]
    assert len(verified) > 0
    skew = grasp_skew(traj, robot.to_dict(), int(verified[-1]))
    assert skew < 2.5e-3, skew
    # The second tumble's box keeps its yaw from the take-off to the switch (it swung by
    # -2.8 to +1.8 deg about one corner of its edge when the grasp closed skewed).
    q = np.asarray(traj["box_quaternion"])
    y_box = rotate(q, np.array([0.0, 1.0, 0.0]))
    yaw = np.degrees(np.arctan2(-y_box[:, 0], y_box[:, 1]))
    second = m["tumbles"][1]
    window = (t >= second["start_s"]) & (t <= second["switch_s"][0])
    assert np.ptp(yaw[window]) < 0.5, np.ptp(yaw[window])
    # Where each switch began, the mission's e0 is the simulated box's near bottom edge within
    # 3 mm (the box turned 180 deg between the tumbles: its local corners swap).
    half = np.array([box.length / 2.0, 0.0, box.height / 2.0])
    for i, tb in enumerate(m["tumbles"]):
        k = int(np.searchsorted(t, tb["switch_s"][0]))
        corner = -half if i % 2 == 0 else half
        e0 = traj["box_position"][k] + rotate(q[k], corner)
        assert abs(traj["ctrl_pivot_x"][k] - e0[0]) < 3e-3, (i, traj["ctrl_pivot_x"][k], e0)
