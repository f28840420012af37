"""The command line: runs, prints JSON, exits non-zero with one clear line on bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from hydrus_pivot.cli import main


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "hydrus_pivot.cli", *args],
        capture_output=True,
        text=True,
        check=False,
    )


def test_model_command_prints_the_lab_hover_thrust() -> None:
    out = _run("model", "--q", "1.5708", "1.5708", "1.5708", "--no-end-effectors", "--json")
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["total_mass_kg"] == pytest.approx(3.7246, abs=5e-5)
    assert summary["hover_thrust_n"] == pytest.approx([9.2307, 8.8147, 9.0322, 9.4482], abs=1e-3)
    assert summary["feasible"] is True


def test_model_table_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["model", "--q", str(math.pi / 2), str(math.pi / 2), str(math.pi / 2)]) == 0
    text = capsys.readouterr().out
    assert "hover thrust" in text and "fc_rp_min" in text


def test_bad_flag_value_names_itself() -> None:
    out = _run("model", "--q", "1.0", "abc", "1.0")
    assert out.returncode == 2
    assert "--q" in out.stderr and "abc" in out.stderr


def test_invalid_params_exit_one_line() -> None:
    out = _run("model", "--n-links", "2")
    assert out.returncode == 1
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hydrus-pivot: error:") and "n_links" in lines[0]
    out = _run("model", "--q", "1.0", "1.0")
    assert out.returncode == 1 and "expected shape (3,)" in out.stderr


def test_hover_and_compensation_commands(tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = _run("hover", "--duration", "2", "--out", str(tmp_path / "h"))
    assert out.returncode == 0, out.stderr
    assert sorted(p.name for p in (tmp_path / "h").iterdir()) == [
        "hover.png",
        "metrics.json",
        "trajectory.npz",
    ]
    out = _run("compensation", "--out", str(tmp_path / "c"))
    assert out.returncode == 0, out.stderr
    summary = json.loads((tmp_path / "c" / "metrics.json").read_text())
    assert summary["goal_met"] is True and "drift ratio" in out.stdout


def test_admittance_command(tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = _run("admittance", "--out", str(tmp_path / "a"))
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "a" / "admittance.png").exists()
    assert json.loads((tmp_path / "a" / "metrics.json").read_text())["goal_met"] is True
