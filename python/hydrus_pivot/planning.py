"""The pivot force planner (paper Sec. V, eq. (7)-(11), Alg. 1) and its result type.

The quasi-static 2-D problem lives in the world x-z plane: the box lies along +x with its pivot
edge at the origin; θ is the box angle (0 lying flat, 90° upright). Forces in newtons, positions
in metres, angles in radians unless the name ends in ``_deg``.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from . import _core
from .errors import InvalidParamsError, as_choice, as_float_array, as_number, expect_type

FloatArray = npt.NDArray[np.float64]

__all__ = ["PivotPlan", "PlannerWeights", "plan_pivot"]


@dataclass(frozen=True)
class PlannerWeights:
    """Weights of the QP (11); the cost is in newtons.

    Attributes:
        v_eps: Reward V_ε on the friction residual ε (dimensionless, >= 0).
        w_r: Penalty W_R on the grasp force, symmetric PSD 2x2, 1/N.
        w_delta: Penalty W_δ on the change of grasp force between steps, symmetric PSD, 1/N.
            ``w_r + w_delta`` must be positive definite.
    """

    v_eps: float = 1.0
    w_r: tuple[tuple[float, float], tuple[float, float]] = ((0.1, 0.0), (0.0, 0.1))
    w_delta: tuple[tuple[float, float], tuple[float, float]] = ((10.0, 0.0), (0.0, 10.0))


@dataclass(frozen=True)
class PivotPlan:
    """The sequential force plan, one row per box angle (ascending from 0 to 90°).

    A view of the compiled plan (:class:`hydrus_pivot._core.PivotPlan`, which is what crosses
    into the simulator) plus the inputs it was made with. Every array is float64 unless noted.

    Attributes:
        core: The compiled plan.
        inputs: The robot's μ_ee and gravity, the box and every option the plan was made with
            (JSON-serialisable).
    """

    core: _core.PivotPlan
    inputs: dict[str, Any] = field(default_factory=dict)

    _ARRAYS = (
        "angle",
        "grasp_force",
        "ground_force",
        "friction_residual",
        "cone_margin",
        "grasp_point",
        "box_com",
        "squeeze_force",
        "iterations",
        "solve_time",
    )

    @property
    def angle(self) -> FloatArray:
        """Box angle θ, rad, shape (N,)."""
        return self.core.angle

    @property
    def grasp_force(self) -> FloatArray:
        """Total force f_R of both end effectors on the box (x, z), N, (N, 2)."""
        return self.core.grasp_force

    @property
    def ground_force(self) -> FloatArray:
        """Ground force f_e on the box (x, z), N, (N, 2)."""
        return self.core.ground_force

    @property
    def friction_residual(self) -> FloatArray:
        """Friction residual ε, N, (N,)."""
        return self.core.friction_residual

    @property
    def cone_margin(self) -> FloatArray:
        """(-f_e,x + μ f_e,z, f_e,x + μ f_e,z), N, (N, 2)."""
        return self.core.cone_margin

    @property
    def grasp_point(self) -> FloatArray:
        """Grasp point p_R(θ) in the world x-z plane (pivot edge at the origin), m, (N, 2)."""
        return self.core.grasp_point

    @property
    def box_com(self) -> FloatArray:
        """Box centre of mass p_g(θ), world x-z, m, (N, 2)."""
        return self.core.box_com

    @property
    def squeeze_force(self) -> FloatArray:
        """Squeeze each end effector needs, |f_R| / (2 μ_ee) · safety, N, (N,)."""
        return self.core.squeeze_force

    @property
    def iterations(self) -> npt.NDArray[np.int64]:
        """Interior-point iterations per step, (N,) int64."""
        return self.core.iterations

    @property
    def status(self) -> list[str]:
        """Solver status per step."""
        return self.core.status

    @property
    def solve_time(self) -> FloatArray:
        """Solver time per step, s, (N,)."""
        return self.core.solve_time

    @property
    def angle_deg(self) -> FloatArray:
        """Box angle θ, degrees, shape (N,)."""
        return np.degrees(self.angle)

    def __len__(self) -> int:
        return len(self.core)

    def summary(self) -> dict[str, float]:
        """Peak forces, the minimum margin and where the profile turns (JSON-ready).

        ``com_over_pivot_angle_deg`` is NaN (``null`` in ``plan.json``) when the box's centre of
        mass never passes over the pivot edge within the plan.
        """
        mg = float(self.inputs["box"]["mass"]) * float(self.inputs["gravity"])
        norm = np.hypot(self.grasp_force[:, 0], self.grasp_force[:, 1])
        k_peak = int(np.argmax(norm))
        k_fz = int(np.argmax(self.grasp_force[:, 1]))
        delta = np.diff(self.grasp_force, axis=0)
        step = np.hypot(delta[:, 0], delta[:, 1]) if len(delta) else np.zeros(1)
        com_x = self.box_com[:, 0]
        crossing = np.nonzero(np.sign(com_x[:-1]) != np.sign(com_x[1:]))[0]
        return {
            "peak_grasp_force_n": float(norm[k_peak]),
            "peak_grasp_force_angle_deg": float(self.angle_deg[k_peak]),
            "peak_lift_force_n": float(self.grasp_force[k_fz, 1]),
            "peak_lift_over_box_weight": float(self.grasp_force[k_fz, 1] / mg),
            "box_weight_n": mg,
            "min_friction_residual_n": float(self.friction_residual.min()),
            "min_cone_margin_n": float(self.cone_margin.min()),
            "max_force_step_n": float(step.max()),
            "peak_squeeze_force_n": float(self.squeeze_force.max()),
            "com_over_pivot_angle_deg": float(self.angle_deg[crossing[0] + 1])
            if len(crossing)
            else float("nan"),
            "total_iterations": int(self.iterations.sum()),
        }

    def to_npz(self, path: str | Path) -> None:
        """Writes every array plus the inputs (as JSON) to an ``.npz`` file."""
        arrays = {name: getattr(self, name) for name in self._ARRAYS}
        np.savez(
            Path(path),
            **arrays,
            status=np.array(self.status),
            inputs=np.array(json.dumps(self.inputs, allow_nan=False)),
        )

    @classmethod
    def from_npz(cls, path: str | Path) -> PivotPlan:
        """Reads a plan written by :meth:`to_npz` (its arrays are checked again).

        Raises:
            OSError: The file cannot be opened (``FileNotFoundError`` for a missing one).
            InvalidParamsError: The file is not a plan: not an ``.npz`` archive, arrays missing
                or malformed, ``inputs`` not JSON, a status not one of the solver's; the message
                starts with the path.
        """
        path = Path(path)
        with path.open("rb"):  # a missing or unreadable file is the OSError naming it
            pass

        def bad(reason: str) -> InvalidParamsError:
            return InvalidParamsError(f"{path}: not a plan written by PivotPlan.to_npz: {reason}")

        if not zipfile.is_zipfile(path):
            raise bad("not an .npz (zip) archive")
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = [n for n in (*cls._ARRAYS, "status", "inputs") if n not in z.files]
                if missing:
                    raise bad(f"missing arrays {', '.join(missing)}")
                arrays: dict[str, Any] = {name: np.array(z[name]) for name in cls._ARRAYS}
                status, inputs_text = np.array(z["status"]), np.array(z["inputs"])
        except (zipfile.BadZipFile, ValueError, EOFError) as e:
            raise bad(f"unreadable archive ({e})") from None
        if status.dtype.kind != "U" or inputs_text.dtype.kind != "U" or inputs_text.ndim != 0:
            raise bad("`status` and `inputs` must be text")
        try:
            inputs = json.loads(str(inputs_text))
        except json.JSONDecodeError as e:
            raise bad(f"invalid `inputs`: not JSON ({e})") from None
        if not isinstance(inputs, dict):
            raise bad("invalid `inputs`: not a JSON object")
        iterations = arrays["iterations"]
        if iterations.dtype.kind not in "iu" or (iterations < 0).any():
            raise bad("invalid `iterations`: expected whole numbers >= 0")
        arrays["iterations"] = [int(i) for i in iterations]
        try:
            core = _core.PivotPlan(**arrays, status=[str(s) for s in status])
        except InvalidParamsError as e:
            raise InvalidParamsError(f"{path}: {e}") from None
        return cls(core=core, inputs=inputs)


def plan_pivot(
    box: _core.BoxParams | None = None,
    *,
    robot: _core.RobotParams | None = None,
    mu: float | None = None,
    step_deg: float = 1.0,
    weights: PlannerWeights | None = None,
    grasp_from_end: float | None = None,
    warm_start: Literal["zero", "solve"] = "zero",
    squeeze_safety: float = 1.5,
    min_margin: float = 0.0,
    min_normal: float = 0.0,
    solver: Literal["clarabel", "exact"] = "clarabel",
) -> PivotPlan:
    """Plans the grasp force over the pivot, θ from 0° to 90° (Alg. 1).

    Args:
        box: The box (default: the paper's).
        robot: The robot that grasps it (default: the HYDRUS quad). The squeeze uses its
            end-effector friction μ_ee and the statics its gravity, the values the simulator
            uses; it must have end effectors.
        mu: Box-ground friction coefficient (default: ``box.mu``).
        step_deg: Angle step, degrees; must divide 90.
        weights: QP weights (default :class:`PlannerWeights`).
        grasp_from_end: Grasp point's distance from the far end, m (default: the box's).
        warm_start: ``"zero"``: the first step's reference force is 0 as Alg. 1 writes;
            ``"solve"``: it is the single-step optimum.
        squeeze_safety: Safety factor on the squeeze force (>= 1).
        min_margin: Smallest acceptable friction residual ε, N.
        min_normal: Smallest acceptable ground normal force on the box, N. The ground only
            pushes: every plan has a normal force ≥ 0 whatever μ is, so at μ = 0 (no friction)
            the pivot is refused at the angle where the ground would have to pull.
        solver: ``"clarabel"`` (interior point to 1e-4, then an active-set polish that solves
            the KKT system of the active constraints exactly and checks every KKT condition; the
            reference) or ``"exact"`` (the closed-form solution of the same QP: the forces
            satisfying (7)-(8) form a line, on which the cost is a convex quadratic plus
            V_ε |f_R,x|; about 10x faster). The two agree to rounding (1e-14 N).

    Returns:
        The plan; nothing partial is ever returned.

    Raises:
        InvalidParamsError: For a bad input, naming the field.
        InfeasibleError: Naming θ and the reason when a step has no solution.
    """
    box = box if box is not None else _core.BoxParams.paper()
    robot = robot if robot is not None else _core.RobotParams.hydrus()
    weights = weights if weights is not None else PlannerWeights()
    expect_type("box", box, _core.BoxParams)
    expect_type("robot", robot, _core.RobotParams)
    expect_type("weights", weights, PlannerWeights)
    mu = box.mu if mu is None else as_number("mu", mu)
    if grasp_from_end is None:
        grasp_from_end = box.grasp_from_end
    grasp_from_end = as_number("grasp_from_end", grasp_from_end)
    as_choice("warm_start", warm_start, ("zero", "solve"))
    as_choice("solver", solver, ("clarabel", "exact"))
    core = _core.plan_pivot(
        robot,
        box,
        mu,
        as_number("step_deg", step_deg),
        grasp_from_end,
        as_number("weights.v_eps", weights.v_eps),
        as_float_array("weights.w_r", weights.w_r),
        as_float_array("weights.w_delta", weights.w_delta),
        warm_start,
        as_number("squeeze_safety", squeeze_safety),
        as_number("min_margin", min_margin),
        as_number("min_normal", min_normal),
        solver,
    )
    inputs = {
        "box": box.to_dict(),
        "mu": mu,
        "mu_ee": (robot.end_effector or {}).get("friction"),
        "step_deg": float(step_deg),
        "grasp_from_end": grasp_from_end,
        "weights": {k: np.asarray(v, dtype=float).tolist() for k, v in asdict(weights).items()},
        "warm_start": warm_start,
        "squeeze_safety": float(squeeze_safety),
        "min_margin": float(min_margin),
        "min_normal": float(min_normal),
        "solver": solver,
        "gravity": robot.gravity,
    }
    return PivotPlan(core=core, inputs=inputs)
