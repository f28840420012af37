"""The validation checks: the same scene in hydrus_pivot's world and in MuJoCo, against a
closed form.

Every check returns a :class:`Check`: rows of (quantity, closed form, MuJoCo, hydrus_pivot,
tolerance), a method paragraph saying how it was measured and why the tolerance is what it is,
and the series its plot draws. MuJoCo is optional: without it (``pip install .[validate]``) its
column says so and the closed-form comparisons still run.

Every scene is built twice from one :class:`Setup`: hydrus_pivot's world with
``Setup.ours_box`` (the same box unless a test breaks it on purpose), MuJoCo's from
:func:`~hydrus_pivot.validate.mjcf.world_mjcf` with ``Setup.box``; the closed forms use
``Setup.box``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import _core
from ..geometry import box_pose_on_edge, grasp_placement, grasp_shape, rotate
from ..planning import plan_pivot
from . import closed_form as cf
from .base import Check, Row, Setup, mujoco_module
from .closed_form import angle_between
from .mjcf import world_mjcf
from .plots import (
    plot_aero,
    plot_flight,
    plot_grasp,
    plot_sliding,
    plot_statics,
    plot_tipping,
)

__all__ = [
    "CHECKS",
    "Check",
    "Row",
    "Setup",
    "check_aero",
    "check_free_flight",
    "check_grasp_friction",
    "check_hover_statics",
    "check_pivot_statics",
    "check_sliding_onset",
    "check_tipping",
    "mujoco_module",
]

FloatArray = npt.NDArray[np.float64]


def _mujoco_status(mj: Any | None) -> str:
    return "ran" if mj is not None else "not installed (pip install .[validate])"


# ----------------------------------------------------------------------------- the box held


def _hold_gains(box: _core.BoxParams) -> tuple[list[float], float]:
    """PID gains (N/rad, N/(rad·s), N·s/rad) of the tangential holding force that place the
    held box's angle dynamics at ω = 20 rad/s, critically damped, the integral four times
    slower; and the lever |p_R|, m."""
    inertia = box.mass * (box.length**2 + box.height**2) / 3  # about the pivot edge
    lever = math.hypot(box.length - box.grasp_from_end, box.height / 2)
    w = 20.0
    kp = inertia * w * w / lever
    return [kp, kp * w / 4, 2 * w * inertia / lever], lever


@dataclass
class _Hold:
    """Averages over the last part of a hold: holding force, ground reaction and contact
    point (x, z; N and m), the pivot edge's drift over the hold (m) and the largest
    penetration (m)."""

    hold: FloatArray
    ground: FloatArray
    point: FloatArray
    drift: float


def _edge_point(box: _core.BoxParams, pos: FloatArray, quat: FloatArray) -> FloatArray:
    """World position of the pivot edge's midpoint for box centre ``pos``, ``quat`` [x,y,z,w]."""
    out: FloatArray = pos + rotate(quat, [-box.length / 2, 0.0, -box.height / 2])
    return out


def _ours_hold(
    s: Setup, theta: float, radial: float, steps: int, window: int, tangential0: float
) -> _Hold:
    box = s.our_box
    gains, _ = _hold_gains(s.box)
    world = _core.Sim(
        s.robot, box, s.sim, robot_pose=s.far_robot, box_pose=box_pose_on_edge(box, theta)
    )
    tr = world.hold_box(theta, radial, gains, steps, initial_tangential=tangential0)
    last = slice(-window, None)
    edge0 = _edge_point(box, tr["box_position"][0], tr["box_quaternion"][0])
    edge1 = _edge_point(box, tr["box_position"][-1], tr["box_quaternion"][-1])
    return _Hold(
        hold=np.array([tr["ctrl_hold_force_x"][last].mean(), tr["ctrl_hold_force_z"][last].mean()]),
        ground=tr["ground_force"][last][:, [0, 2]].mean(axis=0),
        point=tr["ground_point"][last][:, [0, 2]].mean(axis=0),
        drift=float(edge1[0] - edge0[0]),
    )


class _MjBox:
    """The box alone in MuJoCo (the robot left out), with its contact readout."""

    def __init__(self, mj: Any, s: Setup, box_pose: FloatArray) -> None:
        self.mj = mj
        self.box = s.box
        xml = world_mjcf(
            s.robot, s.box, s.sim, robot_pose=s.far_robot, box_pose=box_pose, include_robot=False
        )
        self.m = mj.MjModel.from_xml_string(xml)
        self.d = mj.MjData(self.m)
        self.body = mj.mj_name2id(self.m, mj.mjtObj.mjOBJ_BODY, "box")
        self.geom = mj.mj_name2id(self.m, mj.mjtObj.mjOBJ_GEOM, "box")
        mj.mj_forward(self.m, self.d)

    def angle(self) -> tuple[float, float]:
        """Planar angle θ (rad) and rate (rad/s)."""
        r = self.d.xmat[self.body].reshape(3, 3)
        omega = r @ self.d.qvel[3:6]  # the free joint's angular velocity is in the body frame
        return math.atan2(r[2, 0], r[0, 0]), -float(omega[1])

    def pose(self) -> tuple[FloatArray, FloatArray]:
        """Box centre (m) and orientation ``[x, y, z, w]``."""
        w, x, y, z = self.d.xquat[self.body]
        return np.array(self.d.xpos[self.body]), np.array([x, y, z, w])

    def ground_contact(self) -> tuple[FloatArray, FloatArray]:
        """Ground force on the box (world, N) and its force-weighted contact point (m)."""
        f = np.zeros(3)
        wp = np.zeros(3)
        w = 0.0
        out = np.zeros(6)
        for i in range(self.d.ncon):
            c = self.d.contact[i]
            self.mj.mj_contactForce(self.m, self.d, i, out)
            fw = c.frame.reshape(3, 3).T @ out[:3]
            # MuJoCo's force acts on geom2 along the normal from geom1 to geom2.
            fw = fw if c.geom2 == self.geom else -fw
            f += fw
            wp += c.pos * np.linalg.norm(fw)
            w += float(np.linalg.norm(fw))
        return f, (wp / w if w > 0 else np.full(3, np.nan))


def _mj_hold(
    mj: Any, s: Setup, theta: float, radial: float, steps: int, window: int, tangential0: float
) -> _Hold:
    box = s.box
    sim = _MjBox(mj, s, box_pose_on_edge(box, theta))
    gains, _ = _hold_gains(box)
    kp, ki, kd = gains
    integral = tangential0 / ki
    lever = np.array([box.length - box.grasp_from_end, 0.0, box.height / 2])
    point = np.array([box.length / 2 - box.grasp_from_end, 0.0, 0.0])
    d, b = sim.d, sim.body
    dt = sim.m.opt.timestep
    acc: list[FloatArray] = []
    edge0 = _edge_point(box, *sim.pose())
    for k in range(steps):
        th, rate = sim.angle()
        r = d.xmat[b].reshape(3, 3)
        e_r = r @ lever
        e_r /= np.linalg.norm(e_r)
        e_t = np.cross([0.0, -1.0, 0.0], e_r)
        error = theta - th
        integral += error * dt
        f = radial * e_r + (kp * error + ki * integral - kd * rate) * e_t
        at = d.xpos[b] + r @ point
        d.xfrc_applied[b, :3] = f
        d.xfrc_applied[b, 3:] = np.cross(at - d.xipos[b], f)
        mj.mj_step(sim.m, d)
        if k >= steps - window:
            g, p = sim.ground_contact()
            acc.append(np.r_[f[[0, 2]], g[[0, 2]], p[[0, 2]]])
    a = np.mean(acc, axis=0)
    edge1 = _edge_point(box, *sim.pose())
    return _Hold(a[0:2], a[2:4], a[4:6], float(edge1[0] - edge0[0]))


#: The contact-point shift whose moment sets the statics tolerance, m: larger than either
#: engine's penetration under the box's weight (see the pivot-statics method).
PIVOT_SHIFT = 1e-4


def _moment(h: _Hold, com: FloatArray, grasp: FloatArray, weight: float) -> float:
    """Net moment (N·m, θ-positive) about the measured contact point of the holding force at
    ``grasp`` and the weight at ``com`` (x, z, m)."""
    rg, rr = com - h.point, grasp - h.point
    return float((rr[1] * h.hold[0] - rr[0] * h.hold[1]) + rg[0] * weight)


def _val(h: _Hold | None, f: Callable[[_Hold], float]) -> float | None:
    return None if h is None else f(h)


def check_pivot_statics(s: Setup, quick: bool) -> Check:
    """1. Quasi-static pivot: the box held at θ by a force at the grasp point."""
    mj = s.mujoco()
    box = s.box
    mg = box.mass * s.robot.gravity
    angles = [1, 45, 85] if quick else [1, 15, 30, 45, 60, 75, 85]

    plan = plan_pivot(box, robot=s.robot)
    plan_theta = np.asarray(plan.angle_deg)
    _, lever = _hold_gains(box)
    tol_f = mg * PIVOT_SHIFT / lever
    tol_m = mg * PIVOT_SHIFT
    steps, window = 1500, 300
    rows: list[Row] = []
    series: dict[str, list[float]] = {k: [] for k in ("theta", "closed_x", "closed_z")}
    for k in ("ours", "mujoco"):
        series[f"{k}_x"], series[f"{k}_z"] = [], []
    depth: dict[str, list[float]] = {"ours": [], "mujoco": []}
    for deg in angles:
        th = math.radians(deg)
        # The plan's grasp force at θ fixes the radial part; (8) then fixes the rest.
        i = int(np.argmin(np.abs(plan_theta - deg)))
        f_plan = np.asarray(plan.grasp_force)[i]
        e_r, _, _ = cf.grasp_directions(box, th)
        radial = float(f_plan @ e_r)
        st = cf.pivot_statics(box, th, radial, s.robot.gravity)
        ours = _ours_hold(s, th, radial, steps, window, st.tangential)
        mjr = _mj_hold(mj, s, th, radial, steps, window, st.tangential) if mj else None
        com = np.array(
            [
                box.length / 2 * math.cos(th) - box.height / 2 * math.sin(th),
                box.length / 2 * math.sin(th) + box.height / 2 * math.cos(th),
            ]
        )
        grasp = lever * e_r
        moment = functools.partial(_moment, com=com, grasp=grasp, weight=mg)

        components = [
            ("holding force f_R,x", "hold", 0),
            ("holding force f_R,z", "hold", 1),
            ("ground friction f_e,x", "ground", 0),
            ("ground normal f_e,z", "ground", 1),
        ]
        rows += [
            Row(
                f"θ = {deg}°: {label}",
                "N",
                float(getattr(st, field)[i]),
                None if mjr is None else float(getattr(mjr, field)[i]),
                float(getattr(ours, field)[i]),
                tol_f,
            )
            for label, field, i in components
        ]
        rows += [
            Row(
                f"θ = {deg}°: moment about the contact point",
                "N·m",
                0.0,
                _val(mjr, moment),
                moment(ours),
                tol_m,
            ),
            Row(
                f"θ = {deg}°: eq. (7)–(8) vs the force plan, |f_R − f_plan|",
                "N",
                0.0,
                None,
                float(np.linalg.norm(st.hold - f_plan)),
                tol_f,
            ),
        ]
        series["theta"].append(deg)
        series["closed_x"].append(float(st.hold[0]))
        series["closed_z"].append(float(st.hold[1]))
        series["ours_x"].append(float(ours.hold[0]))
        series["ours_z"].append(float(ours.hold[1]))
        series["mujoco_x"].append(float(mjr.hold[0]) if mjr else math.nan)
        series["mujoco_z"].append(float(mjr.hold[1]) if mjr else math.nan)
        depth["ours"].append(float(ours.point[1]))
        if mjr:
            depth["mujoco"].append(float(mjr.point[1]))
    method = (
        "The box rests on its pivot edge at θ, the robot away. A force at the grasp point holds "
        "it: its part along the line from the edge to the grasp point (radial, no moment about "
        "the edge) is the force plan's at θ; its perpendicular part is set every physics step by "
        "a PID on the angle (20 rad/s, critically damped, integral action), in Rust for "
        "hydrus_pivot (`Sim.hold_box`) and per `mj_step` for MuJoCo. Averages over the last "
        f"{window} of {steps} steps. Closed form: the moment balance (8) about the edge fixes "
        "the perpendicular part, f_t |p_R| = m g x_g, and (7) gives the ground's reaction "
        "f_e = m g ẑ − f_R. The last row checks the planner's f_R(θ) against the same statics. "
        f"Tolerance: the moment of a {PIVOT_SHIFT * 1e3:.1f} mm shift of the contact point, "
        f"m g · {PIVOT_SHIFT * 1e3:.1f} mm / |p_R| = {tol_f * 1e3:.2f} mN for forces and "
        f"m g · {PIVOT_SHIFT * 1e3:.1f} mm = {tol_m * 1e3:.2f} mN·m for the moment. The shift "
        "bounds both engines' penetration under the box's weight (rapier's 200 Hz contact "
        "spring: ~0.03 mm at 10 N; MuJoCo's solref/solimp: the contact points' depth, reported "
        "below); the holding loop's residual oscillation is below 0.1 mN. θ = 0 is measured at "
        "1°: lying flat, the box's whole face touches the ground and the reaction may act "
        "anywhere under it, so the closed form is the limit θ → 0⁺ where only the edge touches."
    )
    notes = [
        "Height of the force-weighted contact point (half the penetration, both engines "
        "report the midpoint of the two surfaces), largest over the angles: hydrus_pivot "
        f"{1e6 * max(abs(x) for x in depth['ours']):.2f} µm"
        + (f", MuJoCo {1e6 * max(abs(x) for x in depth['mujoco']):.2f} µm" if mj else "")
        + f"; both far below the {PIVOT_SHIFT * 1e3:.1f} mm behind the tolerance."
    ]
    return Check(
        "pivot_statics",
        "1. Quasi-static pivot: holding force, ground reaction, moment balance",
        method,
        rows,
        _mujoco_status(mj),
        notes=notes,
        series=dict(series),
        plot=plot_statics,
    )


def check_sliding_onset(s: Setup, quick: bool) -> Check:
    """2. Onset of sliding at the pivot edge: a sweep in μ around the friction-cone bound."""
    mj = s.mujoco()
    angles = [30] if quick else [30, 60]
    ratio = 0.3
    factors = [0.95, 1.05] if quick else [0.9, 0.95, 0.98, 1.02, 1.05, 1.1]
    steps, window = 600, 100
    # A pivot that moves this far over the hold slides; static friction moves it by far less.
    threshold = 1e-3
    rows: list[Row] = []
    series: dict[str, Any] = {"factors": factors, "curves": [], "threshold": threshold}
    for deg in angles:
        th = math.radians(deg)
        radial = cf.radial_force_for_ratio(s.box, th, ratio, s.robot.gravity)
        st = cf.pivot_statics(s.box, th, radial, s.robot.gravity)
        drifts: dict[str, list[float]] = {"ours": [], "mujoco": []}
        for f in factors:
            mu = ratio * f
            sub = Setup(
                s.robot,
                s.box.replace(mu=mu),
                s.sim,
                s.our_box.replace(mu=s.our_box.mu * mu / s.box.mu),
                s.use_mujoco,
            )
            drifts["ours"].append(
                abs(_ours_hold(sub, th, radial, steps, window, st.tangential).drift)
            )
            if mj:
                drifts["mujoco"].append(
                    abs(_mj_hold(mj, sub, th, radial, steps, window, st.tangential).drift)
                )

        def onset(d: list[float]) -> float:
            """Midpoint between the largest sliding μ and the smallest holding μ, when every
            sliding μ lies below every holding one; NaN otherwise."""
            slides = [ratio * f for f, x in zip(factors, d, strict=True) if x > threshold]
            holds = [ratio * f for f, x in zip(factors, d, strict=True) if x <= threshold]
            if not slides or not holds or max(slides) > min(holds):
                return math.nan
            return 0.5 * (max(slides) + min(holds))

        gap = min(abs(f - 1) for f in factors) * ratio
        rows.append(
            Row(
                f"θ = {deg}°: μ at which the pivot starts to slide",
                "",
                st.friction_ratio,
                onset(drifts["mujoco"]) if mj else None,
                onset(drifts["ours"]),
                gap,
            )
        )
        series["curves"].append({"theta": deg, **drifts})
    notes = []
    above = min((f for f in factors if f > 1), default=None)
    if above is not None:
        k = factors.index(above)
        for cv in series["curves"]:
            line = (
                f"θ = {cv['theta']}°, μ = {above:g} × the bound (holds): the pivot moves "
                f"{cv['ours'][k] * 1e3:.4f} mm in hydrus_pivot (Coulomb friction, static)"
            )
            if cv["mujoco"]:
                line += (
                    f", {cv['mujoco'][k] * 1e3:.4f} mm in MuJoCo: its friction is soft (a "
                    "constraint with solref/solimp and impratio), the pivot creeps under a "
                    "load inside the cone"
                )
            notes.append(line + ".")
    method = (
        f"The box is held at θ as in check 1, with the radial part of the holding force chosen so "
        f"that the ground's friction demand |f_e,x| / f_e,z is {ratio} (closed form: the "
        f"friction-cone bound, the pivot slides for μ below it and sticks above). μ is swept at "
        f"{', '.join(f'{f:g}' for f in factors)} × {ratio}; a pivot that moves more than "
        f"{threshold * 1e3:g} mm in {steps} ms slides. The measured onset is the midpoint "
        "between the largest sliding and the smallest holding μ; the tolerance is the sweep's "
        "half-gap around the bound (the resolution of the sweep)."
    )
    return Check(
        "sliding_onset",
        "2. Onset of sliding at the pivot edge",
        method,
        rows,
        _mujoco_status(mj),
        notes=notes,
        series=series,
        plot=plot_sliding,
    )


# ----------------------------------------------------------------------------- tipping


def _fall_pose(box: _core.BoxParams, theta: float) -> FloatArray:
    """Box pose resting from rest at θ on the edge (0, 0), or past upright on (0, H)."""
    if theta <= math.pi / 2:
        return box_pose_on_edge(box, theta)
    c, sn = math.cos(theta), math.sin(theta)
    a, b = box.length / 2, -box.height / 2  # the centre relative to the edge (0, H)
    return np.array(
        [a * c - b * sn, 0.0, a * sn + b * c, 0.0, -math.sin(theta / 2), 0.0, math.cos(theta / 2)]
    )


def _planar(quat: FloatArray) -> FloatArray:
    """Planar box angle (rad, valid past π/2) of ``[x, y, z, w]`` quaternions (T, 4)."""
    axis = rotate(quat, np.array([1.0, 0.0, 0.0]))
    out: FloatArray = np.arctan2(axis[..., 2], axis[..., 0])
    return out


def _impact(t: FloatArray, th: FloatArray, rising: bool) -> float:
    """First time θ reaches upright (π/2) from below (``rising``) or above; NaN if never."""
    hit = (th >= math.pi / 2) if rising else (th <= math.pi / 2)
    return float(t[np.argmax(hit)]) if hit.any() else math.nan


def _max_dev(
    t: FloatArray, th: FloatArray, t_hit: float, t_c: FloatArray, th_c: FloatArray
) -> float:
    """Largest |θ − θ_closed| before the closed-form impact ``t_hit``, deg."""
    before = t < t_hit
    ref = np.interp(t[before], t_c, th_c)
    return float(np.degrees(np.max(np.abs(th[before] - ref))))


def check_tipping(s: Setup, quick: bool) -> Check:
    """3. Tipping without the robot: the box released on its edge near upright."""
    mj = s.mujoco()
    box = s.box
    starts = [80] if quick else [80, 100]
    duration = 0.7
    dt = s.sim.dt
    steps = round(duration / dt)
    rows: list[Row] = []
    curves: list[dict[str, Any]] = []
    for deg in starts:
        th0 = math.radians(deg)
        t_c, th_c, reaction = cf.edge_fall(box, th0, duration, gravity=s.robot.gravity)
        impact = functools.partial(_impact, rising=th0 < math.pi / 2)
        t_hit = impact(t_c, th_c)
        world = _core.Sim(
            s.robot, s.our_box, s.sim, robot_pose=s.far_robot, box_pose=_fall_pose(s.our_box, th0)
        )
        n = s.robot.n_links
        tr = world.run_open_loop(np.zeros((steps, n)), s.robot.default_shape())
        t_o = tr["time"]
        th_o = _planar(tr["box_quaternion"])
        th_m = t_m = None
        if mj:
            sim = _MjBox(mj, s, _fall_pose(box, th0))
            out = []
            for _ in range(steps):
                mj.mj_step(sim.m, sim.d)
                out.append(sim.angle()[0])
            th_m = np.array(out)
            t_m = t_o

        max_dev = functools.partial(_max_dev, t_hit=t_hit, t_c=t_c, th_c=th_c)

        # A time shift of two steps at the fall's fastest rate before impact.
        rate = float(np.max(np.abs(np.gradient(th_c, t_c)[t_c < t_hit])))
        tol_angle = math.degrees(rate * 2 * dt)
        rows += [
            Row(
                f"from {deg}°: time to upright (θ = 90°)",
                "s",
                t_hit,
                impact(t_m, th_m) if th_m is not None and t_m is not None else None,
                impact(t_o, th_o),
                2 * dt,
            ),
            Row(
                f"from {deg}°: largest |θ − θ_closed| before impact",
                "°",
                0.0,
                max_dev(t_m, th_m) if th_m is not None and t_m is not None else None,
                max_dev(t_o, th_o),
                tol_angle,
            ),
        ]
        demand = float(np.max(np.abs(reaction[:, 0]) / reaction[:, 1]))
        curves.append(
            {
                "theta0": deg,
                "t_closed": t_c,
                "closed": th_c,
                "t": t_o,
                "ours": th_o,
                "mujoco": th_m,
                "demand": demand,
                "t_hit": t_hit,
            }
        )
    dem = max(float(c["demand"]) for c in curves)
    method = (
        f"The box alone is released from rest on an edge of its end face at "
        f"{', '.join(f'{d}°' for d in starts)}. The CoM stands above the pivot edge at "
        f"atan(L/H) = {math.degrees(cf.balance_angle(box)):.2f}°, so from 80° the box falls "
        "forward onto its end face (upright, 90°); from 100° it rests on the end face's other "
        "edge and falls back to upright, the mirror image. Closed form: the rigid body about a "
        "fixed edge, θ̈ = −(3g/4ρ) cos(θ + β), ρ = ½√(L² + H²), β = atan(H/L), integrated "
        "by RK4 at 0.1 ms. The fixed edge needs a friction ratio of at most "
        f"{dem:.3f} < μ = {box.mu} and the normal force stays positive, so the edge neither "
        "slides nor lifts. Tolerances: the impact time to two physics steps (the step that "
        "detects it, and the O(dt) phase error of the engines' first-order integrators over "
        "~0.5 s, measured below one step); the angle to the same two-step time shift at the "
        "fall's fastest rate before impact, 2 dt · max θ̇."
    )
    return Check(
        "tipping",
        "3. Tipping without the robot",
        method,
        rows,
        _mujoco_status(mj),
        series={"curves": curves},
        plot=plot_tipping,
    )


# ----------------------------------------------------------------------------- free flight


def _flight_inputs(
    s: Setup, duration: float, dt: float
) -> tuple[list[float], FloatArray, FloatArray, FloatArray]:
    """Start shape, start pose, and per-step thrust (T, n) and joint targets (T, n − 1)."""
    robot = s.robot
    q0 = robot.default_shape()
    c = _core.RobotModel(robot).at(q0)
    steps = round(duration / dt)
    t = np.arange(steps) * dt
    hover = np.asarray(c.hover_thrust)
    n = robot.n_links
    # 2 % above hover, a roll/pitch-exciting ±0.3 N on alternate rotors, a sine on rotor 1.
    pattern = np.array([0.3 if i % 2 == 0 else -0.3 for i in range(n)])
    thrust = hover * 1.02 + pattern + 0.5 * np.outer(np.sin(2 * math.pi * 2 * t), np.eye(n)[0])
    target = np.tile(q0, (steps, 1))
    target[:, 0] += 0.3 * (t >= 0.2)
    target[:, -1] -= 0.2 * (t >= 0.5)
    pose = np.array([0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 1.0])
    return q0, pose, thrust, target


def _ours_flight(s: Setup, duration: float, dt: float) -> dict[str, FloatArray]:
    sim = s.sim.replace(dt=dt, ground_effect=False)
    q0, pose, thrust, target = _flight_inputs(s, duration, dt)
    world = _core.Sim(s.robot, None, sim, q0=q0, robot_pose=pose)
    world.set_rotor_state(thrust[0])
    tr = world.run_open_loop(thrust, target)
    return {
        "t": tr["time"],
        "com": tr["robot_position"],
        "quat": tr["link_quaternion"][:, 0],
        "q": tr["joint_angle"],
    }


def _mj_flight(mj: Any, s: Setup, duration: float, dt: float) -> dict[str, FloatArray]:
    sim = s.sim.replace(dt=dt)
    q0, pose, thrust, target = _flight_inputs(s, duration, dt)
    m = mj.MjModel.from_xml_string(world_mjcf(s.robot, None, sim, q=q0, robot_pose=pose))
    d = mj.MjData(m)
    n = s.robot.n_links
    d.act[:n] = thrust[0]
    root = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, "link0")
    hinges = [m.jnt_qposadr[mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, f"j{j}")] for j in range(n - 1)]
    com, quat, q = [], [], []
    for k in range(len(thrust)):
        d.ctrl[:n] = thrust[k]
        d.ctrl[n:] = target[k]
        mj.mj_step(m, d)
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        com.append(np.array(d.subtree_com[root]))
        w, x, y, z = d.xquat[root]
        quat.append([x, y, z, w])
        q.append(d.qpos[hinges].copy())
    return {
        "t": (np.arange(len(thrust)) + 1) * dt,
        "com": np.array(com),
        "quat": np.array(quat),
        "q": np.array(q),
    }


def _flight_diff(a: dict[str, FloatArray], b: dict[str, FloatArray]) -> tuple[float, ...]:
    """Largest CoM (m), root attitude (rad) and joint angle (rad) difference; ``b`` may have a
    finer step (sampled at ``a``'s times)."""
    every = round(len(b["t"]) / len(a["t"]))
    sl = slice(every - 1, None, every)
    return (
        float(np.max(np.linalg.norm(a["com"] - b["com"][sl], axis=1))),
        float(np.max(angle_between(a["quat"], b["quat"][sl]))),
        float(np.max(np.abs(a["q"] - b["q"][sl]))),
    )


#: MuJoCo's status in a check that has no closed form and runs only against MuJoCo.
NO_REFERENCE = "not installed (pip install .[validate]); with no closed form, this check needs it"


def check_free_flight(s: Setup, quick: bool) -> Check:
    """4. Free flight: the same open-loop thrust and joint commands in both engines (no rows
    without MuJoCo: it is the reference)."""
    mj = s.mujoco()
    duration, dt = 1.0, s.sim.dt
    ours = _ours_flight(s, duration, dt)
    ours_fine = _ours_flight(s, duration, dt / 2)
    # First-order integrators: err(dt) ≈ 2 |x(dt) − x(dt/2)| (Richardson).
    e_ours = [2 * v for v in _flight_diff(ours, ours_fine)]
    names = [
        ("CoM position", "mm", 1e3),
        ("root attitude", "°", 180 / math.pi),
        ("joint angles", "°", 180 / math.pi),
    ]
    rows: list[Row] = []
    series: dict[str, Any] = {"ours": ours}
    if mj:
        mjr = _mj_flight(mj, s, duration, dt)
        mj_fine = _mj_flight(mj, s, duration, dt / 2)
        e_mj = [2 * v for v in _flight_diff(mjr, mj_fine)]
        diff = _flight_diff(ours, mjr)
        series["mujoco"] = mjr
        for (name, unit, k), dv, eo, em in zip(names, diff, e_ours, e_mj, strict=True):
            # No closed form: MuJoCo is the reference; the tolerance is both engines'
            # estimated integration error (floor: 1 µm / 1 µrad).
            rows.append(
                Row(
                    f"largest {name} difference over {duration:g} s",
                    unit,
                    None,
                    0.0,
                    dv * k,
                    max(eo + em, 1e-6) * k,
                )
            )
    method = (
        "The robot (rest shape, 3 m up, no contacts, ground effect off: MuJoCo has none) gets "
        "the same open-loop commands in both engines for 1 s: thrusts 2 % above hover with "
        "±0.3 N on alternate rotors and a 2 Hz, 0.5 N sine on rotor 1 (through each engine's "
        "20 ms rotor lag: MuJoCo's exact first-order filter), and joint-target steps of +0.3 rad "
        "(joint 1, at 0.2 s) and −0.2 rad (last joint, at 0.5 s) for the servo PD. There is no "
        "closed form, so MuJoCo is the reference. Tolerance: the two engines' integration "
        "errors, each estimated by halving its step (first order: err(dt) ≈ 2 |x(dt) − "
        "x(dt/2)|), summed."
    )
    if mj:
        half = _flight_diff(ours_fine, mj_fine)
        notes_mj = [
            f"Difference at {dt * 500:g} ms steps (both engines): CoM {half[0] * 1e3:.3f} mm, "
            f"attitude {math.degrees(half[1]):.4f}°, joints {math.degrees(half[2]):.4f}°, "
            f"against {diff[0] * 1e3:.3f} mm, {math.degrees(diff[1]):.4f}°, "
            f"{math.degrees(diff[2]):.4f}° at {dt * 1e3:g} ms: the difference shrinks with the "
            "step, as the first-order integrators' error does."
        ]
    else:
        notes_mj = []
    notes = [
        *notes_mj,
        f"Integration error estimate of hydrus_pivot at {dt * 1e3:g} ms: CoM "
        f"{e_ours[0] * 1e3:.3f} mm, attitude {math.degrees(e_ours[1]):.4f}°, joints "
        f"{math.degrees(e_ours[2]):.4f}°.",
    ]
    return Check(
        "free_flight",
        "4. Free-flight dynamics",
        method,
        rows,
        _mujoco_status(mj) if mj else NO_REFERENCE,
        notes=notes,
        series=series,
        plot=plot_flight,
    )


# ----------------------------------------------------------------------------- hover statics


#: The lab's hover thrusts (N) at its three reference shapes (docs/physics.md §2.3).
LAB_HOVER = {
    (math.pi / 2, math.pi / 2, math.pi / 2): (9.2307, 8.8147, 9.0322, 9.4482),
    (0.785, 1.571, 0.785): (9.3039, 8.8129, 8.9590, 9.4500),
    (1.2, 0.6, 1.2): (9.3894, 8.7254, 8.8735, 9.5375),
}


def _momentum_wrench(
    step: Callable[[FloatArray], tuple[float, FloatArray, FloatArray]],
    lam0: FloatArray,
    delta: float = 0.5,
) -> FloatArray:
    """The thrusts that hold the robot, from one step from rest per thrust vector.

    ``step(λ)`` returns (dt, linear momentum, angular momentum about the CoM) after one step
    from rest with rotor thrusts λ; the wrench (F_z, τ_x, τ_y, τ_z) = Δ(P, H)/dt is affine in
    λ, so the thrusts with zero wrench solve W(λ0) + A (λ − λ0) = 0, A by one step per rotor.
    """

    def wrench(lam: FloatArray) -> FloatArray:
        dt, p, h = step(lam)
        out: FloatArray = np.r_[p[2], h] / dt
        return out

    w0 = wrench(lam0)
    a = np.stack([(wrench(lam0 + delta * e) - w0) / delta for e in np.eye(len(lam0))], axis=1)
    out: FloatArray = lam0 - np.linalg.lstsq(a, w0, rcond=None)[0]
    return out


def _ours_step(s: Setup, robot: _core.RobotParams, q: list[float]) -> Callable[..., Any]:
    sim = s.sim.replace(ground_effect=False)
    pose = [0.0, 0.0, 3.0]

    def step(lam: FloatArray) -> tuple[float, FloatArray, FloatArray]:
        world = _core.Sim(robot, None, sim, q0=q, robot_pose=pose)
        world.set_rotor_state(lam)
        tr = world.run_open_loop(lam[None, :], q)
        st = {k: v[-1] for k, v in tr.items()}
        mass = [world.mass_properties(i) for i in range(robot.n_links)]
        total = sum(m["mass"] for m in mass)
        v_c = st["robot_velocity"]
        c = st["robot_position"]
        h = np.zeros(3)
        for i, mp in enumerate(mass):
            quat = st["link_quaternion"][i]
            w = st["link_angular_velocity"][i]
            ci = st["link_position"][i] + rotate(quat, mp["com"])
            vi = st["link_velocity"][i] + np.cross(w, ci - st["link_position"][i])
            rot_i = rotate(quat, np.eye(3)).T  # columns: body axes in the world
            inertia = rot_i @ mp["inertia"] @ rot_i.T
            h += inertia @ w + mp["mass"] * np.cross(ci - c, vi - v_c)
        return sim.dt, total * v_c, h

    return step


def _mj_step(mj: Any, s: Setup, robot: _core.RobotParams, q: list[float]) -> Callable[..., Any]:
    m = mj.MjModel.from_xml_string(world_mjcf(robot, None, s.sim, q=q, robot_pose=[0, 0, 3.0]))
    n = robot.n_links
    root = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, "link0")

    def step(lam: FloatArray) -> tuple[float, FloatArray, FloatArray]:
        d = mj.MjData(m)
        d.act[:n] = lam
        d.ctrl[:n] = lam
        d.ctrl[n:] = q
        mj.mj_step(m, d)
        mj.mj_forward(m, d)
        mj.mj_subtreeVel(m, d)
        mass = float(m.body_subtreemass[root])
        return (
            m.opt.timestep,
            mass * np.array(d.subtree_linvel[root]),
            np.array(d.subtree_angmom[root]),
        )

    return step


def check_hover_statics(s: Setup, quick: bool) -> Check:
    """5. Hover statics at the lab's reference shapes: the thrusts that hold the robot."""
    mj = s.mujoco()
    robot = s.robot.replace(end_effector=None)
    shapes = list(LAB_HOVER)[:1] if quick else list(LAB_HOVER)
    rows: list[Row] = []
    tol = 1e-3
    model = _core.RobotModel(robot)
    for q in shapes:
        ql = list(q)
        lam = np.asarray(model.at(ql).hover_thrust)
        ours = _momentum_wrench(_ours_step(s, robot, ql), lam)
        mjr = _momentum_wrench(_mj_step(mj, s, robot, ql), lam) if mj else None
        label = "(" + ", ".join(f"{x:.3g}" for x in q) + ")"
        for i in range(robot.n_links):
            rows.append(
                Row(
                    f"q = {label}: rotor {i + 1} thrust",
                    "N",
                    float(lam[i]),
                    None if mjr is None else float(mjr[i]),
                    float(ours[i]),
                    tol,
                )
            )
        rows.append(
            Row(
                f"q = {label}: eq. (3) vs the lab's numbers, max |Δλ|",
                "N",
                0.0,
                None,
                float(np.max(np.abs(lam - np.array(LAB_HOVER[q])))),
                tol,
            )
        )
    method = (
        "The robot without end effectors (the lab's model) floats at rest 3 m up in each lab "
        "reference shape. In each engine the thrusts that hold it are measured, not assumed: "
        "one physics step from rest per thrust vector gives the change of the robot's linear "
        "momentum and of its angular momentum about the CoM (internal joint and servo forces "
        "cancel), so the wrench (F_z, τ) on the robot is affine in the thrusts; five steps "
        "(the eq. (3) thrusts and one 0.5 N change per rotor) give it, and the zero-wrench "
        "thrusts solve it. Closed form: eq. (3), F_T = Q⁻¹ [0; M g], and the lab's published "
        "values (physics.md §2.3). Tolerance: 1 mN, the lab-reference tolerance of the model "
        "(its values are printed to 0.1 mN)."
    )
    thrust_rows = [r for r in rows if "rotor" in r.quantity]
    worst = max(abs(r.ours - r.closed) for r in thrust_rows if r.closed is not None)
    note = f"Largest |λ − eq. (3)|: hydrus_pivot {worst * 1e6:.1f} µN"
    if mj:
        worst_mj = max(abs(r.mujoco_error or 0.0) for r in thrust_rows)
        note += f", MuJoCo {worst_mj * 1e6:.1f} µN"
    if not quick:
        # Where ours' residual comes from: it falls with the step squared and with more
        # solver iterations (the impulse joints' one iteration per step).
        q0 = list(shapes[0])
        lam0 = np.asarray(model.at(q0).hover_thrust)
        fine = {}
        for label, sim in (
            ("a 0.1 ms step", s.sim.replace(dt=s.sim.dt / 10)),
            ("4 solver iterations", s.sim.replace(solver_iterations=4)),
        ):
            sub = Setup(s.robot, s.box, sim, s.ours_box, s.use_mujoco)
            got = _momentum_wrench(_ours_step(sub, robot, q0), lam0)
            fine[label] = float(np.max(np.abs(got - lam0)))
        note += (
            "; hydrus_pivot's at the first shape with "
            + " and with ".join(f"{k}: {v * 1e6:.2f} µN" for k, v in fine.items())
            + (
                " (the impulse joints' solver, one iteration per step, leaves a residual of "
                "order dt²)"
            )
        )
    return Check(
        "hover_statics",
        "5. Hover statics at the lab's reference shapes",
        method,
        rows,
        _mujoco_status(mj),
        notes=[note + "."],
    )


# ----------------------------------------------------------------------------- grasp


@dataclass(frozen=True)
class _GraspScene:
    """The robot standing (frictionless feet) with its spheres on the faces of a small free
    box held off the ground, all three joints commanded closed to squeeze it."""

    robot: _core.RobotParams
    box: _core.BoxParams
    sim: _core.SimParams
    q: list[float]
    target: list[float]
    pose: FloatArray
    box_pose: FloatArray


#: When the load is applied and the run ends, s.
GRASP_LOAD_AT, GRASP_END = 0.4, 1.0
#: A box that drops more than this after the load slips, m (it falls 30 mm to the ground).
GRASP_SLIP = 1e-3


def _grasp_scene(s: Setup, box: _core.BoxParams) -> _GraspScene:
    robot = s.robot
    paper = _core.BoxParams.paper().replace(width=box.width)
    q = grasp_shape(robot, box.width)
    model = _core.RobotModel(robot)
    pose = grasp_placement(model, q, paper)
    ee = np.asarray(model.at(q).ee_positions)
    centre = pose[:3] + rotate(pose[3:], 0.5 * (ee[0] + ee[1]))
    # Frictionless feet: the squeeze is internal to the robot, not spent on the legs' friction.
    sim = s.sim.replace(robot_friction=0.0)
    return _GraspScene(
        robot, box, sim, q, [a + 0.15 for a in q], pose, np.r_[centre, 0.0, 0.0, 0.0, 1.0]
    )


def _ours_grasp(g: _GraspScene, load: float) -> tuple[float, float]:
    """hydrus_pivot: (mean squeeze before the load, N; the box's drop after it, m)."""
    world = _core.Sim(g.robot, g.box, g.sim, q0=g.q, robot_pose=g.pose, box_pose=g.box_pose)
    if load > 0:
        world.add_disturbance("box", [0.0, 0.0, -load], start=GRASP_LOAD_AT)
    steps = round(GRASP_END / g.sim.dt)
    tr = world.run_open_loop(np.zeros((steps, g.robot.n_links)), g.target)
    t, z = tr["time"], tr["box_position"][:, 2]
    pre = (t > GRASP_LOAD_AT - 0.1) & (t < GRASP_LOAD_AT)
    squeeze = float(np.abs(tr["ee_force"][pre][:, :, 1]).mean())
    return squeeze, float(z[t < GRASP_LOAD_AT][-1] - z[-1])


def _mj_grasp(mj: Any, g: _GraspScene, load: float) -> tuple[float, float]:
    """MuJoCo: (mean squeeze before the load, N; the box's drop after it, m)."""
    xml = world_mjcf(g.robot, g.box, g.sim, q=g.q, robot_pose=g.pose, box_pose=g.box_pose)
    m = mj.MjModel.from_xml_string(xml)
    d = mj.MjData(m)
    n = g.robot.n_links
    d.ctrl[n:] = g.target
    box_geom = mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, "box")
    body = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, "box")
    spheres = {mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, f"l{i}_ee") for i in (0, n - 1)}
    steps = round(GRASP_END / g.sim.dt)
    out = np.zeros(6)
    squeeze: list[float] = []
    z_load = math.nan
    for k in range(steps):
        t = k * g.sim.dt
        if t >= GRASP_LOAD_AT:
            d.xfrc_applied[body, 2] = -load
        mj.mj_step(m, d)
        if GRASP_LOAD_AT - 0.1 < t < GRASP_LOAD_AT:
            total = 0.0
            for i in range(d.ncon):
                c = d.contact[i]
                if box_geom in (c.geom1, c.geom2) and {c.geom1, c.geom2} & spheres:
                    mj.mj_contactForce(m, d, i, out)
                    total += float(out[0])  # the normal force, along the contact normal
            squeeze.append(total / 2)
        if k + 1 == round(GRASP_LOAD_AT / g.sim.dt):
            z_load = float(d.xpos[body, 2])
    return float(np.mean(squeeze)), z_load - float(d.xpos[body, 2])


def check_grasp_friction(s: Setup, quick: bool) -> Check:
    """6. Grasp by friction: the load at which a squeezed free box slips."""
    mj = s.mujoco()
    ee = s.robot.to_dict()["end_effector"]
    mu_ee = float(ee["friction"])
    factors = [0.95, 1.05] if quick else [0.9, 0.95, 0.98, 1.02, 1.05, 1.1]
    box = _core.BoxParams(
        length=0.3, width=s.box.width, height=0.2, mass=0.5, mu=s.box.mu, grasp_from_end=0.15
    )
    ours_box = box.replace(mass=box.mass * s.our_box.mass / s.box.mass)
    weight = box.mass * s.robot.gravity
    rows: list[Row] = []
    series: dict[str, Any] = {"factors": factors}
    engines: list[tuple[str, Callable[[float], tuple[float, float]]]] = [
        ("ours", functools.partial(_ours_grasp, _grasp_scene(s, ours_box)))
    ]
    if mj:
        engines.append(("mujoco", functools.partial(_mj_grasp, mj, _grasp_scene(s, box))))
    onsets: dict[str, float] = {}
    squeezes: dict[str, float] = {}
    for name, run in engines:
        f_n, _ = run(0.0)
        squeezes[name] = f_n
        drops = []
        for f in factors:
            # The extra downward load that makes the box's weight plus it f × 2 μ_ee f_n.
            _, drop = run(max(f * 2 * mu_ee * f_n - weight, 0.0))
            drops.append(drop)
        series[name] = drops
        slips = [f for f, x in zip(factors, drops, strict=True) if x > GRASP_SLIP]
        holds = [f for f, x in zip(factors, drops, strict=True) if x <= GRASP_SLIP]
        ok = slips and holds and min(slips) > max(holds)
        onsets[name] = 0.5 * (min(slips) + max(holds)) if ok else math.nan
    gap = min(abs(f - 1) for f in factors)
    rows.append(
        Row(
            "load at which the box slips / (2 μ_ee f_n)",
            "",
            1.0,
            onsets.get("mujoco"),
            onsets["ours"],
            gap,
        )
    )
    notes = [
        f"Squeeze f_n per sphere before the load: hydrus_pivot {squeezes['ours']:.3f} N"
        + (f", MuJoCo {squeezes['mujoco']:.3f} N" if "mujoco" in squeezes else "")
        + f"; the box's weight {weight:.3f} N."
    ]
    method = (
        f"The robot stands (feet frictionless, so the squeeze stays inside it) with its two "
        f"spheres on the faces of a free {box.length:g} × {box.width:g} × {box.height:g} m, "
        f"{box.mass:g} kg box held 3 cm off the ground, its CoM on the line between the "
        "contacts; the three joint targets are 0.15 rad closed, and the servo PD squeezes. "
        f"Each engine's squeeze f_n (the mean sphere normal force over the 0.1 s before the "
        f"load) is measured; from {GRASP_LOAD_AT:g} s a downward force makes the total load "
        f"W = f × 2 μ_ee f_n, swept at f = {', '.join(f'{x:g}' for x in factors)}. Closed form: "
        f"the box holds while W ≤ 2 μ_ee f_n (μ_ee = {mu_ee:g}, two point contacts without "
        f"torsional friction). A box that drops more than {GRASP_SLIP * 1e3:g} mm by "
        f"{GRASP_END:g} s slips (it falls 30 mm to the ground). Tolerance: the sweep's "
        "half-gap around 1."
    )
    return Check(
        "grasp_friction",
        "6. Grasp by friction",
        method,
        rows,
        _mujoco_status(mj),
        notes=notes,
        series=series,
        plot=plot_grasp,
    )


# ----------------------------------------------------------------------------- aerodynamics


def _downwash_integral(
    sim: _core.SimParams,
    robot: _core.RobotParams,
    box: _core.BoxParams,
    centre: FloatArray,
    jets: list[tuple[FloatArray, FloatArray, float]],
    cells: tuple[int, int, int] = (60, 60, 60),
) -> FloatArray:
    """The downwash force (N, world) on an axis-aligned box by a midpoint integral of
    ½ ρ C_d u² |n·e| over its faces (``cells`` along the box's x, y, z), u the round-jet
    profile."""
    rho, cd, k, r0 = sim.air_density, sim.box_drag_coefficient, sim.jet_spread, robot.rotor_radius
    half = np.array([box.length, box.width, box.height]) / 2
    total = np.zeros(3)
    for origin, direction, thrust in jets:
        vh = math.sqrt(thrust / (2 * rho * math.pi * r0 * r0))
        for face in range(3):
            ua, ub = (face + 1) % 3, (face + 2) % 3
            for sign in (-1.0, 1.0):
                normal = np.zeros(3)
                normal[face] = sign
                cos = float(normal @ direction)
                if cos > -1e-3:
                    continue
                na, nb = cells[ua], cells[ub]
                ga = ((np.arange(na) + 0.5) / na * 2 - 1) * half[ua]
                gb = ((np.arange(nb) + 0.5) / nb * 2 - 1) * half[ub]
                pa, pb = np.meshgrid(ga, gb, indexing="ij")
                pts = np.zeros((na, nb, 3)) + centre + normal * half[face]
                pts[..., ua] += pa
                pts[..., ub] += pb
                rel = pts - origin
                sd = rel @ direction
                rr = np.linalg.norm(rel - sd[..., None] * direction, axis=-1)
                b = r0 + k * np.maximum(sd, 0)
                u = np.where(sd >= 0, 2 * vh * r0 / b * np.exp(-((rr / b) ** 2)), 0.0)
                area = 4 * half[ua] * half[ub] / (na * nb)
                total += direction * np.sum(0.5 * rho * cd * u * u * area * -cos)
    return total


def check_aero(s: Setup, quick: bool) -> Check:
    """7. Downwash load and ground-effect gain against their formulas (ours only)."""
    robot, box = s.robot, s.our_box
    rows: list[Row] = []
    notes: list[str] = []
    # Ground effect: the robot level at several heights, one step at hover thrust.
    # The rotors stand 0.203 m above the ground when the robot stands, so the clipped range
    # (h < 0.5 R = 0.089 m) is reached with a larger clip ratio (the last case).
    cases = (
        [(0.21, None), (0.5, None)]
        if quick
        else [(0.21, None), (0.25, None), (0.3, None), (0.5, None), (1.0, None), (0.21, 1.5)]
    )
    q = robot.default_shape()
    lam = np.asarray(_core.RobotModel(robot).at(q).hover_thrust)
    sim = s.sim.replace(rotor_time_constant=0.0)
    rotor_z = np.array([lk["rotor"][2] for lk in robot.to_dict()["links"]])
    ge_series: dict[str, Any] = {"h": [], "ours": []}
    for h, clip in cases:
        sim_h = sim if clip is None else sim.replace(ground_effect_min_height=clip)
        world = _core.Sim(robot, None, sim_h, q0=q, robot_pose=[0.0, 0.0, h - rotor_z[0]])
        tr = world.run_open_loop(lam[None, :], q)
        ge = float(tr["ground_effect"][-1][0])
        ratio = sim_h.ground_effect_min_height
        closed = cf.cheeseman_bennett(h, robot.rotor_radius, ratio)
        label = f"ground-effect factor, rotor at h = {h:g} m" + (
            f" (clipped at {ratio:g} R)" if clip is not None else ""
        )
        rows.append(Row(label, "", closed, None, ge, 1e-3))
        if clip is None:
            ge_series["h"].append(h)
            ge_series["ours"].append(ge)
    # Downwash: the robot hovering level above the box lying flat, one step.
    heights_dw = [0.5] if quick else [0.4, 0.6, 1.0]
    for hz in heights_dw:
        pose = [box.length / 2 - 0.3, 0.3, box.height + hz]
        world = _core.Sim(robot, box, sim, q0=q, robot_pose=pose)
        world.set_rotor_state(lam)
        tr = world.run_open_loop(lam[None, :], q)
        st = {k: v[-1] for k, v in tr.items()}
        jets = []
        for i, lk in enumerate(robot.to_dict()["links"]):
            quat = st["link_quaternion"][i]
            origin = st["link_position"][i] + rotate(quat, lk["rotor"])
            jets.append((origin, -rotate(quat, [0.0, 0.0, 1.0]), float(st["thrust"][i])))
        centre = np.array([box.length / 2, 0.0, box.height / 2])
        closed_f = -float(_downwash_integral(sim, robot, box, centre, jets, PATCHES)[2])
        fine = -float(_downwash_integral(sim, robot, box, centre, jets)[2])
        ours_f = -float(st["downwash_force"][2])
        rows.append(
            Row(
                f"downwash load on the box, rotors {hz:g} m above it (−f_z)",
                "N",
                closed_f,
                None,
                ours_f,
                1e-3 * closed_f,
            )
        )
        notes.append(
            f"Rotors {hz:g} m above the box: the documented {PATCHES[0]} × {PATCHES[1]} × "
            f"{PATCHES[2]} patches give {closed_f:.4f} N, a 60 × 60-cell integral of the same "
            f"jet {fine:.4f} N: the world's quadrature is {100 * (closed_f / fine - 1):+.1f} % "
            "off the converged load (three patches across the 0.26 m faces against a jet "
            "~0.2 m wide). Left as documented: 12 × 6 × 6 patches would cut it to ~2 % at "
            "twice the cost."
        )
    hh = np.linspace(0.05, max(ge_series["h"]), 300)
    ge_series["curve_h"] = hh
    ge_series["curve"] = [
        cf.cheeseman_bennett(float(x), robot.rotor_radius, sim.ground_effect_min_height) for x in hh
    ]
    method = (
        "hydrus_pivot's aerodynamics against their formulas (physics.md §6); MuJoCo has "
        "neither rotor downwash nor ground effect, so its column is empty. Ground effect: the "
        "level robot one step at hover thrust with its rotors at height h; the recorded factor "
        "against Cheeseman–Bennett 1/(1 − (R/4h)²), clipped at h = "
        f"{sim.ground_effect_min_height:g} R; tolerance 10⁻³ (the rotor height moves by less "
        "than 1 µm in the step). Downwash: the level robot at hover thrust above the box lying "
        "flat; the load the world applies against the model's formula evaluated here in numpy: "
        "the round-jet profile ½ ρ C_d u² |n·e| summed over 12 × 3 × 3 patches per face "
        "(physics.md §6.1) with the jets where the world put them; tolerance 10⁻³ of the load "
        "(the jets move by less than 1 µm in the step). The patches' quadrature error against "
        "the converged integral is measured in the notes."
    )
    return Check(
        "aero",
        "7. Downwash load and ground effect (hydrus_pivot only)",
        method,
        rows,
        "cannot take part: MuJoCo models neither downwash nor ground effect",
        notes=notes,
        series=ge_series,
        plot=plot_aero,
    )


#: Patches per box face of the world's downwash quadrature along the box's x, y, z
#: (physics.md §6.1).
PATCHES = (12, 3, 3)


#: The checks in report order, each ``(setup, quick) -> Check``.
CHECKS: list[Callable[[Setup, bool], Check]] = [
    check_pivot_statics,
    check_sliding_onset,
    check_tipping,
    check_free_flight,
    check_hover_statics,
    check_grasp_friction,
    check_aero,
]
