//! Conversions at the edan-sim boundary: Rapier 0.36's public math is glam (`DVec3`,
//! `DQuat`, `Pose3`), edan-model's is nalgebra.

use edan_model::Se3;
use nalgebra::{Matrix3, Vector3};
use rapier3d_f64::glamx::{DMat3, DVec3};
use rapier3d_f64::math::{Pose, Rotation, Vector};

/// nalgebra vector → glam.
pub fn v3(v: &Vector3<f64>) -> Vector {
    DVec3::new(v.x, v.y, v.z)
}

/// glam vector → nalgebra.
pub fn nv3(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// Rotation matrix → quaternion.
pub fn quat(r: &Matrix3<f64>) -> Rotation {
    let m = DMat3::from_cols_array(&[r[(0, 0)], r[(1, 0)], r[(2, 0)], r[(0, 1)], r[(1, 1)], r[(2, 1)], r[(0, 2)], r[(1, 2)], r[(2, 2)]]);
    Rotation::from_mat3(&m).normalize()
}

/// Quaternion → rotation matrix.
pub fn mat(q: &Rotation) -> Matrix3<f64> {
    let m = DMat3::from_quat(*q);
    let c = m.to_cols_array();
    Matrix3::new(c[0], c[3], c[6], c[1], c[4], c[7], c[2], c[5], c[8])
}

/// Se3 → Pose.
pub fn pose(x: &Se3) -> Pose {
    Pose::from_parts(v3(&x.trans), quat(&x.rot))
}

/// Pose → Se3.
pub fn se3(p: &Pose) -> Se3 {
    Se3::new(mat(&p.rotation), nv3(p.translation))
}

/// A rotation taking the x axis onto the unit vector `a` (Rapier's revolute joints turn
/// about their frames' x axis).
pub fn x_to(a: &Vector3<f64>) -> Matrix3<f64> {
    let x = Vector3::x();
    let c = x.dot(a);
    if c > 1.0 - 1e-12 {
        return Matrix3::identity();
    }
    if c < -1.0 + 1e-12 {
        return Matrix3::new(-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0);
    }
    let axis = x.cross(a).normalize();
    *nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(axis), c.acos()).matrix()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips() {
        let x = Se3::from_xyz_rpy([0.1, -0.2, 0.3], [0.4, -1.1, 2.0]);
        let y = se3(&pose(&x));
        assert!((x.rot - y.rot).amax() < 1e-12 && (x.trans - y.trans).amax() < 1e-15);
        for a in [Vector3::x(), -Vector3::x(), Vector3::y(), -Vector3::y(), Vector3::z(), Vector3::new(0.3, 0.4, -0.5).normalize()] {
            assert!((x_to(&a) * Vector3::x() - a).norm() < 1e-12);
        }
    }
}
