"""The validation report: ``validate --quick`` passes, a broken world fails it, and the MuJoCo
model reads its masses, inertias and contact geometry from the rapier world."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from pathlib import Path

# MuJoCo is in the [test] extras: without it this file fails (it does not skip its checks).
import mujoco
import numpy as np
import pytest

import hydrus_pivot as hp
from conftest import CliRun
from hydrus_pivot import validate
from hydrus_pivot.commands import Context
from hydrus_pivot.errors import InvalidParamsError
from hydrus_pivot.experiments.validate import COMMAND as validate_command
from hydrus_pivot.geometry import box_pose_on_edge
from hydrus_pivot.validate import checks


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path]:
    """``hydrus-pivot validate --quick`` once, in-process: (exit code, run folder)."""
    from hydrus_pivot.cli import main

    out = tmp_path_factory.mktemp("validate") / "report"
    return main(["validate", "--quick", "--out", str(out)]), out


def test_quick_validation_passes_and_writes_the_report(quick_report: tuple[int, Path]) -> None:
    code, out = quick_report
    data = json.loads((out / "validation.json").read_text())
    failed = [
        (k, r["quantity"]) for k, c in data["checks"].items() for r in c["rows"] if not r["passed"]
    ]
    assert code == 0 and data["passed"] and not failed, failed
    assert data["quick"] and data["mujoco_version"] == mujoco.__version__
    assert set(data["checks"]) == {
        "pivot_statics",
        "sliding_onset",
        "tipping",
        "free_flight",
        "hover_statics",
        "grasp_friction",
        "aero",
    }
    engines = ("pivot_statics", "sliding_onset", "tipping", "free_flight", "hover_statics")
    for key in (*engines, "grasp_friction"):
        rows = data["checks"][key]["rows"]
        assert rows and data["checks"][key]["mujoco"] == "ran"
        # MuJoCo took part in every row that has no closed form of hydrus_pivot only.
        assert any(r["mujoco"] is not None for r in rows), key
    text = (out / "validation.md").read_text()
    assert "| quantity | unit | closed form | MuJoCo | hydrus_pivot |" in text
    for png in ("pivot_statics", "sliding_onset", "tipping", "free_flight", "grasp_friction"):
        assert (out / f"{png}.png").stat().st_size > 10_000
        assert f"]({png}.png)" in text


def test_broken_physics_fails_the_checks() -> None:
    # Only our world's box changes: its mass (statics) and its ground friction (sliding).
    box = hp.BoxParams.paper()
    heavy = checks.check_pivot_statics(checks.Setup(ours_box=box.replace(mass=1.1)), True)
    assert not heavy.passed
    bad = [r for r in heavy.rows if not r.passed]
    # Every failure is ours: MuJoCo, built from the unbroken box, stays within tolerance.
    assert all(r.mujoco_error is None or abs(r.mujoco_error) <= r.tolerance for r in bad)
    assert any("holding force f_R,z" in r.quantity for r in bad)
    slippery = checks.check_sliding_onset(checks.Setup(ours_box=box.replace(mu=0.45)), True)
    assert not slippery.passed and math.isnan(slippery.rows[0].ours)


def test_without_mujoco_the_closed_form_checks_still_run() -> None:
    c = checks.check_tipping(checks.Setup(use_mujoco=False), True)
    assert c.passed and c.mujoco.startswith("not installed")
    assert all(r.mujoco is None and r.closed is not None for r in c.rows)
    flight = checks.check_free_flight(checks.Setup(use_mujoco=False), True)
    assert flight.rows == [] and flight.mujoco == checks.NO_REFERENCE
    v = validate.Validation([c, flight], True, None, 0.0)
    md = validate.markdown(v)
    assert "MuJoCo not installed" in md and "| n/a |" in md and "| 0/0 | not run" in md
    # What ran passed, but the suite is incomplete: the report and the exit code say so.
    assert v.passed and not v.complete and v.not_run() == [flight.title]
    assert "INCOMPLETE (1 check not run, MuJoCo not installed)" in md
    assert "every check passed" not in md
    report = validate_command.summary((v, ["validation.md"]), argparse.Namespace(), _ctx())
    assert report.exit_code == 3 and "INCOMPLETE" in report.title
    assert dict(report.rows)[flight.title].startswith("not run (MuJoCo ")
    assert f"not run: {flight.title}" in report.notes
    # With MuJoCo and every check run, the same passing checks are a complete suite: exit 0.
    full = validate.Validation([c], True, "3.3.0", 0.0)
    summary = validate_command.summary((full, []), argparse.Namespace(), _ctx())
    assert full.complete and summary.exit_code == 0 and "every check passed" in summary.title


def _ctx() -> Context:
    return Context(hp.RobotParams.hydrus(), hp.BoxParams.paper(), 0, Path("report"), False)


def _mj_model(robot: hp.RobotParams, box: hp.BoxParams | None, **kw: object) -> object:
    return mujoco.MjModel.from_xml_string(validate.world_mjcf(robot, box, **kw))


def test_mujoco_and_rapier_bodies_have_the_same_mass_properties() -> None:
    robot, box = hp.RobotParams.hydrus(), hp.BoxParams.paper()
    pose = [box.length + 5.0, 0.0, robot.leg_length]
    world = hp.Sim(robot, box, robot_pose=pose)
    m = _mj_model(robot, box, robot_pose=pose)
    model_bodies = hp.RobotModel(robot).link_bodies()
    names = ["box"] + [f"link{i}" for i in range(robot.n_links)]
    for name in names:
        k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        ours = world.mass_properties("box" if name == "box" else int(name[4:]))
        # MuJoCo stores the principal inertia and its frame; rebuild the tensor.
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, m.body_iquat[k])
        r = rot.reshape(3, 3)
        inertia = r @ np.diag(m.body_inertia[k]) @ r.T
        assert m.body_mass[k] == pytest.approx(ours["mass"], rel=1e-12), name
        assert m.body_ipos[k] == pytest.approx(ours["com"], abs=1e-12), name
        np.testing.assert_allclose(inertia, ours["inertia"], atol=1e-10, err_msg=name)
        if name != "box":
            # Both read the robot model's lumped bodies (end effectors merged in).
            ref = model_bodies[int(name[4:])]
            assert ours["mass"] == pytest.approx(ref["mass"], rel=1e-12)
            np.testing.assert_allclose(ours["inertia"], ref["inertia"], atol=1e-12)
    # The box: a uniform cuboid, I_xx = m (w² + h²) / 12.
    b = world.mass_properties("box")
    assert b["inertia"][0, 0] == pytest.approx(box.mass * (box.width**2 + box.height**2) / 12)


def test_mujoco_geoms_are_the_world_colliders() -> None:
    robot, box = hp.RobotParams.hydrus(), hp.BoxParams.paper()
    world = hp.Sim(robot, box, robot_pose=[box.length + 5.0, 0.0, robot.leg_length])
    colliders = world.colliders()
    m = _mj_model(robot, box, robot_pose=[box.length + 5.0, 0.0, robot.leg_length])
    # Every collider is a geom (the ground slab as the plane at its top face).
    assert m.ngeom == len(colliders)
    radii = sorted(c["radius"] for c in colliders if c["shape"] == "ball")
    mj_radii = sorted(m.geom_size[m.geom_type == mujoco.mjtGeom.mjGEOM_SPHERE][:, 0])
    assert mj_radii == pytest.approx(radii)
    ee = robot.to_dict()["end_effector"]
    assert radii.count(ee["sphere_radius"]) == 2
    guards = m.geom_size[m.geom_type == mujoco.mjtGeom.mjGEOM_CYLINDER]
    assert guards[:, 0] == pytest.approx([robot.rotor_guard_radius] * robot.n_links)
    # Friction pairs are rapier's products: box–ground μ, sphere–box μ_ee.
    k_box = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "box")
    k_ee = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "l0_ee")
    pairs = {
        (int(a), int(b)): f[0]
        for a, b, f in zip(m.pair_geom1, m.pair_geom2, m.pair_friction, strict=True)
    }
    assert pairs[(0, k_box)] == pytest.approx(box.mu)
    assert pairs[(k_box, k_ee)] == pytest.approx(ee["friction"])


def test_hold_box_holds_the_closed_form_and_refuses_bad_input() -> None:
    box = hp.BoxParams.paper()
    theta = math.radians(40)
    world = hp.Sim(
        hp.RobotParams.hydrus(),
        box,
        robot_pose=[6.0, 0.0, 0.19],
        box_pose=box_pose_on_edge(box, theta),
    )
    gains, lever = checks._hold_gains(box)
    tr = world.hold_box(theta, 0.0, gains, 1500)
    x_g = box.length / 2 * math.cos(theta) - box.height / 2 * math.sin(theta)
    expected = box.mass * hp._core.GRAVITY * x_g / lever
    assert tr["ctrl_hold_tangential"][-300:].mean() == pytest.approx(expected, abs=1e-3)
    assert tr["ctrl_hold_radial"][-1] == 0.0
    with pytest.raises(InvalidParamsError, match="angle"):
        world.hold_box(math.nan, 0.0, gains, 10)
    with pytest.raises(InvalidParamsError, match="gains"):
        world.hold_box(theta, 0.0, [1.0, -1.0, 0.0], 10)
    with pytest.raises(InvalidParamsError, match="steps"):
        world.hold_box(theta, 0.0, gains, 0)
    with pytest.raises(InvalidParamsError, match="box"):
        hp.Sim(hp.RobotParams.hydrus(), None).hold_box(theta, 0.0, gains, 10)
    with pytest.raises(InvalidParamsError, match="body"):
        world.mass_properties(9)


def test_validate_cli_refuses_a_nonempty_out_dir(
    run_cli: Callable[..., CliRun], tmp_path: Path
) -> None:
    (tmp_path / "x").write_text("keep")
    r = run_cli("validate", "--quick", "--out", str(tmp_path))
    assert r.code == 2 and "x" in {p.name for p in tmp_path.iterdir()}
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hydrus-pivot: error:"), r.err
    assert "--overwrite" in lines[0], lines[0]
    assert not (tmp_path / "validation.md").exists()
