"""Pivoting a box that is not what the robot believes: the online pivot estimator, the re-plan
on the estimate and the polar admittance (docs/physics.md §8.7).

The missions fly the paper box with downwash and noise on; the reference for "today" is the
paper's x/z admittance without estimation, flown here with the same seed.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import CliRun
from hydrus_pivot import _core
from hydrus_pivot.errors import InvalidParamsError
from hydrus_pivot.experiments import pivot
from hydrus_pivot.experiments.common import RunResult, in_phases

BOX = _core.BoxParams.paper()
#: The paper's x/z admittance without estimation (the mission before the estimator).
PAPER_XZ = {"admittance_frame": "world_xz", "estimation": False}


@pytest.fixture(scope="module")
def runs() -> dict[str, RunResult]:
    """The missions several tests read, flown once: believed 3 cm longer with the default
    (estimation, x/z) and with the paper's x/z admittance alone, believed 20 % heavier."""
    longer = BOX.replace(length=BOX.length + 0.03)
    return {
        "longer": pivot.run(seed=1, box_model=longer),
        "longer_paper": pivot.run(seed=1, box_model=longer, mission=PAPER_XZ),
        "heavier": pivot.run(seed=2, box_model=BOX.replace(mass=BOX.mass * 1.2)),
    }


@pytest.mark.slow
def test_estimation_keeps_the_force_error_within_1_n_where_the_paper_law_exceeds_1_5(
    runs: dict[str, RunResult],
) -> None:
    m, paper = runs["longer"].metrics, runs["longer_paper"].metrics
    assert m["success"] and paper["success"]
    assert m["max_force_error_n"] <= 1.0, m["max_force_error_n"]
    assert paper["max_force_error_n"] > 1.5, paper["max_force_error_n"]
    assert m["max_theta_error_deg"] <= 0.5 < paper["max_theta_error_deg"]
    assert m["pivot_slip_m"] <= 1e-3 and not m["saturated"]
    h = runs["heavier"].metrics
    assert h["success"] and h["max_force_error_n"] <= 1.0 and not h["saturated"]


@pytest.mark.slow
def test_the_estimate_finds_the_true_pivot_and_moment(runs: dict[str, RunResult]) -> None:
    m, paper = runs["longer"].metrics, runs["longer_paper"].metrics
    # Without estimation the controller keeps the believed edge: the length error away.
    assert paper["pivot_estimate_error_m"] == pytest.approx(0.03, abs=1e-3)
    assert paper["replans"] == 0 and np.isnan(paper["estimated_box_moment_nm"])
    assert m["pivot_estimate_error_m"] < 5e-3 and m["replans"] >= 1
    # The estimate the controller last used (its own signal, not the metric) against the true
    # box's gravity moment about its edge flat on the ground, m g L/2: the believed box's is
    # 3 % larger, the heavier belief's 20 %.
    true_moment = BOX.mass * _core.RobotParams.hydrus().gravity * BOX.length / 2
    for name, bound in (("longer", 0.02), ("heavier", 0.03)):
        traj = runs[name].trajectories["mission"]
        pivoting = np.flatnonzero(in_phases(traj["ctrl_phase"], "pivot"))
        estimate = float(traj["ctrl_est_moment"][pivoting[-1]])
        assert abs(estimate - true_moment) < bound * true_moment, (name, estimate, true_moment)


@pytest.mark.slow
def test_the_estimate_is_plotted(runs: dict[str, RunResult], tmp_path: Path) -> None:
    from hydrus_pivot.plots import pivot_figure

    traj = runs["longer"].trajectories["mission"]
    assert np.isfinite(traj["ctrl_est_pivot_x"]).any()
    fig = pivot_figure(traj)
    labels = [a.get_ylabel() for a in fig.axes]
    assert any(label.startswith("(d) pivot edge") for label in labels), labels
    paper = pivot_figure(runs["longer_paper"].trajectories["mission"])
    assert not any(a.get_ylabel().startswith("(d)") for a in paper.axes)


@pytest.mark.slow
def test_cli_believed_flags(run_cli: Any, out_dir: Path) -> None:
    r: CliRun = run_cli("pivot", "--believed-length-error", "0.03", "--out", str(out_dir))
    assert r.code == 0, r.err
    metrics = json.loads((out_dir / "metrics.json").read_text())
    assert metrics["success"] and metrics["max_force_error_n"] <= 1.0
    assert metrics["replans"] >= 1 and "re-plans" in r.out
    assert (out_dir / "pivot.png").exists() and (out_dir / "run.rrd").exists()


def test_new_mission_parameters_are_checked_naming_the_field() -> None:
    ranges = _core.MissionParams.ranges()
    for field in ("polar_stiffness[*]", "estimator.noise", "replan_distance"):
        assert field in ranges
    with pytest.raises(InvalidParamsError, match="admittance_frame"):
        _core.MissionParams.from_dict({"admittance_frame": "polar"})
    with pytest.raises(InvalidParamsError, match=r"estimator\.noise"):
        _core.MissionParams.from_dict({"estimator": {"noise": -1.0}})
    with pytest.raises(InvalidParamsError, match="believed_pivot_offset"):
        pivot.run(believed_pivot_offset=float("nan"), max_duration=1.0)
    # The default is the paper's x-z frame (docs/physics.md §8.7).
    assert _core.MissionParams().to_dict()["admittance_frame"] == "world_xz"


@pytest.mark.slow
def test_the_arc_fit_and_the_estimated_pivot_are_in_the_recording(
    runs: dict[str, RunResult], tmp_path: Path
) -> None:
    from rerun.chunk import RrdReader

    out = tmp_path / "run"
    runs["longer"].save(out)
    entities: dict[str, list[float]] = {}
    for chunk in RrdReader(str(out / "run.rrd")).store().stream().to_chunks():
        values = entities.setdefault(str(chunk.entity_path), [])
        if str(chunk.entity_path) == "/plots/pivot_estimate/x" and not chunk.is_static:
            batch = chunk.to_record_batch()
            values.extend(batch.column("Scalars:scalars").flatten().to_numpy().tolist())
    for entity in ("/world/estimate/arc_fit", "/world/estimate/pivot", "/plots/estimator/arc_deg"):
        assert entity in entities, sorted(entities)
    # The believed edge is 3 cm short of the true one along +x (the box is believed longer):
    # the estimate ends about +30 mm from it.
    assert entities["/plots/pivot_estimate/x"][-1] == pytest.approx(30.0, abs=5.0)


@pytest.mark.slow
def test_the_acceptance_table_holds_for_the_default_controller(tmp_path: Path) -> None:
    # The robust pivot's acceptance, flown as the ablation's campaign (default controller, noise
    # seeds 0-2): every case succeeds unsaturated within 1 N, 0.5 deg and 1 mm of pivot slip.
    import pyarrow.parquet as pq

    from hydrus_pivot.campaign import run_campaign
    from hydrus_pivot.experiments import robust

    spec = robust.ablation_spec(3, robust.ACCEPTANCE, ["default"])
    run_campaign(spec, tmp_path / "ablation", workers=2, keep_runs="none", report=False)
    rows = pq.read_table(tmp_path / "ablation" / "results.parquet").to_pylist()
    assert len(rows) == 3 * len(robust.ACCEPTANCE) == 27
    for r in rows:
        where = f"{r['case']} seed {r['noise_seed']}"
        assert r["status"] == "success" and r["success"] and not r["saturated"], where
        assert r["max_force_error_n"] <= 1.0, (where, r["max_force_error_n"])
        assert r["max_theta_error_deg"] <= 0.5, (where, r["max_theta_error_deg"])
        assert r["pivot_slip_m"] <= 1e-3, (where, r["pivot_slip_m"])
    assert robust.acceptance(rows)["met"]
    # The tables and the figure are drawn from the same rows.
    text = robust.ablation_table(rows)
    # Three metric tables and the success count, one row per case in each.
    assert text.count("| believed mass +20 % |") == 4
    assert "| believed mass +20 % | 3/3 |" in text
    png = robust.draw_ablation(rows, tmp_path / "ablation.png")
    assert png.stat().st_size > 10_000


def test_the_ablation_flies_the_same_noise_for_every_controller() -> None:
    # Rows differ in their campaign run seeds, but a noise seed flies the same noise whatever
    # the controller: the mission's seed is the noise seed.
    from hydrus_pivot.experiments import robust

    a = robust.run(case="exact", controller="default", noise_seed=1, seed=5, max_duration=4.0)
    b = robust.run(case="exact", controller="default", noise_seed=1, seed=9, max_duration=4.0)
    c = robust.run(case="exact", controller="default", noise_seed=2, seed=5, max_duration=4.0)
    ta, tb, tc = (r.trajectories["mission"]["mocap_position"] for r in (a, b, c))
    assert np.array_equal(ta, tb)
    assert not np.array_equal(ta, tc)
    with pytest.raises(InvalidParamsError, match="case"):
        robust.run(case="wobbly")
    with pytest.raises(InvalidParamsError, match="controller"):
        robust.run(controller="magic")


def test_the_preset_is_the_ablation_spec_and_the_command_checks_its_flags(
    run_cli: Any, out_dir: Path
) -> None:
    from hydrus_pivot.campaign import preset
    from hydrus_pivot.experiments import robust

    rows = preset("robust-ablation").rows()
    assert [r.factors for r in rows] == [r.factors for r in robust.ablation_spec().rows()]
    assert len(rows) == len(robust.CASES) * len(robust.CONTROLLERS) * 3
    r: CliRun = run_cli("robust", "--case", "sideways", "--out", str(out_dir))
    assert r.code == 2 and "--case" in r.err and not out_dir.exists()


def _light_threshold_kg() -> float:
    """The lightest paper-shaped box whose estimates the mission uses: m g L/2 at
    ``min_moment_snr`` × ``moment_noise`` (docs/physics.md §8.7)."""
    est = _core.MissionParams().to_dict()["estimator"]
    g = _core.RobotParams.hydrus().gravity
    return float(est["min_moment_snr"] * est["moment_noise"] / (g * BOX.length / 2))


@pytest.mark.slow
@pytest.mark.parametrize("mass", [0.011, 0.05, 0.1, 0.2, 0.5, "0.95 of the pivot limit"])
def test_estimation_is_never_worse_than_the_paper_law_over_the_mass_range(
    mass: float | str,
) -> None:
    """From the lightest box the robot accepts (0.01 kg) to its pivot limit: where the paper's
    law succeeds, so does the mission with estimation, with a box angle error at most 1 deg
    larger; a box below the threshold keeps the prior (no re-plan, no usable fit), a heavier
    one uses the estimate."""
    from hydrus_pivot import capability

    if isinstance(mass, str):
        mass = 0.95 * capability.limits(_core.RobotParams.hydrus(), BOX).pivot_kg
    box = BOX.replace(mass=mass)
    est = pivot.run(box=box)
    paper = pivot.run(box=box, mission={"estimation": False})
    m, p = est.metrics, paper.metrics
    assert p["success"], p
    assert m["success"], m
    assert m["max_theta_error_deg"] <= p["max_theta_error_deg"] + 1.0, (m, p)
    usable = est.trajectories["mission"]["ctrl_est_usable"]
    if mass < _light_threshold_kg():
        assert m["replans"] == 0 and not usable.any(), m
    else:
        assert m["replans"] >= 1 and usable.any(), m
        assert m["max_theta_error_deg"] <= 2.0 and m["max_force_error_n"] <= 2.0, m


def test_a_push_along_the_box_is_carried_not_learnt_as_weight() -> None:
    # The 2 N push along +x (3 s mid-pivot) changes the moment the grasp must hold by about
    # 0.8 N·m, four times the moment fit's innovation gate: the fit does not take it for the
    # box's weight (its m g a stays within 1 % through the push, where the ungated fit fell
    # by 6 %) and the pivot's force target carries it, so the force error stays within the
    # acceptance's 0.85 N (docs/physics.md §8.7).
    from hydrus_pivot.experiments import robust

    for seed in range(3):
        r = robust.run(case="push_x", noise_seed=seed)
        m, tr = r.metrics, r.trajectories["mission"]
        where = f"seed {seed}"
        assert m["success"] and not m["saturated"], where
        assert m["max_force_error_n"] <= 0.85, (where, m["max_force_error_n"])
        t, moment = tr["time"], tr["ctrl_est_moment"]
        push = (t >= robust.PUSH_START_S) & (t <= robust.PUSH_START_S + robust.PUSH_DURATION_S)
        before = moment[np.searchsorted(t, robust.PUSH_START_S) - 1]
        drift = float(np.max(np.abs(moment[push] - before)) / before)
        assert drift <= 0.01, (where, drift)
    # Without the gate (one beyond any innovation) the fit learns the push: m g a falls and
    # the re-plans on it raise the force error beyond the acceptance.
    ungated = robust.run(case="push_x", noise_seed=0, mission={"estimator": {"moment_gate": 1e3}})
    tr = ungated.trajectories["mission"]
    t, moment = tr["time"], tr["ctrl_est_moment"]
    before = moment[np.searchsorted(t, robust.PUSH_START_S) - 1]
    assert np.min(moment[t <= robust.PUSH_START_S + robust.PUSH_DURATION_S]) < 0.97 * before
    assert ungated.metrics["max_force_error_n"] > 0.85, ungated.metrics["max_force_error_n"]


def test_a_push_across_the_box_is_held_laterally() -> None:
    # The 2 N push across the pivot plane (3 s mid-pivot): the FT force across is found within
    # 0.1 s and the lateral hold keeps the pivot edge within 5 mm and theta-hat within 0.5 deg
    # (docs/physics.md §15); without it the box yaws about one corner of its edge and the
    # edge slides more than 10 mm.
    from hydrus_pivot.experiments import robust

    for seed in range(3):
        m = robust.run(case="push_y", noise_seed=seed).metrics
        where = f"seed {seed}"
        found = [d["time_s"] for d in m["detections"] if d["kind"] == "lateral_load"]
        assert found and 0.0 < found[0] - robust.PUSH_START_S <= 0.1, (where, found)
        assert m["success"], where
        assert m["pivot_slip_m"] <= 5e-3, (where, m["pivot_slip_m"])
        assert m["max_theta_error_deg"] <= 0.5, (where, m["max_theta_error_deg"])
    # Seed 6: the stiff lateral loop makes the force residual take the push for an FT bias; the
    # hold stays on (letting go slid the edge 8 mm).
    m = robust.run(case="push_y", noise_seed=6).metrics
    kinds = [d["kind"] for d in m["detections"]]
    assert kinds[:2] == ["lateral_load", "ft_bias"], kinds
    assert m["success"] and m["pivot_slip_m"] <= 5e-3, m["pivot_slip_m"]
    off = robust.run(case="push_y", noise_seed=0, mission={"lateral_hold": False}).metrics
    assert off["pivot_slip_m"] > 10e-3, off["pivot_slip_m"]
    # Still found (the hold is what is off, not the watch), the soft loop lets the robot
    # drift across the pivot plane with the push (the drift watch, beyond 1 cm), and the slide
    # it causes takes the fitted edge off the floor (edge_slide).
    kinds = {d["kind"] for d in off["detections"]}
    assert kinds == {"lateral_load", "lateral_drift", "edge_slide"}, kinds
    # A healthy pivot never finds a lateral load.
    assert robust.run(case="exact", noise_seed=0).metrics["detections"] == []
