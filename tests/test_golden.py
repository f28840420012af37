"""Golden digests: reference runs pinned to the bit.

Each case below runs a piece of the public API on fixed inputs and reduces every array it
returns to a SHA-256 digest of its dtype, shape and bytes. ``tests/golden/digests.json`` holds
the digests of the code they were taken from; the test reruns every case and fails, naming the
case and the arrays, when a single bit of any array differs. A refactor that must not change
behaviour keeps them unchanged; a change that is meant to alter results regenerates them on
purpose and says why in its commit:

    make golden        # .venv/bin/python tests/test_golden.py --write

Arrays that measure the machine rather than the physics (the planner's ``solve_time``, s) are
left out by name in :data:`NOT_DIGESTED`.

The digests hold for one platform and CPU family (x86-64 with FMA, CPython's numpy): the
trajectories are bit-for-bit deterministic for a seed on one machine; across processors only
the grid evaluator's fused multiply-adds may round differently (docs/architecture.md §7).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import hydrus_pivot as hp
from hydrus_pivot import _core

#: Where the digests live.
DIGESTS = Path(__file__).parent / "golden" / "digests.json"

#: Array names that are timings (wall clock), never digested.
NOT_DIGESTED = frozenset({"solve_time"})


def digest(a: Any) -> str:
    """SHA-256 of an array's dtype, shape and C-order bytes (strings: their UTF-8 JSON)."""
    h = hashlib.sha256()
    arr = np.asarray(a)
    if arr.dtype.kind in "OUS":
        h.update(b"json:")
        h.update(json.dumps(arr.tolist(), sort_keys=True).encode())
    else:
        h.update(arr.dtype.str.encode())
        h.update(repr(arr.shape).encode())
        h.update(np.ascontiguousarray(arr).tobytes())
    return h.hexdigest()


def digests(arrays: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    """Digests of every array-valued entry of ``arrays`` (nested mappings flattened with
    ``/``), by name, sorted."""
    out: dict[str, str] = {}
    for name, value in arrays.items():
        key = f"{prefix}{name}"
        if name in NOT_DIGESTED:
            continue
        if isinstance(value, Mapping):
            out.update(digests(value, key + "/"))
        elif isinstance(value, np.ndarray):
            out[key] = digest(value)
        elif (
            isinstance(value, list | tuple)
            and value
            and all(isinstance(v, int | float | str | bool) for v in value)
        ):
            out[key] = digest(np.asarray(value))
    return dict(sorted(out.items()))


def _plan_arrays(plan: hp.PivotPlan) -> dict[str, Any]:
    return {name: getattr(plan, name) for name in plan._ARRAYS}


def case_plan_pivot() -> dict[str, str]:
    """The paper's box, Clarabel and the exact solver."""
    box = hp.BoxParams.paper()
    out = digests(_plan_arrays(hp.plan_pivot(box)), "clarabel/")
    out |= digests(_plan_arrays(hp.plan_pivot(box, solver="exact")), "exact/")
    return out


def case_plan_pivot_multi() -> dict[str, str]:
    """Two grasps on a 2 kg box on the ground, each within a quad's thrust envelope."""
    robot = hp.RobotParams.hydrus()
    box = hp.BoxParams.paper().replace(mass=2.0)
    w = hp.PlannerWeights()
    weight = 3.2 * robot.gravity
    plan = _core.plan_pivot_multi(
        robot,
        box,
        [[box.length - 0.05, box.height / 2], [0.90, box.height - 0.02]],
        [[0.0, -weight, 80.0], [0.0, -weight, 80.0]],
        None,
        "ground",
        [0.0, 0.0],
        None,
        None,
        box.mu,
        1.0,
        w.v_eps,
        w.w_r,
        w.w_delta,
        "zero",
        3.0,
        0.0,
        0.0,
        "clarabel",
        0.01,
        16,
    )
    return digests(plan)


def case_optimize_grasp() -> dict[str, str]:
    """The grasp the pivot mission flies: the paper's box, every plan step."""
    robot = hp.RobotParams.hydrus()
    box = hp.BoxParams.paper()
    plan = hp.plan_pivot(box, robot=robot, squeeze_safety=3.0)
    g = hp.optimize_grasp(robot, box, plan, load_case="all")
    cands = {k: v for k, v in g.candidates.items() if k != "reason"}
    reasons = np.asarray(g.candidates["reason"], dtype=str)
    return digests({"q_best": g.q_best, "candidates": cands, "reason": reasons})


def _run_arrays(result: Any) -> dict[str, str]:
    out = digests(result.trajectories)
    if result.plan is not None:
        out |= digests(_plan_arrays(result.plan), "plan/")
    if result.grasp is not None:
        out["grasp/q"] = digest(np.asarray(result.grasp["q"]))
    return dict(sorted(out.items()))


def case_pivot_default() -> dict[str, str]:
    """``hydrus-pivot pivot`` on its defaults (seed 0, downwash and noise on)."""
    from hydrus_pivot.experiments import pivot

    return _run_arrays(pivot.run())


def case_pivot_believed_box() -> dict[str, str]:
    """The robot believes the box 3 cm longer and 20 % heavier than it is (the estimator
    re-plans), seed 1."""
    from hydrus_pivot.experiments import pivot

    box = hp.BoxParams.paper()
    belief = box.replace(length=box.length + 0.03, mass=box.mass * 1.2)
    return _run_arrays(pivot.run(box=box, box_model=belief, seed=1))


def case_cooperative_ground() -> dict[str, str]:
    """Two quads pivot a 2 kg box on the ground (seed 0)."""
    from hydrus_pivot.experiments import cooperative

    return _run_arrays(cooperative.run(mode="ground"))


def case_cooperative_air() -> dict[str, str]:
    """Two quads pivot the paper's box (0.8 kg) in the air (seed 0)."""
    from hydrus_pivot.experiments import cooperative

    return _run_arrays(cooperative.run(mode="air"))


def case_env_episode() -> dict[str, str]:
    """``HydrusPivot-v0``: 400 steps (4 s) of seeded random residual actions after a
    reset with seed 7, then zero actions until the episode ends or 3,000 steps."""
    from hydrus_pivot.envs import HydrusPivotEnv

    env = HydrusPivotEnv()
    obs, _ = env.reset(seed=7)
    rng = np.random.default_rng(7)
    observations, rewards, flags = [obs], [], []
    for k in range(3000):
        action = rng.uniform(-1, 1, 4) * 0.3 if k < 400 else np.zeros(4)
        obs, reward, terminated, truncated, _ = env.step(action.astype(np.float32))
        observations.append(obs)
        rewards.append(reward)
        flags.append((terminated, truncated))
        if terminated or truncated:
            break
    return digests(
        {
            "observation": np.asarray(observations),
            "reward": np.asarray(rewards, dtype=np.float64),
            "flags": np.asarray(flags, dtype=bool),
        }
    )


def case_compensation() -> dict[str, str]:
    """The paper's experiment (a): a 0.5 kg payload bar attached at 5 s and released at 15 s,
    with and without the wrench compensation."""
    from hydrus_pivot.experiments import compensation

    return _run_arrays(compensation.run())


def case_admittance() -> dict[str, str]:
    """The paper's experiment (b): two pushes on the held bar under admittance."""
    from hydrus_pivot.experiments import admittance

    return _run_arrays(admittance.run())


def case_hover() -> dict[str, str]:
    """Hover with a transformation between two shapes (LQI gain updates on the way)."""
    from hydrus_pivot.experiments import hover

    return _run_arrays(hover.run(transform_to=[1.2, 1.2, 1.2]))


def case_lift() -> dict[str, str]:
    """Lifting a 0.5 kg box grasped at its CoM."""
    from hydrus_pivot.experiments import lift

    return _run_arrays(lift.run(box=hp.BoxParams.paper().replace(mass=0.5)))


def case_sim_probes() -> dict[str, str]:
    """The validation probe holding the box on its edge at 30°, an open-loop replay, and the
    engine's read-backs of the default world."""
    robot = hp.RobotParams.hydrus()
    box = hp.BoxParams.paper()
    far = [3.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    held = hp.Sim(robot, box, robot_pose=far, box_pose=hp.box_pose_on_edge(box, np.radians(30)))
    hold = held.hold_box(np.radians(30), 2.0, [60.0, 30.0, 4.0], 1500, record_every=5)
    world = hp.Sim(robot, box, robot_pose=far)
    n = robot.n_links
    steps = 800
    thrust = np.full((steps, n), 9.0)
    thrust[:200] = 0.0
    replay = world.run_open_loop(thrust, np.full(n - 1, 1.2), record_every=4)
    reads: dict[str, Any] = {"state": world.state()}
    for body in [*range(n), "box"]:
        mp = world.mass_properties(body)
        reads[f"mass_{body}"] = {k: np.asarray(v, dtype=np.float64) for k, v in mp.items()}
    colliders = world.colliders()
    for i, c in enumerate(colliders):
        reads[f"collider_{i}"] = {
            k: np.asarray(v, dtype=np.float64)
            for k, v in c.items()
            if isinstance(v, list | tuple | float | np.ndarray) and k != "shape"
        }
    out = digests(hold, "hold/") | digests(replay, "replay/") | digests(reads)
    out["colliders/shape"] = digest(np.asarray([str(c["shape"]) for c in colliders]))
    return out


def case_grid_evaluation() -> dict[str, str]:
    """The free-grid evaluator on a 0.1 rad lattice of quad shapes (its vectorised kernel) and
    on 2,000 random hexa shapes (the model's row path)."""
    quad = hp.RobotModel(hp.RobotParams.hydrus())
    axis = np.arange(-1.55, 1.56, 0.1)
    q = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    out = digests(quad.evaluate_grid(q), "quad/")
    hexa = hp.RobotModel(hp.RobotParams.from_toml(_data("hydrus_hexa.toml")))
    qh = np.random.default_rng(3).uniform(-1.5, 1.5, (2000, 5))
    return out | digests(hexa.evaluate_grid(qh), "hexa/")


def _data(name: str) -> str:
    from importlib.resources import files

    return str(files("hydrus_pivot") / "data" / name)


#: Every case, by name.
CASES: dict[str, Callable[[], dict[str, str]]] = {
    "plan_pivot": case_plan_pivot,
    "plan_pivot_multi": case_plan_pivot_multi,
    "optimize_grasp": case_optimize_grasp,
    "pivot_default": case_pivot_default,
    "pivot_believed_box": case_pivot_believed_box,
    "cooperative_ground": case_cooperative_ground,
    "cooperative_air": case_cooperative_air,
    "env_episode": case_env_episode,
    "compensation": case_compensation,
    "admittance": case_admittance,
    "hover": case_hover,
    "lift": case_lift,
    "sim_probes": case_sim_probes,
    "grid_evaluation": case_grid_evaluation,
}


def _stored() -> dict[str, dict[str, str]]:
    data: dict[str, dict[str, str]] = json.loads(DIGESTS.read_text())
    return data


def test_every_case_has_stored_digests() -> None:
    assert set(_stored()) == set(CASES), "regenerate with `make golden`"


@pytest.mark.parametrize("name", list(CASES))
def test_golden_digests_are_unchanged(name: str) -> None:
    want = _stored()[name]
    got = CASES[name]()
    assert got, f"case {name} digested no array"
    missing = sorted(set(want) - set(got))
    added = sorted(set(got) - set(want))
    changed = sorted(k for k in set(want) & set(got) if want[k] != got[k])
    assert not (missing or added or changed), (
        f"{name}: {len(changed)} arrays changed {changed[:12]}, missing {missing[:12]}, "
        f"new {added[:12]}; if the change is intended, regenerate with `make golden` and say "
        "why in the commit"
    )


def test_digest_sees_a_single_bit() -> None:
    a = np.linspace(0.0, 1.0, 7)
    b = a.copy()
    b.view(np.uint64)[3] ^= 1
    assert digest(a) != digest(b)
    assert digest(a) != digest(a.reshape(7, 1))
    assert digest(a) != digest(a.astype(np.float32))


def main(argv: list[str] | None = None) -> int:
    """``--write``: run every case (or those named) and store their digests."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", action="store_true", help="store the digests (else compare)")
    p.add_argument("cases", nargs="*", help="only these cases (default: all)")
    args = p.parse_args(argv)
    names = args.cases or list(CASES)
    stored = _stored() if DIGESTS.exists() else {}
    bad = 0
    for name in names:
        got = CASES[name]()
        same = stored.get(name) == got
        print(f"{name}: {len(got)} arrays, {'unchanged' if same else 'CHANGED'}")
        bad += not same
        stored[name] = got
    if args.write:
        DIGESTS.parent.mkdir(exist_ok=True)
        ordered = {k: stored[k] for k in CASES if k in stored}
        DIGESTS.write_text(json.dumps(ordered, indent=1) + "\n")
        print(f"wrote {DIGESTS}")
        return 0
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
