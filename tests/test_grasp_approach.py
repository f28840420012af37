"""The grasp from flight: the approach planner against numpy geometry and the grasp placement,
its refusals, and flown grasps from hovering and landed starts (docs/physics.md §14)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import hydrus_pivot as hp
from hydrus_pivot import _core
from hydrus_pivot.errors import InfeasibleError
from hydrus_pivot.experiments import grasp_approach as ga
from hydrus_pivot.geometry import grasp_placement
from hydrus_pivot.task import prepare_task


@pytest.fixture(scope="module")
def paper_task() -> tuple[_core.RobotParams, _core.BoxParams, np.ndarray]:
    robot, box = _core.RobotParams.hydrus(), _core.BoxParams.paper()
    return robot, box, prepare_task(robot, box).q


def _plan(robot, box, q, start=(2.6, 0.3, 1.0), yaw=0.4, **kw):  # type: ignore[no-untyped-def]
    model = _core.RobotModel(robot)
    q0 = np.full(len(q), math.pi / 2)
    return _core.plan_approach(model, box, q, list(start), yaw, q0, **kw)


@pytest.mark.parametrize("width", [0.26, 0.2])
def test_planned_clearance_holds_the_margin_at_every_sample_in_numpy_geometry(
    paper_task: tuple[_core.RobotParams, _core.BoxParams, np.ndarray], width: float
) -> None:
    robot, paper, _ = paper_task
    box = paper.replace(width=width)
    q = prepare_task(robot, box).q
    plan = _plan(robot, box, q)
    margin = _core.ApproachParams().margin
    ours = ga.path_clearance(robot, box, plan, (box.length / 2, 0.0, 0.0))
    assert ours.min() >= margin
    # The planner's samples include every keyframe: the same clearance there (the numpy
    # segments are sampled every 0.5 mm).
    at_keys = np.interp(plan["time"], plan["clearance_time"], plan["clearance"])
    np.testing.assert_allclose(ours, at_keys, atol=6e-4)
    assert plan["min_clearance"] >= margin
    # The tilt bound holds and the shape changes only above the box (every joint moves only
    # while the clearance is the transit's).
    assert plan["peak_tilt"] <= _core.ApproachParams().tilt_limit + 1e-12
    moving = np.any(np.abs(np.diff(plan["joints"], axis=0)) > 1e-12, axis=1)
    assert (plan["position"][1:][moving][:, 2] >= plan["transit_z"] - 1e-9).all()


def test_the_landing_is_the_grasp_placement_and_the_open_shape_straddles(
    paper_task: tuple[_core.RobotParams, _core.BoxParams, np.ndarray],
) -> None:
    robot, box, q = paper_task
    plan = _plan(robot, box, q)
    np.testing.assert_allclose(
        plan["grasp_root"], grasp_placement(_core.RobotModel(robot), q, box), atol=1e-12
    )
    model = _core.RobotModel(robot)

    def sep(qq: np.ndarray) -> float:
        return float(np.linalg.norm(np.subtract(*model.at(qq).ee_positions)))

    r = robot.to_dict()["end_effector"]["sphere_radius"]
    assert sep(plan["q_open"]) == pytest.approx(box.width + 2 * r + 2 * 0.04, abs=1e-6)
    # The spheres sit on the faces at the grasp point, mid-height of the box.
    pts = plan["grasp_points"]
    np.testing.assert_allclose(np.abs(pts[:, 1]), box.width / 2 + r, atol=1e-9)
    np.testing.assert_allclose(pts[:, 2], box.height / 2, atol=1e-9)


def test_a_box_too_wide_is_refused_naming_the_width(
    paper_task: tuple[_core.RobotParams, _core.BoxParams, np.ndarray],
) -> None:
    robot, box, q = paper_task
    # The quad's spheres open to 2.6 m apart (links straight); the open shape needs
    # W + 2 r + 2 opening: 2.46 m is the widest box, refused before anything flies.
    widest = _core.max_separation(_core.RobotModel(robot))
    assert widest == pytest.approx(4 * 0.6 + 2 * 0.1, abs=1e-3)
    with pytest.raises(InfeasibleError, match=r"2\.500 m wide \(box\.width\)"):
        ga.run(robot, box.replace(width=2.5))
    with pytest.raises(InfeasibleError, match=r"box\.width"):
        _plan(robot, box.replace(width=2.5), q)


def test_a_start_inside_the_box_and_bad_inputs_are_refused(
    paper_task: tuple[_core.RobotParams, _core.BoxParams, np.ndarray],
) -> None:
    robot, box, q = paper_task
    with pytest.raises(InfeasibleError, match="inside the box"):
        _plan(robot, box, q, start=(0.5, 0.0, 0.2), yaw=0.0)
    with pytest.raises(hp.InvalidParamsError, match="end"):
        _plan(robot, box, q, end="middle")
    with pytest.raises(hp.InvalidParamsError, match="opening"):
        _plan(robot, box, q, params={"opening": -1.0})


@pytest.mark.parametrize("yaw", [0.0, 2.5])
def test_a_hovering_start_grasps_in_one_attempt_without_touching_the_box(yaw: float) -> None:
    box = _core.BoxParams.paper()
    r = ga.run(start=(box.length + 1.5, 0.0, 1.0, yaw), seed=1)
    m = r.metrics
    assert m["grasp_closed"] and m["grasp_attempts"] == 1, m["failures"]
    assert m["box_disturbance_m"] <= 0.005
    assert m["squeeze_error_fraction"] <= 0.10
    assert m["final_phase"] == "done"
    assert m["robot_box_contact_n"] == 0.0  # no part but the spheres touched the box
    # Measured from the world's poses (beams 2 cm thick, guards their radius): clear of the
    # box all the way (the plan keeps 3 cm).
    assert m["min_clearance_m"] > 0.0
    assert m["ee_position_error_m"] <= 0.01
    # The closing squares the grasp: the spheres 0.8-1.1 mm apart along the box from the
    # world's poses (2.1 and 7.5 mm from these two starts before the joints squared it).
    assert m["grasp_skew_m"] <= 1.5e-3


def test_a_landed_start_then_pivot_turns_the_box_upright() -> None:
    r = ga.run(start="landed", then_pivot=True, seed=2)
    m = r.metrics
    assert m["grasp_closed"], m["failures"]
    pm = m["pivot"]
    assert pm["abort_reason"] is None and pm["final_phase"] == "done", pm
    assert pm["final_box_angle_deg"] > 85.0
    assert not pm["grasp_lost"]
    assert pm["max_force_error_n"] <= 1.0  # from a grasped start: 0.52-0.65 N


def test_a_wrong_belief_of_where_the_box_is_still_closes_on_the_faces() -> None:
    r = ga.run(box_offset=(0.0, 0.01), seed=3)
    m = r.metrics
    assert m["grasp_closed"], m["failures"]
    assert m["box_disturbance_m"] <= 0.005


def test_a_missing_box_is_no_contact_not_a_grasp(
    paper_task: tuple[_core.RobotParams, _core.BoxParams, np.ndarray],
) -> None:
    # The robot believes the box 0.5 m to the side of where it lies: it lands around nothing.
    r = ga.run(box_offset=(0.0, 0.5), seed=4)
    m = r.metrics
    assert not m["grasp_closed"]
    assert m["abort_reason"] == "no contact"


def test_a_box_knocked_during_the_descent_is_detected_and_the_grasp_given_up() -> None:
    # 5 N across the box for 1 s as the robot descends: it slides 0.2 m under the robot, which
    # then touches down on it, above the standing height, at every attempt.
    push = {"body": "box", "force": [0.0, 5.0, 0.0], "start": 21.0, "end": 22.0}
    r = ga.run(seed=0, disturbances=[push])
    m = r.metrics
    assert m["box_disturbance_m"] > 0.05  # the push moved it
    assert not m["grasp_closed"]
    limit = _core.ApproachParams().max_attempts
    assert m["grasp_attempts"] == limit and len(m["failures"]) == limit
    assert m["abort_reason"] == "grasp not verified"


def test_the_near_end_is_approached_from_the_other_side(
    paper_task: tuple[_core.RobotParams, _core.BoxParams, np.ndarray],
) -> None:
    robot, box, q = paper_task
    far = _plan(robot, box, q)
    near = _plan(robot, box, q, start=(-1.5, 0.3, 1.0), end="near")
    # The near end's landing is the far end's mirrored through the box centre.
    centre = np.array([box.length / 2, 0.0])
    np.testing.assert_allclose(
        near["landed_cog"][:2] - centre, -(far["landed_cog"][:2] - centre), atol=1e-9
    )
    assert near["min_clearance"] >= _core.ApproachParams().margin
    r = ga.run(start=(-1.5, 0.0, 1.0, math.pi), end="near", seed=5)
    assert r.metrics["grasp_closed"] and r.metrics["robot_box_contact_n"] == 0.0


def test_the_grasp_command_writes_its_run_folder_and_recording(
    run_cli: Any, tmp_path: Path
) -> None:
    from rerun.chunk import RrdReader

    out = tmp_path / "grasp"
    r = run_cli("grasp", "--landed", "--then-pivot", "--out", str(out), "--seed", "1")
    assert r.code == 0, r.err
    assert "Grasp from flight" in r.out and "pivot" in r.out
    names = sorted(p.name for p in out.iterdir())
    expected = ["frames.png", "grasp_approach.png", "metrics.json", "run.rrd", "trajectory.npz"]
    assert names == expected
    meta = json.loads((out / "metrics.json").read_text())
    for key in (
        "grasp_closed",
        "grasp_attempts",
        "approach_time_s",
        "min_clearance_m",
        "box_disturbance_m",
        "ee_position_error_m",
        "squeeze_error_fraction",
    ):
        assert key in meta, key
    assert meta["grasp_closed"] is True and meta["pivot"]["success"] is True
    store = RrdReader(str(out / "run.rrd")).store()
    paths = {c.entity_path for c in store.stream().to_chunks()}
    assert {"/world/plan/approach_path", "/world/box", "/world/contacts/ee_head"} <= paths


def test_pivot_release_and_grasp_the_upright_box_again_in_one_recording() -> None:
    r = ga.run(start="landed", then_pivot=True, then_regrasp=True, seed=0)
    m = r.metrics
    assert m["grasp_closed"] and m["pivot"]["success"]
    again = m["regrasp"]
    assert again["grasp_closed"] and again["grasp_attempts"] == 1, again
    assert again["squeeze_error_fraction"] <= 0.10
    assert m["robot_box_contact_n"] == 0.0 and m["final_phase"] == "done"
    traj = r.trajectories["mission"]
    phase = traj["ctrl_phase"].astype(int)
    names = [hp._core.PHASES[k] for k in phase[np.r_[0, np.flatnonzero(np.diff(phase)) + 1]]]
    # One recording: the grasp, the pivot, the release, and the grasp again.
    first = ["approach", "descend", "close", "verify", "ground", "takeoff", "hover", "pivot"]
    assert names[: len(first)] == first
    assert names[len(first) :] == [
        "release",
        "retreat",
        "approach",
        "descend",
        "close",
        "verify",
        "done",
    ]
    # The box still stands upright, on the edge it pivoted about.
    assert math.degrees(traj["box_angle"][-1]) > 85.0


def test_an_upright_box_is_straddled_across_its_footprint(
    paper_task: tuple[_core.RobotParams, _core.BoxParams, np.ndarray],
) -> None:
    robot, box, q = paper_task
    pose = (-box.height / 2, 0.0, 0.0)
    plan = _plan(robot, box, q, start=(1.5, 0.0, 1.6), box_pose=pose, upright=True)
    # The grasp point is grasp_from_end in from the footprint's +x face, at standing height.
    np.testing.assert_allclose(plan["grasp_points"][:, 0], -box.grasp_from_end, atol=1e-9)
    # The transit clears the upright box's top (its length).
    assert plan["transit_z"] > box.length
    with pytest.raises(hp.InvalidParamsError, match="then_regrasp"):
        ga.run(then_regrasp=True)
