//! Spatial algebra in the `[linear; angular]` convention (Pinocchio's), on nalgebra.
//!
//! A motion (twist) `v = (ν, ω)` is the velocity of the body point that currently coincides
//! with the origin of the frame it is expressed in, plus the angular velocity. A force
//! (wrench) `f = (f, n)` is the force and the moment about that origin. Inertias are kept in
//! the compact, additive form (m, h = m·c, I_o about the origin) so that composite inertias
//! are plain sums.

use nalgebra::{Matrix3, Matrix6, Rotation3, Vector3, Vector6};

/// A rigid transform: `p_in_a = rot * p_in_b + trans` for the pose of frame B in frame A.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Se3 {
    /// Rotation matrix (columns are B's axes expressed in A).
    pub rot: Matrix3<f64>,
    /// Position of B's origin expressed in A, metres.
    pub trans: Vector3<f64>,
}

impl Default for Se3 {
    fn default() -> Self {
        Self::identity()
    }
}

/// The rotation by `th` (rad) about z.
pub fn rot_z(th: f64) -> Matrix3<f64> {
    let (s, c) = th.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// An angle wrapped to [−π, π).
pub fn wrap_angle(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

impl Se3 {
    /// The identity transform.
    pub fn identity() -> Self {
        Se3 { rot: Matrix3::identity(), trans: Vector3::zeros() }
    }

    /// From a rotation and a translation.
    pub fn new(rot: Matrix3<f64>, trans: Vector3<f64>) -> Self {
        Se3 { rot, trans }
    }

    /// The planar pose `xi = (x, y, θ)` on the floor: a rotation `θ` about z and a
    /// translation in the floor plane (the chair's pose C in F from odometry or ground truth).
    pub fn planar(xi: [f64; 3]) -> Self {
        Se3 { rot: rot_z(xi[2]), trans: Vector3::new(xi[0], xi[1], 0.0) }
    }

    /// URDF `<origin xyz rpy>`: `R = Rz(yaw)·Ry(pitch)·Rx(roll)`.
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let r = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
        Se3 { rot: *r.matrix(), trans: Vector3::new(xyz[0], xyz[1], xyz[2]) }
    }

    /// Composition `self * other` (pose of C in A from B in A and C in B).
    #[inline]
    pub fn mul(&self, other: &Se3) -> Se3 {
        Se3 { rot: self.rot * other.rot, trans: self.rot * other.trans + self.trans }
    }

    /// The inverse transform.
    #[inline]
    pub fn inverse(&self) -> Se3 {
        let rt = self.rot.transpose();
        Se3 { rot: rt, trans: -(rt * self.trans) }
    }

    /// Transform a point from B to A.
    #[inline]
    pub fn act_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rot * p + self.trans
    }

    /// Homogeneous 4×4 matrix, row-major nested arrays (for printing and Python).
    pub fn to_homogeneous(&self) -> [[f64; 4]; 4] {
        let mut m = [[0.0; 4]; 4];
        for r in 0..3 {
            for c in 0..3 {
                m[r][c] = self.rot[(r, c)];
            }
            m[r][3] = self.trans[r];
        }
        m[3][3] = 1.0;
        m
    }

    /// The 6×6 adjoint `Ad` mapping a twist expressed in B to the same twist expressed in A
    /// (`[linear; angular]`): `Ad = [[R, p̂R], [0, R]]`.
    pub fn adjoint(&self) -> Matrix6<f64> {
        let mut ad = Matrix6::zeros();
        let pr = skew(&self.trans) * self.rot;
        ad.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rot);
        ad.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.rot);
        ad.fixed_view_mut::<3, 3>(0, 3).copy_from(&pr);
        ad
    }
}

/// The skew-symmetric matrix `â` with `â·b = a × b`.
#[inline]
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Linear part of a `[linear; angular]` 6-vector.
#[inline]
pub fn lin(v: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

/// Angular part of a `[linear; angular]` 6-vector.
#[inline]
pub fn ang(v: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(v[3], v[4], v[5])
}

/// Stack linear and angular parts.
#[inline]
pub fn stack(l: &Vector3<f64>, a: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(l.x, l.y, l.z, a.x, a.y, a.z)
}

/// Motion cross product `v × m` (Featherstone's `crm(v)·m`).
#[inline]
pub fn motion_cross(v: &Vector6<f64>, m: &Vector6<f64>) -> Vector6<f64> {
    let (nu, w) = (lin(v), ang(v));
    let (mnu, mw) = (lin(m), ang(m));
    stack(&(w.cross(&mnu) + nu.cross(&mw)), &w.cross(&mw))
}

/// Force cross product `v ×* f` (Featherstone's `crf(v)·f`).
#[inline]
pub fn force_cross(v: &Vector6<f64>, f: &Vector6<f64>) -> Vector6<f64> {
    let (nu, w) = (lin(v), ang(v));
    let (fl, n) = (lin(f), ang(f));
    stack(&w.cross(&fl), &(w.cross(&n) + nu.cross(&fl)))
}

/// A rigid-body inertia about the origin of the frame it is expressed in, compact and
/// additive: mass `m`, first moment `h = m·c`, rotational inertia `i_o` about the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    /// Mass, kg.
    pub mass: f64,
    /// First moment of mass `m·c`, kg·m.
    pub h: Vector3<f64>,
    /// Rotational inertia about the frame origin, kg·m².
    pub i_o: Matrix3<f64>,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::zero()
    }
}

impl Inertia {
    /// The zero inertia (a massless frame).
    pub fn zero() -> Self {
        Inertia { mass: 0.0, h: Vector3::zeros(), i_o: Matrix3::zeros() }
    }

    /// From mass, centre of mass `com` and the rotational inertia `i_c` about the centre
    /// of mass, both expressed in this frame.
    pub fn from_com(mass: f64, com: Vector3<f64>, i_c: Matrix3<f64>) -> Self {
        // Parallel-axis theorem: I_o = I_c + m (|c|² 1 − c cᵀ).
        let i_o = i_c + (Matrix3::identity() * com.norm_squared() - com * com.transpose()) * mass;
        Inertia { mass, h: com * mass, i_o }
    }

    /// Centre of mass (zero for a massless inertia).
    pub fn com(&self) -> Vector3<f64> {
        if self.mass > 0.0 { self.h / self.mass } else { Vector3::zeros() }
    }

    /// Rotational inertia about the centre of mass.
    pub fn i_com(&self) -> Matrix3<f64> {
        let c = self.com();
        self.i_o - (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * self.mass
    }

    /// Express an inertia given in frame B in frame A, where `x` is the pose of B in A.
    #[inline]
    pub fn transformed(&self, x: &Se3) -> Inertia {
        // With c_a = R c_b + p and I_c unchanged up to rotation:
        // h_a = R h_b + m p;  I_o,a = R I_o,b Rᵀ + m(|p|²1 − ppᵀ) + (2 p·(R h_b) 1 − p (R h_b)ᵀ − (R h_b) pᵀ).
        let rh = x.rot * self.h;
        let p = x.trans;
        let m = self.mass;
        let rir = x.rot * self.i_o * x.rot.transpose();
        let pp = p.norm_squared();
        let prh = p.dot(&rh);
        let cross = Matrix3::identity() * (m * pp + 2.0 * prh) - p * p.transpose() * m - p * rh.transpose() - rh * p.transpose();
        Inertia { mass: m, h: rh + p * m, i_o: rir + cross }
    }

    /// Sum of two inertias expressed in the same frame.
    #[inline]
    pub fn add(&self, o: &Inertia) -> Inertia {
        Inertia { mass: self.mass + o.mass, h: self.h + o.h, i_o: self.i_o + o.i_o }
    }

    /// Momentum `I·v` of a twist `v` (both about the same origin).
    #[inline]
    pub fn apply(&self, v: &Vector6<f64>) -> Vector6<f64> {
        let (nu, w) = (lin(v), ang(v));
        // p = m ν + ω × h ;  L = I_o ω + h × ν
        let p = nu * self.mass + w.cross(&self.h);
        let l = self.i_o * w + self.h.cross(&nu);
        stack(&p, &l)
    }

    /// The 6×6 matrix `[[m·1, −ĥ], [ĥ, I_o]]`.
    pub fn matrix(&self) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        let hh = skew(&self.h);
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(Matrix3::identity() * self.mass));
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-hh));
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&hh);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.i_o);
        m
    }

    /// The Christoffel-consistent body Coriolis factor
    /// `B(I, v) = ½[(v×*)I − I(v×) + (I v)×̄*]` [Echeandia & Wensing 2021, Eq. 18],
    /// with `B v = v ×* (I v)` and `B + Bᵀ = İ`.
    #[inline]
    pub fn coriolis_factor(&self, v: &Vector6<f64>) -> Matrix6<f64> {
        let (nu, w) = (lin(v), ang(v));
        let wh = skew(&w);
        let nuh = skew(&nu);
        let hh = skew(&self.h);
        let f = self.apply(v);
        let flh = skew(&lin(&f));
        let nh = skew(&ang(&f));
        // X = crf(v) I = [[m ŵ, −ŵ ĥ], [m ν̂ + ŵ ĥ, −ν̂ ĥ + ŵ I_o]]
        let x00 = wh * self.mass;
        let x01 = -(wh * hh);
        let x10 = nuh * self.mass + wh * hh;
        let x11 = wh * self.i_o - nuh * hh;
        // F = (I v)×̄* = [[0, −f̂], [−f̂, −n̂]]
        let mut b = Matrix6::zeros();
        b.fixed_view_mut::<3, 3>(0, 0).copy_from(&((x00 + x00.transpose()) * 0.5));
        b.fixed_view_mut::<3, 3>(0, 3).copy_from(&((x01 + x10.transpose() - flh) * 0.5));
        b.fixed_view_mut::<3, 3>(3, 0).copy_from(&((x10 + x01.transpose() - flh) * 0.5));
        b.fixed_view_mut::<3, 3>(3, 3).copy_from(&((x11 + x11.transpose() - nh) * 0.5));
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> (Inertia, Vector6<f64>, Se3) {
        let i_c = Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.25, 0.03, -0.02, 0.03, 0.2);
        let inertia = Inertia::from_com(2.5, Vector3::new(0.1, -0.2, 0.3), i_c);
        let v = Vector6::new(0.3, -0.7, 1.1, 0.4, -0.9, 0.2);
        let x = Se3::from_xyz_rpy([0.4, 0.1, -0.3], [0.2, -0.5, 1.3]);
        (inertia, v, x)
    }

    #[test]
    fn inertia_apply_matches_matrix() {
        let (i, v, _) = sample();
        assert!((i.apply(&v) - i.matrix() * v).norm() < 1e-14);
    }

    #[test]
    fn coriolis_factor_identities() {
        let (i, v, _) = sample();
        let b = i.coriolis_factor(&v);
        // B v = v ×* (I v)
        assert!((b * v - force_cross(&v, &i.apply(&v))).norm() < 1e-13);
        // B + Bᵀ = İ = crf(v) I − I crm(v)
        let mut crm = Matrix6::zeros();
        for k in 0..6 {
            let mut e = Vector6::zeros();
            e[k] = 1.0;
            crm.set_column(k, &motion_cross(&v, &e));
        }
        let crf = -crm.transpose();
        let idot = crf * i.matrix() - i.matrix() * crm;
        assert!((b + b.transpose() - idot).norm() < 1e-13);
    }

    #[test]
    fn transformed_inertia_matches_adjoint_congruence() {
        let (i, _, x) = sample();
        // Force transform Ad⁻ᵀ: I_a = Ad⁻ᵀ I_b Ad⁻¹
        let adinv = x.inverse().adjoint();
        let expected = adinv.transpose() * i.matrix() * adinv;
        assert!((i.transformed(&x).matrix() - expected).norm() < 1e-12);
    }
}
