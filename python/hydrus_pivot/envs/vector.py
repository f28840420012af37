"""The native vector env of ``HydrusPivot-v0``: N worlds stepped in one Rust call.

:func:`hydrus_pivot._core.step_batch` steps every world once, in parallel over the worlds
(rayon, the GIL released), each exactly as its own :class:`~hydrus_pivot.envs.HydrusPivotEnv`
would: the same seeds give the same episodes as the ``"sync"`` vector env. Autoreset is
Gymnasium's default, next-step: the step after an episode ended resets that env (reward 0, not
terminated, not truncated) and returns its first observation.

``gymnasium.make_vec("HydrusPivot-v0", num_envs=N, vectorization_mode="vector_entry_point")``
builds it; every keyword is passed to each :class:`~hydrus_pivot.envs.HydrusPivotEnv`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium.vector.utils import batch_space

from .. import _core
from ..errors import InvalidParamsError
from .pivot_env import INFO_VALUES, HydrusPivotEnv

__all__ = ["HydrusPivotVectorEnv"]


class HydrusPivotVectorEnv(gym.vector.VectorEnv[Any, Any, Any]):
    """``num_envs`` copies of :class:`~hydrus_pivot.envs.HydrusPivotEnv` stepped in one call.

    Args:
        num_envs: Number of worlds (≥ 1).
        **kwargs: The keywords of :class:`~hydrus_pivot.envs.HydrusPivotEnv` (``render_mode``
            excepted), the same for every world.

    Raises:
        InvalidParamsError: For a bad count or bad keywords.
    """

    metadata: dict[str, Any] = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(self, num_envs: int = 2, **kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise InvalidParamsError(f"invalid `num_envs` = {num_envs!r}: must be an int >= 1")
        if kwargs.get("render_mode") is not None:
            raise InvalidParamsError(
                "invalid `render_mode` for the native vector env: render a single env instead"
            )
        kwargs.pop("render_mode", None)
        self.envs = [HydrusPivotEnv(**kwargs) for _ in range(num_envs)]
        self.num_envs = num_envs
        first = self.envs[0]
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(first.observation_space, num_envs)
        self.action_space = batch_space(first.action_space, num_envs)
        self.render_mode = None
        self._ended = np.zeros(num_envs, dtype=bool)
        self._residual_mode = first.action_mode == "residual"

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Resets every world; ``seed`` an int (world ``i`` gets ``seed + i``) or one per world."""
        if seed is None or isinstance(seed, int):
            seeds: list[int | None] = (
                [None] * self.num_envs if seed is None else [seed + i for i in range(self.num_envs)]
            )
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise InvalidParamsError(
                    f"invalid `seed`: {len(seeds)} seeds for {self.num_envs} envs"
                )
        observations: list[Any] = []
        infos: dict[str, Any] = {}
        for i, (env, s) in enumerate(zip(self.envs, seeds, strict=True)):
            obs, info = env.reset(seed=s, options=options)
            observations.append(obs)
            infos = self._add_info(infos, info, i)
        self._ended[:] = False
        return self._stack(observations, None, {}), infos

    def step(
        self, actions: Any
    ) -> tuple[Any, npt.NDArray[Any], npt.NDArray[Any], npt.NDArray[Any], dict[str, Any]]:
        """Steps every world once (one Rust call for all that are not being reset)."""
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != self.action_space.shape:
            raise InvalidParamsError(
                f"invalid `actions` of shape {actions.shape}: expected {self.action_space.shape}"
            )
        live = np.flatnonzero(~self._ended)
        first = self.envs[0]
        infos: dict[str, Any] = {}
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        stepped: dict[int, int] = {}  # world -> its row of the batch's observation
        values: dict[int, tuple[Any, ...]] = {}  # world -> its info's Python values
        batch: Any = None
        if live.size:
            residuals, setpoints = first._map_actions(actions[live])
            obs, truth, _ = _core.step_batch(
                [self.envs[i]._require() for i in live], residuals=residuals, setpoints=setpoints
            )
            infos = self._truth_infos(live, truth)
            batch = first._observation(obs)
            for k, i in enumerate(live.tolist()):
                rewards[i], terminated[i], truncated[i], values[i] = self.envs[i]._outcome(
                    obs[k], truth[k]
                )
                stepped[i] = k
        observations: list[Any] = []
        resets: dict[int, dict[str, Any]] = {}
        for i, env in enumerate(self.envs):
            if i in stepped:
                observations.append(None)
            else:
                o, resets[i] = env.reset()
                observations.append(o)
        self._add_values(infos, values, resets)
        for i, env in enumerate(self.envs):
            infos = self._add_info(infos, resets.get(i) or {"factors": env._factors()}, i)
        self._ended = terminated | truncated
        return self._stack(observations, batch, stepped), rewards, terminated, truncated, infos

    def _truth_infos(self, live: npt.NDArray[np.intp], truth: npt.NDArray[Any]) -> dict[str, Any]:
        """The true state's arrays of the info for the stepped worlds ``live`` (rows of
        ``truth``), as Gymnasium's ``_add_info`` would lay them out (one row per world, a
        mask of the worlds that have it), in one slice per key instead of one per world; the
        keys the info gives as a Python value (``INFO_VALUES``) left to it."""
        infos: dict[str, Any] = {}
        if live.size == self.num_envs:
            rows = truth.copy()
        else:
            rows = np.zeros((self.num_envs, truth.shape[1]))
            rows[live] = truth
        mask = np.zeros(self.num_envs, dtype=np.bool_)
        mask[live] = True
        for key, sl in self.envs[0]._truth_slices.items():
            if key not in INFO_VALUES:
                infos[key], infos[f"_{key}"] = rows[:, sl], mask.copy()
        return infos

    def _add_values(
        self,
        infos: dict[str, Any],
        values: dict[int, tuple[Any, ...]],
        resets: dict[int, dict[str, Any]],
    ) -> None:
        """The info's Python values (:data:`~hydrus_pivot.envs.pivot_env.INFO_VALUES`) of
        every world, stepped (``values``) or reset (``resets``), into ``infos`` as Gymnasium's
        ``_add_info`` lays them out: one array per key whose type is the first world's value's
        (a number: that dtype; anything else: objects), with a mask of the worlds."""
        rows = [
            values[i] if i in values else tuple(resets[i][k] for k in INFO_VALUES)
            for i in range(self.num_envs)
        ]
        every = np.ones(self.num_envs, dtype=np.bool_)
        for key, column in zip(INFO_VALUES, zip(*rows, strict=True), strict=True):
            kind = type(column[0])
            if kind in (int, float, bool) or issubclass(kind, np.number):
                array = np.array(column, dtype=kind)  # None in a float column: NaN, as there
            else:
                array = np.empty(self.num_envs, dtype=object)
                array[:] = column
            infos[key], infos[f"_{key}"] = array, every.copy()

    def _stack(self, observations: list[Any], batch: Any, stepped: dict[int, int]) -> Any:
        """The worlds' observations in one array (or one per key): the stepped worlds' rows
        of ``batch`` (their observation, mapped for all at once), the others' from their
        ``observations`` entry (a reset's)."""

        def row(i: int, o: Any, key: str | None = None) -> Any:
            if i not in stepped:
                return o if key is None else o[key]
            return batch[stepped[i]] if key is None else batch[key][stepped[i]]

        if len(stepped) == self.num_envs:
            return batch  # every world stepped: the batch's rows are the worlds in order
        if self.envs[0].observation_mode != "flat":
            keys = batch.keys() if batch is not None else observations[0].keys()
            return {k: np.stack([row(i, o, k) for i, o in enumerate(observations)]) for k in keys}
        return np.stack([row(i, o) for i, o in enumerate(observations)])

    def close_extras(self, **kwargs: Any) -> None:
        """Drops the worlds."""
        for env in self.envs:
            env.close()
