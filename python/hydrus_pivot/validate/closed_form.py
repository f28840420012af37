"""Closed forms the validation checks compare the engines against (SI units, pivot plane x–z).

Box coordinates as in architecture.md §3.5: a along the box from the pivot end, b across its
thickness; the pivot edge (0, 0) at the origin, the CoM (L/2, H/2), the grasp point
(L − grasp_from_end, H/2). Angles in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .. import _core

__all__ = [
    "PivotStatics",
    "angle_between",
    "balance_angle",
    "cheeseman_bennett",
    "edge_fall",
    "grasp_directions",
    "pivot_statics",
    "radial_force_for_ratio",
]

FloatArray = npt.NDArray[np.float64]


def _point(a: float, b: float, theta: float) -> FloatArray:
    """World (x, z) of the box point (a, b) at angle θ, pivot edge at the origin."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([a * c - b * s, a * s + b * c])


@dataclass(frozen=True)
class PivotStatics:
    """Equilibrium of the box on its pivot edge at θ, held by a force at the grasp point.

    Attributes:
        hold: Holding force f_R (x, z), N.
        ground: Ground reaction f_e = m g ẑ − f_R (x: friction, z: normal), N (eq. (7)).
        tangential: The holding force's part perpendicular to the pivot–grasp line, N: the
            one moment balance (8) fixes, m g x_g / |p_R|.
        radial: Its part along that line (away from the edge), N: free, it has no moment.
        friction_ratio: |f_e,x| / f_e,z, the least μ that keeps the pivot from sliding.
    """

    hold: FloatArray
    ground: FloatArray
    tangential: float
    radial: float
    friction_ratio: float


def grasp_directions(box: _core.BoxParams, theta: float) -> tuple[FloatArray, FloatArray, float]:
    """Unit radial (from the pivot edge to the grasp point) and tangential (θ-positive)
    directions (x, z) at the grasp point, and the lever |p_R|, m."""
    p = _point(box.length - box.grasp_from_end, box.height / 2, theta)
    lever = float(np.linalg.norm(p))
    e_r = p / lever
    e_t = np.array([-e_r[1], e_r[0]])
    return e_r, e_t, lever


def pivot_statics(
    box: _core.BoxParams, theta: float, radial: float, gravity: float = _core.GRAVITY
) -> PivotStatics:
    """Eq. (7)–(8) for a holding force with radial part ``radial`` (N) at angle θ (rad).

    The moment of gravity about the edge, −m g x_g, with x_g the CoM's x, is balanced by the
    tangential part alone: f_t |p_R| = m g x_g. The ground takes the rest of the weight.
    """
    mg = box.mass * gravity
    e_r, e_t, lever = grasp_directions(box, theta)
    x_g = _point(box.length / 2, box.height / 2, theta)[0]
    tangential = mg * x_g / lever
    hold = radial * e_r + tangential * e_t
    ground = np.array([0.0, mg]) - hold
    ratio = abs(ground[0]) / ground[1] if ground[1] > 0 else math.inf
    return PivotStatics(hold, ground, float(tangential), float(radial), float(ratio))


def radial_force_for_ratio(
    box: _core.BoxParams, theta: float, ratio: float, gravity: float = _core.GRAVITY
) -> float:
    """The radial force (N) at which the ground's friction demand |f_e,x| / f_e,z equals
    ``ratio``: the friction-cone boundary, so the pivot slides for μ < ``ratio`` and holds
    above.

    With f = f_r e_r + f_t e_t, the friction f_e,x = −f_x and the normal f_e,z = m g − f_z are
    linear in f_r; of the roots of |f_e,x| = ratio · f_e,z with a positive normal force it
    returns the smallest in magnitude.
    """
    base = pivot_statics(box, theta, 0.0, gravity)
    e_r, _, _ = grasp_directions(box, theta)
    fx0, fn0 = base.ground
    # f_e,x = fx0 − f_r e_rx and f_e,z = fn0 − f_r e_rz;
    # solve ±(fx0 − f_r e_rx) = ratio (fn0 − f_r e_rz).
    roots = []
    for sign in (1.0, -1.0):
        den = sign * e_r[0] - ratio * e_r[1]
        if abs(den) > 1e-12:
            roots.append((sign * fx0 - ratio * fn0) / den)
    ok = [r for r in roots if fn0 - r * e_r[1] > 0 and math.isfinite(r)]
    if not ok:
        raise ValueError(f"no radial force gives a friction ratio of {ratio}")
    return float(min(ok, key=abs))


def balance_angle(box: _core.BoxParams) -> float:
    """The angle at which the CoM stands above the pivot edge, atan(L / H), rad."""
    return math.atan2(box.length, box.height)


def edge_fall(
    box: _core.BoxParams,
    theta0: float,
    duration: float,
    dt: float = 1e-4,
    gravity: float = _core.GRAVITY,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The box released from rest at θ0 on a fixed edge, by RK4 of the rigid-body ODE.

    Rotating about an edge at distance ρ = ½√(L² + H²) from the CoM, with I_edge = (4/3) m ρ²:
    θ̈ = −(3 g / (4 ρ)) cos(θ + β), β = atan(H / L), for the edge (0, 0) (θ ≤ π/2). Past
    upright (θ0 > π/2) the box rests on the other edge of its end face, (0, H); the motion is
    the mirror image, θ̈ = +(3 g / (4 ρ)) cos(π − θ + β).

    Returns:
        Time (s), θ (rad) and the ground reaction per unit weight (f_x / m g, f_z / m g) the
        fixed edge needs, shape (K, 2): friction demand |f_x| / f_z ≤ μ and f_z > 0 keep the
        edge fixed.
    """
    rho = 0.5 * math.hypot(box.length, box.height)
    beta = math.atan2(box.height, box.length)
    k = 3 * gravity / (4 * rho)
    mirror = theta0 > math.pi / 2

    def acc(th: float) -> float:
        return k * math.cos(math.pi - th + beta) if mirror else -k * math.cos(th + beta)

    steps = round(duration / dt)
    t = np.arange(steps + 1) * dt
    th = np.empty(steps + 1)
    w = np.empty(steps + 1)
    th[0], w[0] = theta0, 0.0
    for i in range(steps):
        x, v = th[i], w[i]
        k1x, k1v = v, acc(x)
        k2x, k2v = v + 0.5 * dt * k1v, acc(x + 0.5 * dt * k1x)
        k3x, k3v = v + 0.5 * dt * k2v, acc(x + 0.5 * dt * k2x)
        k4x, k4v = v + dt * k3v, acc(x + dt * k3x)
        th[i + 1] = x + dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        w[i + 1] = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    # CoM about the edge at angle φ: (ρ cos φ, ρ sin φ), φ = θ + β (or π − θ + β mirrored, x
    # flipped). Its acceleration gives the reaction: f = m (a + g ẑ).
    alpha = np.array([acc(x) for x in th])
    phi = th + beta if not mirror else math.pi - th + beta
    dphi = w if not mirror else -w
    ddphi = alpha if not mirror else -alpha
    ax = rho * (-np.sin(phi) * ddphi - np.cos(phi) * dphi**2)
    az = rho * (np.cos(phi) * ddphi - np.sin(phi) * dphi**2)
    if mirror:
        ax = -ax
    reaction: FloatArray = np.stack([ax / gravity, az / gravity + 1.0], axis=1)
    times: FloatArray = t.astype(np.float64)
    return times, th, reaction


def cheeseman_bennett(height: float, radius: float, min_height_ratio: float) -> float:
    """Ground-effect thrust factor 1 / (1 − (R / 4h)²), h clipped below ``min_height_ratio`` R."""
    h = max(height, min_height_ratio * radius)
    return 1.0 / (1.0 - (radius / (4.0 * h)) ** 2)


def angle_between(a: FloatArray, b: FloatArray) -> FloatArray:
    """Rotation angle between ``[x, y, z, w]`` quaternions (rad), row-wise."""
    dot = np.abs(np.sum(a * b, axis=-1)).clip(0.0, 1.0)
    out: FloatArray = 2.0 * np.arccos(dot)
    return out
