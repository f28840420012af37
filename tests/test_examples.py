"""Every script in examples/ runs and ends with one summary line within physical bounds.

Each example is run as a user would run it (a subprocess, ``MPLBACKEND=Agg``, a fresh output
folder). Its stdout must be exactly one line matching the example's pattern, and the numbers in it
must be physically sane. The bounds come from the physics (closed forms, limits, the acceptance
criteria of the experiments), not from a previous run's floats. A script in examples/ without an
entry in ``EXAMPLES`` fails ``test_every_example_has_an_entry``.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import hydrus_pivot as hp

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES_DIR = ROOT / "examples"
NUM = r"-?\d+\.\d+"
G = 9.80665


def _robot_mass() -> float:
    """Total mass of the default robot with its end effectors, kg."""
    robot = hp.RobotParams.hydrus()
    return float(hp.RobotModel(robot).at(robot.default_shape()).total_mass)


def _check_pivot(m: dict[str, Any], out: Path) -> None:
    assert m["success"] == "True"
    assert 88.0 <= float(m["angle"]) <= 92.0  # upright, not tipped over
    assert float(m["ferr"]) <= 2.0  # the paper's force-tracking error bound
    assert 0.0 <= float(m["slip"]) <= 10.0  # the pivot edge stays put (mm)
    # One rotor at least carries its share of the robot's weight; none exceeds the limit.
    robot = hp.RobotParams.hydrus()
    share = _robot_mass() * robot.gravity / robot.n_links
    assert share <= float(m["thrust"]) <= robot.thrust_max
    assert (out / "run" / "run.rrd").is_file() and (out / "run" / "metrics.json").is_file()


def _check_compensation(m: dict[str, Any], out: Path) -> None:
    assert m["goal"] == "True"
    for event in ("attach", "release"):
        comp, unc = float(m[f"{event}_comp"]), float(m[f"{event}_unc"])
        assert 0.0 <= comp <= 30.0  # mm: compensated, the robot barely moves
        assert unc >= 3.0 * comp  # the compensation removes at least two thirds of the drift
    assert (out / "run" / "compensation.png").is_file()


def _check_admittance(m: dict[str, Any], out: Path) -> None:
    assert m["goal"] == "True"
    expected = float(m["force"]) / float(m["damping"])  # K_x = 0: v = f / D_x
    assert float(m["expected"]) == pytest.approx(expected, abs=1e-4)
    assert abs(float(m["velocity"]) - expected) <= 0.10 * expected
    assert float(m["ret"]) <= 20.0  # mm: the robot stays where it is left
    assert float(m["pos_ret"]) >= 3.0 * float(m["ret"])  # position control springs back
    assert (out / "run" / "admittance.png").is_file()


def _check_grasp(m: dict[str, Any], out: Path) -> None:
    robot = hp.RobotParams.hydrus()
    q = [float(m[k]) for k in ("q0", "q1", "q2")]
    limit = math.degrees(robot.joint_max) + 1e-2
    assert all(abs(v) <= limit for v in q)
    assert q[0] == pytest.approx(q[2], abs=1e-2)  # the mirror-symmetric family (S = 0)
    feasible, total = int(m["feasible"]), int(m["total"])
    assert 0 < feasible <= total
    assert math.isfinite(float(m["score"]))
    margin = 1.0  # optimize_grasp's default thrust margin, N
    assert float(m["tmin"]) >= robot.thrust_min + margin - 1e-2
    assert float(m["tmax"]) <= robot.thrust_max - margin + 1e-2
    # Four rotors carry at least the robot's weight on average (the box pulls down too).
    assert float(m["tmax"]) >= _robot_mass() * robot.gravity / robot.n_links
    assert 0.0 <= float(m["torque"]) <= robot.joint_effort
    assert (out / "grasp_landscape.png").is_file() and (out / "grasp.json").is_file()


def _min_grasp_force(length: float, height: float, mass: float, from_end: float) -> float:
    """Largest over θ of the smallest |f_R| satisfying the moment balance (8) about the pivot.

    With p_e = 0, (8) reads p_R × f_R = p_g × (0, m g), so |f_R| ≥ |p_g,x| m g / |p_R|.
    """
    th = np.radians(np.arange(0.0, 90.0 + 1e-9, 1.0))
    a, b = length - from_end, height / 2
    p_r = np.hypot(a * np.cos(th) - b * np.sin(th), a * np.sin(th) + b * np.cos(th))
    p_gx = length / 2 * np.cos(th) - height / 2 * np.sin(th)
    return float((np.abs(p_gx) * mass * G / p_r).max())


def _check_plan(m: dict[str, Any], out: Path) -> None:
    length, height, mass = float(m["l"]), float(m["h"]), float(m["mass"])
    weight = mass * G
    assert float(m["weight"]) == pytest.approx(weight, abs=1e-3)
    assert int(m["steps"]) == 91  # 0 … 90° in 1° steps
    bound = _min_grasp_force(length, height, mass, float(m["from_end"]))
    peak = float(m["peak"])
    # Every feasible force satisfies (8), so the peak is at least the bound. The QP's cost
    # drives f_R towards the smallest admissible force, so the peak stays within 10 % of it,
    # and the ground always carries part of the weight.
    assert bound - 1e-3 <= peak <= min(1.1 * bound, weight)
    assert 0.0 < float(m["lift"]) <= peak + 1e-4
    assert 0.0 <= float(m["at"]) <= 90.0
    # Squeeze per end effector: |f_R| / (2 μ_ee) times the default safety 1.5, μ_ee = 1.
    assert float(m["squeeze"]) == pytest.approx(1.5 * peak / 2.0, rel=1e-3)
    assert float(m["margin"]) >= 0.0  # inside the friction cone at every step
    assert (out / "plan.npz").is_file() and (out / "plan.png").is_file()


def _check_rrd(m: dict[str, Any], out: Path) -> None:
    samples = int(m["samples"])
    # 100 Hz recording of a mission that takes at least ~15 s (take-off, 80° at 5°/s, release).
    assert float(m["t_end"]) >= 15.0
    assert samples >= 0.9 * 100 * float(m["t_end"])
    assert int(m["est_samples"]) == samples
    assert 88.0 <= float(m["final"]) <= 92.0
    assert float(m["final"]) <= float(m["max"]) <= 92.0
    assert (out / "box_angle.png").is_file() and (out / "run" / "run.rrd").is_file()


def _check_rl(m: dict[str, Any], out: Path) -> None:
    import json

    assert int(m["episodes"]) >= 1
    # The model-based controller pivots every seed; uniform residual noise earns less.
    assert float(m["b_ok"]) == 1.0
    assert float(m["r_ret"]) < float(m["b_ret"])
    # A success earns the progress (10 per 89°: at most 90°) and the bonus (10) less the
    # tracking costs, which stay below the bonus.
    assert 10.0 < float(m["b_ret"]) <= 10.0 * 90.0 / 89.0 + 10.0 + 1e-6
    rows = json.loads((out / "returns.json").read_text())
    assert len(rows["baseline"]) == len(rows["random"]) == int(m["episodes"])


@dataclass(frozen=True)
class Example:
    """A summary-line pattern (named groups) and the checks on its values."""

    pattern: str
    check: Callable[[dict[str, Any], Path], None]


EXAMPLES: dict[str, Example] = {
    "pivot_changed_box.py": Example(
        rf"pivot_changed_box: box_mass_kg=(?P<mass>{NUM}) mu=(?P<mu>{NUM}) "
        rf"success=(?P<success>True|False) final_angle_deg=(?P<angle>{NUM}) "
        rf"max_force_error_n=(?P<ferr>{NUM}|nan) pivot_slip_mm=(?P<slip>{NUM}) "
        rf"max_thrust_n=(?P<thrust>{NUM})",
        _check_pivot,
    ),
    "experiment_a_compensation.py": Example(
        rf"experiment_a: payload_kg=(?P<payload>{NUM}) goal_met=(?P<goal>True|False) "
        rf"drift_attach_mm comp=(?P<attach_comp>{NUM}) uncomp=(?P<attach_unc>{NUM}) "
        rf"drift_release_mm comp=(?P<release_comp>{NUM}) uncomp=(?P<release_unc>{NUM})",
        _check_compensation,
    ),
    "experiment_b_admittance.py": Example(
        rf"experiment_b: force_n=(?P<force>{NUM}) damping_nspm=(?P<damping>{NUM}) "
        rf"goal_met=(?P<goal>True|False) velocity_mps=(?P<velocity>{NUM}) "
        rf"expected_mps=(?P<expected>{NUM}) return_mm=(?P<ret>{NUM}) "
        rf"position_only_return_mm=(?P<pos_ret>{NUM})",
        _check_admittance,
    ),
    "grasp_landscape.py": Example(
        rf"grasp_landscape: q_best_deg=\((?P<q0>{NUM}), (?P<q1>{NUM}), (?P<q2>{NUM})\) "
        rf"feasible=(?P<feasible>\d+)/(?P<total>\d+) score=(?P<score>{NUM}) "
        rf"thrust_n=\[(?P<tmin>{NUM}), (?P<tmax>{NUM})\] "
        rf"max_joint_torque_nm=(?P<torque>{NUM})",
        _check_grasp,
    ),
    "force_plan_other_box.py": Example(
        rf"force_plan_other_box: box=(?P<l>{NUM})x(?P<w>{NUM})x(?P<h>{NUM})m "
        rf"mass_kg=(?P<mass>{NUM}) mu=(?P<mu>{NUM}) grasp_from_end_m=(?P<from_end>{NUM}) "
        rf"steps=(?P<steps>\d+) peak_grasp_force_n=(?P<peak>{NUM}) at_deg=(?P<at>{NUM}) "
        rf"peak_lift_n=(?P<lift>{NUM}) box_weight_n=(?P<weight>{NUM}) "
        rf"peak_squeeze_n=(?P<squeeze>{NUM}) min_cone_margin_n=(?P<margin>{NUM})",
        _check_plan,
    ),
    "rl_random_and_baseline.py": Example(
        rf"rl_random_and_baseline: episodes=(?P<episodes>\d+) baseline_return=(?P<b_ret>{NUM}) "
        rf"baseline_success=(?P<b_ok>{NUM}) random_return=(?P<r_ret>{NUM}) "
        rf"random_success=(?P<r_ok>{NUM})",
        _check_rl,
    ),
    "read_rrd.py": Example(
        rf"read_rrd: entity=/plots/box_angle/true samples=(?P<samples>\d+) "
        rf"t_end_s=(?P<t_end>{NUM}) final_deg=(?P<final>{NUM}) max_deg=(?P<max>{NUM}) "
        rf"estimate_samples=(?P<est_samples>\d+)",
        _check_rrd,
    ),
}


def _run(script: str, out: Path) -> str:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES_DIR / script), str(out)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, f"{script} exited {proc.returncode}:\n{proc.stderr[-3000:]}"
    lines = proc.stdout.splitlines()
    assert len(lines) == 1, f"{script} must print exactly one summary line, got {lines!r}"
    return lines[0]


def test_every_example_has_an_entry() -> None:
    scripts = {p.name for p in EXAMPLES_DIR.glob("*.py")}
    assert scripts == set(EXAMPLES), (
        f"examples without a test entry: {sorted(scripts - set(EXAMPLES))}; "
        f"entries without a script: {sorted(set(EXAMPLES) - scripts)}"
    )


def test_readme_lists_every_example() -> None:
    readme = (EXAMPLES_DIR / "README.md").read_text()
    missing = [name for name in EXAMPLES if f"`{name}`" not in readme]
    assert not missing, f"examples/README.md does not list {missing}"


@pytest.mark.parametrize("script", sorted(EXAMPLES))
def test_example_runs_and_its_summary_is_sane(script: str, tmp_path: Path) -> None:
    example = EXAMPLES[script]
    line = _run(script, tmp_path / "out")
    match = re.fullmatch(example.pattern, line)
    assert match, f"{script}: summary line {line!r} does not match {example.pattern!r}"
    example.check(match.groupdict(), tmp_path / "out")


def test_summary_line_is_deterministic(tmp_path: Path) -> None:
    first = _run("force_plan_other_box.py", tmp_path / "a")
    second = _run("force_plan_other_box.py", tmp_path / "b")
    assert first == second


def test_read_rrd_reads_a_cooperative_recording(tmp_path: Path) -> None:
    """``read_rrd.py --rrd`` on a cooperative run's recording: the true angle and each robot's
    estimate (while it carries the box) are read and plotted."""
    from hydrus_pivot.experiments import cooperative

    run = cooperative.run(max_duration=6.0).save(tmp_path / "coop")
    proc = subprocess.run(
        [
            sys.executable,
            str(EXAMPLES_DIR / "read_rrd.py"),
            str(tmp_path),
            "--rrd",
            str(run / "run.rrd"),
        ],
        capture_output=True,
        text=True,
        env={**os.environ, "MPLBACKEND": "Agg"},
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    m = re.fullmatch(EXAMPLES["read_rrd.py"].pattern, proc.stdout.strip())
    assert m, proc.stdout
    samples, est = int(m["samples"]), int(m["est_samples"])
    # Two robots, each estimating over the 6 s it carries the box: about twice the samples.
    assert 600 <= samples <= 601 and est == pytest.approx(2 * samples, rel=0.02)
    assert (tmp_path / "box_angle.png").is_file()
