"""What the commands write: strict JSON, run folders that never lose data or look complete when
they are not, one answer for one question, and the ways a run can end (exit codes)."""

from __future__ import annotations

import argparse
import functools
import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import hydrus_pivot as hp
from conftest import CliRun, CommandRuns
from hydrus_pivot import plots
from hydrus_pivot.commands import Context
from hydrus_pivot.errors import OutputError
from hydrus_pivot.experiments import pivot
from hydrus_pivot.rundir import check_out_dir, default_run_dir, run_dir

RunCli = Callable[..., CliRun]


def strict_loads(text: str, where: str = "") -> Any:
    """``json.loads`` that refuses NaN, Infinity and -Infinity (RFC 8259, like ``JSON.parse``)."""

    def refuse(constant: str) -> Any:
        raise ValueError(f"{where}: {constant} is not JSON")

    return json.loads(text, parse_constant=refuse)


def _nulls(data: Any, prefix: str = "") -> set[str]:
    """The keys (dotted) whose value is null."""
    if isinstance(data, dict):
        return {k for key, v in data.items() for k in _nulls(v, f"{prefix}{key}.")} | {
            f"{prefix}{key}" for key, v in data.items() if v is None
        }
    return set()


def test_the_strict_parser_refuses_what_python_writes_by_default() -> None:
    for constant in ("NaN", "Infinity", "-Infinity"):
        with pytest.raises(ValueError, match="is not JSON"):
            strict_loads(json.dumps({"x": float(constant.replace("Infinity", "inf"))}))


def test_every_json_file_every_command_writes_is_strict(command_runs: CommandRuns) -> None:
    seen = []
    for name, out in command_runs.dirs.items():
        r = command_runs.results[name]
        assert r.code == 0, (name, r.err)
        files = sorted(out.glob("*.json"))
        assert files, name
        for path in files:
            strict_loads(path.read_text(), str(path))
            seen.append(f"{name}/{path.name}")
        for npz in out.glob("plan.npz"):
            with np.load(npz, allow_pickle=False) as z:
                strict_loads(str(z["inputs"]), str(npz))
    assert {"plan/plan.json", "optimize/grasp.json", "pivot/metrics.json", "pivot/grasp.json"} <= {
        *seen
    }


def test_model_json_is_strict(run_cli: RunCli) -> None:
    r = run_cli("model", "--json")
    assert r.code == 0, r.err
    assert strict_loads(r.out)["feasible"] is True


def test_compensation_writes_null_for_never_settled(command_runs: CommandRuns) -> None:
    # The uncompensated run never settles into the 1 cm band after the grasp: inf in Python,
    # null in the file (the module's documentation says so), never the bare `Infinity`.
    data = strict_loads((command_runs.dirs["compensation"] / "metrics.json").read_text())
    settle = data["modes"]["uncompensated"]["settle_attach_s"]
    assert settle is None
    assert "never settled" in (hp.experiments.compensation.__doc__ or "")


def test_a_failed_mission_writes_strict_json_with_nulls(tmp_path: Path) -> None:
    # A phase timeout shorter than the ground phase aborts the mission before the pivot: every
    # pivot metric is NaN in Python and null in the file.
    result = pivot.run(mission={"phase_timeout": 0.2}, max_duration=10.0)
    m = result.metrics
    assert m["success"] is False and m["abort_reason"]
    assert np.isnan(m["max_force_error_n"])
    out = result.save(tmp_path / "failed")
    data = strict_loads((out / "metrics.json").read_text(), "metrics.json")
    nulls = _nulls(data)
    assert {"max_force_error_n", "rms_force_error_n", "max_theta_error_deg"} <= nulls
    for key in nulls - {"abort_reason", "inputs.box_model"}:
        assert key.split(".")[-1] in (pivot.__doc__ or "") or key.startswith("inputs."), key
    strict_loads((out / "grasp.json").read_text(), "grasp.json")
    # The command line reports it with exit code 3 (the run folder written all the same).
    ctx = Context(hp.RobotParams.hydrus(), hp.BoxParams.paper(), 0, out)
    report = pivot.COMMAND.summary(result, argparse.Namespace(), ctx)
    assert report.exit_code == 3 and "FAILED" in report.title


def test_grasp_json_names_both_hover_thrusts(command_runs: CommandRuns) -> None:
    for name in ("optimize", "pivot"):
        data = strict_loads((command_runs.dirs[name] / "grasp.json").read_text())
        bare, loaded = data["bare_hover_thrust_n"], data["best"]["loaded_hover_thrust_n"]
        assert "hover_thrust_n" not in data  # the unlabelled one is gone
        q = data["q_rad"]
        model = hp.RobotModel(hp.RobotParams.hydrus())
        np.testing.assert_allclose(bare, model.at(q).hover_thrust, rtol=0, atol=1e-12)
        # Under the box's load the thrusts differ from the bare robot's.
        assert np.max(np.abs(np.subtract(loaded, bare))) > 0.1


def test_optimize_answers_the_configuration_the_pivot_flies(command_runs: CommandRuns) -> None:
    # One default squeeze safety and one load case for both: the same q, the same plan.
    opt = strict_loads((command_runs.dirs["optimize"] / "grasp.json").read_text())
    mission = strict_loads((command_runs.dirs["pivot"] / "grasp.json").read_text())
    assert opt["q_deg"] == mission["q_deg"]
    assert opt["inputs"]["plan"]["squeeze_safety"] == pivot.run.__kwdefaults__["squeeze_safety"]
    with (
        np.load(command_runs.dirs["plan"] / "plan.npz") as a,
        np.load(command_runs.dirs["pivot"] / "plan.npz") as b,
    ):
        np.testing.assert_array_equal(a["squeeze_force"], b["squeeze_force"])


def test_spawn_without_a_viewer_writes_the_run_and_warns(command_runs: CommandRuns) -> None:
    r, out = command_runs.results["pivot"], command_runs.dirs["pivot"]
    assert r.code == 0, r.err  # the exit code of a run without --spawn
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hydrus-pivot: warning:"), r.err
    assert "DISPLAY" in lines[0] and str(out / "run.rrd") in lines[0]
    assert (out / "run.rrd").stat().st_size > 10_000 and (out / "metrics.json").exists()


def test_a_viewer_that_cannot_be_reached_is_one_line(
    command_runs: CommandRuns, monkeypatch: pytest.MonkeyPatch
) -> None:
    from hydrus_pivot import recording

    def unreachable(*args: Any, **kwargs: Any) -> None:
        raise RuntimeError("gRPC has been unable to connect for 6s\nmore detail")

    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setattr(recording, "record_pivot", unreachable)
    result = pivot.RunResult(
        "pivot", {}, {"mission": {}}, {"robot": {}, "box": {}}, plan=hp.plan_pivot()
    )
    assert pivot.stream_to_viewer(result) == "gRPC has been unable to connect for 6s"


# --- run folders --------------------------------------------------------------------------------


def test_a_non_empty_out_is_refused_and_left_untouched(run_cli: RunCli, tmp_path: Path) -> None:
    out = tmp_path / "d"
    out.mkdir()
    (out / "notes.txt").write_text("x\n")
    r = run_cli("plan", "--out", str(out))
    assert r.code == 2 and r.out == ""
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and str(out) in lines[0] and "--overwrite" in lines[0]
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert (out / "notes.txt").read_text() == "x\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]  # no hidden leftovers


def test_overwrite_replaces_only_the_files_it_writes(run_cli: RunCli, tmp_path: Path) -> None:
    out = tmp_path / "d"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    (out / "plan.json").write_text("old\n")
    r = run_cli("plan", "--step-deg", "5", "--out", str(out), "--overwrite")
    assert r.code == 0, r.err
    assert sorted(p.name for p in out.iterdir()) == [
        "notes.txt",
        "plan.json",
        "plan.npz",
        "plan.png",
    ]
    assert (out / "notes.txt").read_text() == "mine\n"
    assert strict_loads((out / "plan.json").read_text())["inputs"]["step_deg"] == 5.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]


def test_the_api_refuses_a_non_empty_folder_too(tmp_path: Path) -> None:
    (tmp_path / "keep.txt").write_text("x")
    with pytest.raises(OutputError, match="not empty"), run_dir(tmp_path):
        pass
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]


@pytest.mark.parametrize(
    ("out", "why"),
    [
        ("/proc/forbidden", "/proc/forbidden"),
        (".", "cannot write the run folder .:"),
        ("..", "cannot write the run folder ..:"),
        ("{cwd}", "the current folder"),
        ("{file}", "is not a folder"),
        ("{file}/sub", "is not a folder"),
    ],
)
def test_unusable_out_fails_before_the_run(
    run_cli: RunCli,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    out: str,
    why: str,
) -> None:
    if out.startswith("/proc") and not Path("/proc").is_dir():
        pytest.skip("no /proc here")
    work = tmp_path / "work"
    work.mkdir()
    (work / "a-file").write_text("x")
    monkeypatch.chdir(work)
    ran: list[bool] = []
    original = hp.planning.plan_pivot

    @functools.wraps(original)
    def planning(*args: Any, **kwargs: Any) -> Any:
        ran.append(True)
        return original(*args, **kwargs)

    monkeypatch.setattr(hp.planning, "plan_pivot", planning)
    given = out.format(cwd=work, file=work / "a-file")
    r = run_cli("plan", "--out", given)
    assert r.code == 2 and r.out == "", r.err
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and why in lines[0] and given in lines[0], r.err
    assert not ran  # checked before the run
    assert sorted(p.name for p in work.iterdir()) == ["a-file"]  # nothing left behind


def test_missing_parents_appear_only_with_the_completed_run(tmp_path: Path) -> None:
    out = tmp_path / "a" / "b" / "run"
    check_out_dir(out)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(RuntimeError), run_dir(out) as tmp:
        (tmp / "x.json").write_text("{}")
        raise RuntimeError("failed run")
    assert list(tmp_path.iterdir()) == []
    with run_dir(out) as tmp:
        (tmp / "x.json").write_text("{}")
    assert [p.name for p in out.iterdir()] == ["x.json"]


def test_default_run_folders_are_unique(tmp_path: Path) -> None:
    # Two processes started together, within the same second: two folders.
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    argv = [sys.executable, "-m", "hydrus_pivot.cli", "plan", "--step-deg", "10"]
    procs = [
        subprocess.Popen(
            [*argv, "--mu", mu],
            cwd=tmp_path,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for mu in ("0.3", "0.6")
    ]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    runs = sorted((tmp_path / "runs").iterdir())
    assert len(runs) == 2 and all(d.name.startswith("plan-") for d in runs)
    mus = sorted(strict_loads((d / "plan.json").read_text())["inputs"]["mu"] for d in runs)
    assert mus == [0.3, 0.6]
    # Within one process too (the same second, the same pid).
    assert default_run_dir("plan") != default_run_dir("plan")


# --- how a run ends -----------------------------------------------------------------------------


def _interrupt(*args: Any, **kwargs: Any) -> None:
    raise KeyboardInterrupt


def test_ctrl_c_is_one_line_and_exit_130_leaving_nothing(
    run_cli: RunCli, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Interrupted while writing (plan.npz and plan.json already in the temporary folder).
    monkeypatch.setattr(plots, "plot_plan", _interrupt)
    out = tmp_path / "run"
    r = run_cli("plan", "--step-deg", "10", "--out", str(out))
    assert r.code == 130 and r.err == "hydrus-pivot: interrupted\n" and r.out == ""
    assert list(tmp_path.iterdir()) == []
    # An interrupted --overwrite leaves the folder as it was.
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "plan.json").write_text("old")
    r = run_cli("plan", "--step-deg", "10", "--out", str(out), "--overwrite")
    assert r.code == 130
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "plan.json"]
    assert (out / "plan.json").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_closed_stdout_is_quiet() -> None:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    # `hydrus-pivot model | head -1`: the reader leaves after one line.
    script = (
        f"{sys.executable} -m hydrus_pivot.cli model | head -1 >/dev/null; echo ${{PIPESTATUS[0]}}"
    )
    out = subprocess.run(
        ["bash", "-c", script], env=env, capture_output=True, text=True, check=False, timeout=60
    )
    assert out.stdout.strip() == "0" and out.stderr == "", out.stderr
