"""``HydrusPivot-v0``: aerial pivoting of a box with HYDRUS as a Gymnasium environment.

The physics (1 kHz) and the model-based pivot controller run in Rust; each env step crosses
into Rust once (:class:`hydrus_pivot._core.PivotStepper`) and runs ``1 / (control_rate · dt)``
physics steps there. The episode is the pivot mission of ``hydrus-pivot pivot``: on the ground
grasping the box lying flat, take-off, hover, the pivot, the release. With a zero residual the
env flies exactly :func:`hydrus_pivot.experiments.pivot.run` of the same seed.

Ending: ``terminated`` on success (the mission released the box, i.e. entered its retreat —
with ``full_mission`` once it is done — with the true box angle ≥ ``success_angle_deg``) or on a
failure: the mission aborted (grasp lost, tilt, thrust saturation, phase timeout), the pivot
edge slid more than ``slide_limit`` on the ground, or the box was released short of the angle.
``truncated`` at ``time_limit`` (simulated seconds). ``info`` holds the true state (the entries
of :func:`~hydrus_pivot.envs.spaces.truth_layout`), ``phase``, ``abort_reason``, ``success``,
``failure`` (why, or None) and the episode's randomised ``factors``.
"""

from __future__ import annotations

import json
import math
from collections import OrderedDict
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from .. import _core
from ..errors import (
    InfeasibleError,
    InvalidParamsError,
    as_choice,
    as_float_array,
    as_number,
    expect_type,
)
from ..faults import fault_spec
from ..recording import record_pivot
from ..task import SQUEEZE_SAFETY, Task, prepare_task
from .randomisation import Episode, check_ranges, draw
from .reward import RewardWeights, step_reward
from .spaces import (
    RESIDUAL_SCALE,
    action_space,
    observation_layout,
    observation_space,
    setpoint_bounds,
    truth_layout,
)

__all__ = ["HydrusPivotEnv", "Task", "task_for"]

FloatArray = npt.NDArray[np.float64]

#: Mission phases by number (``_core.PHASES``): carrying the box, released, aborted.
#: How far beyond [-1, 1] an action component may lie (float32 rounding) before it is refused.
ACTION_TOLERANCE = 1e-6
_CARRYING = (1, 2, 3)
_RETREAT, _DONE, _ABORTED = 5, 6, 7


_TASKS: OrderedDict[str, Task] = OrderedDict()
_TASK_CACHE_SIZE = 64


def task_for(
    robot: _core.RobotParams,
    box: _core.BoxParams,
    box_model: _core.BoxParams | None,
    squeeze_safety: float,
) -> Task:
    """The plan for the believed box and the optimizer's grasp on the true one
    (:func:`~hydrus_pivot.task.prepare_task`, as :func:`~hydrus_pivot.experiments.pivot.run`
    makes them); cached per (robot, box, belief, safety), so a reset with the same box does not
    optimise again.

    Raises:
        InfeasibleError: No plan or no grasp for this box.
    """
    key = json.dumps(
        [
            robot.to_dict(),
            box.to_dict(),
            box_model.to_dict() if box_model else None,
            squeeze_safety,
        ],
        sort_keys=True,
    )
    if key in _TASKS:
        _TASKS.move_to_end(key)
        return _TASKS[key]
    task = prepare_task(robot, box, box_model, squeeze_safety)
    _TASKS[key] = task
    if len(_TASKS) > _TASK_CACHE_SIZE:
        _TASKS.popitem(last=False)
    return task


#: When a randomised fault starts (``fault_kinds``): uniform over the hover and the pivot, s.
FAULT_TIMES = (4.0, 17.0)


#: The info's Python values, in the order of :meth:`HydrusPivotEnv._info_values`:
#: ``force_error`` (N, None outside the pivot), ``phase`` (the phase's name), ``abort_reason``
#: (its name, None unless aborted), ``success``, ``failure`` (why the episode failed, or None)
#: and ``sim_time`` (s). The first three replace the true state's entries of the same names.
INFO_VALUES = ("force_error", "phase", "abort_reason", "success", "failure", "sim_time")

#: The info's Python values of one step, in the order of :data:`INFO_VALUES`.
InfoValues = tuple[float | None, str, str | None, bool, str | None, float]


class HydrusPivotEnv(gym.Env[Any, Any]):
    """Aerial pivoting with HYDRUS (see the module docs and the README's "Learning" section).

    Args:
        action_mode: ``"residual"`` (default: a normalised residual on the model-based
            controller, zero = the controller unchanged) or ``"setpoint"`` (the CoG position,
            yaw and joint targets; see :mod:`hydrus_pivot.envs.spaces`).
        control_rate: Env steps per simulated second, Hz (default 100; ``1 / (rate · dt)`` must
            be a whole number of physics steps).
        observation_mode: ``"flat"`` (a float32 ``Box``) or ``"dict"``.
        time_limit: Simulated seconds after which the episode is truncated.
        robot: Robot parameters (default the HYDRUS quad with end effectors).
        box: The nominal box (default the paper's).
        sim: Simulation parameters (the seed is set per episode).
        mission: Mission parameter overrides (``MissionParams`` fields).
        flight: Flight parameters (default ``FlightParams.contact()``).
        squeeze_safety: The force plan's squeeze safety factor (``pivot.run``'s default 3).
        randomize: Domain-randomisation ranges, ``{factor: (lo, hi)}`` (see
            :mod:`hydrus_pivot.envs.randomisation`); ``reset(options={"randomize": …})``
            replaces them for one episode.
        reward: Reward weights (see :mod:`hydrus_pivot.envs.reward`).
        full_mission: End a successful episode when the mission is done (after the retreat and
            the final hover, as ``pivot.run`` does) instead of at the release.
        success_angle_deg: True box angle the release must reach for a success, degrees.
        slide_limit: Travel of the pivot edge on the ground that ends the episode, m.
        residual_scale: Scale of the residual action (default
            :data:`~hydrus_pivot.envs.spaces.RESIDUAL_SCALE`).
        render_mode: None (no rendering), ``"rgb_array"`` (:meth:`render` returns the scene
            now as an RGB image, the frames ``gymnasium.wrappers.RecordVideo`` writes) or
            ``"rerun"`` (record every env step and write the episode's Rerun recording, the
            entity layout of ``run.rrd``, when it ends or :meth:`render` is called).
        rerun_path: Where ``"rerun"`` writes (episode ``k`` to ``<stem>_<k>.rrd``); None streams
            to a spawned viewer.
        faults: Faults injected in every episode (``Sim.add_faults`` specs);
            ``reset(options={"faults": […]})`` replaces them for one episode.
        fault_kinds: Randomised faults: each episode draws one of these kinds
            (:data:`hydrus_pivot.faults.SEVERITIES`) at ``fault_severity``, starting at a time
            drawn from :data:`FAULT_TIMES` (s), on top of ``faults``. ``info["faults"]`` at the
            reset lists the episode's faults.
        fault_severity: ``"mild"``, ``"realistic"`` or ``"severe"``.

    Raises:
        InvalidParamsError: For any bad argument, naming it, before anything runs.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": ["rgb_array", "rerun"],
        "render_fps": 100,
    }

    def __init__(
        self,
        action_mode: str = "residual",
        control_rate: float = 100.0,
        observation_mode: str = "flat",
        time_limit: float = 40.0,
        robot: _core.RobotParams | None = None,
        box: _core.BoxParams | None = None,
        sim: _core.SimParams | None = None,
        mission: dict[str, Any] | None = None,
        flight: _core.FlightParams | None = None,
        squeeze_safety: float = SQUEEZE_SAFETY,
        randomize: dict[str, tuple[float, float]] | None = None,
        reward: RewardWeights | None = None,
        full_mission: bool = False,
        success_angle_deg: float = 88.0,
        slide_limit: float = 0.05,
        residual_scale: tuple[float, float, float, float] = RESIDUAL_SCALE,
        render_mode: str | None = None,
        rerun_path: str | Path | None = None,
        faults: list[dict[str, Any]] | None = None,
        fault_kinds: list[str] | None = None,
        fault_severity: str = "realistic",
    ) -> None:
        self.action_mode = as_choice("action_mode", action_mode, ("residual", "setpoint"))
        self.observation_mode = as_choice("observation_mode", observation_mode, ("flat", "dict"))
        if render_mode is not None:
            as_choice("render_mode", render_mode, tuple(self.metadata["render_modes"]))
        self.render_mode = render_mode
        for field, value, cls in (
            ("robot", robot, _core.RobotParams),
            ("box", box, _core.BoxParams),
            ("sim", sim, _core.SimParams),
            ("flight", flight, _core.FlightParams),
            ("reward", reward, RewardWeights),
        ):
            if value is not None:
                expect_type(field, value, cls)
        self.robot = robot or _core.RobotParams.hydrus()
        self.box = box or _core.BoxParams.paper()
        self.sim = sim or _core.SimParams()
        self.mission = _core.MissionParams().replace(**(mission or {}))
        self.flight = flight or _core.FlightParams.contact()
        rate = as_number("control_rate", control_rate)
        substeps = round(1.0 / (rate * self.sim.dt)) if rate > 0 and math.isfinite(rate) else 0
        if substeps < 1 or abs(substeps * rate * self.sim.dt - 1.0) > 1e-9:
            raise InvalidParamsError(
                f"invalid `control_rate` = {control_rate!r}: must be > 0 and divide the physics "
                f"rate {1.0 / self.sim.dt:g} Hz into a whole number of steps"
            )
        self.control_rate, self.substeps = rate, substeps
        self.time_limit = _positive("time_limit", time_limit)
        self.squeeze_safety = _positive("squeeze_safety", squeeze_safety)
        self.success_angle = math.radians(_positive("success_angle_deg", success_angle_deg))
        self.slide_limit = _positive("slide_limit", slide_limit)
        self.full_mission = bool(full_mission)
        self.randomize = check_ranges(randomize)
        self.weights = reward or RewardWeights()
        scale = as_float_array_checked("residual_scale", residual_scale, 4)
        self.residual_scale = scale
        self.rerun_path = Path(rerun_path) if rerun_path is not None else None
        self.faults = [dict(f) for f in faults or []]
        self.fault_kinds = list(fault_kinds or [])
        self.fault_severity = fault_severity
        for kind in self.fault_kinds:  # checked now, not at the first reset
            fault_spec(kind, fault_severity)
        self.observation_space = observation_space(self.robot, self.observation_mode)
        self._flat_space = observation_space(self.robot, "flat")
        self.action_space = action_space(self.robot, self.action_mode)
        self._sp_lo, self._sp_hi = setpoint_bounds(self.robot)
        self._obs_layout = observation_layout(self.robot)
        self._truth_slices = _slices(truth_layout(self.robot))
        self._truth_at = {k: sl.start for k, sl in self._truth_slices.items()}
        flat = self._flat_space
        assert isinstance(flat, gym.spaces.Box)
        self._obs_low = flat.low.astype(np.float64)
        self._obs_high = flat.high.astype(np.float64)
        self._dt = 1.0 / self.control_rate
        self._tilt_abort = math.radians(self.mission.abort_tilt_deg)
        self._mu = self.box.mu
        self._model = _core.RobotModel(self.robot)
        self._theta_end = math.radians(self.mission.end_angle_deg)
        self._stepper: _core.PivotStepper | None = None
        self._episode: Episode | None = None
        self._episodes = 0
        self._chunks: list[dict[str, Any]] = []
        self._done = False
        self._view: tuple[FloatArray, FloatArray] = (np.zeros(3), np.ones(3))

    # -- episode --------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Starts an episode: draws the randomised factors, builds the world at the grasp.

        Args:
            seed: Seeds the env's generator; the episode's sensor noise then uses this seed
                (so ``reset(seed=s)`` with a zero residual flies ``pivot.run(seed=s)``). Without
                it, the noise seed is drawn from the generator.
            options: ``{"randomize": ranges}`` (this episode's ranges instead of the
                constructor's), ``{"box": BoxParams}`` (this episode's nominal box).

        Raises:
            InvalidParamsError: For bad options.
            InfeasibleError: When no drawn box in 10 draws has a plan and a grasp.
        """
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"randomize", "box", "faults"}
        if unknown:
            raise InvalidParamsError(
                f"invalid `options` keys {sorted(unknown)}: known are 'randomize', 'box' and "
                "'faults'"
            )
        ranges = (
            check_ranges(options["randomize"], "options.randomize")
            if "randomize" in options
            else self.randomize
        )
        box = options.get("box", self.box)
        if not isinstance(box, _core.BoxParams):
            raise InvalidParamsError(f"invalid `options.box` = {box!r}: expected BoxParams")
        noise_seed = seed if seed is not None else int(self.np_random.integers(0, 2**62))
        sim = self.sim.replace(seed=noise_seed)
        for attempt in range(10):
            episode = draw(ranges, self.np_random, box, sim)
            try:
                task = task_for(self.robot, episode.box, episode.box_model, self.squeeze_safety)
                break
            except InfeasibleError:
                if not ranges or attempt == 9:
                    raise
        self._episode, self._task = episode, task
        stepper = _core.PivotStepper(
            self.robot,
            episode.box,
            task.plan.core,
            task.q,
            sim=episode.sim,
            robot_pose=task.pose,
            mission=self.mission,
            flight=self.flight,
            box_model=episode.box_model,
            squeeze_safety=self.squeeze_safety,
            substeps=self.substeps,
            record=self.render_mode == "rerun",
        )
        for push in episode.pushes:
            stepper.add_disturbance(**push)
        faults = [dict(f) for f in options.get("faults", self.faults)]
        if self.fault_kinds:
            kind = self.fault_kinds[int(self.np_random.integers(len(self.fault_kinds)))]
            onset = float(self.np_random.uniform(*FAULT_TIMES))
            faults.append(fault_spec(kind, self.fault_severity, onset))
        stepper.add_faults(faults)
        self._faults = faults
        self._stepper = stepper
        self._chunks = []
        self._done = False
        self._episodes += 1
        obs, truth = stepper.observe()
        v = truth.tolist()
        at = self._truth_at
        self._edge0 = (v[at["pivot_edge"]], v[at["pivot_edge"] + 1])
        self._edge = self._edge0
        self._theta = v[at["box_angle"]]
        self._mu = episode.box.mu
        if self.render_mode == "rgb_array":
            self._view = _view_limits(stepper.scene(), episode.box)
        com = truth[self._truth_slices["robot_com"]]
        yaw = _core.grasp_yaw(self._model, task.q) + self._model.at(task.q).cog_yaw
        self._grasp_setpoint = np.concatenate([com, [yaw], task.q])
        info = self._info(truth, self._info_values(v, None, False, float(obs[0])))
        info["faults"] = self._faults
        return self._observation(obs), info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """One env step: ``substeps`` physics steps in Rust with this action (clipped to
        [-1, 1]); returns observation, reward, terminated, truncated, info."""
        stepper = self._require()
        residual, setpoint = self._action_args(action)
        obs, truth, _ = stepper.step(residual, setpoint)
        return self._finish(obs, truth)

    def grasp_setpoint(self) -> FloatArray:
        """The episode's start as a set point, ``[x, y, z, yaw, q_1 … q_{n−1}]``: the CoG where
        the robot stands at its grasp (world, m), the CoG frame's yaw (rad) and the grasp's
        joint angles (rad); e.g. raise ``z`` and pass it to :meth:`setpoint_action`."""
        self._require()
        return self._grasp_setpoint.copy()

    def setpoint_action(self, setpoint: Any) -> npt.NDArray[np.float32]:
        """The normalised ``"setpoint"`` action for a physical set point ``[x, y, z, yaw, q…]``
        (m, rad; the inverse of the action's mapping, clipped to [-1, 1]).

        Raises:
            InvalidParamsError: For a wrong length or a non-finite value.
        """
        sp = np.asarray(setpoint, dtype=np.float64).reshape(-1)
        if sp.shape != self._sp_lo.shape or not np.isfinite(sp).all():
            raise InvalidParamsError(
                f"invalid `setpoint` = {np.asarray(setpoint).tolist()}: expected "
                f"{self._sp_lo.size} finite values [x, y, z, yaw, q...]"
            )
        a = 2.0 * (sp - self._sp_lo) / (self._sp_hi - self._sp_lo) - 1.0
        return np.clip(a, -1.0, 1.0).astype(np.float32)

    def render(self) -> npt.NDArray[np.uint8] | None:
        """With ``render_mode="rgb_array"``: the scene now as a ``(height, width, 3)`` uint8
        image (:func:`hydrus_pivot.plots.scene_image`, the same view every frame of the
        episode). With ``"rerun"``: writes (or streams) the episode recorded so far; None.
        Without a render mode: None.

        Raises:
            gymnasium.error.ResetNeeded: For ``"rgb_array"`` before :meth:`reset`.
        """
        if self.render_mode == "rgb_array":
            from ..plots import scene_image

            scene = self._require().scene()
            traj = {k: np.asarray([v]) for k, v in scene.items() if v is not None}
            assert self._episode is not None
            return scene_image(traj, self.robot.to_dict(), self._episode.box.to_dict(), self._view)
        if self.render_mode != "rerun" or self._stepper is None:
            return None

        chunk = self._stepper.recording()
        if chunk is not None and len(chunk["time"]):
            self._chunks.append(chunk)
        if not self._chunks:
            return None
        traj = {
            k: np.concatenate([c[k] for c in self._chunks])
            for k, v in self._chunks[0].items()
            if isinstance(v, np.ndarray)
        }
        self._chunks = [traj]
        assert self._episode is not None
        path = None
        if self.rerun_path is not None:
            stem, suffix = self.rerun_path.stem, self.rerun_path.suffix or ".rrd"
            path = self.rerun_path.with_name(f"{stem}_{self._episodes}{suffix}")
            path.parent.mkdir(parents=True, exist_ok=True)
        record_pivot(
            path,
            traj,
            self.robot.to_dict(),
            self._episode.box.to_dict(),
            self._task.plan.grasp_point,
            spawn=path is None,
            recording_id=f"episode_{self._episodes}",
        )
        return None

    # -- pieces shared with the vector env ------------------------------------------------

    def _require(self) -> _core.PivotStepper:
        if self._stepper is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        return self._stepper

    def _action_args(self, action: Any) -> tuple[FloatArray | None, FloatArray | None]:
        """The stepper's (residual, set point) for a normalised action."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != self.action_space.shape:
            raise InvalidParamsError(
                f"invalid `action` of shape {np.shape(action)}: expected {self.action_space.shape}"
            )
        return self._map_actions(a)

    def _map_actions(self, a: FloatArray) -> tuple[FloatArray | None, FloatArray | None]:
        """The stepper's (residual, set point) for normalised actions ``a`` (float64, the
        action's width last; one action or one row per world), checked."""
        if not np.isfinite(a).all():
            raise InvalidParamsError(f"invalid `action` = {a.tolist()}: must be finite")
        if (np.abs(a) > 1.0 + ACTION_TOLERANCE).any():
            raise InvalidParamsError(
                f"invalid `action` = {a.tolist()}: outside the action space [-1, 1] (clip it, "
                "e.g. with gymnasium.wrappers.ClipAction)"
            )
        a = np.minimum(np.maximum(a, -1.0), 1.0)
        if self.action_mode == "residual":
            return a * self.residual_scale, None
        return None, self._sp_lo + (a + 1.0) / 2.0 * (self._sp_hi - self._sp_lo)

    def _finish(
        self, obs: FloatArray, truth: FloatArray
    ) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Observation, reward, ending and info of the state after a step."""
        reward, terminated, truncated, values = self._outcome(obs, truth)
        info = self._info(truth, values)
        return self._observation(obs), reward, terminated, truncated, info

    def _outcome(self, obs: FloatArray, truth: FloatArray) -> tuple[float, bool, bool, InfoValues]:
        """Reward, ending and the info's Python values (:data:`INFO_VALUES`) of the state
        after a step (``obs`` and ``truth`` one world's rows); advances the episode's state."""
        stepper = self._require()
        v = truth.tolist()  # scalars as Python floats: cheaper to index than the array
        at = self._truth_at
        phase = int(v[at["phase"]])
        theta = v[at["box_angle"]]
        edge = (v[at["pivot_edge"]], v[at["pivot_edge"] + 1])
        slide = math.hypot(edge[0] - self._edge[0], edge[1] - self._edge[1])
        slid = math.hypot(edge[0] - self._edge0[0], edge[1] - self._edge0[1]) > self.slide_limit
        finished = stepper.finished
        released = phase == _DONE and finished if self.full_mission else phase in (_RETREAT, _DONE)
        success = released and theta >= self.success_angle and not slid
        failure: str | None = None
        if phase == _ABORTED:
            failure = stepper.abort_reason or "aborted"
        elif slid:
            failure = "box slid"
        elif released and not success:
            failure = "released short of the angle"
        terminated = success or failure is not None
        time = float(obs[0])
        truncated = not terminated and (time >= self.time_limit - 1e-9 or finished)
        reward = step_reward(
            self.weights,
            dt=self._dt,
            theta=theta,
            theta_before=self._theta,
            theta_end=self._theta_end,
            carrying=phase in _CARRYING,
            force_error=v[at["plan_force_error"]],
            cone_margin=v[at["cone_margin"]],
            normal_force=v[at["ground_force"] + 2],
            mu=self._mu,
            slide=slide,
            tilt=v[at["tilt"]],
            tilt_abort=self._tilt_abort,
            success=success,
            failure=failure is not None,
        )
        self._theta, self._edge = theta, edge
        values = self._info_values(v, failure, success, time)
        if (terminated or truncated) and not self._done:
            self._done = True
            if self.render_mode == "rerun":
                self.render()
        return reward, terminated, truncated, values

    def _observation(self, obs: FloatArray) -> Any:
        """The observation of one world's row (or of a batch of rows, one per world)."""
        flat = np.minimum(np.maximum(obs, self._obs_low), self._obs_high).astype(np.float32)
        if self.observation_mode == "flat":
            return flat
        out, at = {}, 0
        for name, w in self._obs_layout:
            out[name] = flat[..., at : at + w]
            at += w
        return out

    def _info_values(
        self, v: list[float], failure: str | None, success: bool, time: float
    ) -> InfoValues:
        """The info's Python values (:data:`INFO_VALUES`, in that order) of the true state
        ``v`` (a list)."""
        err = v[self._truth_at["force_error"]]
        phase = int(v[self._truth_at["phase"]])
        stepper = self._stepper
        return (
            err if math.isfinite(err) else None,  # None outside the pivot
            _core.PHASES[phase],
            stepper.abort_reason if stepper and phase == _ABORTED else None,
            success,
            failure,
            time,
        )

    def _info(self, truth: FloatArray, values: InfoValues) -> dict[str, Any]:
        info: dict[str, Any] = {k: truth[sl] for k, sl in self._truth_slices.items()}
        info.update(zip(INFO_VALUES, values, strict=True))
        info["factors"] = self._factors()
        return info

    def _factors(self) -> dict[str, float]:
        """The episode's randomised factors (a fresh dict; empty without randomisation)."""
        return dict(self._episode.factors) if self._episode else {}


def _view_limits(scene: dict[str, Any], box: _core.BoxParams) -> tuple[FloatArray, FloatArray]:
    """The world box an ``"rgb_array"`` episode is drawn in (lower, upper corners, m): the
    robot and the box at the start, 0.4 m around them, from the ground to the upright box
    with the robot above it."""
    pts = np.asarray(scene["link_position"], dtype=np.float64).reshape(-1, 3)
    if scene.get("box_position") is not None:
        pts = np.vstack([pts, np.asarray(scene["box_position"], dtype=np.float64)])
    lo, hi = pts.min(axis=0) - 0.4, pts.max(axis=0) + 0.4
    lo[0] = min(lo[0], -0.4)
    lo[2] = 0.0
    hi[2] = max(hi[2], box.length + 0.8)
    return lo, hi


def _slices(layout: list[tuple[str, int]]) -> dict[str, slice]:
    out, at = {}, 0
    for name, w in layout:
        out[name] = slice(at, at + w)
        at += w
    return out


def _positive(field: str, value: object) -> float:
    v = as_number(field, value)
    if not (math.isfinite(v) and v > 0):
        raise InvalidParamsError(f"invalid `{field}` = {value!r}: must be finite and > 0")
    return v


def as_float_array_checked(field: str, value: object, n: int) -> FloatArray:
    """``value`` as ``n`` finite non-negative floats, or an error naming ``field``."""

    a = as_float_array(field, value)
    if a.shape != (n,) or not np.isfinite(a).all() or (a < 0).any():
        raise InvalidParamsError(f"invalid `{field}` = {value!r}: must be {n} finite numbers >= 0")
    return np.asarray(a, dtype=np.float64)
