"""Cooperative pivoting (physics.md §13): two quads pivot a box too heavy for one, on the
ground; the run folder and the command; the contrast case, one quad refusing the same box
before take-off; modes and inputs that are refused. The two-robot world, the statics, the
k = 1 equivalence and the grasp-loss abort are tested in Rust
(``crates/hydrus_sim/tests/multi_world.rs``, ``coop_mission.rs``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import hydrus_pivot as hp
from hydrus_pivot.cli import main
from hydrus_pivot.experiments import cooperative, pivot

#: The box of the cooperative ground case: the paper's shape at 2.0 kg, 1.35x the quad's
#: single-robot pivot limit of 1.48 kg (physics.md §12).
COOP_BOX = hp.BoxParams.paper().replace(mass=cooperative.DEFAULT_BOX_MASS_KG)


def test_one_quad_refuses_the_cooperative_box_before_take_off() -> None:
    assert COOP_BOX.mass >= 1.3 * 1.48
    with pytest.raises(hp.InfeasibleError, match=r"torque limit|thrust out of limits"):
        pivot.run(box=COOP_BOX)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_two_quads_pivot_the_box_on_the_ground(seed: int) -> None:
    # The acceptance row (downwash and noise on).
    m = cooperative.run(seed=seed).metrics
    assert m["success"], m
    assert m["final_box_angle_deg"] >= 88.0
    assert m["pivot_slip_m"] <= 0.01
    assert not m["saturated"]
    for r, rm in enumerate(m["robots"]):
        assert rm["final_phase"] == "done", (r, rm)
        assert 0.0 < rm["max_force_error_n"] <= 1.5, (r, rm)
        assert not rm["saturated"] and not rm["grasp_lost"], (r, rm)
    # Each robot works within its thrust envelope, the two at the same share.
    u = m["max_utilisation"]
    assert max(u) < 1.0 and abs(u[0] - u[1]) < 0.05, u


def test_the_command_writes_the_run_folder(tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    out = tmp_path / "run"
    assert main(["cooperative", "--out", str(out), "--seed", "1"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "cooperative.png",
        "frames.png",
        "metrics.json",
        "plan.npz",
        "run.rrd",
        "trajectory.npz",
    ]
    assert (out / "frames.png").stat().st_size > 0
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


def test_unavailable_modes_and_bad_inputs_are_refused() -> None:
    with pytest.raises(hp.InvalidParamsError, match="air"):
        cooperative.run(mode="air")
    with pytest.raises(hp.InvalidParamsError, match="mode"):
        cooperative.run(mode="sideways")
    with pytest.raises(hp.InvalidParamsError, match="robots"):
        cooperative.run(robots=1)
    with pytest.raises(hp.InvalidParamsError, match=r"grasp_from_end\[1\]"):
        cooperative.run(spacing=2.0)
