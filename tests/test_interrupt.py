"""Ctrl-C stops a long Rust call within about 100 ms (the waiting thread checks Python's signals
every 100 ms), and progress reaches a callback while it runs."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import hydrus_pivot as hp


def _hover_world() -> tuple[hp.Sim, list[dict[str, object]]]:
    robot = hp.RobotParams.hydrus(end_effectors=False)
    q = robot.default_shape()
    c = hp.RobotModel(robot).at(q)
    world = hp.Sim(robot, None, q0=q, robot_pose=[0.0, 0.0, 1.0])
    world.set_rotor_state(c.hover_thrust)
    cog = (np.asarray(c.cog) + np.array([0.0, 0.0, 1.0])).tolist()
    return world, [{"time": 0.0, "position": cog, "yaw": 0.0, "joints": q}]


def test_sigint_stops_a_long_flight_promptly() -> None:
    world, keys = _hover_world()
    # Python's own Ctrl-C handler, whatever this process inherited: a test run started in the
    # background of a shell without job control inherits SIGINT ignored, and then Python never
    # sees it (nor should a run stop on it).
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    t0 = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            world.run_flight(3000.0, keys)  # about 40 s of wall time if not stopped
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, inherited)
    elapsed = time.perf_counter() - t0
    assert elapsed < 0.5 + 1.0, f"stopped {elapsed - 0.5:.2f} s after SIGINT"
    # The world is still usable: it stopped where the run was interrupted.
    assert 0.0 < world.time < 3000.0


def test_progress_reaches_the_callback() -> None:
    world, keys = _hover_world()
    seen: list[tuple[int, int]] = []
    world.run_flight(1.5, keys, progress=lambda done, total: seen.append((done, total)))
    assert seen, "no progress reported"
    done, total = seen[-1]
    assert total == 1500 and done == 1500
    assert all(d <= t for d, t in seen)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)


def test_an_exception_in_the_callback_stops_the_run() -> None:
    world, keys = _hover_world()

    def boom(done: int, total: int) -> None:
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        world.run_flight(30.0, keys, progress=boom)
    assert world.time < 30.0


def test_sigint_to_a_long_cli_hover_exits_130_within_a_second(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = _long_hover(out)
    try:
        time.sleep(4.0)  # interpreter start-up, imports and well into the flight
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        t0 = time.perf_counter()
        stdout, stderr = proc.communicate(timeout=30)
        elapsed = time.perf_counter() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert elapsed < 1.0, f"exited {elapsed:.2f} s after SIGINT"
    assert stderr.strip().splitlines() == ["hydrus-pivot: interrupted"], stderr
    assert "Traceback" not in stderr and stdout == ""
    # Nothing that looks like a finished run is left behind.
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == []


def _long_hover(out: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hydrus_pivot.cli",
            "hover",
            "--duration",
            "1000",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_sigterm_is_handled_as_sigint_exit_143_and_nothing_left(tmp_path: Path) -> None:
    """SIGTERM (kill, a scheduler) ends the run as Ctrl-C does: one line, exit 143, and no
    hidden temporary folder left beside the run folder."""
    out = tmp_path / "run"
    proc = _long_hover(out)
    try:
        time.sleep(4.0)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, stderr
    assert stderr.strip().splitlines() == ["hydrus-pivot: terminated"], stderr
    assert stdout == "" and "Traceback" not in stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [], "a partial folder was left"


def test_stale_partial_folders_of_dead_processes_are_removed(tmp_path: Path) -> None:
    """A run killed outright (kill -9) leaves its hidden folder; the next run into the same
    folder removes it, and keeps one of a process that is still running."""
    from hydrus_pivot.rundir import run_dir

    out = tmp_path / "run"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".run.partial-{dead.pid}-1"
    stale.mkdir()
    (stale / "metrics.json").write_text("{}")
    live = tmp_path / f".run.partial-{os.getppid()}-2"
    live.mkdir()
    with run_dir(out) as tmp:
        (tmp / "a.txt").write_text("a")
    assert not stale.exists(), "the dead process's folder was kept"
    assert live.exists(), "a running process's folder was removed"
    assert (out / "a.txt").read_text() == "a"


def test_an_interrupt_after_the_run_folder_is_complete_changes_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Ctrl-C (or SIGTERM) while the report is being made, once the run folder is written, is
    ignored: the report is printed and the exit code is the run's, not 130."""
    from hydrus_pivot import cli
    from hydrus_pivot.commands import builtin

    summary = builtin.PLAN.summary

    def late(*args: object) -> object:
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)  # the signals are delivered to this (the main) thread
        return summary(*args)  # type: ignore[arg-type]

    plan = builtin.PLAN.__class__(**{**builtin.PLAN.__dict__, "summary": late})
    monkeypatch.setattr(builtin, "BUILTIN", [builtin.MODEL, plan, builtin.OPTIMIZE])
    monkeypatch.setattr(cli, "BUILTIN", [builtin.MODEL, plan, builtin.OPTIMIZE])
    before = signal.getsignal(signal.SIGINT)
    code = cli.main(["plan", "--out", str(tmp_path / "plan")])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "Pivot force plan" in captured.out and captured.err == ""
    assert (tmp_path / "plan" / "plan.npz").exists()
    assert signal.getsignal(signal.SIGINT) is before  # restored after an in-process call


def test_progress_bar_only_on_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    import io

    from hydrus_pivot import progress

    piped = io.StringIO()
    monkeypatch.setattr(sys, "stderr", piped)
    with progress.progress_bar("quiet") as cb:
        assert cb is None
    assert piped.getvalue() == ""

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty = Terminal()
    monkeypatch.setattr(sys, "stderr", tty)
    monkeypatch.setattr(progress, "DELAY_S", 0.0)
    with progress.progress_bar("flight") as cb:
        assert cb is not None
        cb(500, 1000)
        cb(1000, 1000)
    assert "flight" in tty.getvalue() and "1.00k/1.00k" in tty.getvalue()
    monkeypatch.setenv("HYDRUS_PIVOT_PROGRESS", "0")
    with progress.progress_bar("silenced") as cb:
        assert cb is None
