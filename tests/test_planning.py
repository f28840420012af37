"""The pivot force planner against statics, two independent QP formulations and monotonicity."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import minimize

import hydrus_pivot as hp
from conftest import run_program
from hydrus_pivot.planning import PivotPlan, PlannerWeights, plan_pivot

G = 9.80665
BOX = hp.BoxParams.paper()


def geometry(box: hp.BoxParams, theta: float) -> tuple[np.ndarray, np.ndarray]:
    """Grasp point and CoM in the world x-z plane, written independently of the library."""
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    grasp = rot @ [box.length - box.grasp_from_end, box.height / 2]
    com = rot @ [box.length / 2, box.height / 2]
    return grasp, com


def cross(a: np.ndarray, f: np.ndarray) -> float:
    return float(a[0] * f[1] - a[1] * f[0])


def clarabel_qp(
    hess: np.ndarray,
    lin: np.ndarray,
    a_eq: np.ndarray,
    b_eq: np.ndarray,
    a_in: np.ndarray,
    b_in: np.ndarray,
) -> np.ndarray:
    """min ½ xᵀ H x + cᵀ x s.t. A_eq x = b_eq, A_in x <= b_in, by the Python Clarabel package
    (the independent reference), to 1e-11."""
    st = clarabel.DefaultSettings()
    st.verbose = False
    st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = 1e-11
    s = clarabel.DefaultSolver(
        sp.triu(sp.csc_matrix(hess)).tocsc(),
        lin,
        sp.csc_matrix(np.vstack([a_eq, a_in])),
        np.r_[b_eq, b_in],
        [clarabel.ZeroConeT(len(b_eq)), clarabel.NonnegativeConeT(len(b_in))],
        st,
    )
    sol = s.solve()
    assert sol.status == clarabel.SolverStatus.Solved
    return np.asarray(sol.x)


def reduced_qp(box, mu, weights, prev, theta, solver: str) -> np.ndarray:
    """The same QP with f_e eliminated: variables (f_R,x, f_R,z, ε)."""
    mg = box.mass * G
    p_r, p_g = geometry(box, theta)
    w_r, w_d = np.asarray(weights.w_r), np.asarray(weights.w_delta)
    hess = np.zeros((3, 3))
    hess[:2, :2] = 2 * (w_r + w_d)
    lin = np.r_[-2 * w_d @ prev, -weights.v_eps]
    a_eq = np.array([[-p_r[1], p_r[0], 0.0]])
    b_eq = np.array([p_g[0] * mg])
    # -f_e,x + μ f_e,z >= ε and f_e,x + μ f_e,z >= ε with f_e = (0, m g) - f_R; ε >= 0.
    a_in = np.array([[-1.0, mu, 1.0], [1.0, mu, 1.0], [0.0, 0.0, -1.0]])
    b_in = np.array([mu * mg, mu * mg, 0.0])
    if solver == "clarabel":
        return clarabel_qp(hess, lin, a_eq, b_eq, a_in, b_in)
    res = minimize(
        lambda x: 0.5 * x @ hess @ x + lin @ x,
        x0=np.r_[prev, 0.0],
        jac=lambda x: hess @ x + lin,
        constraints=[
            {"type": "eq", "fun": lambda x: a_eq @ x - b_eq, "jac": lambda x: a_eq},
            {"type": "ineq", "fun": lambda x: b_in - a_in @ x, "jac": lambda x: -a_in},
        ],
        method="SLSQP",
        options={"ftol": 1e-12, "maxiter": 1000},
    )
    assert res.success, res.message
    return np.asarray(res.x)


@pytest.fixture(scope="module")
def plan() -> PivotPlan:
    return plan_pivot(BOX)


def test_every_step_is_in_equilibrium_inside_the_cone(plan: PivotPlan) -> None:
    mg = BOX.mass * G
    assert len(plan) == 91
    np.testing.assert_allclose(plan.angle_deg, np.arange(91.0), atol=1e-12)
    for k, theta in enumerate(plan.angle):
        p_r, p_g = geometry(BOX, theta)
        np.testing.assert_allclose(plan.grasp_point[k], p_r, atol=1e-12)
        f_r, f_e = plan.grasp_force[k], plan.ground_force[k]
        np.testing.assert_allclose(f_r + f_e, [0.0, mg], atol=1e-9)  # (7)
        assert abs(cross(p_r, f_r) - cross(p_g, np.array([0.0, mg]))) < 1e-9  # (8), p_e = 0
        eps = plan.friction_residual[k]
        assert eps >= -1e-9
        assert -f_e[0] + BOX.mu * f_e[1] >= eps - 1e-9  # (9)-(10)
        assert f_e[0] + BOX.mu * f_e[1] >= eps - 1e-9
    assert all(s in ("Solved", "AlmostSolved") for s in plan.status)


@pytest.mark.parametrize("solver", ["clarabel", "scipy"])
def test_independent_formulations_agree(plan: PivotPlan, solver: str) -> None:
    weights = PlannerWeights()
    prev = np.zeros(2)
    mg = BOX.mass * G
    for k, theta in enumerate(plan.angle):
        x = reduced_qp(BOX, BOX.mu, weights, prev, theta, solver)
        np.testing.assert_allclose(plan.grasp_force[k], x[:2], atol=1e-6, err_msg=f"θ_{k}")
        np.testing.assert_allclose(plan.ground_force[k], [-x[0], mg - x[1]], atol=1e-6)
        assert abs(plan.friction_residual[k] - x[2]) < 1e-6
        prev = x[:2]


@pytest.mark.parametrize("warm_start", ["zero", "solve"])
def test_exact_path_agrees_with_clarabel(plan: PivotPlan, warm_start: str) -> None:
    ref = plan if warm_start == "zero" else plan_pivot(BOX, warm_start="solve")
    exact = plan_pivot(BOX, solver="exact", warm_start=warm_start)
    np.testing.assert_allclose(exact.grasp_force, ref.grasp_force, atol=1e-6)
    np.testing.assert_allclose(exact.friction_residual, ref.friction_residual, atol=1e-6)


def test_lift_at_zero_is_the_lever_rule_when_horizontal_force_vanishes() -> None:
    # The single-step optimum at θ = 0 has f_R,x = 0 (the cost has a kink there), so the lift is
    # exactly m g x_g / x_R: about half the weight with the grasp near the far end.
    plan = plan_pivot(BOX, warm_start="solve")
    mg = BOX.mass * G
    p_r, p_g = geometry(BOX, 0.0)
    assert abs(plan.grasp_force[0, 0]) < 1e-6
    assert plan.grasp_force[0, 1] == pytest.approx(mg * p_g[0] / p_r[0], abs=1e-6)
    assert 0.45 * mg < plan.grasp_force[0, 1] < 0.55 * mg


def test_forces_follow_gravity_moment_sign_change(plan: PivotPlan) -> None:
    turn = math.degrees(math.atan2(BOX.length, BOX.height))  # CoM over the pivot edge
    mg = BOX.mass * G
    gravity_moment = np.array([cross(geometry(BOX, t)[1], np.array([0, mg])) for t in plan.angle])
    grasp_moment = np.array(
        [cross(plan.grasp_point[k], plan.grasp_force[k]) for k in range(len(plan))]
    )
    before, after = plan.angle_deg < turn, plan.angle_deg > turn
    assert np.all(gravity_moment[before] > 0) and np.all(gravity_moment[after] < 0)
    assert np.all(grasp_moment[before] > 0) and np.all(grasp_moment[after] < 0)
    assert plan.summary()["com_over_pivot_angle_deg"] == math.ceil(turn)


def _max_step(p: PivotPlan) -> float:
    return float(np.abs(np.diff(p.grasp_force, axis=0)).max())


def test_monotonic_in_the_weights_and_mu() -> None:
    steps = [
        _max_step(plan_pivot(BOX, weights=PlannerWeights(w_delta=((w, 0), (0, w)))))
        for w in (0.5, 5.0, 50.0)
    ]
    assert steps[0] > steps[1] > steps[2]
    eps = [
        plan_pivot(BOX, weights=PlannerWeights(v_eps=v)).friction_residual.mean()
        for v in (0.5, 1.0, 2.0)
    ]
    assert eps[0] < eps[1] < eps[2]
    margins = [plan_pivot(BOX, mu=mu).cone_margin.min() for mu in (0.3, 0.5, 0.8)]
    assert margins[0] < margins[1] < margins[2]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mu": -0.1}, "mu"),
        ({"step_deg": 7.0}, "step_deg"),
        ({"step_deg": 0.0}, "step_deg"),
        ({"weights": PlannerWeights(v_eps=math.nan)}, "weights.v_eps"),
        ({"weights": PlannerWeights(w_r=((1.0, 2.0), (2.0, 1.0)))}, "weights.w_r"),
        ({"weights": PlannerWeights(w_delta=((1.0, 0.0), (0.5, 1.0)))}, "weights.w_delta"),
        ({"weights": PlannerWeights(w_r=((0, 0), (0, 0)), w_delta=((0, 0), (0, 0)))}, "weights"),
        ({"grasp_from_end": 1.5}, "grasp_from_end"),
        ({"warm_start": "hot"}, "warm_start"),
        ({"solver": "osqp"}, "solver"),
    ],
)
def test_bad_inputs_name_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(hp.InvalidParamsError, match=field):
        plan_pivot(BOX, **kwargs)


def test_negative_mass_is_rejected_by_the_box() -> None:
    with pytest.raises(hp.InvalidParamsError, match="mass"):
        hp.BoxParams(mass=-1.0)


def test_impossible_margin_raises_infeasible_naming_theta() -> None:
    with pytest.raises(hp.InfeasibleError, match=r"θ = \d+\.\d+°"):
        plan_pivot(BOX, mu=0.05, min_margin=3.0)


def test_npz_round_trip(plan: PivotPlan, tmp_path: Path) -> None:
    path = tmp_path / "plan.npz"
    plan.to_npz(path)
    back = PivotPlan.from_npz(path)
    for name in PivotPlan._ARRAYS:
        np.testing.assert_array_equal(getattr(back, name), getattr(plan, name))
    assert back.status == plan.status and back.inputs == plan.inputs
    exact = plan_pivot(BOX, solver="exact")
    assert set(plan.status) | set(exact.status) <= {"Solved", "AlmostSolved", "Polished", "Exact"}


def _rewritten(plan: PivotPlan, path: Path, **changes: object) -> Path:
    """``plan`` written with some arrays replaced (``None`` drops one)."""
    arrays: dict[str, object] = {n: getattr(plan, n) for n in PivotPlan._ARRAYS}
    arrays |= {"status": np.array(plan.status), "inputs": np.array(json.dumps(plan.inputs))}
    for name, value in changes.items():
        if value is None:
            del arrays[name]
        else:
            arrays[name] = value
    np.savez(path, **arrays)  # type: ignore[arg-type]
    return path


@pytest.mark.parametrize(
    ("case", "words"),
    [
        ("random-bytes", "not an .npz (zip) archive"),
        ("truncated-zip", "not an .npz (zip) archive|unreadable archive"),
        ("missing-array", "missing arrays grasp_force"),
        ("inputs-not-json", "invalid `inputs`: not JSON"),
        ("banana-status", 'invalid `status[3]` = "banana"'),
        ("short-status", "iterations/status"),
        ("object-array", "unreadable archive"),
    ],
)
def test_a_file_that_is_not_a_plan_is_an_error_naming_it(
    plan: PivotPlan, tmp_path: Path, case: str, words: str
) -> None:
    path = tmp_path / f"{case}.npz"
    if case == "random-bytes":
        path.write_bytes(np.random.default_rng(0).bytes(4096))
    elif case == "truncated-zip":
        plan.to_npz(path)
        path.write_bytes(path.read_bytes()[:300])
    elif case == "missing-array":
        _rewritten(plan, path, grasp_force=None)
    elif case == "inputs-not-json":
        _rewritten(plan, path, inputs=np.array("{not json"))
    elif case == "banana-status":
        status = list(plan.status)
        status[3] = "banana"
        _rewritten(plan, path, status=np.array(status))
    elif case == "short-status":
        _rewritten(plan, path, status=np.array(plan.status[:-1]))
    else:
        _rewritten(plan, path, angle=np.array([{"a": 1}] * len(plan.angle), dtype=object))
    with pytest.raises(hp.InvalidParamsError, match=f"^{re.escape(str(path))}: ") as e:
        PivotPlan.from_npz(path)
    assert any(w in str(e.value) for w in words.split("|")), str(e.value)
    assert "\n" not in str(e.value)
    with pytest.raises(FileNotFoundError, match="nowhere"):
        PivotPlan.from_npz(tmp_path / "nowhere.npz")


def test_cli_plan_writes_the_run_folder(tmp_path: Path) -> None:
    out = tmp_path / "run"
    res = run_program("plan", "--mu", "0.6", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == ["plan.json", "plan.npz", "plan.png"]
    meta = json.loads((out / "plan.json").read_text())
    assert meta["inputs"]["mu"] == 0.6
    assert meta["summary"]["peak_lift_force_n"] > 0
    assert "peak lift" in res.stdout
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    argv = ["plan", "--step-deg", "7", "--out", str(out), "--overwrite"]
    bad = subprocess.run(
        [sys.executable, "-m", "hydrus_pivot.cli", *argv],
        capture_output=True,
        text=True,
        check=False,
    )
    # A bad input (7 does not divide 90) is exit 2, before anything is written.
    assert bad.returncode == 2 and "step_deg" in bad.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    # The failed run left the previous folder untouched and no partial folder behind.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_end_effector_friction_and_gravity_come_from_the_robot() -> None:
    robot = hp.RobotParams.hydrus()
    base = plan_pivot(BOX, robot=robot)
    # The squeeze is |f_R| / (2 μ_ee) · safety: halving μ_ee doubles it, the forces stay.
    slippery = plan_pivot(BOX, robot=robot.replace(end_effector={"friction": 0.5}))
    np.testing.assert_allclose(slippery.squeeze_force, 2 * base.squeeze_force, rtol=1e-12)
    np.testing.assert_array_equal(slippery.grasp_force, base.grasp_force)
    # The force balance (7) holds with the robot's gravity, not a constant.
    moon = plan_pivot(BOX, robot=robot.replace(gravity=1.62))
    lift = moon.grasp_force[:, 1] + moon.ground_force[:, 1]
    np.testing.assert_allclose(lift, BOX.mass * 1.62, rtol=1e-9)
    assert moon.inputs["gravity"] == 1.62
    with pytest.raises(hp.InvalidParamsError, match=r"robot\.end_effector"):
        plan_pivot(BOX, robot=robot.replace(end_effector=None))


def test_compiled_plan_from_arrays_is_checked(plan: PivotPlan) -> None:
    arrays = {name: getattr(plan, name) for name in PivotPlan._ARRAYS}
    arrays["iterations"] = arrays["iterations"].tolist()
    again = hp._core.PivotPlan(**arrays, status=plan.status)
    assert again == plan.core
    bad = {**arrays, "squeeze_force": arrays["squeeze_force"][:-1]}
    with pytest.raises(hp.InvalidParamsError, match="squeeze_force"):
        hp._core.PivotPlan(**bad, status=plan.status)
    backwards = {**arrays, "angle": arrays["angle"][::-1].copy()}
    with pytest.raises(hp.InvalidParamsError, match="increasing"):
        hp._core.PivotPlan(**backwards, status=plan.status)


# --- The k-contact plan (`_core.plan_pivot_multi`) against the Python clarabel package ---

MULTI_POINTS = np.array([[BOX.length - 0.05, BOX.height / 2], [BOX.length - 0.35, BOX.height]])
MULTI_LIMITS = np.array([[0.0, 0.0, 3.0], [0.0, -0.5, 5.0]])


def multi_plan(**kw: Any) -> dict[str, Any]:
    """The k-contact plan with the single plan's defaults, 5° steps and 8-sided envelopes."""
    args: dict[str, Any] = dict(
        robot=hp.RobotParams(),
        box_params=BOX,
        points=MULTI_POINTS,
        limits=MULTI_LIMITS,
        squeeze_max=None,
        pivot="ground",
        pivot_point=(0.0, 0.0),
        pivot_limit=None,
        pivot_squeeze_max=None,
        mu=BOX.mu,
        step_deg=5.0,
        v_eps=1.0,
        w_r=((0.1, 0.0), (0.0, 0.1)),
        w_delta=((10.0, 0.0), (0.0, 10.0)),
        warm_start="zero",
        squeeze_safety=1.5,
        min_margin=0.0,
        min_normal=0.0,
        solver="clarabel",
        share_weight=100.0,
        polygon_sides=8,
    )
    args.update(kw)
    return hp._core.plan_pivot_multi(**args)


def full_qp(theta: float, prev: np.ndarray, share_weight: float, sides: int) -> np.ndarray:
    """Two grasps on the ground, unsubstituted: x = (f_1, f_2, f_e, ε), the force and moment
    balance as equalities, written from the physics and solved by the clarabel package."""
    mg = BOX.mass * G
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    pts = [rot @ p for p in MULTI_POINTS]
    com = rot @ [BOX.length / 2, BOX.height / 2]
    hess = np.zeros((7, 7))
    lin = np.zeros(7)
    for i in range(2):
        hess[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = 2 * (0.1 + 10.0) * np.eye(2)
        lin[2 * i : 2 * i + 2] = -2 * 10.0 * prev[i]
    lin[6] = -1.0
    # Load sharing: w_s r̄² Σ |u_i − ū|², u_i = (f_i − c_i) / r_i.
    c, r = MULTI_LIMITS[:, :2], MULTI_LIMITS[:, 2]
    lmap = np.zeros((4, 7))
    off = np.zeros(4)
    for a in range(2):
        for j in range(2):
            w = (1.0 if a == j else 0.0) - 0.5
            lmap[2 * a : 2 * a + 2, 2 * j : 2 * j + 2] += w / r[j] * np.eye(2)
            off[2 * a : 2 * a + 2] -= w * c[j] / r[j]
    ws = share_weight * r.mean() ** 2
    hess += 2 * ws * lmap.T @ lmap
    lin += 2 * ws * lmap.T @ off
    a_eq = np.zeros((3, 7))
    a_eq[0, [0, 2, 4]] = 1.0
    a_eq[1, [1, 3, 5]] = 1.0
    for i, p in enumerate(pts):
        a_eq[2, 2 * i : 2 * i + 2] = [-p[1], p[0]]
    b_eq = np.array([0.0, mg, cross(com, np.array([0.0, mg]))])
    rows, rhs = [], []
    mu = BOX.mu
    for sx in (1.0, -1.0):  # ε <= μ f_e,z ∓ f_e,x
        rows.append([0, 0, 0, 0, sx, -mu, 1.0])
        rhs.append(0.0)
    rows.append([0, 0, 0, 0, 0, -1.0, 0])  # f_e,z >= 0
    rhs.append(0.0)
    rows.append([0, 0, 0, 0, 0, 0, -1.0])  # ε >= 0
    rhs.append(0.0)
    for i in range(2):
        for j in range(sides):
            n = np.array([math.cos(2 * math.pi * j / sides), math.sin(2 * math.pi * j / sides)])
            row = np.zeros(7)
            row[2 * i : 2 * i + 2] = n
            rows.append(row)
            rhs.append(r[i] * math.cos(math.pi / sides) + n @ c[i])
    return clarabel_qp(hess, lin, a_eq, b_eq, np.array(rows, dtype=float), np.asarray(rhs))


@pytest.mark.parametrize("share_weight", [0.0, 100.0])
def test_two_grasp_plan_matches_clarabel_package(share_weight: float) -> None:
    plan = multi_plan(share_weight=share_weight)
    prev = np.zeros((2, 2))
    for k, theta in enumerate(plan["angle"]):
        x = full_qp(float(theta), prev, share_weight, 8)
        np.testing.assert_allclose(plan["grasp_force"][k].ravel(), x[:4], atol=1e-6)
        np.testing.assert_allclose(plan["pivot_force"][k], x[4:6], atol=1e-6)
        assert abs(plan["friction_residual"][k] - x[6]) <= 1e-6
        prev = x[:4].reshape(2, 2)
    # Statics of every step, from the returned points and forces.
    mg = BOX.mass * G
    total = plan["grasp_force"].sum(axis=1) + plan["pivot_force"]
    np.testing.assert_allclose(total, np.tile([0.0, mg], (len(plan["angle"]), 1)), atol=1e-9)


def test_one_grasp_plan_is_the_single_plan() -> None:
    single = plan_pivot(BOX)
    point = np.array([[BOX.length - BOX.grasp_from_end, BOX.height / 2]])
    multi = multi_plan(points=point, limits=None, step_deg=1.0, polygon_sides=16)
    assert np.array_equal(multi["grasp_force"][:, 0], single.grasp_force)
    assert np.array_equal(multi["pivot_force"], single.ground_force)


def test_multi_plan_errors_name_the_field() -> None:
    with pytest.raises(hp.InvalidParamsError, match="pivot"):
        multi_plan(pivot="wall")
    with pytest.raises(hp.InvalidParamsError, match="limits"):
        multi_plan(limits=np.ones((3, 3)))
    heavy = hp.BoxParams(mass=20.0)
    with pytest.raises(hp.InfeasibleError, match="force limit"):
        multi_plan(box_params=heavy)
