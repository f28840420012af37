"""The capability envelope: lift statics, the lift and pivot limits, and their confirmation
in simulation (quad, the paper's box shape).

The statics are checked independently of the analysis: force and moment sums over the model's
rotor and sphere positions (numpy), the named constraint against the limits themselves.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import hydrus_pivot as hp
from conftest import CliRun, check_lift_acceptance, check_pivot_acceptance
from hydrus_pivot import _core, capability
from hydrus_pivot.cli import main
from hydrus_pivot.planning import plan_pivot

RunCli = Callable[..., CliRun]
ROBOT = hp.RobotParams.hydrus()
BOX = hp.BoxParams.paper()


@pytest.fixture(scope="module")
def quad_limits() -> capability.Limits:
    return capability.limits(ROBOT, BOX)


def _drag(robot: hp.RobotParams) -> np.ndarray:
    return (
        np.array([link["rotor_direction"] for link in robot.to_dict()["links"]])
        * (robot.to_dict()["m_f_rate"])
    )


def test_lift_statics_balance_at_the_limit(quad_limits: capability.Limits) -> None:
    lim = quad_limits
    assert lim.lift_q is not None and lim.lift_kg > 0.1
    box = BOX.replace(mass=lim.lift_kg)
    s = capability.lift_statics(ROBOT, box, lim.lift_q)
    assert s["violation"] is None
    c = hp.RobotModel(ROBOT).at(lim.lift_q)
    g = ROBOT.gravity
    f = np.asarray(s["hover_thrust"])
    ee_f, ee_p, cog = np.asarray(s["ee_force"]), np.asarray(s["ee_position"]), c.cog
    # The robot: thrusts (along +z in every level link) and the box's forces on the spheres
    # carry its weight, and their moments about its CoG (with the rotor drag moments) vanish.
    force = np.array([0.0, 0.0, f.sum()]) + ee_f.sum(axis=0) - [0.0, 0.0, c.total_mass * g]
    np.testing.assert_allclose(force, 0.0, atol=1e-9)
    rotors = np.asarray(c.rotor_positions_root)
    moment = sum(np.cross(rotors[i] - cog, [0.0, 0.0, f[i]]) for i in range(len(f)))
    moment = moment + sum(np.cross(ee_p[j] - cog, ee_f[j]) for j in range(2))
    moment = moment + np.array([0.0, 0.0, (_drag(ROBOT) * f).sum()])
    np.testing.assert_allclose(moment, 0.0, atol=1e-9)
    # The box: the spheres' reaction holds its weight, about its CoM (the sphere midpoint:
    # the lift grasps at the centre of mass) without a moment, the squeeze cancels.
    on_box = -ee_f
    np.testing.assert_allclose(on_box.sum(axis=0), [0.0, 0.0, box.mass * g], atol=1e-9)
    mid = ee_p.mean(axis=0)
    box_moment = sum(np.cross(ee_p[j] - mid, on_box[j]) for j in range(2))
    np.testing.assert_allclose(box_moment, 0.0, atol=1e-9)
    assert s["grasp_from_end"] == pytest.approx(BOX.length / 2)
    # The friction cones hold with the squeeze safety: tangential m g / 2 against μ_ee N.
    mu_ee = ROBOT.to_dict()["end_effector"]["friction"]
    assert s["squeeze"] == pytest.approx(3.0 * box.mass * g / (2 * mu_ee))
    assert s["friction_use"] == pytest.approx(1 / 3)
    # Every limit: thrust margin 1 N, joint effort.
    assert (f >= ROBOT.thrust_min + 1 - 1e-12).all() and (f <= ROBOT.thrust_max - 1 + 1e-12).all()
    assert np.abs(s["joint_torque"]).max() <= ROBOT.joint_effort


def _violated(binding: str, s: dict[str, object]) -> bool:
    f = np.asarray(s["hover_thrust"])
    if binding == "rotor thrust":
        return bool((f < ROBOT.thrust_min + 1).any() or (f > ROBOT.thrust_max - 1).any())
    if binding == "joint torque":
        return bool(np.abs(np.asarray(s["joint_torque"])).max() > ROBOT.joint_effort)
    raise AssertionError(f"unexpected binding {binding}")


def test_lift_limit_is_tight(quad_limits: capability.Limits) -> None:
    lim = quad_limits
    assert lim.lift_binding in capability.BINDINGS
    heavy = BOX.replace(mass=1.01 * lim.lift_kg)
    s = capability.lift_statics(ROBOT, heavy, lim.lift_q or [])
    assert s["violation"] == lim.lift_binding
    assert _violated(lim.lift_binding, s)
    # Not only this configuration: no configuration lifts it.
    with pytest.raises(hp.InfeasibleError, match=lim.lift_binding):
        capability.lift_grasp(ROBOT, heavy)
    assert capability.lift_grasp(ROBOT, BOX.replace(mass=lim.lift_kg)) == pytest.approx(lim.lift_q)


def test_pivot_limit_is_tight(quad_limits: capability.Limits) -> None:
    lim = quad_limits
    assert lim.pivot_kg > lim.lift_kg
    reasons = {"rotor thrust": "thrust out of limits", "joint torque": "torque limit"}
    at = BOX.replace(mass=lim.pivot_kg)
    r = hp.optimize_grasp(ROBOT, at, plan_pivot(at, squeeze_safety=3.0), load_case="all")
    np.testing.assert_allclose(r.q_best, lim.pivot_q or [], atol=1e-12)
    heavy = BOX.replace(mass=1.01 * lim.pivot_kg)
    plan = plan_pivot(heavy, squeeze_safety=3.0)  # the plan exists: the grasp binds
    with pytest.raises(hp.InfeasibleError, match=reasons[lim.pivot_binding]):
        hp.optimize_grasp(ROBOT, heavy, plan, load_case="all")


def test_ground_friction_binds_a_box_the_plan_cannot_turn() -> None:
    slippery = BOX.replace(mu=0.05)
    lim = capability.limits(ROBOT, slippery)
    assert lim.pivot_kg == 0.0 and lim.pivot_binding == "ground friction"


def test_bad_input_names_the_field() -> None:
    with pytest.raises(hp.InvalidParamsError, match="squeeze_safety"):
        capability.limits(ROBOT, BOX, squeeze_safety=0.5)
    with pytest.raises(hp.InvalidParamsError, match="mass_tolerance"):
        capability.limits(ROBOT, BOX, mass_tolerance=float("nan"))
    with pytest.raises(hp.InvalidParamsError, match=r"robot\.end_effector"):
        capability.limits(hp.RobotParams.hydrus(4, end_effectors=False), BOX)


@pytest.mark.slow
def test_confirmation_in_simulation(quad_limits: capability.Limits) -> None:
    from hydrus_pivot.experiments import lift, pivot

    check_pivot_acceptance(pivot.run(box=BOX.replace(mass=0.95 * quad_limits.pivot_kg)).metrics)
    with pytest.raises(hp.InfeasibleError, match=r"torque limit|thrust out of limits"):
        pivot.run(box=BOX.replace(mass=1.10 * quad_limits.pivot_kg))
    check_lift_acceptance(lift.run(box=BOX.replace(mass=0.95 * quad_limits.lift_kg)).metrics)
    with pytest.raises(hp.InfeasibleError, match=quad_limits.lift_binding):
        lift.run(box=BOX.replace(mass=1.10 * quad_limits.lift_kg))


@pytest.mark.slow
def test_cli_capability_and_lift(tmp_path: Path) -> None:
    out = tmp_path / "cap"
    assert main(["capability", "--quick", "--out", str(out)]) == 0
    data = json.loads((out / "capability.json").read_text())
    assert len(data["shapes"]) == len(capability.DEFAULT_GRID["length"])
    assert all(r["lift_binding"] in capability.BINDINGS for r in data["shapes"])
    import pyarrow.parquet as pq

    table = pq.read_table(out / "capability.parquet")
    assert table.num_rows == len(data["shapes"])
    assert (out / "capability.png").stat().st_size > 0


@pytest.mark.slow
def test_lift_runs_on_its_defaults_and_writes_its_recording(tmp_path: Path) -> None:
    from hydrus_pivot.experiments import lift

    out = tmp_path / "lift"
    assert main(["lift", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    check_lift_acceptance(m)
    assert m["inputs"]["box"]["mass"] == lift.LIFT_BOX_MASS_KG
    assert {"lift.png", "run.rrd", "trajectory.npz"} <= {p.name for p in out.iterdir()}
    assert (out / "lift.png").stat().st_size > 10_000 and (out / "run.rrd").stat().st_size > 0


def test_a_box_too_heavy_to_lift_names_the_limit_and_the_flag(
    run_cli: RunCli, quad_limits: capability.Limits, tmp_path: Path
) -> None:
    r = run_cli("lift", "--box-mass", "1.06", "--out", str(tmp_path / "heavy"))
    assert r.code == 1, r.err
    line = r.err.strip()
    assert "\n" not in line
    assert "lift limit of this robot" in line and f"{quad_limits.lift_kg:.2f} kg" in line
    assert "--box-mass" in line
    assert not (tmp_path / "heavy").exists()


@pytest.mark.slow
def test_hexa_pivot_runs_end_to_end(tmp_path: Path) -> None:
    assert main(["pivot", "--n-links", "6", "--out", str(tmp_path / "hexa")]) == 0
    check_pivot_acceptance(json.loads((tmp_path / "hexa" / "metrics.json").read_text()))


def test_core_refuses_a_bad_box() -> None:
    with pytest.raises(hp.InvalidParamsError, match="box"):
        _core.capability(hp.RobotModel(ROBOT), "box")  # type: ignore[arg-type]
