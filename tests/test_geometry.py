"""Geometry helpers against independent references (SciPy's rotations)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from hydrus_pivot.geometry import rotate


def test_rotate_matches_scipy_per_sample_and_broadcast() -> None:
    rng = np.random.default_rng(7)
    rot = Rotation.random(200, random_state=rng)
    q = rot.as_quat()  # scalar last: [x, y, z, w], the package's order
    v = rng.normal(size=(200, 3))
    np.testing.assert_allclose(rotate(q, v), rot.apply(v), atol=1e-12)
    # One vector for every quaternion, and one quaternion for every vector.
    np.testing.assert_allclose(rotate(q, v[0]), rot.apply(v[0]), atol=1e-12)
    np.testing.assert_allclose(rotate(q[3], v), rot[3].apply(v), atol=1e-12)
    # The conjugate undoes the rotation.
    back = rotate(q * np.array([-1.0, -1.0, -1.0, 1.0]), rotate(q, v))
    np.testing.assert_allclose(back, v, atol=1e-12)


def test_rotate_a_quarter_turn_about_z() -> None:
    # By hand: +90° about z takes x to y, y to -x and leaves z.
    q = [0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)]
    np.testing.assert_allclose(
        rotate(q, np.eye(3)), [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], atol=1e-15
    )
