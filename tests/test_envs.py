"""The Gymnasium environment ``HydrusPivot-v0``: API conformance, determinism, the zero
residual against the mission it must reproduce, the baseline against a random policy, the
randomisation ranges, the vector envs and the Rerun recording.

Independent references: Gymnasium's own ``check_env``; ``experiments.pivot.run`` (the mission
flown in one Rust call, not through the stepper); the sync vector env (plain Python stepping)
for the native batched one; the requested ranges for the randomised draws.
"""

from __future__ import annotations

import math
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hydrus_pivot as hp
import hydrus_pivot.envs as envs
from hydrus_pivot.envs import HydrusPivotEnv, rollout
from hydrus_pivot.experiments import pivot


def _check(env: gym.Env[Any, Any]) -> None:
    """``check_env`` with every warning it emits turned into a failure."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)


@pytest.mark.parametrize("mode", ["residual", "setpoint"])
def test_check_env_passes_for_both_action_modes(mode: str) -> None:
    env = gym.make("HydrusPivot-v0", action_mode=mode)
    _check(env.unwrapped)
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    assert env.action_space.shape == ((4,) if mode == "residual" else (4 + 3,))


def test_check_env_passes_for_the_dict_observation() -> None:
    env = HydrusPivotEnv(observation_mode="dict")
    _check(env)
    obs, _ = env.reset(seed=0)
    assert set(obs) == {name for name, _ in envs.spaces.observation_layout(env.robot)}


def test_observation_holds_no_true_state_and_info_does() -> None:
    """The observation is the sensors' view: with noise on, the mocap position differs from
    the true baselink position, and the true box angle is only in ``info``."""
    env = HydrusPivotEnv()
    env.reset(seed=3)
    for _ in range(50):
        obs, _, _, _, info = env.step(np.zeros(4))
    layout = dict(envs.spaces.observation_layout(env.robot))
    assert "box_angle" not in layout and "box_angle" in info
    assert info["phase"] in hp._core.PHASES
    # One entry per phase of a mission that starts grasped (the first ones of PHASES).
    phase = obs[-layout["phase"] :]
    assert phase.sum() == 1.0 and hp._core.PHASES[int(np.argmax(phase))] == info["phase"]


def _fly_setpoint(rise: float) -> tuple[float, float, dict[str, Any]]:
    """Box angle and CoG rise (true) after 3.5 s holding the grasp set point raised by ``rise``."""
    env = HydrusPivotEnv(action_mode="setpoint")
    env.reset(seed=0)
    target = env.grasp_setpoint()
    z0 = target[2]
    target[2] += rise
    action = env.setpoint_action(target)
    for _ in range(350):  # ground 0.5 s, then the take-off
        _, _, term, trunc, info = env.step(action)
        assert not (term or trunc), info["failure"]
    return math.degrees(float(info["box_angle"][0])), float(info["robot_com"][2]) - z0, info


def test_setpoint_mode_follows_the_commanded_set_point() -> None:
    """Holding the ground set point keeps the box flat, where the mission alone would have
    turned it to its 8° take-off angle by now; a set point 10 cm higher lifts the grasped end
    (and the box turns about its edge)."""
    flat, rise, _ = _fly_setpoint(0.0)
    assert abs(flat) < 1.0 and abs(rise) < 0.02
    env = HydrusPivotEnv()
    env.reset(seed=0)
    for _ in range(350):
        _, _, _, _, mission = env.step(np.zeros(4))
    assert math.degrees(float(mission["box_angle"][0])) > 5.0
    lifted, rise, _ = _fly_setpoint(0.10)
    assert lifted > 3.0 and rise > 0.05
    env = HydrusPivotEnv(action_mode="setpoint")
    env.reset(seed=0)
    with pytest.raises(hp.InvalidParamsError, match="setpoint"):
        env.setpoint_action([0.0, 0.0])


def test_same_seed_and_actions_give_identical_episodes() -> None:
    def rollout(seed: int) -> tuple[np.ndarray, np.ndarray]:
        env = HydrusPivotEnv(randomize={"box_mu": (0.4, 0.6), "noise_scale": (0.5, 1.5)})
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(42)
        observations, rewards = [obs], []
        for _ in range(120):
            obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 4))
            observations.append(obs)
            rewards.append(r)
            assert not (term or trunc)
        return np.array(observations), np.array(rewards)

    o1, r1 = rollout(7)
    o2, r2 = rollout(7)
    assert o1.tobytes() == o2.tobytes() and r1.tobytes() == r2.tobytes()
    o3, _ = rollout(8)
    assert o3.tobytes() != o1.tobytes()


@pytest.mark.slow
def test_zero_residual_reproduces_the_pivot_mission() -> None:
    """Stepped at 100 Hz with zero residuals, the env flies ``pivot.run(seed=s)``: the same
    final box angle and the same worst force error (both to 1e-9; in fact bit for bit)."""
    seed = 2
    reference = pivot.run(seed=seed).metrics
    env = HydrusPivotEnv(full_mission=True, time_limit=80.0)
    env.reset(seed=seed)
    worst, steps = 0.0, 0
    while True:
        _, _, term, trunc, info = env.step(np.zeros(4))
        steps += 1
        if info["phase"] == "pivot" and info["force_error"] is not None:
            worst = max(worst, info["force_error"])
        if term or trunc:
            break
    assert term and info["success"] and reference["success"]
    angle = math.degrees(float(info["box_angle"][0]))
    assert abs(angle - reference["final_box_angle_deg"]) <= 1e-9
    assert abs(worst - reference["max_force_error_n"]) <= 1e-9
    assert abs(info["sim_time"] - reference["sim_duration_s"]) <= 1e-9


@pytest.mark.slow
def test_random_policy_does_worse_than_the_baseline() -> None:
    env = HydrusPivotEnv(time_limit=30.0)
    rng = np.random.default_rng(0)
    seeds = range(5)
    baseline = [rollout(env, s, lambda: np.zeros(4)) for s in seeds]
    random = [rollout(env, s, lambda: rng.uniform(-1, 1, 4)) for s in seeds]
    base_rate = np.mean([ok for _, ok in baseline])
    random_rate = np.mean([ok for _, ok in random])
    assert base_rate == 1.0, baseline  # the model-based controller pivots every seed
    assert random_rate < base_rate, random
    assert max(r for r, _ in random) < min(r for r, _ in baseline)


def test_randomisation_draws_inside_the_ranges() -> None:
    ranges = {
        "box_mass": (0.5, 0.8),
        "box_mu": (0.4, 0.7),
        "downwash_gain": (0.5, 1.5),
        "noise_scale": (0.0, 2.0),
        "belief_length_error": (-0.02, 0.02),
        "push_force": (1.0, 2.0),
        "push_time": (5.0, 6.0),
    }
    env = HydrusPivotEnv(randomize=ranges)
    nominal = hp.SimParams()
    seen = []
    for seed in range(3):
        _, info = env.reset(seed=seed)
        f = info["factors"]
        assert set(f) == set(ranges)
        for k, (lo, hi) in ranges.items():
            assert lo <= f[k] <= hi, (k, f[k])
        ep = env._episode
        assert ep is not None
        assert ep.box.mass == f["box_mass"] and ep.box.mu == f["box_mu"]
        assert ep.sim.downwash_gain == f["downwash_gain"] and ep.sim.seed == seed
        assert ep.sim.gyro_noise == pytest.approx(nominal.gyro_noise * f["noise_scale"])
        assert ep.box_model is not None
        assert ep.box_model.length - ep.box.length == pytest.approx(f["belief_length_error"])
        (push,) = ep.pushes
        assert np.hypot(*push["force"][:2]) == pytest.approx(f["push_force"])
        assert push["start"] == f["push_time"]
        seen.append(f["box_mass"])
    assert len(set(seen)) == 3
    # Options replace the constructor's ranges for one episode.
    _, info = env.reset(seed=0, options={"randomize": {"box_mass": (0.6, 0.6)}})
    assert info["factors"] == {"box_mass": 0.6}


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"randomize": {"box_mass": (-1.0, 0.5)}}, "randomize.box_mass"),
        ({"randomize": {"box_mu": (0.8, 0.2)}}, "lo <= hi"),
        ({"randomize": {"box_colour": (0, 1)}}, "unknown factor"),
        ({"randomize": {"push_force": (math.nan, 1.0)}}, "randomize.push_force"),
        ({"action_mode": "torque"}, "action_mode"),
        ({"control_rate": 300.0}, "control_rate"),
        ({"time_limit": -1.0}, "time_limit"),
        ({"residual_scale": (1.0, 1.0, -1.0, 1.0)}, "residual_scale"),
        ({"box": {"mass": 0.5}}, "box"),
        ({"mission": {"pivot_rate_deg": -1.0}}, "pivot_rate_deg"),
    ],
)
def test_bad_arguments_are_clear_errors_at_construction(
    kwargs: dict[str, Any], message: str
) -> None:
    with pytest.raises(hp.InvalidParamsError, match=message):
        HydrusPivotEnv(**kwargs)


def test_bad_actions_and_options_are_clear_errors() -> None:
    env = HydrusPivotEnv()
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(4))
    env.reset(seed=0)
    with pytest.raises(hp.InvalidParamsError, match="action"):
        env.step(np.array([0.0, math.nan, 0.0, 0.0]))
    with pytest.raises(hp.InvalidParamsError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(hp.InvalidParamsError, match=r"outside the action space \[-1, 1\]"):
        env.step(np.full(4, 100.0))
    env.step(np.full(4, np.float32(1.0) + np.float32(1e-7)))  # float32 rounding is accepted
    with pytest.raises(hp.InvalidParamsError, match="options"):
        env.reset(options={"colour": 1})


def test_vector_envs_step_as_the_single_env() -> None:
    """sync, async and the native batched env: the same seeds and actions give the same
    observations and rewards (the native one in one Rust call per step)."""
    rng = np.random.default_rng(5)
    actions = rng.uniform(-1, 1, (40, 2, 4))
    results = {}
    for mode in ("sync", "async", "vector_entry_point"):
        vec = gym.make_vec("HydrusPivot-v0", num_envs=2, vectorization_mode=mode)
        obs, _ = vec.reset(seed=11)
        observations, rewards = [obs], []
        for a in actions:
            obs, r, _, _, info = vec.step(a)
            assert vec.observation_space.contains(obs.astype(np.float32))
            observations.append(obs)
            rewards.append(r)
        assert info["box_angle"].shape == (2, 1)
        vec.close()
        results[mode] = (np.array(observations), np.array(rewards, dtype=np.float64))
    for mode in ("async", "vector_entry_point"):
        assert np.array_equal(results[mode][0], results["sync"][0]), mode
        assert np.array_equal(results[mode][1], results["sync"][1]), mode
    native = envs.HydrusPivotVectorEnv(num_envs=2)
    assert isinstance(native.envs[0], HydrusPivotEnv)
    _check(native.envs[0])


def test_native_vector_env_autoresets_on_the_next_step() -> None:
    vec = envs.HydrusPivotVectorEnv(num_envs=2, time_limit=0.05)
    vec.reset(seed=0)
    for _ in range(5):  # 0.05 s at 100 Hz
        _, _, _, truncated, _ = vec.step(np.zeros((2, 4)))
    assert truncated.all()
    _, rewards, terminated, truncated, info = vec.step(np.zeros((2, 4)))
    assert not (terminated.any() or truncated.any()) and (rewards == 0).all()
    assert (info["sim_time"] == 0.0).all()


def _same_info(a: dict[str, Any], b: dict[str, Any], where: str) -> None:
    """Two vector infos hold the same keys, dtypes, shapes and values (nested dicts too)."""
    assert a.keys() == b.keys(), where
    for key, x in a.items():
        y = b[key]
        if isinstance(x, dict):
            _same_info(x, y, f"{where}/{key}")
            continue
        assert x.dtype == y.dtype and x.shape == y.shape, f"{where}/{key}"
        if x.dtype == object:
            assert all((p is None and q is None) or p == q for p, q in zip(x, y, strict=True)), (
                f"{where}/{key}"
            )
        else:
            assert np.array_equal(x, y, equal_nan=True), f"{where}/{key}"


@pytest.mark.parametrize("observation_mode", ["flat", "dict"])
def test_native_vector_env_info_is_gymnasiums_layout_through_an_autoreset(
    observation_mode: str,
) -> None:
    """The native env maps the observations and builds the info's arrays for all worlds at
    once; they must be what the sync vector env gives (each world's own env, Gymnasium's
    per-world ``_add_info``), key for key, dtype for dtype, through the pivot's start, a
    truncation and the next-step autoreset."""
    kwargs = {
        "time_limit": 0.3,
        "randomize": {"box_mass": (0.9, 1.2)},
        "observation_mode": observation_mode,
    }
    sync = gym.make_vec("HydrusPivot-v0", num_envs=2, vectorization_mode="sync", **kwargs)
    native = gym.make_vec(
        "HydrusPivot-v0", num_envs=2, vectorization_mode="vector_entry_point", **kwargs
    )
    _, info_s = sync.reset(seed=3)
    _, info_n = native.reset(seed=3)
    _same_info(info_s, info_n, "reset")
    rng = np.random.default_rng(1)
    ended, autoreset = False, False
    for k in range(40):  # 0.3 s at 100 Hz, then the autoreset and ten more steps
        a = rng.uniform(-1, 1, (2, 4))
        obs_s, r_s, term_s, trunc_s, info_s = sync.step(a)
        obs_n, r_n, term_n, trunc_n, info_n = native.step(a)
        assert np.array_equal(trunc_s, trunc_n) and np.array_equal(term_s, term_n)
        assert np.array_equal(r_s, r_n), f"step {k}"
        if observation_mode == "dict":
            assert obs_s.keys() == obs_n.keys()
            for key in obs_s:
                assert obs_s[key].dtype == obs_n[key].dtype, key
                assert np.array_equal(obs_s[key], obs_n[key]), f"step {k}: {key}"
        else:
            assert obs_s.dtype == obs_n.dtype and np.array_equal(obs_s, obs_n), f"step {k}"
        _same_info(info_s, info_n, f"step {k}")
        autoreset |= ended and "faults" in info_n  # a reset world's info came through
        ended |= bool(trunc_s.any())
    assert ended and autoreset
    sync.close()
    native.close()


def test_step_batch_refuses_a_stepper_listed_twice() -> None:
    env = HydrusPivotEnv()
    env.reset(seed=0)
    stepper = env._require()
    with pytest.raises(hp.InvalidParamsError, match=r"steppers\[1\]"):
        hp._core.step_batch([stepper, stepper], residuals=np.zeros((2, 4)))


def test_rerun_render_writes_the_episode(tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    env = HydrusPivotEnv(render_mode="rerun", rerun_path=tmp_path / "ep.rrd", time_limit=0.3)
    env.reset(seed=0)
    steps = 0
    while True:
        steps += 1
        _, _, term, trunc, _ = env.step(np.zeros(4))
        if term or trunc:
            break
    path = tmp_path / "ep_1.rrd"
    assert path.is_file()
    rows = 0
    entities = set()
    for chunk in RrdReader(str(path)).store().stream().to_chunks():
        entities.add(chunk.entity_path)
        if chunk.entity_path == "/plots/box_angle/true" and not chunk.is_static:
            rows += chunk.to_record_batch().num_rows
    assert rows == steps == 30
    assert {"/world/box", "/plots/box_angle/estimated"} <= entities


def _fresh(code: str) -> str:
    """Runs ``code`` in a fresh interpreter; returns its stdout (fails on a non-zero exit)."""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False, timeout=120
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout.strip()


@pytest.mark.parametrize(
    "imports",
    [
        "import hydrus_pivot\nimport gymnasium as gym\n",
        "import gymnasium as gym\nimport hydrus_pivot\n",
    ],
    ids=["hydrus_pivot first", "gymnasium first"],
)
def test_import_hydrus_pivot_registers_the_env_in_either_order(imports: str) -> None:
    code = imports + "print(type(gym.make('HydrusPivot-v0').unwrapped).__name__)\n"
    assert _fresh(code) == "HydrusPivotEnv"


def test_import_hydrus_pivot_alone_does_not_import_gymnasium() -> None:
    code = "import sys, hydrus_pivot\nprint('gymnasium' in sys.modules)\n"
    assert _fresh(code) == "False"


def test_registered_through_the_module_form_without_a_prior_import() -> None:
    """A fresh interpreter makes the env by ``module:id`` (Gymnasium imports the module)."""
    code = (
        "import gymnasium as gym\n"
        "env = gym.make('hydrus_pivot.envs:HydrusPivot-v0')\n"
        "print(type(env.unwrapped).__name__)\n"
    )
    assert _fresh(code) == "HydrusPivotEnv"


def _box_pixels(frame: np.ndarray) -> np.ndarray:
    """The (row, column) of every pixel of the drawn box's colour (its faces blended over the
    white background or the grey ground)."""
    from hydrus_pivot.recording import BOX_COLOR

    rgb = frame.astype(float)
    # The box's hue: red over green over blue, as (200, 150, 80) faded towards white or grey.
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    ratio = np.asarray(BOX_COLOR, float) / 255.0
    mask = (r - b > 40) & (g - b > 15) & (r > g)
    assert ratio[0] > ratio[1] > ratio[2]
    return np.argwhere(mask)


def test_rgb_array_render_draws_the_scene_as_it_moves() -> None:
    """``render_mode="rgb_array"``: ``check_env``'s render check passes, every frame is the same
    uint8 image size, and the box's pixels rise in the image as the box turns upright."""
    env = gym.make("HydrusPivot-v0", render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.reset(seed=0)
    first = env.render()
    assert isinstance(first, np.ndarray) and first.dtype == np.uint8
    assert first.ndim == 3 and first.shape[2] == 3 and first.shape[0] > 300
    angle = 0.0
    while angle < math.radians(30):
        _, _, term, trunc, info = env.step(np.zeros(4))
        assert not (term or trunc), info
        angle = float(info["box_angle"][0])
    later = env.render()
    assert isinstance(later, np.ndarray) and later.shape == first.shape
    box0, box1 = _box_pixels(first), _box_pixels(later)
    assert len(box0) > 500 and len(box1) > 500
    # Image rows grow downwards: the turning box's pixels reach higher (smaller rows).
    assert box1[:, 0].min() < box0[:, 0].min() - 20, (box0[:, 0].min(), box1[:, 0].min())


def test_no_render_mode_renders_nothing_and_vector_envs_take_rgb_array() -> None:
    env = HydrusPivotEnv()
    env.reset(seed=0)
    assert env.render() is None
    # Stable-Baselines3's make_vec_env makes each env with render_mode="rgb_array".
    vec = gym.vector.SyncVectorEnv(
        [lambda: gym.make("HydrusPivot-v0", render_mode="rgb_array")] * 2
    )
    obs, _ = vec.reset(seed=0)
    obs, reward, *_ = vec.step(np.zeros((2, 4)))
    assert obs.shape[0] == 2 and np.isfinite(reward).all()
    vec.close()
