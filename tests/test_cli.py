"""The command line: runs, prints JSON, exits non-zero with one clear line on bad input."""

from __future__ import annotations

import argparse
import functools
import json
import math
import pkgutil
import re
from collections.abc import Callable
from importlib import import_module
from pathlib import Path

import numpy as np
import pytest

import hydrus_pivot as hp
from conftest import CliRun, CommandRuns, run_program
from hydrus_pivot import experiments
from hydrus_pivot.cli import EXIT_CODES, build_parser, registry
from hydrus_pivot.commands import Command, Flags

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


def test_the_module_runs_as_a_program_with_the_exit_code(out_dir: Path) -> None:
    # μ = 0: the ground would have to pull on the box, so there is no force plan (exit 1).
    out = run_program("plan", "--mu", "0", "--out", str(out_dir))
    assert out.returncode == 1, out.stderr
    assert out.stderr.startswith("hydrus-pivot: error:") and len(out.stderr.splitlines()) == 1
    assert not out_dir.exists()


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
        (["model", "--q", "1.0", "1.0"], "--q: invalid `q`"),
        (["hover", "--q", "1.0", "1.0"], "--q: invalid `q`"),
        (["plan", "--step-deg", "7"], "--step-deg: "),
    ],
)
def test_invalid_params_exit_two_naming_the_flag(
    run_cli: RunCli, out_dir: Path, argv: list[str], message: str
) -> None:
    # Values that pass the flag's own check but not the parameters' rules: the parameter
    # layer's error, with the flag the user typed in front.
    r = run_cli(*argv, *(["--out", str(out_dir)] if argv[0] != "model" else []))
    assert r.code == 2, r.err
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hydrus-pivot: error:") and message in lines[0]
    assert not out_dir.exists() and r.out == ""


def test_a_bad_parameter_file_exits_two_naming_the_field(run_cli: RunCli, tmp_path: Path) -> None:
    box = tmp_path / "box.toml"
    box.write_text(hp.BoxParams.paper().to_toml().replace("mass = 1.06", "mass = -1.0"))
    r = run_cli("plan", "--box", str(box), "--out", str(tmp_path / "run"))
    assert r.code == 2, r.err
    assert len(r.err.strip().splitlines()) == 1 and "`mass` = -1" in r.err
    assert not (tmp_path / "run").exists()
    # A file that leaves fields out is refused too, naming them (not completed silently).
    box.write_text("mass = 1.2\n")
    r = run_cli("plan", "--box", str(box), "--out", str(tmp_path / "run"))
    assert r.code == 2 and "missing: length, width, height, mu, grasp_from_end" in r.err


@pytest.mark.parametrize(
    ("text", "flags", "words"),
    [
        # A misspelt key, a broken document, and a bad value with an override flag beside it:
        # each names --box and the file, on one line; the file is checked before --box-mass.
        ("widht = 1\n", [], ["`widht`"]),
        ("mass = \n", [], ["line 1"]),
        (None, ["--box-mass", "1.0"], ["`mass` = -1"]),
    ],
    ids=["misspelt-key", "broken-toml", "bad-value-with-override"],
)
def test_a_parameter_file_error_names_the_flag_and_the_file(
    run_cli: RunCli, tmp_path: Path, text: str | None, flags: list[str], words: list[str]
) -> None:
    box = tmp_path / "box.toml"
    paper = hp.BoxParams.paper().to_toml()
    box.write_text(text if text is not None else paper.replace("mass = 1.06", "mass = -1.06"))
    r = run_cli("plan", "--box", str(box), *flags, "--out", str(tmp_path / "run"))
    assert r.code == 2, r.err
    lines = r.err.strip().splitlines()
    assert len(lines) == 1, r.err
    assert lines[0].startswith(f"hydrus-pivot: error: --box: {box}: "), lines[0]
    assert "--box-mass" not in lines[0] and "|" not in lines[0], lines[0]
    assert all(w in lines[0] for w in words), lines[0]
    assert not (tmp_path / "run").exists()


def test_a_parameter_file_error_from_python_names_the_file(tmp_path: Path) -> None:
    robot = tmp_path / "robot.toml"
    robot.write_text("n_links = [\n")
    with pytest.raises(hp.InvalidParamsError, match=f"^{re.escape(str(robot))}: invalid `toml`"):
        hp.RobotParams.from_toml(robot)


@functools.cache
def _parser() -> argparse.ArgumentParser:
    return build_parser()


def _subparser(command: Command[object]) -> argparse.ArgumentParser:
    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    parser: argparse.ArgumentParser = sub.choices[command.name]
    return parser


def _numeric_flags() -> list[tuple[str, str, argparse.Action]]:
    """(command, flag, action) of every numeric flag of every command."""
    found = []
    for command in registry():
        for action in _subparser(command)._actions:
            if getattr(action.type, "__name__", "") in ("number", "integer"):
                found.append((command.name, action.option_strings[0], action))
    return found


#: The values every numeric flag must refuse, by case.
BAD_VALUES = {"nan": "nan", "inf": "inf", "negative": "-1", "huge": "1e300", "type": "abc"}

#: Cases where the value is legitimately allowed: (flag, case) -> why.
ALLOWED = {
    ("--q", "negative"): "a joint angle may be negative",
    ("--transform", "negative"): "a joint angle may be negative",
    ("--start", "negative"): "a start position or yaw may be negative",
}


def test_every_number_flag_is_checked_at_parse_time() -> None:
    # A plain float/int type lets NaN, inf and any range through to the parameter layer.
    for command in registry():
        for action in _subparser(command)._actions:
            assert action.type not in (float, int), (command.name, action.option_strings)
    assert len(_numeric_flags()) >= 20


@pytest.mark.parametrize("case", list(BAD_VALUES))
@pytest.mark.parametrize(
    ("command", "flag"), [(c, f) for c, f, _ in _numeric_flags()], ids=lambda x: str(x)
)
def test_bad_numbers_exit_two_naming_the_flag(
    run_cli: RunCli, out_dir: Path, command: str, flag: str, case: str
) -> None:
    if (flag, case) in ALLOWED:
        pytest.skip(ALLOWED[flag, case])
    value = BAD_VALUES[case]
    action = next(a for c, f, a in _numeric_flags() if (c, f) == (command, flag))
    # A flag of a fixed number of values (--start X Y Z YAW) gets the value that many times.
    given = (
        [flag, *[value] * action.nargs] if isinstance(action.nargs, int) else [f"{flag}={value}"]
    )
    r = run_cli(command, *given, *(["--out", str(out_dir)] if command != "model" else []))
    assert r.code == 2, (r.out, r.err)
    assert f"argument {flag}: '{value}'" in r.err and r.out == ""
    assert not out_dir.exists()


def test_hover_and_compensation_commands(command_runs: CommandRuns) -> None:
    r, h = command_runs.results["hover"], command_runs.dirs["hover"]
    assert r.code == 0, r.err
    assert sorted(p.name for p in h.iterdir()) == ["hover.png", "metrics.json", "trajectory.npz"]
    assert r.out.startswith("Hover for 2.0 s\n") and f"wrote {h}/" in r.out
    r, c = command_runs.results["compensation"], command_runs.dirs["compensation"]
    assert r.code == 0, r.err
    summary = json.loads((c / "metrics.json").read_text())
    assert summary["goal_met"] is True and "drift ratio" in r.out


def test_admittance_command(command_runs: CommandRuns) -> None:
    r, out = command_runs.results["admittance"], command_runs.dirs["admittance"]
    assert r.code == 0, r.err
    assert (out / "admittance.png").exists()
    assert json.loads((out / "metrics.json").read_text())["goal_met"] is True
    # The summary's numbers are those of the trajectory, push by push (not a mix of the worse
    # of two pushes): each push's travel and rest, and where the run ends.
    with np.load(out / "trajectory.npz") as z:
        arrays = {k: z[k] for k in z.files}
    rows = re.findall(
        r"push ([+-])x\s+moved ([\d.]+) cm, came back ([\d.]+) cm, rests ([\d.]+) cm", r.out
    )
    ends = [float(v) for v in re.findall(r"end of run\s+([\d.]+) cm from its start", r.out)]
    assert len(rows) == 4 and len(ends) == 2, r.out
    for i, mode in enumerate(("admittance", "position")):
        t, x = arrays[f"{mode}/time"], arrays[f"{mode}/robot_position"][:, 0]
        for (sign, moved, back, rests), (start, quiet_end) in zip(
            rows[2 * i : 2 * i + 2], ((2.0, 9.0), (9.0, 16.0)), strict=True
        ):
            s = 1.0 if sign == "+" else -1.0
            x0, x1 = np.interp(start, t, x), np.interp(start + 3.0, t, x)
            assert float(moved) == pytest.approx((x1 - x0) * s * 100, abs=0.06)
            quiet = (t >= quiet_end - 0.5) & (t <= quiet_end)
            assert float(rests) == pytest.approx(np.mean(np.abs(x[quiet] - x0)) * 100, abs=0.06)
            # What came back cannot exceed the travel by more than an overshoot past the start.
            assert float(back) <= float(moved) + float(rests) + 0.1
        last = t >= t[-1] - 0.5
        assert ends[i] == pytest.approx(np.mean(np.abs(x[last] - x[0])) * 100, abs=0.06)
    # The admittance follows both opposite pushes: it ends near its start (the plot's picture).
    assert ends[0] < 2.0


def test_every_experiment_module_is_a_registered_command() -> None:
    # What makes a new experiment one new file: its module's COMMAND is found by itself.
    found = registry()
    names = [c.name for c in found]
    builtin = ["model", "plan", "optimize", "export"]
    assert names[:4] == builtin and len(set(names)) == len(names)
    modules = {
        m.name: import_module(f"hydrus_pivot.experiments.{m.name}")
        for m in pkgutil.iter_modules(experiments.__path__)
    }
    runnable = [name for name, module in modules.items() if hasattr(module, "run")]
    assert {"admittance", "compensation", "hover", "pivot"} <= set(runnable)
    for name in runnable:
        # The command's name is its module's, or the module name's first word when the module
        # says more (experiments.grasp_approach is `hydrus-pivot grasp`).
        command = modules[name].COMMAND
        assert command in found and command.name in (name, name.split("_")[0])
    # Then the campaign's commands (sweep, sweep-report), which run any of them.
    assert names[4 : 4 + len(runnable)] == [modules[n].COMMAND.name for n in sorted(runnable)]


@pytest.mark.parametrize("command", registry(), ids=lambda c: c.name)
def test_every_command_help_lists_its_flags_with_defaults(
    run_cli: RunCli, command: Command[object]
) -> None:
    r = run_cli(command.name, "--help")
    assert r.code == 0, r.err
    text = " ".join(r.out.split())  # argparse wraps long help lines
    # What the command does and what it writes.
    assert command.description and " ".join(command.description.split()) in text
    assert "Writes " in command.description or "writes no files" in command.description
    assert EXIT_CODES.splitlines()[0] in r.out
    flags = [a for a in _subparser(command)._actions if a.dest != "help"]
    assert flags
    for action in flags:
        for option in action.option_strings:
            assert option in text, option
        if action.default not in (None, False):
            assert f"default {action.default}" in text, action.option_strings
    for _, flag, action in (f for f in _numeric_flags() if f[0] == command.name):
        # Every real-valued flag says its unit (or that it has none), its default and range.
        help_text = " ".join((action.help or "").split())
        assert "(default " in help_text and " <= " in help_text.split("(default ")[1], flag
        if action.type.__name__ == "number":  # type: ignore[union-attr]
            assert re.search(r", (kg|N|m|s|deg|rad|dimensionless)[ ;,(]", help_text), flag
    # The shared groups' defaults come from the parameter objects.
    if Flags.BOX in command.flags:
        paper = hp.BoxParams.paper()
        assert f"box mass, kg (default the box's, the paper's {paper.mass};" in text
        assert f"dimensionless (default the box's, the paper's {paper.mu};" in text
    if Flags.ROBOT in command.flags:
        assert f"(default {hp.RobotParams.hydrus().n_links};" in text
    if Flags.OUT in command.flags:
        assert f"runs/{command.name}-<time>" in text and "--overwrite" in text


def test_top_level_help_lists_the_commands_and_the_exit_codes(run_cli: RunCli) -> None:
    r = run_cli("--help")
    assert r.code == 0
    for command in registry():
        assert command.name in r.out
    assert EXIT_CODES in r.out
    for code in ("0", "1", "2", "3", "130"):
        assert f"\n  {code}  " in EXIT_CODES


def test_a_command_takes_its_help_from_its_run_docstring() -> None:
    def _run(args: argparse.Namespace, ctx: object) -> None:
        """the one line

        What it does, over
        two lines."""

    c = Command("x", Flags(0), lambda p: None, _run, lambda r, a, c: None)  # type: ignore[arg-type]
    assert (c.help, c.description) == ("the one line", "What it does, over two lines.")
    given = Command("x", Flags(0), lambda p: None, _run, lambda r, a, c: None, help="h")  # type: ignore[arg-type]
    assert given.help == "h" and given.description.startswith("What it does")
    with pytest.raises(ValueError, match="'y': its run function has no docstring"):
        Command("y", Flags(0), lambda p: None, lambda a, c: None, lambda r, a, c: None)
    # Every registered command says what it does in both places.
    assert all(c.help and c.description for c in registry())


def test_run_with_flags_passes_the_flags_named_like_the_keywords(tmp_path: Path) -> None:
    from hydrus_pivot.commands import Context
    from hydrus_pivot.experiments.common import run_with_flags

    seen: dict[str, object] = {}

    class Saved:
        def save(self, out: Path, overwrite: bool = False) -> None:
            seen["saved"] = (out, overwrite)

    def fn(
        robot: str,
        *,
        seed: int = 0,
        noise: bool = True,
        height: float = 1.0,
        duration: float = 5.0,
        mode: str = "a",
    ) -> Saved:
        seen.update(
            robot=robot, seed=seed, noise=noise, height=height, duration=duration, mode=mode
        )
        return Saved()

    ctx = Context(hp.RobotParams(), hp.BoxParams(), seed=7, out=tmp_path, overwrite=True)
    # `robot` is positional: the --robot flag's path never reaches it; `duration` has no flag.
    args = argparse.Namespace(robot="r.toml", seed=7, no_noise=True, height=2.5, mode="b")
    run_with_flags(fn, args, ctx, "the robot", mode="given")  # type: ignore[arg-type]
    assert seen == {
        "robot": "the robot",
        "seed": 7,
        "noise": False,
        "height": 2.5,
        "duration": 5.0,
        "mode": "given",
        "saved": (tmp_path, True),
    }
