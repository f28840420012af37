"""Flight control: the 12-state HYDRUS CARE versus SciPy, and the closed-loop real-time factor.

CARE: the LQI design problem at q = π/2 and at a nearby shape (the gain-update case), solved by
hydrus_pivot (timed inside Rust, and from Python including the call) and by SciPy's
``solve_continuous_are`` + K = R⁻¹BᵀP. Closed loop: simulated seconds per wall second of the
hover experiment (physics, sensors, LQI at 1 kHz, position loop, gain updates at 15 Hz).
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.linalg import solve_continuous_are

import hydrus_pivot as hp
from hydrus_pivot import _core
from hydrus_pivot.experiments import hover

from common import Timing, table, timeit


def main() -> str:
    model = hp.RobotModel(hp.RobotParams.hydrus())
    q0 = [math.pi / 2] * 3
    d = _core.lqi_design(model, q0)
    near = _core.lqi_design(model, [q + 0.02 for q in q0])
    a, b, q, r = d["a"], d["b"], d["q"], d["r"]

    def scipy_solve() -> np.ndarray:
        p = solve_continuous_are(a, b, q, r)
        return np.linalg.solve(r, b.T @ p)

    assert np.abs(scipy_solve() - d["k"]).max() < 1e-6 * np.abs(d["k"]).max()
    cold = _core.time_care(a, b, q, r, repeats=300)
    warm = _core.time_care(
        near["a"], near["b"], near["q"], near["r"], warm_start=d["k"], repeats=300
    )
    rows = [
        Timing("hydrus_pivot CARE, warm start (gain update), in Rust", warm, warm, 300),
        Timing("hydrus_pivot CARE, cold start, in Rust", cold, cold, 300),
        timeit(
            "hydrus_pivot solve_care from Python (cold)",
            lambda: _core.solve_care(a, b, q, r),
            repeats=300,
        ),
        timeit("SciPy solve_continuous_are + K", scipy_solve, repeats=300),
    ]
    out = table("CARE for the 12-state HYDRUS LQI (4 inputs)", rows, unit="us")
    t0 = time.perf_counter()
    res = hover.run(duration=20.0)
    wall = time.perf_counter() - t0
    out += (
        f"\n\nClosed-loop hover, 20 s simulated: {res.metrics['wall_time_s'] * 1e3:.0f} ms in "
        f"Sim.run_flight, real-time factor {res.metrics['real_time_factor']:.0f}x "
        f"({wall * 1e3:.0f} ms with the experiment's set-up and metrics)."
    )
    return out


if __name__ == "__main__":
    print(main())
