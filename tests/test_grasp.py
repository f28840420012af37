"""The grasp optimizer against an independent numpy brute force, the model, limits and weights.

The numpy reference below is written from the math (docs/physics.md §2.5 and §9.2, and the
module docs of ``hydrus_core::planning::grasp_config``), not by calling the library's scorer:
kinematics from the parameters, the contact constraint by dense sampling and bisection, the box
section by clipping the turned rectangle, distances by dense sampling, Q inverted by numpy, the
joint statics by summing moments.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hydrus_pivot as hp
from conftest import run_program
from hydrus_pivot.grasp import GraspWeights, optimize_grasp

G = 9.80665
JOINT_TOL = 3.8e-4  # the model's joint-limit slack (half an encoder count), rad


class Reference:
    """The quad's planar model in numpy, batched over joint vectors."""

    def __init__(self, robot: hp.RobotParams) -> None:
        d = robot.to_dict()
        self.d = d
        self.l = d["link_length"]
        links = d["links"]
        self.n = len(links)
        ee = d["end_effector"]
        a, al = ee["arm_length"], ee["arm_angle"]
        self.head = np.array([-a * math.cos(al), a * math.sin(al), ee["height"]])
        self.tail = np.array([self.l + a * math.cos(al), a * math.sin(al), ee["height"]])
        m = np.array([lk["mass"] for lk in links], dtype=float)
        com = np.array([lk["com"] for lk in links], dtype=float)
        for i, p in ((0, self.head), (self.n - 1, self.tail)):
            total = m[i] + ee["mass"]
            com[i] = (com[i] * m[i] + p * ee["mass"]) / total
            m[i] = total
        self.m, self.com, self.mass = m, com, m.sum()
        self.rotor = np.array([lk["rotor"] for lk in links], dtype=float)
        self.drag = np.array([lk["rotor_direction"] for lk in links]) * d["m_f_rate"]
        self.base = d["baselink"] - 1
        self.guard = d["rotor_guard_radius"]
        self.r = ee["sphere_radius"]
        self.ee_height = ee["height"]

    def kin(self, q: np.ndarray) -> dict[str, np.ndarray]:
        q = np.atleast_2d(q)
        yaw = np.zeros((len(q), self.n))
        yaw[:, 1:] = np.cumsum(q, axis=1)
        c, s = np.cos(yaw), np.sin(yaw)
        o = np.zeros((len(q), self.n, 2))
        for i in range(1, self.n):
            o[:, i] = o[:, i - 1] + self.l * np.stack([c[:, i - 1], s[:, i - 1]], -1)

        def point(i: int, p: np.ndarray) -> np.ndarray:
            rot = np.stack([c[:, i] * p[0] - s[:, i] * p[1], s[:, i] * p[0] + c[:, i] * p[1]], -1)
            return o[:, i] + rot

        bodies = np.stack([point(i, self.com[i]) for i in range(self.n)], 1)
        cog = np.einsum("kid,i->kd", bodies, self.m) / self.mass
        cog_z = float(self.m @ self.com[:, 2] / self.mass)
        return {
            "yaw": yaw,
            "o": o,
            "end": o + self.l * np.stack([c, s], -1),
            "cog": cog,
            "cog_z": np.full(len(q), cog_z),
            "rotor": np.stack([point(i, self.rotor[i]) for i in range(self.n)], 1),
            "head": point(0, self.head),
            "tail": point(self.n - 1, self.tail),
        }

    def separation(self, q: np.ndarray) -> np.ndarray:
        k = self.kin(q)
        return np.linalg.norm(k["head"] - k["tail"], axis=-1)


def contact_roots(ref: Reference, a: float, target: float) -> list[float]:
    """Every b in [-π, π] with separation(a, b, a) = target: sampling and bisection."""
    b = np.linspace(-math.pi, math.pi, 4001)
    f = ref.separation(np.stack([np.full_like(b, a), b, np.full_like(b, a)], -1)) - target
    idx = np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)
    lo, hi = b[idx], b[idx + 1]
    flo = f[idx]
    for _ in range(60):
        mid = (lo + hi) / 2
        fm = ref.separation(np.stack([np.full_like(mid, a), mid, np.full_like(mid, a)], -1))
        fm = fm - target
        same = np.sign(fm) == np.sign(flo)
        lo, flo, hi = np.where(same, mid, lo), np.where(same, fm, flo), np.where(same, hi, mid)
    return list((lo + hi) / 2)


def box_section(box: hp.BoxParams, d: float) -> tuple[float, float]:
    """Hull of the x' ranges where the plane z' = d cuts the turned box, θ in [0, 90°]."""
    g, length, h = box.grasp_from_end, box.length, box.height
    corners = np.array([[-(length - g), -h / 2], [g, -h / 2], [g, h / 2], [-(length - g), h / 2]])
    lo, hi = math.inf, -math.inf
    for theta in np.radians(np.linspace(0.0, 90.0, 9001)):
        rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
        p = corners @ rot.T  # (x', z')
        for k in range(4):
            (x0, z0), (x1, z1) = p[k], p[(k + 1) % 4]
            if (z0 - d) * (z1 - d) <= 0 and z0 != z1:
                x = x0 + (d - z0) / (z1 - z0) * (x1 - x0)
                lo, hi = min(lo, x), max(hi, x)
    return lo, hi


def strip_distance(points: np.ndarray, x0: float, x1: float, hw: float) -> np.ndarray:
    dx = np.maximum(np.maximum(x0 - points[..., 0], points[..., 0] - x1), 0.0)
    dy = np.maximum(np.abs(points[..., 1]) - hw, 0.0)
    return np.hypot(dx, dy)


def segment_distance(a: np.ndarray, b: np.ndarray, x0: float, x1: float, hw: float) -> float:
    t = np.linspace(0.0, 1.0, 4001)[:, None]
    return float(strip_distance(a + t * (b - a), x0, x1, hw).min())


def authority(inv: np.ndarray, f: np.ndarray, fmin: float, fmax: float) -> np.ndarray:
    margin = np.maximum(np.minimum(fmax - f, f - fmin), 0.0)
    out = np.zeros(3)
    for k in range(3):
        d = np.abs(inv[:, k])
        ok = d > 1e-15
        out[k] = np.min(margin[ok] / d[ok])
    return out


def reference_search(
    robot: hp.RobotParams,
    box: hp.BoxParams,
    plan: hp.PivotPlan,
    step_deg: float,
    weights: GraspWeights,
    margin: float = 1.0,
    beam: float = 0.02,
) -> list[dict[str, object]]:
    """Brute-force symmetric search; every candidate with its feasibility and score."""
    ref = Reference(robot)
    d = ref.d
    fmin, fmax, effort = d["thrust_min"], d["thrust_max"], d["joint_effort"]
    target = box.width + 2 * ref.r
    x_near, x_far = box_section(box, -ref.ee_height)
    hw = box.width / 2
    k = int(np.argmax(np.hypot(plan.grasp_force[:, 0], plan.grasp_force[:, 1])))
    (fx, fz), squeeze = plan.grasp_force[k], plan.squeeze_force[k]

    def alloc(kin: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        yb = kin["yaw"][0, ref.base]
        rc = np.array([[math.cos(yb), -math.sin(yb)], [math.sin(yb), math.cos(yb)]])
        p_c = (kin["rotor"][0] - kin["cog"][0]) @ rc  # rows: rcᵀ (p − cog)
        q_mat = np.vstack([p_c[:, 1], -p_c[:, 0], ref.drag, np.ones(ref.n)])
        return q_mat, rc

    # Reference scales: physical ones and the authority at q = π/2 unloaded.
    q_ref = np.full(3, math.pi / 2)
    q_mat, _ = alloc(ref.kin(q_ref))
    f_ref = np.linalg.solve(q_mat, [0, 0, 0, ref.mass * G])
    mt_ref = authority(np.linalg.inv(q_mat), f_ref, fmin, fmax)
    s_var, s_sum, s_tau = ((fmax - fmin) / 2) ** 2, 3 * effort**2, effort**2

    out: list[dict[str, object]] = []
    for a in np.radians(np.arange(-90.0, 90.0 + 1e-9, step_deg)):
        for b in contact_roots(ref, float(a), target):
            q = np.array([a, b, a])
            kin = ref.kin(q)
            head, tail, cog = kin["head"][0], kin["tail"][0], kin["cog"][0]
            reason = ""
            if np.any(np.abs(q) > math.pi / 2 + JOINT_TOL):
                reason = "joint limit"
            rotor = kin["rotor"][0]
            pairs = [(0, 2), (0, 3), (1, 3)]
            if not reason and (
                any(np.linalg.norm(rotor[i] - rotor[j]) < 2 * ref.guard for i, j in pairs)
                or any(np.linalg.norm(head - rotor[i]) < ref.guard + ref.r for i in (1, 2, 3))
                or any(np.linalg.norm(tail - rotor[i]) < ref.guard + ref.r for i in (0, 1, 2))
            ):
                reason = "self-collision"
            mid = (head + tail) / 2
            u = (head - tail) / np.linalg.norm(head - tail)
            e = np.array([-u[1], u[0]])
            if (cog - mid) @ e < 0:
                e = -e

            def to_grasp(
                p: np.ndarray, mid: np.ndarray = mid, e: np.ndarray = e, u: np.ndarray = u
            ) -> np.ndarray:
                return np.stack([(p - mid) @ e, (p - mid) @ u], -1)

            if not reason:
                o, end = kin["o"][0], kin["end"][0]
                segs = [(o[i], end[i]) for i in range(4)] + [(o[0], head), (end[3], tail)]
                hit = any(
                    segment_distance(to_grasp(p0), to_grasp(p1), x_near, x_far, hw) < beam
                    for p0, p1 in segs
                ) or np.any(strip_distance(to_grasp(rotor), x_near, x_far, hw) < ref.guard)
                if hit:
                    reason = "box collision"
            # Loads on the spheres (at their centres): −f_R/2 each, squeeze outwards.
            e3, u3 = np.r_[e, 0.0], np.r_[u, 0.0]
            base = -fx / 2 * e3 + np.array([0.0, 0.0, -fz / 2])
            forces = [base + squeeze * u3, base - squeeze * u3]
            pos = [np.r_[head, ref.ee_height], np.r_[tail, ref.ee_height]]
            cog3 = np.r_[cog, kin["cog_z"][0]]
            tau = sum(np.cross(p - cog3, f) for p, f in zip(pos, forces, strict=True))
            f_net = forces[0] + forces[1]
            q_mat, rc = alloc(kin)
            rc3 = np.eye(3)
            rc3[:2, :2] = rc
            f_c, tau_c = rc3.T @ f_net, rc3.T @ tau
            sv = np.linalg.svd(q_mat, compute_uv=False)
            if not reason and sv.min() < 1e-7 * sv.max():
                reason = "singular allocation"
            thrust = np.linalg.solve(q_mat, np.r_[-tau_c, ref.mass * G - f_c[2]])
            if not reason and np.any((thrust < fmin + margin) | (thrust > fmax - margin)):
                reason = "thrust out of limits"
            mt = authority(np.linalg.inv(q_mat), thrust, fmin, fmax) if not reason else np.zeros(3)
            # Joint statics: hover balances vertical force and all moments; the in-plane net
            # force is carried by tilting each rotor's thrust in proportion to its share.
            total = ref.mass * G - f_c[2]
            p_c = (rotor - cog) @ rc  # rotor positions in frame C
            q_tilt = q_mat.copy()
            q_tilt[2] += -(p_c[:, 0] * f_c[1] - p_c[:, 1] * f_c[0]) / total
            thrust_s = np.linalg.solve(q_tilt, np.r_[-tau_c, total])
            tilt = -np.outer(thrust_s / total, np.r_[f_net[:2], 0.0])
            torque = np.zeros(3)
            for j in range(3):
                oj = kin["o"][0, j + 1]

                def mz(r: np.ndarray, f: np.ndarray, oj: np.ndarray = oj) -> float:
                    return float((r[0] - oj[0]) * f[1] - (r[1] - oj[1]) * f[0])

                moment = mz(tail, forces[1])
                for i in range(j + 1, 4):
                    moment += ref.drag[i] * thrust_s[i] + mz(rotor[i], tilt[i])
                torque[j] = -moment
            if not reason and np.any(np.abs(torque) > effort):
                reason = "torque limit"
            terms = [
                np.var(thrust) / s_var,
                float(np.mean(mt / mt_ref)),
                float(torque @ torque) / s_sum,
                np.var(torque) / s_tau,
            ]
            score = (
                weights.thrust_var * terms[0]
                - weights.authority * terms[1]
                + weights.torque_sum * terms[2]
                + weights.torque_var * terms[3]
            )
            out.append(
                {"q": q, "reason": reason, "score": score, "thrust": thrust, "torque": torque}
            )
    return out


@pytest.fixture(scope="module")
def paper_plan() -> hp.PivotPlan:
    return hp.plan_pivot(hp.BoxParams.paper())


@pytest.fixture(scope="module")
def best(robot: hp.RobotParams, paper_plan: hp.PivotPlan) -> hp.GraspResult:
    return optimize_grasp(robot, hp.BoxParams.paper(), paper_plan)


def test_best_grasp_touches_both_faces_and_respects_every_limit(
    robot: hp.RobotParams, model: hp.RobotModel, best: hp.GraspResult
) -> None:
    box = hp.BoxParams.paper()
    q = best.q_best
    assert q.shape == (3,)
    assert q[0] == q[2], "S = 0"
    c = model.at(q)
    p = c.ee_positions
    assert p is not None
    assert abs(np.linalg.norm(p[0] - p[1]) - (box.width + 2 * 0.03)) <= 1e-6
    assert c.is_feasible, c.infeasible_reason  # joint limits and self-collision unloaded
    k = best.best_index
    thrust = best.candidates["hover_thrust"][k]
    assert np.all(thrust >= robot.thrust_min + 1.0) and np.all(thrust <= robot.thrust_max - 1.0)
    assert np.all(np.abs(best.candidates["joint_torque"][k]) <= robot.joint_effort)
    # The sphere line is perpendicular to the box axis when the robot is placed on the box.
    pose = hp.geometry.grasp_placement(model, q, box)
    yaw = 2 * math.atan2(pose[5], pose[6])
    d = p[0] - p[1]
    assert abs(math.cos(yaw) * d[0] - math.sin(yaw) * d[1]) < 1e-9  # world x component
    # Every candidate with a root satisfies D = 0.
    err = best.candidates["separation_error"]
    has_root = np.array([r != "no contact solution" for r in best.candidates["reason"]])
    assert np.all(err[has_root] <= 1e-6)


def test_loaded_values_agree_with_the_model(
    model: hp.RobotModel, best: hp.GraspResult, paper_plan: hp.PivotPlan
) -> None:
    """Rebuild the load by hand and evaluate it with model.at and model.joint_torques."""
    q = best.q_best
    c = model.at(q)
    p = c.ee_positions
    assert p is not None
    mid = (p[0] + p[1]) / 2
    u = (p[0] - p[1]) / np.linalg.norm(p[0] - p[1])
    e = np.array([-u[1], u[0], 0.0])
    if (c.cog - mid) @ e < 0:
        e = -e
    k = int(np.argmax(np.hypot(*paper_plan.grasp_force.T)))
    (fx, fz), n = paper_plan.grasp_force[k], paper_plan.squeeze_force[k]
    base = -fx / 2 * e + [0.0, 0.0, -fz / 2]
    forces = np.array([base + n * u, base - n * u])
    tau = np.cross(p[0] - c.cog, forces[0]) + np.cross(p[1] - c.cog, forces[1])
    rc = np.array(
        [
            [math.cos(c.cog_yaw), -math.sin(c.cog_yaw), 0],
            [math.sin(c.cog_yaw), math.cos(c.cog_yaw), 0],
            [0, 0, 1],
        ]
    )
    loaded = model.at(q, rc.T @ forces.sum(0), rc.T @ tau)
    kb = best.best_index
    np.testing.assert_allclose(best.candidates["hover_thrust"][kb], loaded.hover_thrust, atol=1e-9)
    np.testing.assert_allclose(best.candidates["authority"][kb], loaded.authority, atol=1e-9)
    np.testing.assert_allclose(
        best.candidates["joint_torque"][kb], model.joint_torques(q, forces), atol=1e-9
    )
    # Vertical balance: the thrust carries the robot and the lift f_R,z it gives the box.
    assert loaded.hover_thrust.sum() == pytest.approx(c.total_mass * G + fz, abs=1e-9)


def test_numpy_brute_force_finds_the_same_best(
    robot: hp.RobotParams, paper_plan: hp.PivotPlan
) -> None:
    box = hp.BoxParams.paper()
    step = 3.0
    for weights in (GraspWeights(), GraspWeights(torque_sum=30.0), GraspWeights(authority=0.0)):
        ours = optimize_grasp(robot, box, paper_plan, resolution_deg=step, weights=weights)
        ref = reference_search(robot, box, paper_plan, step, weights)
        feasible = [r for r in ref if not r["reason"]]
        assert feasible
        best = min(feasible, key=lambda r: float(r["score"]))  # type: ignore[arg-type]
        assert np.all(np.abs(ours.q_best - best["q"]) <= math.radians(step)), (ours.q_best, best)
        assert ours.score_best == pytest.approx(best["score"], rel=1e-6)
        # Same candidate set and the same verdicts.
        n_ref = sum(1 for r in ref if r["reason"] != "joint limit")
        skip = ("joint limit", "no contact solution")
        n_ours = sum(1 for r in ours.candidates["reason"] if r not in skip)
        assert n_ours == n_ref
        assert ours.counts()["feasible"] == len(feasible)


@pytest.mark.parametrize("guard", [0.2, 0.32])
def test_grid_evaluator_agrees_with_model_at(robot: hp.RobotParams, guard: float) -> None:
    # The default guards never touch within the joint limits; larger ones do (self-collision).
    model = hp.RobotModel(robot.replace(rotor_guard_radius=guard))
    rng = np.random.default_rng(0)
    q = rng.uniform(-1.65, 1.65, size=(1000, 3))
    q[0] = 0.0  # straight line: singular
    g = model.evaluate_grid(q)
    assert g["hover_thrust"].shape == (1000, 4) and g["joint_torque"].shape == (1000, 3)
    names = g["reason_names"]
    kinds = set()
    for i in range(1000):
        c = model.at(q[i])
        np.testing.assert_allclose(g["hover_thrust"][i], c.hover_thrust, rtol=1e-9, atol=1e-9)
        assert g["thrust_variance"][i] == pytest.approx(c.thrust_variance, rel=1e-9, abs=1e-9)
        np.testing.assert_allclose(g["authority"][i], c.authority, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(g["joint_torque"][i], c.joint_torque, rtol=1e-9, atol=1e-12)
        assert bool(g["feasible"][i]) == c.is_feasible
        assert names[g["reason_code"][i]] == (c.infeasible_kind or "")
        kinds.add(c.infeasible_kind)
    assert {None, "joint limit", "singular allocation", "thrust out of limits"} <= kinds
    if guard > 0.3:
        assert "self-collision" in kinds


def test_grid_evaluator_reuses_out_arrays(model: hp.RobotModel) -> None:
    rng = np.random.default_rng(3)
    a, b = rng.uniform(-1.6, 1.6, size=(2, 5000, 3))
    first = model.evaluate_grid(a)
    ids = {k: id(v) for k, v in first.items()}
    again = model.evaluate_grid(b, out=first)
    assert again is first and all(id(again[k]) == ids[k] for k in ids)
    fresh = model.evaluate_grid(b)
    for key in ("hover_thrust", "thrust_variance", "authority", "joint_torque"):
        np.testing.assert_array_equal(again[key], fresh[key])
    np.testing.assert_array_equal(again["reason_code"], fresh["reason_code"])
    np.testing.assert_array_equal(again["feasible"], fresh["feasible"])
    with pytest.raises(hp.InvalidParamsError, match="hover_thrust"):
        model.evaluate_grid(b[:10], out=first)


def test_grid_evaluator_without_joint_statics(model: hp.RobotModel) -> None:
    q = np.random.default_rng(4).uniform(-1.7, 1.7, size=(3001, 3))
    full = model.evaluate_grid(q)
    lean = model.evaluate_grid(q, joint_torque=False)
    assert "joint_torque" not in lean
    for key in ("hover_thrust", "thrust_variance", "authority", "reason_code", "feasible"):
        np.testing.assert_array_equal(lean[key], full[key])
    # Reversed rows land in other lanes (chunk tails go through the model): equal to rounding.
    again = model.evaluate_grid(q[::-1].copy(), out=lean, joint_torque=False)
    np.testing.assert_allclose(again["hover_thrust"], full["hover_thrust"][::-1], rtol=1e-12)
    with pytest.raises(hp.InvalidParamsError, match="joint_torque"):
        model.evaluate_grid(q, out=lean)


def test_grid_evaluator_rejects_bad_batches(model: hp.RobotModel) -> None:
    with pytest.raises(hp.InvalidParamsError, match="q_batch"):
        model.evaluate_grid(np.zeros((10, 4)))
    with pytest.raises(hp.InvalidParamsError, match="q_batch"):
        model.evaluate_grid(np.zeros(9))
    q = np.ones((50, 3))
    q[31, 2] = np.nan
    with pytest.raises(hp.InvalidParamsError, match=r"q_batch\[31, 2\]"):
        model.evaluate_grid(q)


def test_heavy_box_is_infeasible_with_reasons(robot: hp.RobotParams) -> None:
    heavy = hp.BoxParams.paper().replace(mass=4.0)
    with pytest.raises(hp.InfeasibleError) as err:
        optimize_grasp(robot, heavy)
    msg = str(err.value)
    assert "no feasible grasp configuration" in msg
    assert "thrust out of limits" in msg and "joint limit" in msg
    # The counts add up to the candidates.
    counts = [int(tok) for tok in msg.split(": ")[-1].replace(",", "").split() if tok.isdigit()]
    assert sum(counts) == int(msg.split(" among ")[1].split()[0])


def test_box_wider_than_any_reach_is_infeasible(robot: hp.RobotParams) -> None:
    with pytest.raises(hp.InfeasibleError, match="no configuration reaches the box width"):
        optimize_grasp(robot, hp.BoxParams.paper().replace(width=3.0))


@pytest.mark.parametrize(
    ("weights", "key", "sign"),
    [
        (GraspWeights(torque_sum=50.0), "torque_sum", -1),
        (GraspWeights(authority=0.0, torque_sum=0.0, torque_var=0.0), "thrust_variance", -1),
        (GraspWeights(authority=200.0), "term_mt", +1),
    ],
)
def test_one_weight_moves_the_optimum_its_way(
    robot: hp.RobotParams, paper_plan: hp.PivotPlan, weights: GraspWeights, key: str, sign: int
) -> None:
    box = hp.BoxParams.paper()
    base = optimize_grasp(robot, box, paper_plan, resolution_deg=1.0)
    moved = optimize_grasp(robot, box, paper_plan, resolution_deg=1.0, weights=weights)
    before = base.candidates[key][base.best_index]
    after = moved.candidates[key][moved.best_index]
    assert sign * (after - before) >= 0
    # It is also the best value of that quantity over the feasible candidates (when the weight
    # dominates), not just a move.
    f = moved.candidates["feasible"]
    vals = moved.candidates[key][f]
    target = vals.min() if sign < 0 else vals.max()
    assert after == pytest.approx(target, rel=1e-3)


def test_large_torque_weight_lowers_the_torques(
    robot: hp.RobotParams, paper_plan: hp.PivotPlan
) -> None:
    box = hp.BoxParams.paper()
    base = optimize_grasp(robot, box, paper_plan)
    heavy = optimize_grasp(robot, box, paper_plan, weights=GraspWeights(torque_sum=100.0))
    assert (
        heavy.candidates["torque_sum"][heavy.best_index]
        < base.candidates["torque_sum"][base.best_index] - 1.0
    )


def test_asymmetric_search_is_at_least_as_good(
    robot: hp.RobotParams, model: hp.RobotModel, paper_plan: hp.PivotPlan
) -> None:
    box = hp.BoxParams.paper()
    sym = optimize_grasp(robot, box, paper_plan, resolution_deg=2.0)
    asym = optimize_grasp(robot, box, paper_plan, symmetric=False, resolution_deg=2.0)
    assert asym.score_best <= sym.score_best + 1e-12
    assert asym.free_joints == [0, 2] and asym.dependent_joints == [1]
    p = model.at(asym.q_best).ee_positions
    assert p is not None
    assert abs(np.linalg.norm(p[0] - p[1]) - asym.target_separation) <= 1e-6
    assert len(asym.grid_values) == 2


def _min_clearance(ref: Reference, q: np.ndarray, box: hp.BoxParams, beam: float) -> float:
    """Smallest (distance − radius) of links, arms and guards to the box's swept strip."""
    x_near, x_far = box_section(box, -ref.ee_height)
    hw = box.width / 2
    kin = ref.kin(q)
    head, tail, cog = kin["head"][0], kin["tail"][0], kin["cog"][0]
    mid = (head + tail) / 2
    u = (head - tail) / np.linalg.norm(head - tail)
    e = np.array([-u[1], u[0]])
    if (cog - mid) @ e < 0:
        e = -e

    def to_grasp(p: np.ndarray) -> np.ndarray:
        return np.stack([(p - mid) @ e, (p - mid) @ u], -1)

    o, end = kin["o"][0], kin["end"][0]
    segs = [(o[i], end[i]) for i in range(4)] + [(o[0], head), (end[3], tail)]
    clear = [segment_distance(to_grasp(a), to_grasp(b), x_near, x_far, hw) - beam for a, b in segs]
    guards = strip_distance(to_grasp(kin["rotor"][0]), x_near, x_far, hw) - ref.guard
    return float(min(*clear, *guards))


def test_box_collision_verdicts_agree_with_sampled_distances(
    robot: hp.RobotParams, paper_plan: hp.PivotPlan
) -> None:
    box = hp.BoxParams.paper()
    res = optimize_grasp(robot, box, paper_plan, symmetric=False, resolution_deg=1.0)
    reasons = res.candidates["reason"]
    hits = [k for k, r in enumerate(reasons) if r == "box collision"]
    clear = [k for k, r in enumerate(reasons) if r in ("", "thrust out of limits", "torque limit")]
    assert len(hits) > 20 and len(clear) > 20
    ref = Reference(robot)
    rng = np.random.default_rng(5)
    for k in rng.choice(hits, 20, replace=False):
        assert _min_clearance(ref, res.candidates["q"][k], box, 0.02) < 1e-6
    for k in rng.choice(clear, 20, replace=False):
        assert _min_clearance(ref, res.candidates["q"][k], box, 0.02) > -1e-6


def test_every_step_is_feasible_at_all_steps(robot: hp.RobotParams) -> None:
    box = hp.BoxParams.paper()
    plan = hp.plan_pivot(box, step_deg=5.0)
    worst = optimize_grasp(robot, box, plan, resolution_deg=2.0)
    every = optimize_grasp(robot, box, plan, resolution_deg=2.0, load_case="all")
    # The worst-step load is among the steps, so the every-step score is never better.
    assert every.score_best >= worst.candidates["score"][every.best_index] - 1e-12
    assert len(every.loads["angle"]) == len(plan)


def test_bad_inputs_name_the_field(robot: hp.RobotParams, paper_plan: hp.PivotPlan) -> None:
    box = hp.BoxParams.paper()
    with pytest.raises(hp.InvalidParamsError, match=r"weights\.thrust_var"):
        optimize_grasp(robot, box, paper_plan, weights=GraspWeights(thrust_var=math.nan))
    with pytest.raises(hp.InvalidParamsError, match=r"weights\.authority"):
        optimize_grasp(robot, box, paper_plan, weights=GraspWeights(authority=-1.0))
    for res in (0.0, -1.0, math.nan):
        with pytest.raises(hp.InvalidParamsError, match="resolution_deg"):
            optimize_grasp(robot, box, paper_plan, resolution_deg=res)
    with pytest.raises(hp.InvalidParamsError, match="thrust_margin"):
        optimize_grasp(robot, box, paper_plan, thrust_margin=12.0)
    with pytest.raises(hp.InvalidParamsError, match=r"robot\.end_effector"):
        optimize_grasp(hp.RobotParams.hydrus(end_effectors=False), box, paper_plan)
    with pytest.raises(hp.InvalidParamsError, match="load_case"):
        optimize_grasp(robot, box, paper_plan, load_case="some")  # type: ignore[arg-type]


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    width=st.floats(0.16, 0.34),
    mass=st.floats(0.4, 1.4),
    grasp=st.floats(0.04, 0.15),
)
def test_best_is_a_valid_grasp_for_random_boxes(
    robot: hp.RobotParams, model: hp.RobotModel, width: float, mass: float, grasp: float
) -> None:
    # Every box of this range (up to 1.4 kg, below the quad's 1.48 kg pivot limit) has a grasp:
    # an infeasible one fails the test instead of being skipped.
    box = hp.BoxParams.paper().replace(width=width, mass=mass, grasp_from_end=grasp)
    res = optimize_grasp(model, box, resolution_deg=2.0)
    q = res.q_best
    p = model.at(q).ee_positions
    assert p is not None
    assert abs(np.linalg.norm(p[0] - p[1]) - (width + 0.06)) <= 1e-6
    k = res.best_index
    assert res.candidates["feasible"][k] and q[0] == q[2]
    assert np.all(np.abs(res.candidates["joint_torque"][k]) <= robot.joint_effort)
    thrust = res.candidates["hover_thrust"][k]
    assert np.all((thrust >= robot.thrust_min + 1) & (thrust <= robot.thrust_max - 1))
    assert res.candidates["score"][k] == np.nanmin(
        np.where(res.candidates["feasible"], res.candidates["score"], np.nan)
    )


def test_optimize_command_writes_json_and_png(tmp_path: Path, best: hp.GraspResult) -> None:
    out = tmp_path / "run"
    # The fixture's question: the paper plan's worst step at the planner's squeeze safety.
    res = run_program(
        "optimize", "--squeeze-safety", "1.5", "--load-case", "worst", "--out", str(out)
    )
    assert res.returncode == 0, res.stderr
    assert "best q" in res.stdout
    data = json.loads((out / "grasp.json").read_text())
    np.testing.assert_allclose(data["best"]["q_deg"], best.q_best_deg, atol=1e-12)
    assert len(data["best"]["hover_thrust_n"]) == 4 and len(data["best"]["joint_torque_nm"]) == 3
    assert set(data["best"]["terms"]) == {"term_var", "term_mt", "term_sum", "term_tau"}
    assert (out / "grasp.png").stat().st_size > 10_000
    asym = run_program(
        "optimize", "--asymmetric", "--resolution-deg", "3", "--out", str(tmp_path / "a")
    )
    assert asym.returncode == 0, asym.stderr
    assert (tmp_path / "a" / "grasp.png").exists()


def test_optimize_command_fails_with_one_line(tmp_path: Path) -> None:
    out = tmp_path / "heavy"
    res = run_program("optimize", "--box-mass", "4", "--out", str(out))
    assert res.returncode == 1
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hydrus-pivot: error:")
    assert "thrust out of limits" in lines[0]
    assert not out.exists()


def _placement_reference(
    model: hp.RobotModel, q: list[float], box: hp.BoxParams, theta: float
) -> np.ndarray:
    """The grasp placement rule in numpy, from the model's sphere centres and CoG."""
    c = model.at(q)
    p = c.ee_positions
    assert p is not None
    mid = (p[0] + p[1]) / 2
    e = (p[0] - p[1]) / np.linalg.norm(p[0] - p[1])
    yaw = math.pi / 2 - math.atan2(e[1], e[0])

    def rz(y: float) -> np.ndarray:
        return np.array(
            [[math.cos(y), -math.sin(y), 0.0], [math.sin(y), math.cos(y), 0.0], [0.0, 0.0, 1.0]]
        )

    if (rz(yaw) @ (c.cog - mid))[0] < 0:
        yaw += math.pi
    a, b = box.length - box.grasp_from_end, box.height / 2
    grasp = np.array(
        [a * math.cos(theta) - b * math.sin(theta), 0.0, a * math.sin(theta) + b * math.cos(theta)]
    )
    pos = grasp - rz(yaw) @ mid
    return np.array([*pos, 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])


@pytest.mark.parametrize("q", [[1.2, 1.5, 1.2], [-1.2, -1.5, -1.2], [0.9, 1.7, 1.3]])
@pytest.mark.parametrize("theta", [0.0, 0.4, math.pi / 2])
def test_grasp_placement_matches_the_numpy_rule(
    model: hp.RobotModel, q: list[float], theta: float
) -> None:
    box = hp.BoxParams.paper()
    pose = hp.geometry.grasp_placement(model, q, box, theta)
    assert pose.shape == (7,)
    np.testing.assert_allclose(pose, _placement_reference(model, q, box, theta), rtol=0, atol=1e-12)
    ref = _placement_reference(model, q, box, 0.0)
    yaw = hp._core.grasp_yaw(model, q)
    assert abs(math.sin(yaw / 2) - ref[5]) <= 1e-12 and abs(math.cos(yaw / 2) - ref[6]) <= 1e-12


def test_grasp_placement_needs_end_effectors(bare_model: hp.RobotModel) -> None:
    with pytest.raises(hp.InvalidParamsError, match=r"`robot\.end_effector`"):
        hp.geometry.grasp_placement(bare_model, [1.2, 1.5, 1.2], hp.BoxParams.paper())
    with pytest.raises(hp.InvalidParamsError, match=r"`robot\.end_effector`"):
        hp._core.grasp_yaw(bare_model, [1.2, 1.5, 1.2])


# --- The scalable search (n > 4) ---------------------------------------------------------


@pytest.fixture(scope="module")
def mission_plan() -> hp.PivotPlan:
    return hp.plan_pivot(hp.BoxParams.paper(), squeeze_safety=3.0)


def test_quad_default_is_the_unchanged_grid_and_the_search_finds_its_optimum(
    robot: hp.RobotParams, mission_plan: hp.PivotPlan
) -> None:
    box = hp.BoxParams.paper()
    auto = optimize_grasp(robot, box, mission_plan, load_case="all")
    grid = optimize_grasp(robot, box, mission_plan, load_case="all", method="grid")
    search = optimize_grasp(robot, box, mission_plan, load_case="all", method="search")
    assert auto.inputs["method"] == "grid" and search.inputs["method"] == "search"
    np.testing.assert_array_equal(auto.q_best, grid.q_best)
    assert auto.score_best == grid.score_best
    # The search evaluates a subset of the grid's candidates and reaches the grid's optimum.
    np.testing.assert_array_equal(search.q_best, grid.q_best)
    assert search.score_best == grid.score_best
    assert len(search) < len(grid)


def test_hexa_search_is_at_least_as_good_as_the_exhaustive_5deg_grid() -> None:
    hexa = hp.RobotParams.hydrus(6)
    box = hp.BoxParams.paper()
    plan = hp.plan_pivot(box, robot=hexa, squeeze_safety=3.0)
    search = optimize_grasp(hexa, box, plan, load_case="all")
    coarse = optimize_grasp(hexa, box, plan, load_case="all", method="grid", resolution_deg=5.0)
    assert search.inputs["method"] == "search"
    assert coarse.inputs["method"] == "grid" and len(coarse) > 1000
    # Lattice points of the 5° grid and the 0.5° lattice agree to rounding (1e-15 rad).
    assert search.score_best <= coarse.score_best + 1e-12
    # Its answer is a valid candidate: D = 0 and every limit under every plan step.
    assert search.candidates["separation_error"][search.best_index] <= 1e-9
    q = search.q_best
    assert q[0] == q[-1] and q[1] == q[-2], "S = 0"


def test_a_search_too_long_is_refused_with_its_estimate() -> None:
    hexa = hp.RobotParams.hydrus(6)
    box = hp.BoxParams.paper()
    plan = hp.plan_pivot(box, robot=hexa, squeeze_safety=3.0)
    with pytest.raises(hp.InvalidParamsError, match=r"would take about \d+ s .*method \"search\""):
        optimize_grasp(hexa, box, plan, load_case="all", method="grid", max_seconds=1.0)
    with pytest.raises(hp.InvalidParamsError, match="max_seconds"):
        optimize_grasp(hexa, box, plan, max_seconds=0.0)
    with pytest.raises(hp.InvalidParamsError, match="method"):
        optimize_grasp(hexa, box, plan, method="bisect")  # type: ignore[arg-type]
