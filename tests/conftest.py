"""Shared fixtures: the default robots and models, the command line run in-process."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from hypothesis import settings

import hydrus_pivot as hp
from hydrus_pivot.cli import main

# Hypothesis profiles: "ci" (the default) draws the same examples on every run, so `make test`
# is reproducible and a failure is seen again; "explore" draws new ones each run
# (`HYPOTHESIS_PROFILE=explore pytest tests/test_properties.py`) to search further.
settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def robot() -> hp.RobotParams:
    return hp.RobotParams.hydrus()


@pytest.fixture(scope="session")
def model(robot: hp.RobotParams) -> hp.RobotModel:
    return hp.RobotModel(robot)


@pytest.fixture(scope="session")
def bare_model() -> hp.RobotModel:
    return hp.RobotModel(hp.RobotParams.hydrus(end_effectors=False))


#: Every parameter class of the public API.
PARAM_CLASSES: list[Any] = [
    hp.RobotParams,
    hp.BoxParams,
    hp.SimParams,
    hp.FlightParams,
    hp.MissionParams,
    hp.InteractionParams,
    hp.ApproachParams,
    hp.TumbleParams,
]


def run_program(*args: str) -> subprocess.CompletedProcess[str]:
    """``python -m hydrus_pivot.cli ARGS`` as a separate process, its output captured."""
    return subprocess.run(
        [sys.executable, "-m", "hydrus_pivot.cli", *args],
        capture_output=True,
        text=True,
        check=False,
    )


@dataclass(frozen=True)
class CliRun:
    """One ``hydrus-pivot`` invocation: its exit code and what it printed."""

    code: int
    out: str
    err: str


@pytest.fixture
def run_cli(capsys: pytest.CaptureFixture[str]) -> Callable[..., CliRun]:
    """Runs ``hydrus_pivot.cli.main(argv)``; argparse's exits (bad flags, ``--help``) become
    exit codes like in a shell."""

    def run(*argv: str) -> CliRun:
        capsys.readouterr()
        try:
            code = main(list(argv))
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else 1
        captured = capsys.readouterr()
        return CliRun(code, captured.out, captured.err)

    return run


@pytest.fixture
def out_dir(tmp_path: Path) -> Path:
    """A run folder that does not exist yet, in a fresh temporary directory."""
    return tmp_path / "run"


@dataclass(frozen=True)
class CommandRuns:
    """Every command that writes files, run once in-process with short settings."""

    root: Path
    #: Command name -> its run folder.
    dirs: dict[str, Path]
    #: Command name -> (exit code, stdout, stderr).
    results: dict[str, CliRun]


#: The command lines of :func:`command_runs` (short where the command allows it). The pivot
#: runs with ``--spawn`` and no display: it must still write its folder, and warn.
COMMAND_LINES: dict[str, list[str]] = {
    "plan": ["plan"],
    "optimize": ["optimize"],
    "hover": ["hover", "--duration", "2"],
    "compensation": ["compensation"],
    "admittance": ["admittance"],
    "pivot": ["pivot", "--spawn"],
}


@pytest.fixture(scope="session")
def command_runs(tmp_path_factory: pytest.TempPathFactory) -> CommandRuns:
    """Runs each command of :data:`COMMAND_LINES` once (session-wide: several tests read the
    folders they write)."""
    import contextlib
    import io

    root = tmp_path_factory.mktemp("commands")
    dirs, results = {}, {}
    with pytest.MonkeyPatch.context() as mp:
        mp.delenv("DISPLAY", raising=False)
        mp.delenv("WAYLAND_DISPLAY", raising=False)
        for name, argv in COMMAND_LINES.items():
            out, err = io.StringIO(), io.StringIO()
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                code = main([*argv, "--out", str(root / name)])
            dirs[name] = root / name
            results[name] = CliRun(code, out.getvalue(), err.getvalue())
    return CommandRuns(root, dirs, results)


def assert_run_folder(out: Path, files: str) -> list[str]:
    """The run folder ``out`` holds exactly ``files`` (names separated by spaces), none of them
    empty; returns the sorted names."""
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(files.split()), names
    empty = [n for n in names if (out / n).stat().st_size == 0]
    assert not empty, f"empty files in {out}: {empty}"
    return names


def check_pivot_acceptance(m: dict) -> None:
    """The pivot mission's acceptance (Sec. VII-C): upright, grasp and pivot edge held, no
    saturation, force and angle errors within 2 N and 2 deg while pivoting."""
    assert m["success"], m
    assert m["final_box_angle_deg"] >= 88.0
    assert not m["grasp_lost"]
    assert m["pivot_slip_m"] <= 0.01
    assert not m["saturated"]
    assert m["max_force_error_n"] <= 2.0
    assert m["max_theta_error_deg"] <= 2.0


def check_lift_acceptance(m: dict, lift_height: float = 0.3) -> None:
    """The lift's acceptance: the box's lowest corner within the tolerance of the lift height
    over the hold, the grasp held (under 2 cm of slip in the box), no saturation."""
    assert m["success"], m
    assert m["min_clearance_m"] >= lift_height - m["clearance_tolerance_m"]
    assert m["grasp_slip_m"] < 0.02 and not m["grasp_lost"]
    assert not m["saturated"]
