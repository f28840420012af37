"""The pivoting mission end to end (Sec. VII-C): success, recording, estimation, failure paths."""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import hydrus_pivot as hp
from conftest import CliRun, assert_run_folder, check_pivot_acceptance
from hydrus_pivot import _core
from hydrus_pivot.commands import Context, fmt_array
from hydrus_pivot.experiments import RunResult, pivot
from hydrus_pivot.experiments.common import in_phases, phase_index
from hydrus_pivot.metrics import pivot_metrics


@pytest.fixture(scope="module")
def default_run() -> RunResult:
    return pivot.run(seed=0)


def test_default_mission_succeeds(default_run: RunResult) -> None:
    check_pivot_acceptance(default_run.metrics)
    phases = default_run.metrics["phase_times_s"]
    assert list(phases) == ["ground", "takeoff", "hover", "pivot", "release", "retreat", "done"]


@pytest.mark.parametrize("seed", [1, 2])
def test_mission_succeeds_for_other_seeds(seed: int) -> None:
    check_pivot_acceptance(pivot.run(seed=seed).metrics)


def test_box_angle_estimate_tracks_the_truth(default_run: RunResult) -> None:
    traj = default_run.trajectories["mission"]
    pivoting = in_phases(traj["ctrl_phase"], "pivot")
    err = np.degrees(np.abs(traj["ctrl_theta_est"] - traj["box_angle"]))[pivoting]
    assert pivoting.sum() > 500 and err.max() <= 2.0


def test_run_folder_and_recording(default_run: RunResult, tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    out = default_run.save(tmp_path / "run")
    assert_run_folder(
        out, "grasp.json grasp.png metrics.json pivot.png plan.npz run.rrd trajectory.npz"
    )
    meta = json.loads((out / "metrics.json").read_text())
    assert meta["success"] is True and "inputs" in meta
    traj = default_run.trajectories["mission"]
    store = RrdReader(str(out / "run.rrd")).store()
    chunks = list(store.stream().to_chunks())
    paths = {c.entity_path for c in chunks}
    for expected in [
        "/world/box",
        "/world/ground",
        "/world/robot/link_1",
        "/world/robot/thrust_1",
        "/world/contacts/ee_head",
        "/world/contacts/ground",
        "/world/plan/grasp_path",
        "/plots/thrust/rotor_1",
        "/plots/pwm/rotor_1",
        "/plots/force/x/measured",
        "/plots/force/z/target",
        "/plots/box_angle/true",
        "/plots/box_angle/estimated",
        "/plots/cone_margin",
        "/plots/phase",
    ]:
        assert expected in paths, expected
    batch = next(c for c in chunks if c.entity_path == "/plots/force/z/measured").to_record_batch()
    values = np.array([v[0] for v in batch.column("Scalars:scalars").to_pylist()])
    times = np.asarray(batch.column("sim_time").cast("int64")) / 1e9  # duration[ns]
    np.testing.assert_allclose(values, traj["ctrl_f_hat_z"])
    assert times[0] == pytest.approx(traj["time"][0]) and times[-1] == pytest.approx(
        traj["time"][-1]
    )
    assert times[-1] == pytest.approx(default_run.metrics["sim_duration_s"], abs=1e-9)
    # The phase is logged by name at each change, in the order the mission went through them.
    logged = [
        v[0]
        for c in chunks
        if c.entity_path == "/plots/phase" and "TextLog:text" in c.to_record_batch().schema.names
        for v in c.to_record_batch().column("TextLog:text").to_pylist()
    ]
    assert logged == list(default_run.metrics["phase_times_s"])


def test_phases_by_name() -> None:
    assert [phase_index(name) for name in _core.PHASES] == list(range(len(_core.PHASES)))
    assert _core.PHASES[phase_index("pivot")] == "pivot"
    mask = in_phases(np.array([0.0, 1.0, 3.0, 4.0, 7.0]), "takeoff", "release")
    assert mask.tolist() == [False, True, False, True, False]
    with pytest.raises(hp.InvalidParamsError, match="invalid phase 'pivoting'"):
        phase_index("pivoting")


def test_too_heavy_box_fails_before_take_off(run_cli: Callable[..., CliRun], out_dir: Path) -> None:
    with pytest.raises(hp.InfeasibleError, match="no feasible grasp configuration"):
        pivot.run(box=hp.BoxParams(mass=8.0))
    r = run_cli("pivot", "--box-mass", "8", "--out", str(out_dir))
    assert r.code == 1 and r.out == ""
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hydrus-pivot: error:")
    assert not out_dir.exists()


def test_the_pivot_command_exits_three_when_the_mission_fails(default_run: RunResult) -> None:
    ctx = Context(hp.RobotParams.hydrus(), hp.BoxParams.paper(), 0, Path("runs/x"))
    args = argparse.Namespace()
    ok = pivot.COMMAND.summary(default_run, args, ctx)
    assert ok.exit_code == 0 and ok.title.endswith(": SUCCESS")
    assert default_run.grasp is not None and default_run.plan is not None
    q_deg = default_run.grasp["q_deg"]
    np.testing.assert_allclose(q_deg, np.degrees(default_run.grasp["q"]))
    assert ok.rows[0] == ("grasp (optimizer)", f"q = {fmt_array(q_deg, 2)} deg")
    lost = {**default_run.metrics, "success": False, "abort_reason": "grasp lost"}
    failed = pivot.COMMAND.summary(dataclasses.replace(default_run, metrics=lost), args, ctx)
    assert failed.exit_code == 3 and failed.title.endswith(": FAILED (grasp lost)")
    assert failed.rows == ok.rows


def test_an_interrupted_save_leaves_no_complete_looking_folder(
    default_run: RunResult, tmp_path: Path
) -> None:
    def boom(path: Path) -> None:
        raise RuntimeError("interrupted")

    broken = RunResult(
        default_run.name,
        default_run.metrics,
        default_run.trajectories,
        default_run.inputs,
        {**default_run.artifacts, "zzz.png": boom},
    )
    with pytest.raises(RuntimeError, match="interrupted"):
        broken.save(tmp_path / "run")
    assert list(tmp_path.iterdir()) == []


def test_without_compensation_take_off_and_release_drift_grow(default_run: RunResult) -> None:
    # Paper Sec. III-B / VII-A: the LQI integral alone lags the contact wrench when the grasp
    # state changes (take-off with the box, release).
    m = default_run.metrics
    ablated = pivot.run(seed=0, compensation=False).metrics
    assert ablated["takeoff_drift_m"] > 2.0 * m["takeoff_drift_m"], (ablated, m)
    assert ablated["release_drift_m"] > 2.0 * m["release_drift_m"], (ablated, m)


def test_admittance_lowers_the_force_error_under_an_unexpected_push() -> None:
    # Paper Sec. III-B / VI-B: the contact force varies in unexpected ways; the admittance
    # yields to it where position control holds on. A 2 N push along +x on the box for 3 s.
    push = [{"body": "box", "force": [2.0, 0.0, 0.0], "start": 10.0, "end": 13.0}]

    def window_error(admittance: bool) -> float:
        traj = pivot.run(seed=0, admittance=admittance, disturbances=push).trajectories
        t, err = traj["mission"]["time"], traj["mission"]["ctrl_force_error"]
        return float(np.nanmax(err[(t >= 10.0) & (t < 13.0)]))

    compliant, stiff = window_error(True), window_error(False)
    assert compliant < 0.9 * stiff, (compliant, stiff)


def test_a_wrong_box_model_shifts_the_estimate_but_the_box_still_ends_upright() -> None:
    # The controller believes the box 3 cm longer: its pivot edge is 3 cm off, so θ̂ is
    # biased (by about atan(3 cm / 1 m) ≈ 1.7°) and the force error grows, but the admittance
    # and joint impedance absorb the geometric conflict. (Without the online estimation, which
    # removes the bias: test_robust.py.)
    box = hp.BoxParams.paper()
    longer = box.replace(length=box.length + 0.03)
    m = pivot.run(seed=0, box_model=longer, mission={"estimation": False}).metrics
    assert m["success"] and m["pivot_slip_m"] <= 0.01, m
    assert 0.8 <= m["max_theta_error_deg"] <= 2.5, m


def test_saturation_is_judged_on_the_motor_thrust_not_the_ground_effect_gain(
    default_run: RunResult,
) -> None:
    """The applied thrust may exceed thrust_max through the ground-effect gain alone; only a
    motor at its limit is saturation."""
    m0 = default_run.metrics
    traj = {
        **default_run.trajectories["mission"],
        "phase_times": m0["phase_times_s"],
        "abort_reason": m0["abort_reason"],
        "final_phase": m0["final_phase"],
        "replans": m0["replans"],
    }
    robot = _core.RobotParams.hydrus()
    box = _core.BoxParams.paper()
    flying = ~in_phases(traj["ctrl_phase"], "ground")
    motor = traj["thrust"] / traj["ground_effect"]
    # Scale every rotor so the largest motor thrust in flight sits 1 % below the limit, and a
    # ground-effect gain of 1.05 lifts the applied thrust 4 % above it.
    gain = np.full_like(motor, 1.05)
    near = {
        **traj,
        "ground_effect": gain,
        "thrust": motor * (0.99 * robot.thrust_max / motor[flying].max()) * gain,
    }
    m = pivot_metrics(near, robot, box)
    assert m["max_thrust_n"] > robot.thrust_max
    assert not m["saturated"]
    at_limit = {**near, "thrust": motor * (robot.thrust_max / motor[flying].max()) * gain}
    assert pivot_metrics(at_limit, robot, box)["saturated"]
