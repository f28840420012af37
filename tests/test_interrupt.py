"""Ctrl-C stops a long Rust call within about 100 ms (the waiting thread checks Python's signals
every 100 ms), and progress reaches a callback while it runs."""

from __future__ import annotations

import os
import signal
import threading
import time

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
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    t0 = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            world.run_flight(3000.0, keys)  # about 40 s of wall time if not stopped
    finally:
        timer.cancel()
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
