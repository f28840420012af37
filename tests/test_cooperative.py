"""Cooperative pivoting (physics.md §13): two quads pivot a box too heavy for one on the
ground, and pivot the paper's box in the air; the run folder and the command; the contrast
case, one quad refusing the heavy box before take-off; inputs that are refused. The two-robot
world, the statics, the k = 1 equivalence and the grasp-loss abort are tested in Rust
(``crates/hydrus_sim/tests/multi_world.rs``, ``coop_mission.rs``)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import hydrus_pivot as hp
from conftest import CliRun, assert_run_folder
from hydrus_pivot.cli import main
from hydrus_pivot.experiments import cooperative, pivot
from hydrus_pivot.experiments.common import RunResult, phase_index

#: The box of the cooperative ground case: the paper's shape at 2.0 kg, 1.35x the quad's
#: single-robot pivot limit of 1.48 kg (physics.md §12).
COOP_BOX = hp.BoxParams.paper().replace(mass=cooperative.DEFAULT_BOX_MASS_KG)


def test_one_quad_refuses_the_cooperative_box_before_take_off() -> None:
    assert COOP_BOX.mass >= 1.3 * 1.48
    with pytest.raises(hp.InfeasibleError, match=r"torque limit|thrust out of limits"):
        pivot.run(box=COOP_BOX)


def test_a_box_too_heavy_for_two_robots_is_named_with_its_own_mass(
    run_cli: Callable[..., CliRun], tmp_path: Path
) -> None:
    # The grasp search sees one robot's half (25 kg); the message names the box the user gave.
    r = run_cli("cooperative", "--box-mass", "50", "--out", str(tmp_path / "run"))
    assert r.code == 1, r.err
    lines = r.err.strip().splitlines()
    assert len(lines) == 1, r.err
    assert "the 50 kg box" in lines[0] and "its half, 25 kg" in lines[0], lines[0]
    assert not (tmp_path / "run").exists()


def test_the_held_edge_bound_is_part_of_success(
    run_cli: Callable[..., CliRun], tmp_path: Path
) -> None:
    # In the air 1 cm above the floor the held edge travels about 7 cm: the documented 3 cm
    # bound fails the run (exit 3) and the report says why, though every mission finished.
    r = run_cli("cooperative", "--mode", "air", "--height", "0.01", "--out", str(tmp_path / "a"))
    m = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert m["pivot_slip_limit_m"] == cooperative.AIR_EDGE_TRAVEL_LIMIT_M == 0.03
    assert all(rm["final_phase"] == "done" for rm in m["robots"])
    assert m["pivot_slip_m"] > 0.03 and not m["success"], m["pivot_slip_m"]
    assert r.code == 3 and "FAILED" in r.out
    assert "failed: the held pivot edge moved" in r.out and m["failures"] == [
        f"the held pivot edge moved {m['pivot_slip_m'] * 1000:.1f} mm > 30 mm"
    ]


def _box_balances(result: RunResult) -> None:
    """Equilibrium of the box while it turns slowly (5 deg/s): the two robots' contact forces,
    the ground's, the downwash and the weight balance on average over the pivot, to 1 % of m g
    (the contact readout must miss nothing)."""
    a, b = result.trajectories["robot_0"], result.trajectories["robot_1"]
    pivot = phase_index("pivot")
    pivoting = (a["ctrl_phase"] == pivot) & (b["ctrl_phase"] == pivot)
    mg = result.metrics["box_mass_kg"] * hp.RobotParams.hydrus().gravity
    on_box = -(a["ee_force"].sum(axis=1) + b["ee_force"].sum(axis=1))
    residual = on_box + a["ground_force"] + a["downwash_force"] + np.array([0.0, 0.0, -mg])
    mean = residual[pivoting].mean(axis=0)
    assert pivoting.sum() > 1000 and np.abs(mean).max() < 0.01 * mg, mean


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_two_quads_pivot_the_box_on_the_ground(seed: int) -> None:
    # The acceptance row (downwash and noise on).
    result = cooperative.run(seed=seed)
    m = result.metrics
    _box_balances(result)
    assert m["success"], m
    assert m["final_box_angle_deg"] >= 88.0
    assert m["pivot_slip_m"] <= 0.01
    assert not m["saturated"]
    for r, rm in enumerate(m["robots"]):
        assert rm["final_phase"] == "done", (r, rm)
        assert 0.0 < rm["max_force_error_n"] <= 1.5, (r, rm)
        assert not rm["saturated"] and not rm["grasp_lost"], (r, rm)
    # The layout is physical: the robots never touch each other, nothing but the spheres
    # touches the box, and robot 1 (over the box) flies from the start.
    assert m["robot_contact_steps"] == 0 and m["box_part_contact_n"] == 0.0
    assert m["airborne"] == [False, True]
    # Each robot's own pivot estimator (on its own sensors) finds the edge: within 3 mm, as the
    # single robot's does (physics.md §8.7), and the grasp radius |(a, b)| of its grasp point.
    for rm, (a, b) in zip(m["robots"], m["grasp_points_m"], strict=True):
        assert rm["pivot_estimate_error_m"] <= 0.003, rm
        assert abs(rm["estimated_radius_m"] - np.hypot(a, b)) <= 0.003, rm
    # Each robot works within its thrust envelope, the two at about the same share.
    u = m["max_utilisation"]
    assert max(u) < 1.0 and abs(u[0] - u[1]) < 0.05, u


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_two_quads_pivot_the_paper_box_in_the_air(seed: int) -> None:
    # The acceptance row (downwash and noise on): the paper's box at 0.8 kg, 0.5 m up.
    result = cooperative.run(mode="air", seed=seed)
    m = result.metrics
    assert m["success"], m
    assert m["box_mass_kg"] == 0.8 and m["roles"] == ["pivot", "grasp 0"]
    assert m["final_box_angle_deg"] >= 88.0
    assert not m["box_ground_contact"] and m["box_lowest_m"] > 0.4
    assert m["pivot_slip_m"] <= 0.03
    assert not m["saturated"] and m["robot_contact_steps"] == 0
    for r, rm in enumerate(m["robots"]):
        assert rm["final_phase"] == "done", (r, rm)
        assert 0.0 < rm["max_force_error_n"] <= 1.5, (r, rm)
    assert not m["box_ground_contact"]
    _box_balances(result)
    # B's own estimator finds the pivot A holds: within A's edge travel (the fit assumes a
    # fixed centre) and 3 mm; A, at the pivot, estimates nothing.
    a_rm, b_rm = m["robots"]
    assert np.isnan(a_rm["pivot_estimate_error_m"])
    assert b_rm["pivot_estimate_error_m"] <= m["pivot_slip_m"] + 0.003, b_rm
    assert abs(b_rm["estimated_radius_m"] - 0.98) <= 0.003, b_rm


def test_the_command_writes_the_run_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from rerun.chunk import RrdReader

    out = tmp_path / "run"
    assert main(["cooperative", "--out", str(out), "--seed", "1"]) == 0
    files = "cooperative.png frames.png metrics.json plan.npz run.rrd trajectory.npz"
    names = assert_run_folder(out, files)
    # The report names what the folder holds and how to open the recording.
    printed = capsys.readouterr().out
    assert f"wrote {out}/ {', '.join(names)}" in printed, printed
    assert f"open the recording with: rerun {out}/run.rrd" in printed
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success"] and len(metrics["robots"]) == 2
    assert metrics["inputs"]["box"]["mass"] == cooperative.DEFAULT_BOX_MASS_KG
    with np.load(out / "trajectory.npz") as z:
        for r in (0, 1):
            assert z[f"robot_{r}/ee_force"].shape[1:] == (2, 3)
        # The box is the same body in both recordings; each robot has its own sensors.
        np.testing.assert_array_equal(z["robot_0/box_position"], z["robot_1/box_position"])
        assert not np.array_equal(z["robot_0/mocap_position"], z["robot_1/mocap_position"])
    with np.load(out / "plan.npz") as plan:
        assert plan["grasp_force"].shape[1:] == (2, 2)
    entities = set()
    for chunk in RrdReader(str(out / "run.rrd")).store().stream().to_chunks():
        entities.add(chunk.entity_path)
    for r in (0, 1):
        assert f"/world/robot_{r}/link_1" in entities, sorted(entities)
        assert f"/plots/robot_{r}/force/z/measured" in entities


def test_the_air_command_writes_its_run_folder(tmp_path: Path) -> None:
    out = tmp_path / "air"
    assert main(["cooperative", "--mode", "air", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success"] and metrics["mode"] == "air"
    assert metrics["inputs"]["box"]["mass"] == cooperative.AIR_BOX_MASS_KG
    assert metrics["inputs"]["height"] == cooperative.DEFAULT_HEIGHT_M
    with np.load(out / "plan.npz") as plan:
        # One turning grasp; the pivot is A's grasp, 0.05 m from the pivot end.
        assert plan["grasp_force"].shape[1:] == (1, 2)
        np.testing.assert_allclose(plan["pivot_box"], [0.05, 0.13])


def test_bad_modes_and_layouts_are_refused() -> None:
    with pytest.raises(hp.InvalidParamsError, match="mode"):
        cooperative.run(mode="sideways")
    q = [-1.47, -1.19, -1.47]
    box = COOP_BOX
    layout = cooperative.ground_layout(box, q)
    with pytest.raises(hp.InvalidParamsError, match="grasps"):
        cooperative.run(mode="air", grasps=layout)
    off = [layout[0], {**layout[1], "point": [2.0, 0.2]}]
    with pytest.raises(hp.InvalidParamsError, match=r"grasps\[1\]\.point\[0\]"):
        cooperative.run(grasps=off)
    with pytest.raises(hp.InvalidParamsError, match="side"):
        cooperative.run(grasps=[layout[0], {**layout[1], "side": "up"}])
    # Both robots at the same grasp: their bodies overlap and the world says which.
    with pytest.raises(hp.InvalidParamsError, match=r"robot 0.*inside robot 1"):
        cooperative.run(grasps=[layout[0], layout[0]])
    with pytest.raises(hp.InvalidParamsError, match="height"):
        cooperative.run(mode="air", height=-1.0)
    with pytest.raises(hp.InvalidParamsError, match="grasps"):
        hp._core.fly_cooperative(
            hp.RobotParams.hydrus(), box, [{"q": q, "point": [0.05, 0.13]}, {"q": q}], mode="air"
        )
