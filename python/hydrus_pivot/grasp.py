"""The grasp configuration optimizer (paper Sec. IV, eq. (3)-(6)) and its result type.

Candidates are joint vectors on a grid whose two end-effector spheres touch the box's side
faces at the grasp point exactly (D = 0: sphere centres ``width + 2 r`` apart, the dependent
joint solved in closed form), by default mirror-symmetric (S = 0, q = (a, b, a) for the quad).
Each is checked (joint limits, self-collision, no link, arm or rotor guard in the box's swept
region, thrust within the limits less a margin, joint torques within the effort limit) and
scored under the force plan's worst step (or every step):

    J = λ_var var(F_T)/s_var − λ_mt mt_n(q) + λ_sum τᵀτ/s_sum + λ_τ var(τ)/s_τ

with s_var = ((thrust_max − thrust_min)/2)², s_sum = (n − 1) effort², s_τ = effort², and mt_n
the mean (or min) over roll, pitch and yaw of the authority divided by its value at the
reference configuration (2π/n per joint, unloaded). Smaller is better. Forces in newtons,
torques in N·m, angles in radians unless the name ends in ``_deg``.

The full grid grows as (180°/resolution)^d with d free parameters (1 for the symmetric quad, 2
for the hexa, 3 for the octa). ``method="auto"`` (the default) keeps it for n <= 4 and uses the
scalable search beyond: the same candidates and score on a coarse sub-grid of the same lattice,
then a pattern search down to ``resolution_deg`` from the best coarse points (the hexa's
optimum in ~0.3 s instead of ~20 s). Before anything runs the cost is estimated from a timed
sample; a search longer than ``max_seconds`` is refused with the estimate in the error.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from . import _core
from .errors import as_choice, as_float_array, as_number, expect_type
from .planning import PivotPlan, plan_pivot
from .progress import progress_bar

FloatArray = npt.NDArray[np.float64]

__all__ = ["REASONS", "GraspResult", "GraspWeights", "optimize_grasp"]

REASONS = (
    "no contact solution",
    "joint limit",
    "self-collision",
    "box collision",
    "singular allocation",
    "thrust out of limits",
    "torque limit",
)
"""Every infeasibility reason, in check order ("" in ``candidates["reason"]`` is feasible)."""

TERM_NAMES = ("term_var", "term_mt", "term_sum", "term_tau")
"""Keys of the four dimensionless, unweighted score terms in ``GraspResult.candidates``."""


@dataclass(frozen=True)
class GraspWeights:
    """Weights λ of the grasp score J (dimensionless, >= 0).

    Attributes:
        thrust_var: λ_var on the thrust variance var(F_T) / s_var (a penalty).
        authority: λ_mt on the normalised control authority mt_n(q) (a reward).
        torque_sum: λ_sum on the squared joint torques τᵀτ / s_sum (a penalty).
        torque_var: λ_τ on the joint-torque variance var(τ) / s_τ (a penalty).
    """

    thrust_var: float = 1.0
    authority: float = 1.0
    torque_sum: float = 1.0
    torque_var: float = 1.0


@dataclass(frozen=True)
class GraspResult:
    """The optimizer's answer: the best configuration and every candidate with each term.

    Attributes:
        q_best: Best joint vector, rad, shape (n-1,).
        score_best: Its score J.
        best_index: Its row in ``candidates``.
        candidates: Dict of arrays, one row per candidate (K rows): ``q`` (K, n-1) rad (NaN in
            the dependent joint where D = 0 has no solution), ``score`` (K,), the unweighted
            dimensionless terms ``term_var``, ``term_mt``, ``term_sum``, ``term_tau`` (K,), the
            raw values ``thrust_variance`` N², ``authority`` (K, 3) N·m (roll, pitch, yaw),
            ``torque_sum`` (τᵀτ) N²m², ``torque_variance`` N²m², ``hover_thrust`` (K, n) N,
            ``joint_torque`` (K, n-1) N·m, ``feasible`` (K,) bool, ``reason`` list[str] (""
            when feasible, else one of :data:`REASONS`), ``separation_error`` |D| m,
            ``cog_offset`` (CoG beyond the grasp point along the box axis) m, ``load_index``
            (plan step used), ``grid_point`` (flat index on the free-joint grid).
        scales: The reference scales: ``thrust_var``, ``authority`` (3,), ``torque_sum``,
            ``torque_var``, ``reference_q``.
        strip: The region the box sweeps in the link plane (grasp frame): ``x_near``,
            ``x_far``, ``half_width``, ``link_height``, ``theta_far``, m / rad; None if the
            link plane never cuts the box.
        free_joints: Gridded joints (0-based); in the symmetric family their mirror joints
            follow them.
        dependent_joints: Joints solved from D = 0 (0-based).
        grid_values: Grid values of each free joint, rad.
        target_separation: Required sphere-centre distance ``width + 2 r``, m.
        loads: The plan steps used: ``angle`` rad, ``grasp_force`` (k, 2) N, ``squeeze_force`` N.
        inputs: Everything the result was computed from (JSON-serialisable).
    """

    q_best: FloatArray
    score_best: float
    best_index: int
    candidates: dict[str, Any]
    scales: dict[str, Any]
    strip: dict[str, float] | None
    free_joints: list[int]
    dependent_joints: list[int]
    grid_values: list[FloatArray]
    target_separation: float
    loads: dict[str, FloatArray]
    inputs: dict[str, Any] = field(default_factory=dict)

    @property
    def q_best_deg(self) -> FloatArray:
        """Best joint vector, degrees."""
        return np.degrees(self.q_best)

    def __len__(self) -> int:
        return int(self.candidates["score"].shape[0])

    def counts(self) -> dict[str, int]:
        """Number of candidates per reason (``"feasible"`` for the feasible ones)."""
        reasons = self.candidates["reason"]
        out = {"feasible": sum(1 for r in reasons if not r)}
        for r in REASONS:
            k = sum(1 for x in reasons if x == r)
            if k:
                out[r] = k
        return out

    def best(self) -> dict[str, Any]:
        """The best candidate's values (JSON-ready): q, thrusts, torques, each term.

        The thrusts, torques and authority are under the load of the plan step at
        ``load_angle_deg`` (the robot carrying its grasp force on the box):
        ``loaded_hover_thrust_n`` (also ``hover_thrust_n``, the same values) is not the bare
        robot's hover thrust in that shape (``RobotModel(robot).at(q_rad).hover_thrust``).
        """
        c, k = self.candidates, self.best_index
        w = self.inputs.get("weights", asdict(GraspWeights()))
        return {
            "q_rad": self.q_best.tolist(),
            "q_deg": self.q_best_deg.tolist(),
            "score": self.score_best,
            "terms": {name: float(c[name][k]) for name in TERM_NAMES},
            "weighted_terms": {
                "var": w["thrust_var"] * float(c["term_var"][k]),
                "mt": -w["authority"] * float(c["term_mt"][k]),
                "sum": w["torque_sum"] * float(c["term_sum"][k]),
                "tau": w["torque_var"] * float(c["term_tau"][k]),
            },
            "loaded_hover_thrust_n": c["hover_thrust"][k].tolist(),
            "hover_thrust_n": c["hover_thrust"][k].tolist(),
            "thrust_variance_n2": float(c["thrust_variance"][k]),
            "authority_nm": c["authority"][k].tolist(),
            "joint_torque_nm": c["joint_torque"][k].tolist(),
            "torque_sum_n2m2": float(c["torque_sum"][k]),
            "torque_variance_n2m2": float(c["torque_variance"][k]),
            "separation_error_m": float(c["separation_error"][k]),
            "cog_offset_m": float(c["cog_offset"][k]),
            "load_angle_deg": float(np.degrees(self.loads["angle"][c["load_index"][k]])),
        }

    def summary(self) -> dict[str, Any]:
        """Best candidate, counts per reason, scales and strip (JSON-ready)."""
        return {
            "best": self.best(),
            "candidates": len(self),
            "counts": self.counts(),
            "scales": {
                k: (np.asarray(v).tolist() if isinstance(v, np.ndarray) else v)
                for k, v in self.scales.items()
            },
            "strip": self.strip,
            "target_separation_m": self.target_separation,
            "free_joints": self.free_joints,
            "dependent_joints": self.dependent_joints,
        }


def optimize_grasp(
    robot: _core.RobotParams | _core.RobotModel,
    box: _core.BoxParams | None = None,
    plan: PivotPlan | None = None,
    symmetric: bool = True,
    resolution_deg: float = 0.5,
    weights: GraspWeights | None = None,
    thrust_margin: float = 1.0,
    *,
    load_case: Literal["worst", "all"] = "worst",
    beam_radius: float = 0.02,
    authority_combine: Literal["mean", "min"] = "mean",
    reference_q: npt.ArrayLike | None = None,
    method: Literal["auto", "grid", "search"] = "auto",
    max_seconds: float = 60.0,
) -> GraspResult:
    """Finds the grasp configuration that best carries the box through the pivot (Sec. IV).

    Args:
        robot: Robot parameters or model (must have end effectors).
        box: The box (default: the paper's).
        plan: The force plan whose loads the grasp must carry (default ``plan_pivot(box)``).
        symmetric: Mirror-equal joints (S = 0) if True; the asymmetric search (paper Fig. 4c:
            every joint but the middle one gridded) if False.
        resolution_deg: Grid step of the free joints, degrees (> 0).
        weights: Score weights (default :class:`GraspWeights`).
        thrust_margin: Every rotor within [thrust_min + margin, thrust_max - margin], N.
        load_case: ``"worst"``: the plan step with the largest |f_R|; ``"all"``: every step
            (feasible at all of them, scored by the worst).
        beam_radius: Half-width of link beams and arms for the box check, m.
        authority_combine: How the normalised roll, pitch and yaw authority are combined.
        reference_q: Reference configuration of the authority scales, rad (default 2π/n per
            joint, clamped to the joint limits).
        method: ``"grid"``: every grid point; ``"search"``: the scalable search (coarse
            sub-grid, then pattern search to ``resolution_deg``); ``"auto"``: the grid for
            n <= 4 (or one free joint), the search beyond. ``inputs["method"]`` records the
            method used.
        max_seconds: Largest estimated run time accepted, s (> 0).

    Returns:
        The best configuration and every candidate.

    Raises:
        InvalidParamsError: For a bad input (NaN or negative weights, ``resolution_deg <= 0``,
            no end effectors, ...), naming the field.
            A search estimated to take longer than ``max_seconds`` is refused (naming
            ``resolution_deg``, the estimate and how to reduce it).
        InfeasibleError: If no candidate is feasible (with the count per reason), or no
            configuration reaches the box width.
    """
    model = robot if isinstance(robot, _core.RobotModel) else _core.RobotModel(robot)
    box = box if box is not None else _core.BoxParams.paper()
    plan = plan if plan is not None else plan_pivot(box, robot=model.params)
    weights = weights if weights is not None else GraspWeights()
    ref = None if reference_q is None else as_float_array("reference_q", reference_q)
    expect_type("box", box, _core.BoxParams)
    expect_type("weights", weights, GraspWeights)
    as_choice("load_case", load_case, ("worst", "all"))
    as_choice("authority_combine", authority_combine, ("mean", "min"))
    as_choice("method", method, ("auto", "grid", "search"))
    with progress_bar("grasp search", unit="candidate") as progress:
        raw = _core.optimize_grasp(
            model,
            box,
            plan.angle,
            plan.grasp_force,
            plan.squeeze_force,
            load_case,
            bool(symmetric),
            as_number("resolution_deg", resolution_deg),
            (
                as_number("weights.thrust_var", weights.thrust_var),
                as_number("weights.authority", weights.authority),
                as_number("weights.torque_sum", weights.torque_sum),
                as_number("weights.torque_var", weights.torque_var),
            ),
            as_number("thrust_margin", thrust_margin),
            as_number("beam_radius", beam_radius),
            authority_combine,
            ref,
            progress,
            method,
            as_number("max_seconds", max_seconds),
        )
    terms = raw["terms"]
    candidates: dict[str, Any] = {
        "q": raw["q"],
        "score": raw["score"],
        **{name: np.ascontiguousarray(terms[:, i]) for i, name in enumerate(TERM_NAMES)},
        "thrust_variance": raw["thrust_variance"],
        "authority": raw["authority"],
        "torque_sum": raw["torque_sum"],
        "torque_variance": raw["torque_variance"],
        "hover_thrust": raw["hover_thrust"],
        "joint_torque": raw["joint_torque"],
        "feasible": np.array([not r for r in raw["reason"]], dtype=bool),
        "reason": list(raw["reason"]),
        "separation_error": raw["separation_error"],
        "cog_offset": raw["cog_offset"],
        "load_index": raw["load_index"],
        "grid_point": raw["grid_point"],
    }
    best = int(raw["best"])
    inputs = {
        "robot": model.params.to_dict(),
        "box": box.to_dict(),
        "plan": plan.inputs,
        "symmetric": bool(symmetric),
        "resolution_deg": float(resolution_deg),
        "weights": asdict(weights),
        "thrust_margin": float(thrust_margin),
        "load_case": load_case,
        "beam_radius": float(beam_radius),
        "authority_combine": authority_combine,
        "reference_q": None if ref is None else ref.tolist(),
        "method": str(raw["method"]),
        "max_seconds": float(max_seconds),
    }
    return GraspResult(
        q_best=np.array(raw["q"][best]),
        score_best=float(raw["score"][best]),
        best_index=best,
        candidates=candidates,
        scales=dict(raw["scales"]),
        strip=None if raw["strip"] is None else dict(raw["strip"]),
        free_joints=list(raw["free_joints"]),
        dependent_joints=list(raw["dependent_joints"]),
        grid_values=list(raw["grid_values"]),
        target_separation=float(raw["target_separation"]),
        loads=dict(raw["loads"]),
        inputs=inputs,
    )


def grasp_json(result: GraspResult, robot: _core.RobotParams) -> dict[str, Any]:
    """What ``grasp.json`` holds: the inputs, the optimizer's summary and the bare robot's hover
    thrust in the chosen shape.

    Two hover thrusts, named apart: ``bare_hover_thrust_n`` is the robot alone in the chosen
    shape (no box); ``best.loaded_hover_thrust_n`` is the robot carrying its grasp force at the
    plan step ``best.load_angle_deg`` (also under ``best.hover_thrust_n``, the same values).
    """
    return {
        "inputs": result.inputs,
        "q_rad": result.q_best.tolist(),
        "q_deg": result.q_best_deg.tolist(),
        "bare_hover_thrust_n": _core.RobotModel(robot).at(result.q_best).hover_thrust.tolist(),
        **result.summary(),
    }
