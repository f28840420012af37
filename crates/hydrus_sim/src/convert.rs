//! nalgebra ↔ glam (rapier's public math) conversions: the only place the two meet.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use rapier3d_f64::prelude::{Pose, Rotation, Vector};

/// nalgebra vector → rapier vector.
pub fn to_g(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

/// rapier vector → nalgebra vector.
pub fn to_n(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// nalgebra unit quaternion → rapier rotation.
pub fn rot_to_g(q: &UnitQuaternion<f64>) -> Rotation {
    Rotation::from_xyzw(q.i, q.j, q.k, q.w)
}

/// rapier rotation → nalgebra unit quaternion.
pub fn rot_to_n(q: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z))
}

/// A rapier pose from a nalgebra translation and rotation.
pub fn pose(t: &Vector3<f64>, r: &UnitQuaternion<f64>) -> Pose {
    Pose::from_parts(to_g(t), rot_to_g(r))
}

/// nalgebra 3×3 matrix → glam matrix (column-major both).
pub fn mat_to_g(m: &Matrix3<f64>) -> rapier3d_f64::math::Matrix {
    rapier3d_f64::math::Matrix::from_cols(
        Vector::new(m[(0, 0)], m[(1, 0)], m[(2, 0)]),
        Vector::new(m[(0, 1)], m[(1, 1)], m[(2, 1)]),
        Vector::new(m[(0, 2)], m[(1, 2)], m[(2, 2)]),
    )
}

/// `[x, y, z, w]` of a unit quaternion (the order used at the Python edge).
pub fn xyzw(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.i, q.j, q.k, q.w]
}
