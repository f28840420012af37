"""Env steps per second of ``HydrusPivot-v0`` at 100 Hz control (10 physics steps per env step).

Rows, each over one whole baseline episode of the default mission (zero residual, seed 0: the
ground phase, take-off, hover, the pivot and the release, 2,350 env steps = 23.5 s simulated):

- the Rust stepper alone (``PivotStepper.step``: one crossing per env step, no Python env);
- the single env (``gymnasium.make``: the stepper, reward, ending, info, the env checker's
  passive wrapper);
- the sync and async vector envs with 2 workers, and the native batched env
  (``vector_entry_point``: both worlds in one Rust call, rayon over the worlds), as env steps
  per second summed over the worlds;
- the native env with one world (the baseline of the batch's scaling);
- MuJoCo alone on ``bench_sim``'s grasped pivot scene, ``mj_step(nstep=10)`` per env step (the
  physics a MuJoCo-based env would pay at this rate, with nothing else);
- the physics and controller cost of one tick, from a ``Sim.run_mission`` of the same mission
  (what bounds every row: an env step is 10 ticks);
- gym-pybullet-drones' ``HoverAviary`` step (one Crazyflie, PyBullet at 240 Hz, 30 Hz
  control: 8 physics steps per env step, no contact), if it is installed. It is not on PyPI
  (``pip install gym-pybullet-drones`` finds no distribution); it installs from its GitHub
  repository (``pip install git+https://github.com/utiasDSL/gym-pybullet-drones``).

Each row gives the env steps per second and the real-time factor (simulated seconds per wall
second). The goal is ≥ 5,000 env steps/s for a single env (≥ 50× real time).
"""

from __future__ import annotations

import os
import time
import warnings
from typing import Any

import gymnasium as gym
import numpy as np

import hydrus_pivot as hp
import hydrus_pivot.envs
from hydrus_pivot.experiments import pivot

STEPS = 2350  # env steps per repeat: the baseline episode, 23.5 s simulated
REPEATS = 5
RATE = 100.0  # Hz


def _rate(fn: Any, steps: int) -> tuple[float, float]:
    """Best of REPEATS of ``steps`` calls of ``fn()``'s step function (a fresh reset each
    time): env steps per wall second and per CPU second of this process (all its threads; the
    async workers' processes are not counted)."""
    best, best_cpu = 0.0, 0.0
    for _ in range(REPEATS):
        step = fn()
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(steps):
            step()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        best, best_cpu = max(best, steps / wall), max(best_cpu, steps / max(cpu, 1e-9))
    return best, best_cpu


def _stepper() -> Any:
    env = hydrus_pivot.envs.HydrusPivotEnv()
    env.reset(seed=0)
    stepper = env._require()
    return stepper.step


def _single() -> Any:
    env = gym.make("HydrusPivot-v0")
    env.reset(seed=0)
    zero = np.zeros(4, dtype=np.float32)
    return lambda: env.step(zero)


def _vector(mode: str, n: int = 2) -> Any:
    vec = gym.make_vec("HydrusPivot-v0", num_envs=n, vectorization_mode=mode)
    vec.reset(seed=0)
    zero = np.zeros((n, 4), dtype=np.float32)
    return lambda: vec.step(zero)


def _mujoco_loop() -> Any:
    """MuJoCo alone on the grasped pivot scene of ``bench_sim`` (the same MJCF), one
    ``mj_step(..., nstep=10)`` from Python per env step: what a MuJoCo-based env's physics
    costs at this control rate, with nothing else."""
    import mujoco

    from bench_sim import mujoco_scene, scene

    m, d = mujoco_scene(*scene())
    return lambda: mujoco.mj_step(m, d, nstep=10)


def _hover_aviary() -> tuple[float, float] | None:
    try:
        from gym_pybullet_drones.envs.HoverAviary import HoverAviary  # type: ignore[import-not-found]
    except ImportError:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its float64 Box bounds warn
        env = HoverAviary()
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape)

    def fresh() -> Any:
        env.reset(seed=0)
        return lambda: env.step(action)

    rates = _rate(fresh, 200)
    env.close()
    return rates


def main() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    rows: list[tuple[str, tuple[float, float], bool]] = [
        ("Rust stepper alone (PivotStepper.step)", _rate(_stepper, STEPS), True),
        ("single env (gymnasium.make)", _rate(_single, STEPS), True),
    ]
    for mode, name in (
        ("sync", "sync vector env, 2 envs"),
        ("async", "async vector env, 2 workers"),
        ("vector_entry_point", "native batched env, 2 worlds per Rust call"),
    ):
        wall, cpu = _rate(lambda m=mode: _vector(m), STEPS)
        rows.append((name, (2 * wall, 2 * cpu), mode != "async"))
    one = _rate(lambda: _vector("vector_entry_point", 1), STEPS)
    rows.append(("native batched env, 1 world", one, True))
    mj = _rate(lambda: _mujoco_loop(), STEPS)
    rows.append(("MuJoCo alone, same scene: mj_step(nstep=10) per env step", mj, True))
    run = pivot.run(seed=0)
    ticks = run.metrics["sim_duration_s"] / hp.SimParams().dt
    tick_us = run.metrics["wall_time_s"] / ticks * 1e6
    per_call = 1e6 / (10 * tick_us)
    rows.append(
        ("whole mission in one Rust call (Sim.run_mission), per 10 ticks", (per_call, 0.0), False)
    )
    hover = _hover_aviary()
    lines = [
        "### HydrusPivot-v0 env steps per second (100 Hz control, 10 physics steps each)",
        "",
        "| implementation | env steps/s | µs per env step | × real time | env steps per CPU s |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, (rate, cpu), has_cpu in rows:
        per_cpu = f"{cpu:,.0f}" if has_cpu else "n/a"
        lines.append(f"| {name} | {rate:,.0f} | {1e6 / rate:.0f} | {rate / RATE:.1f} | {per_cpu} |")
    if hover is None:
        lines.append(
            "| gym-pybullet-drones HoverAviary | not installed (not on PyPI: install it from "
            "its GitHub repository) | | | |"
        )
    else:
        # HoverAviary's default control rate is 30 Hz.
        rate, cpu = hover
        lines.append(
            f"| gym-pybullet-drones HoverAviary (30 Hz control) | {rate:,.0f} | "
            f"{1e6 / rate:.0f} | {rate / 30.0:.1f} | {cpu:,.0f} |"
        )
    by = {name: rate for name, (rate, _), _ in rows}
    native2 = by["native batched env, 2 worlds per Rust call"]
    lines += [
        "",
        f"Native batched env, 2 worlds over 1 world: {native2 / one[0]:.2f}× "
        f"(goal ≥ 1.8× on 2 cores); over the single env: "
        f"{native2 / by['single env (gymnasium.make)']:.2f}×. Single env over the MuJoCo-only "
        f"loop: {by['single env (gymnasium.make)'] / mj[0]:.2f}× (goal ≥ 1.0×).",
        "",
        f"One physics tick (rapier step, sensors, mission controller, recording) costs "
        f"{tick_us:.0f} µs over the whole mission: 10 ticks, {10 * tick_us:.0f} µs, are the "
        "floor of an env step (the mission run also records every 10th step). "
        f"Load average at the start: {load:.1f} on {os.cpu_count()} cores "
        "(wall rates on a shared machine are lower bounds; the CPU-second column is this "
        "process's own cost). Goal: ≥ 5,000 env steps/s (≥ 50× real time) for a single env.",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    print(main())
