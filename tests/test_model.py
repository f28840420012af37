"""The robot model: invariants over random configurations, Jacobians, statics, feasibility."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

import hydrus_pivot as hp

HALF_PI = math.pi / 2
joint = st.floats(min_value=-HALF_PI, max_value=HALF_PI, allow_nan=False)
q3 = st.tuples(joint, joint, joint)
force = st.floats(min_value=-8.0, max_value=8.0, allow_nan=False)
vec3 = st.tuples(force, force, force)


def _wrench_rows(c: hp.Configuration) -> np.ndarray:
    """[-τ_ext; M g - f_ext,z] in the allocation's row order (roll, pitch, yaw, thrust)."""
    g = hp.RobotParams.hydrus().gravity
    return np.r_[-c.external_torque, c.total_mass * g - c.external_force[2]]


@settings(max_examples=200, deadline=None)
@given(q=q3, f=vec3, t=vec3)
def test_hover_thrust_reproduces_the_wrench(
    model: hp.RobotModel, q: tuple[float, ...], f: tuple[float, ...], t: tuple[float, ...]
) -> None:
    c = model.at(q, external_force=f, external_torque=t)
    if c.infeasible_kind == "singular allocation":
        return
    # Q F = [-τ; M g - f_z]: Σ F = M g - f_z and zero net torque about the CoG.
    np.testing.assert_allclose(c.allocation @ c.hover_thrust, _wrench_rows(c), atol=1e-9)
    p = c.rotor_positions
    torque = np.array(
        [p[:, 1] @ c.hover_thrust, -p[:, 0] @ c.hover_thrust, c.allocation[2] @ c.hover_thrust]
    )
    np.testing.assert_allclose(torque + np.asarray(t), 0.0, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(q=q3)
def test_mass_properties_are_frame_consistent(model: hp.RobotModel, q: tuple[float, ...]) -> None:
    c = model.at(q)
    assert c.total_mass == pytest.approx(sum(hp.RobotParams.hydrus().link_masses) + 2 * 0.12)
    eig = np.linalg.eigvalsh(c.inertia)
    assert np.all(eig > 0)
    np.testing.assert_allclose(c.inertia, c.inertia.T, atol=1e-15)
    # Rotor positions in C are the root-frame ones minus the CoG, rotated by the baselink yaw.
    cy, sy = math.cos(c.cog_yaw), math.sin(c.cog_yaw)
    rot = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    np.testing.assert_allclose(
        (c.rotor_positions_root - c.cog) @ rot, c.rotor_positions, atol=1e-12
    )


@settings(max_examples=100, deadline=None)
@given(q=q3)
def test_ee_jacobians_equal_finite_differences(model: hp.RobotModel, q: tuple[float, ...]) -> None:
    c = model.at(q)
    jac = c.ee_jacobians
    assert jac is not None and jac.shape == (2, 2, 6)
    h = 1e-6
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = h
        plus = model.at(np.asarray(q) + dq).ee_positions
        minus = model.at(np.asarray(q) - dq).ee_positions
        assert plus is not None and minus is not None
        fd = (plus - minus)[:, :2] / (2 * h)
        np.testing.assert_allclose(jac[:, :, 3 + j], fd, atol=1e-7)
    # Base columns: translation is the identity; yaw about the root origin is e_z × p.
    p = c.ee_positions
    assert p is not None
    np.testing.assert_allclose(jac[:, :, 0], [[1, 0], [1, 0]])
    np.testing.assert_allclose(jac[:, :, 2], np.c_[-p[:, 1], p[:, 0]], atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(q=q3, squeeze=st.floats(min_value=1.0, max_value=40.0))
def test_squeeze_joint_torques_obey_virtual_work(
    model: hp.RobotModel, q: tuple[float, ...], squeeze: float
) -> None:
    """A balanced squeeze (equal and opposite along the line between the spheres) leaves the
    hover unchanged, so its joint torques are exactly -Jᵀf: τ·δq + Σ f·δp = 0."""
    c = model.at(q)
    if c.infeasible_kind == "singular allocation":
        return
    p = c.ee_positions
    assert p is not None
    u = (p[1] - p[0]) / np.linalg.norm(p[1] - p[0])
    u[2] = 0.0
    forces = np.array([-squeeze * u, squeeze * u])  # pushing the spheres apart from each other
    tau = model.joint_torques(q, forces) - model.joint_torques(q, np.zeros((2, 3)))
    h = 1e-6
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = h
        dp = (
            model.at(np.asarray(q) + dq).ee_positions - model.at(np.asarray(q) - dq).ee_positions
        ) / (2 * h)
        # With link 1 held, the virtual work of the contact forces and the servos cancels.
        work = tau[j] + forces[1] @ dp[1] + forces[0] @ dp[0]
        assert abs(work) < 1e-5 * (1 + abs(tau[j]))


def test_hover_statics_without_contact_are_the_drag_moments(bare_model: hp.RobotModel) -> None:
    c = bare_model.at([HALF_PI] * 3)
    drag = c.allocation[2] * c.hover_thrust
    expected = [-drag[1:].sum(), -drag[2:].sum(), -drag[3:].sum()]
    np.testing.assert_allclose(c.joint_torque, expected, atol=1e-12)
    np.testing.assert_allclose(c.joint_torque, [0.159, 0.007, 0.163], atol=5e-4)


def _symmetric_robot() -> hp.RobotParams:
    """Four identical, mirror-symmetric links (the lab's links are not mirror images)."""
    d = hp.RobotParams.hydrus().to_dict()
    link = {
        "mass": 0.9,
        "com": [0.3, 0.0, 0.01],
        "inertia": [0.003, 0.025, 0.025, 0.0, 0.0, 0.0],
        "rotor": [0.3, 0.0, 0.013],
    }
    for i, entry in enumerate(d["links"]):
        entry.update(link, name=f"link{i + 1}")
    return hp.RobotParams.from_dict(d)


@settings(max_examples=100, deadline=None)
@given(a=joint, b=joint)
def test_mirror_symmetric_q_gives_mirror_symmetric_thrust(a: float, b: float) -> None:
    model = hp.RobotModel(_symmetric_robot())
    c = model.at([a, b, a])
    if c.infeasible_kind == "singular allocation":
        return
    np.testing.assert_allclose(c.hover_thrust, c.hover_thrust[::-1], atol=1e-9)
    np.testing.assert_allclose(c.joint_torque, c.joint_torque[::-1], atol=1e-9)


def test_straight_chain_is_singular_not_nan(model: hp.RobotModel) -> None:
    c = model.at([0.0, 0.0, 0.0])
    assert not c.is_feasible
    assert c.infeasible_reason == "singular allocation"
    assert np.all(np.isfinite(c.hover_thrust))
    np.testing.assert_array_equal(c.authority, 0.0)


def test_joint_limits_and_self_collisions_are_reported(model: hp.RobotModel, robot) -> None:
    c = model.at([2.0, 1.0, 1.0])
    assert c.infeasible_kind == "joint limit"
    assert "joint 1" in (c.infeasible_reason or "")
    crowded = hp.RobotModel(robot.replace(rotor_guard_radius=0.32))
    c = crowded.at([HALF_PI] * 3)
    assert c.infeasible_reason == "self-collision: rotor guard 1 / rotor guard 3"
    # An arm bent 90° inwards puts the head sphere on rotor 4 of the square.
    reaching = hp.RobotModel(robot.replace(end_effector={"arm_angle": HALF_PI, "arm_length": 0.3}))
    c = reaching.at([HALF_PI] * 3)
    assert c.infeasible_reason == "self-collision: head end effector / rotor guard 4"


def test_heavy_pull_saturates_a_rotor(model: hp.RobotModel) -> None:
    c = model.at([HALF_PI] * 3, external_force=[0, 0, -60.0])
    assert c.infeasible_kind == "thrust out of limits"
    assert "rotor" in (c.infeasible_reason or "")


def _authority_lp(c: hp.Configuration, fmin: float, fmax: float) -> np.ndarray:
    """mt(q) by LP with SciPy: per axis and sign, max s with Q u = ±s e_k in the thrust box."""
    q = c.allocation
    n = q.shape[1]
    out = []
    for k in range(3):
        best = math.inf
        for sign in (1.0, -1.0):
            a_eq = np.c_[q, -sign * np.eye(4)[:, k]]
            bounds = [(fmin - f, fmax - f) for f in c.hover_thrust] + [(0, None)]
            res = linprog(np.r_[np.zeros(n), -1.0], A_eq=a_eq, b_eq=np.zeros(4), bounds=bounds)
            assert res.status == 0
            best = min(best, res.x[-1])
        out.append(best)
    return np.array(out)


@settings(max_examples=30, deadline=None)
@given(q=q3)
def test_quad_closed_form_authority_equals_the_lp(
    model: hp.RobotModel, q: tuple[float, ...]
) -> None:
    c = model.at(q)
    if not c.is_feasible:
        return
    np.testing.assert_allclose(c.authority, _authority_lp(c, 1.0, 20.0), rtol=1e-6, atol=1e-9)


def test_six_link_preset_hovers_and_uses_the_lp() -> None:
    robot = hp.RobotParams.hydrus(n_links=6)
    model = hp.RobotModel(robot)
    c = model.at([math.pi / 3] * 5)
    assert c.is_feasible, c.infeasible_reason
    assert c.allocation.shape == (4, 6)
    assert c.hover_thrust.sum() == pytest.approx(c.total_mass * robot.gravity, rel=1e-12)
    np.testing.assert_allclose(c.allocation @ c.hover_thrust, _wrench_rows(c), atol=1e-9)
    np.testing.assert_allclose(c.authority, _authority_lp(c, 1.0, 20.0), rtol=1e-5, atol=1e-6)
    # The minimum-norm solution is orthogonal to the null space of Q.
    null = np.linalg.svd(c.allocation)[2][4:]
    np.testing.assert_allclose(null @ c.hover_thrust, 0.0, atol=1e-9)


def test_arrays_are_float64_with_documented_shapes(model: hp.RobotModel) -> None:
    c = model.at(np.array([1, 1, 1], dtype=np.int64))
    for arr, shape in [
        (c.q, (3,)),
        (c.cog, (3,)),
        (c.inertia, (3, 3)),
        (c.rotor_positions, (4, 3)),
        (c.allocation, (4, 4)),
        (c.hover_thrust, (4,)),
        (c.authority, (3,)),
        (c.ee_positions, (2, 3)),
        (c.joint_torque, (3,)),
    ]:
        assert arr is not None and arr.dtype == np.float64 and arr.shape == shape


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"q": [1.0, 1.0]}, "q"),
        ({"q": [1.0, math.nan, 1.0]}, r"q\[1\]"),
        ({"q": [1.0, 1.0, 1.0], "external_force": [0, 0]}, "external_force"),
        ({"q": "abc"}, "q"),
    ],
)
def test_bad_arguments_name_themselves(model: hp.RobotModel, kwargs: dict, field: str) -> None:
    with pytest.raises(hp.InvalidParamsError, match=field):
        model.at(**kwargs)


def test_joint_torques_rejects_bad_forces(model: hp.RobotModel, bare_model: hp.RobotModel) -> None:
    with pytest.raises(hp.InvalidParamsError, match="ee_forces"):
        model.joint_torques([1, 1, 1], np.zeros((3, 3)))
    with pytest.raises(hp.InvalidParamsError, match="end effectors"):
        bare_model.joint_torques([1, 1, 1], np.zeros((2, 3)))
