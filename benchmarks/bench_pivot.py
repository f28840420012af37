"""The pivoting mission's real-time factor, and where its time goes.

The default mission (paper box, downwash and noise on, seed 0) is flown by ``Sim.run_mission``:
physics at 1 kHz, sensors, the mission state machine, admittance, the flight controller with
gain updates at the mocap rate, and the recording of every step. Side by side on the same scene
and the same number of steps:

- physics only: the same world replayed open loop with the mission's recorded thrust and joint
  commands (rapier, actuators, downwash, ground effect, sensors, recording — no controller);
- the controller's share is what the mission costs beyond the replay.

The issue's goal is a real-time factor ≥ 50 (a 30 s mission in ≤ 0.6 s wall) on 2 cores.
"""

from __future__ import annotations

import time

import numpy as np

import hydrus_pivot as hp
from hydrus_pivot.experiments import pivot
from hydrus_pivot.geometry import grasp_placement

from common import Timing, table

REPEATS = 3


def main() -> str:
    runs = [pivot.run(seed=0) for _ in range(REPEATS)]
    walls = [r.metrics["wall_time_s"] for r in runs]
    m = runs[0].metrics
    traj = runs[0].trajectories["mission"]
    sim_s = m["sim_duration_s"]
    dt = hp.SimParams().dt
    steps = round(sim_s / dt)
    every = round((traj["time"][1] - traj["time"][0]) / dt)  # the mission records every k-th step

    robot, box = hp.RobotParams.hydrus(), hp.BoxParams.paper()
    assert runs[0].grasp is not None, "the pivot run records its grasp"
    q = runs[0].grasp["q"]
    pose = grasp_placement(hp.RobotModel(robot), q, box)
    thrust = np.repeat(traj["thrust_cmd"], every, axis=0)[:steps]
    joints = np.repeat(traj["joint_angle"], every, axis=0)[:steps]
    physics = []
    for _ in range(REPEATS):
        world = hp.Sim(robot, box, hp.SimParams(seed=0), q0=q, robot_pose=pose)
        t0 = time.perf_counter()
        world.run_open_loop(thrust, joints, record_every=every)
        physics.append(time.perf_counter() - t0)

    def timing(name: str, samples: list[float]) -> Timing:
        return Timing(name, float(np.median(samples)), min(samples), len(samples))

    rows = [
        timing("mission: physics + sensors + controller + recording", walls),
        timing("physics + sensors + recording only (open-loop replay)", physics),
    ]
    out = table(
        f"Default pivoting mission, {sim_s:.1f} s simulated ({steps} steps of {dt * 1e3:g} ms)",
        rows,
        unit="ms",
        per=steps // 1000,
        per_name="1000 steps",
    )
    rtf = sim_s / float(np.median(walls))
    share = float(np.median(physics)) / float(np.median(walls))
    out += (
        f"\n\nReal-time factor {rtf:.1f}x (goal ≥ 50x); a 30 s mission takes "
        f"{30.0 / rtf:.2f} s wall (goal ≤ 0.6 s). The open-loop replay (which drifts away from "
        f"the mission, so its contacts differ) costs {share:.0%} of the mission: the physics "
        "step dominates, the controller is the small rest."
    )
    return out


if __name__ == "__main__":
    print(main())
