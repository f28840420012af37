"""The command line: runs, prints JSON, exits non-zero with one clear line on bad input."""

from __future__ import annotations

import argparse
import json
import math
import pkgutil
import subprocess
import sys
from collections.abc import Callable
from importlib import import_module
from pathlib import Path

import pytest

import hydrus_pivot as hp
from conftest import CliRun
from hydrus_pivot import experiments
from hydrus_pivot.cli import EXIT_CODES, build_parser
from hydrus_pivot.commands import Command, Flags, registry

RunCli = Callable[..., CliRun]


def test_model_command_prints_the_lab_hover_thrust(run_cli: RunCli) -> None:
    r = run_cli("model", "--q", "1.5708", "1.5708", "1.5708", "--no-end-effectors", "--json")
    assert r.code == 0, r.err
    summary = json.loads(r.out)
    assert summary["total_mass_kg"] == pytest.approx(3.7246, abs=5e-5)
    assert summary["hover_thrust_n"] == pytest.approx([9.2307, 8.8147, 9.0322, 9.4482], abs=1e-3)
    assert summary["feasible"] is True


def test_model_table_output(run_cli: RunCli) -> None:
    r = run_cli("model", "--q", str(math.pi / 2), str(math.pi / 2), str(math.pi / 2))
    assert r.code == 0, r.err
    lines = r.out.splitlines()
    assert lines[0].startswith("HYDRUS 4-link model (with end effectors) at q = [1.5708")
    assert "hover thrust" in r.out and "fc_rp_min" in r.out
    # Ten rows, indented, the values in one column after the labels.
    rows = lines[1:]
    assert len(rows) == 10
    assert all(row[:2] == "  " and row[18] == " " and row[19] != " " for row in rows), rows


def test_model_defaults_to_the_robots_default_shape(run_cli: RunCli) -> None:
    r = run_cli("model", "--json")
    assert r.code == 0, r.err
    assert json.loads(r.out)["q_rad"] == hp.RobotParams.hydrus().default_shape()


def test_the_module_runs_as_a_program_with_the_exit_code() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "hydrus_pivot.cli", "model", "--n-links", "2"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 1 and out.stderr.startswith("hydrus-pivot: error:")


@pytest.mark.parametrize(
    ("argv", "flag", "value"),
    [
        (["model", "--q", "1.0", "abc", "1.0"], "--q", "abc"),
        (["pivot", "--mu", "lots"], "--mu", "lots"),
        (["plan", "--warm-start", "hot"], "--warm-start", "hot"),
        (["hover", "--seed", "1.5"], "--seed", "1.5"),
    ],
)
def test_bad_flag_value_names_itself(
    run_cli: RunCli, argv: list[str], flag: str, value: str
) -> None:
    r = run_cli(*argv)
    assert r.code == 2
    assert flag in r.err and value in r.err and r.out == ""


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["model", "--n-links", "2"], "n_links"),
        (["model", "--q", "1.0", "1.0"], "expected shape (3,)"),
        (["pivot", "--mu", "-0.2"], "mu"),
    ],
)
def test_invalid_params_exit_one_line(
    run_cli: RunCli, out_dir: Path, argv: list[str], message: str
) -> None:
    r = run_cli(*argv, *(["--out", str(out_dir)] if argv[0] == "pivot" else []))
    assert r.code == 1
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hydrus-pivot: error:") and message in lines[0]
    assert not out_dir.exists()


def test_hover_and_compensation_commands(run_cli: RunCli, tmp_path: Path) -> None:
    r = run_cli("hover", "--duration", "2", "--out", str(tmp_path / "h"))
    assert r.code == 0, r.err
    assert sorted(p.name for p in (tmp_path / "h").iterdir()) == [
        "hover.png",
        "metrics.json",
        "trajectory.npz",
    ]
    assert r.out.startswith("Hover for 2.0 s\n") and f"wrote {tmp_path / 'h'}/" in r.out
    r = run_cli("compensation", "--out", str(tmp_path / "c"))
    assert r.code == 0, r.err
    summary = json.loads((tmp_path / "c" / "metrics.json").read_text())
    assert summary["goal_met"] is True and "drift ratio" in r.out


def test_admittance_command(run_cli: RunCli, out_dir: Path) -> None:
    r = run_cli("admittance", "--out", str(out_dir))
    assert r.code == 0, r.err
    assert (out_dir / "admittance.png").exists()
    assert json.loads((out_dir / "metrics.json").read_text())["goal_met"] is True


def test_every_experiment_module_is_a_registered_command() -> None:
    # What makes a new experiment one new file: its module's COMMAND is found by itself.
    found = registry()
    names = [c.name for c in found]
    assert names[:3] == ["model", "plan", "optimize"] and len(set(names)) == len(names)
    modules = {
        m.name: import_module(f"hydrus_pivot.experiments.{m.name}")
        for m in pkgutil.iter_modules(experiments.__path__)
    }
    runnable = [name for name, module in modules.items() if hasattr(module, "run")]
    assert {"admittance", "compensation", "hover", "pivot"} <= set(runnable)
    for name in runnable:
        assert modules[name].COMMAND in found and modules[name].COMMAND.name == name
    assert names[3:] == sorted(runnable)


def _subparser(command: Command[object]) -> argparse.ArgumentParser:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    parser: argparse.ArgumentParser = sub.choices[command.name]
    return parser


@pytest.mark.parametrize("command", registry(), ids=lambda c: c.name)
def test_every_command_help_lists_its_flags_with_defaults(
    run_cli: RunCli, command: Command[object]
) -> None:
    r = run_cli(command.name, "--help")
    assert r.code == 0, r.err
    text = " ".join(r.out.split())  # argparse wraps long help lines
    assert command.help in text
    flags = [a for a in _subparser(command)._actions if a.dest != "help"]
    assert flags
    for action in flags:
        for option in action.option_strings:
            assert option in text, option
        if action.default not in (None, False):
            assert f"default {action.default}" in text, action.option_strings
    # The shared groups' defaults come from the parameter objects.
    if Flags.BOX in command.flags:
        paper = hp.BoxParams.paper()
        assert f"box mass, kg (default {paper.mass})" in text
        assert f"friction coefficient (default {paper.mu})" in text
    if Flags.ROBOT in command.flags:
        assert f"(default {hp.RobotParams.hydrus().n_links})" in text
    if Flags.OUT in command.flags:
        assert f"runs/{command.name}-<time>" in text


def test_top_level_help_lists_the_commands_and_the_exit_codes(run_cli: RunCli) -> None:
    r = run_cli("--help")
    assert r.code == 0
    for command in registry():
        assert command.name in r.out
    assert EXIT_CODES in r.out
    for code in "0123":
        assert f"\n  {code}  " in EXIT_CODES
