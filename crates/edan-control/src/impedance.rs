//! The arm's whole-body control law, paper Eq. (18), Eq. (19), Eq. (20):
//! `τ_m = τ_imp + τ_null + g_m` with the Cartesian impedance
//! `τ_imp = −J_mᵀ (K x̃ + D ẋ)` at the end-effector (position error, and the orientation error
//! as the rotation vector of `R R_dᵀ` on SO(3)), damping designed from the stiffness and the
//! Cartesian inertia `Λ = (J M⁻¹ Jᵀ)⁻¹` by the factorization design
//! `D = Λ^{½} ζ K^{½} + K^{½} ζ Λ^{½}` [Albu-Schäffer et al. 2003], and the elbow task
//! `τ_null = −N J_elbowᵀ f_elbow` in the statically consistent null space
//! `N = I − J_mᵀ (J_m M⁻¹ J_mᵀ)⁻¹ J_m M⁻¹` [Dietrich et al. 2015]. A task may add a joint
//! posture to the null-space task, `τ_null = −N (J_elbowᵀ f_elbow + K_q (q − q_p) + D_q q̇)`:
//! the 8-joint arm keeps two degrees of freedom beyond the hand's six, which the elbow's
//! three coordinates alone do not fix (the wrist's self-motion about A6 ≈ 0, the branch the
//! shoulder and elbow take), so without it the posture the arm ends in depends on the path.
//! Quantities are in the arm model's world, the chair frame C.

use edan_model::{
    Data, FrameIndex, Model, ReferenceFrame, Se3, compute_all_terms, compute_frame_jacobian, frame_velocity, update_frame_placement,
};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Matrix6xX, Vector3, Vector6};
use serde::Deserialize;

/// Gains of the whole-body arm law.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImpedanceConfig {
    /// Translational stiffness, N/m (typical 300–2000).
    pub k_trans: f64,
    /// Rotational stiffness, N·m/rad (typical 20–150).
    pub k_rot: f64,
    /// Damping ratio ζ of the factorization design (typical 0.7–1.0).
    pub zeta: f64,
    /// Elbow stiffness, N/m (typical 50–300).
    pub k_elbow: f64,
    /// Elbow damping, N·s/m.
    pub d_elbow: f64,
    /// Null-space joint stiffness toward a task state's posture, N·m/rad (0: no posture
    /// task; typical 5–20, enough to pick the arm's branch against joint friction, far
    /// below the hand's impedance, which it cannot disturb: it acts in the null space).
    #[serde(default)]
    pub k_posture: f64,
    /// Null-space joint damping while a posture is set, N·m·s/rad.
    #[serde(default)]
    pub d_posture: f64,
    /// Largest rate at which the posture's reference moves from the arm's posture when it
    /// was set toward the state's posture, rad/s per joint (a slow reconfiguration, which
    /// the contact check's residual does not take for a collision).
    #[serde(default = "default_posture_rate")]
    pub posture_rate: f64,
    /// Rate of the gravity trim, 1/s (0: none): in a task's free-space states the controller
    /// learns the torque its gravity model misses (the plant's link masses and centres, a
    /// payload in the hand) as the low-pass of the momentum observer's residual, `τ_trim ←
    /// τ_trim − rate·dt·(r + τ_trim)`, and adds its part that acts on the hand, `(I − N)
    /// τ_trim`, to `τ_m` (the runtime's `controller/arm.rs`); without it the hand sags by that
    /// torque over the impedance's stiffness (a centimetre at 800 N/m on a robot 10 % off).
    #[serde(default)]
    pub trim_rate: f64,
    /// The trim's bound per joint, as a share of the joint's effort limit (a gravity model
    /// off by more than this is a fault to calibrate, not a trim).
    #[serde(default)]
    pub trim_share: f64,
}

fn default_posture_rate() -> f64 {
    0.2
}

impl ImpedanceConfig {
    /// The paper's law alone, Eq. (18), Eq. (19), Eq. (20): these gains, no posture task and
    /// no gravity trim.
    pub fn paper(k_trans: f64, k_rot: f64, zeta: f64, k_elbow: f64, d_elbow: f64) -> Self {
        ImpedanceConfig {
            k_trans,
            k_rot,
            zeta,
            k_elbow,
            d_elbow,
            k_posture: 0.0,
            d_posture: 0.0,
            posture_rate: default_posture_rate(),
            trim_rate: 0.0,
            trim_share: 0.0,
        }
    }
}

/// The desired end-effector pose and elbow position, in C.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImpedanceTarget {
    /// Desired end-effector pose.
    pub x_ee_d: Se3,
    /// Desired elbow position, m.
    pub p_elbow_d: Vector3<f64>,
}

/// Outputs of one update.
#[derive(Clone, Debug)]
pub struct ImpedanceOutput {
    /// `τ_imp`, N·m.
    pub tau_imp: DVector<f64>,
    /// `τ_null`, N·m.
    pub tau_null: DVector<f64>,
    /// `g_m`, N·m.
    pub tau_g: DVector<f64>,
    /// `τ_m = τ_imp + τ_null + g_m`, N·m.
    pub tau: DVector<f64>,
    /// End-effector pose error `x̃ = (p − p_d, log(R R_dᵀ))`.
    pub x_err: Vector6<f64>,
    /// Potential energy stored in the end-effector spring, J.
    pub potential: f64,
    /// Potential energy stored in the elbow spring, J.
    pub potential_elbow: f64,
}

/// The law with its preallocated buffers (no allocation per update).
#[derive(Clone, Debug)]
pub struct WholeBodyImpedance {
    /// Gains.
    pub cfg: ImpedanceConfig,
    /// End-effector frame.
    pub ee: FrameIndex,
    /// Elbow frame.
    pub elbow: FrameIndex,
    /// Model buffers.
    pub data: Data,
    j: Matrix6xX<f64>,
    j_elbow: Matrix6xX<f64>,
    minv: DMatrix<f64>,
    chol_buf: DMatrix<f64>,
    minv_jt: DMatrix<f64>,
    nullspace: DMatrix<f64>,
    tmp_n: DVector<f64>,
    /// The posture `q_p` of the null-space joint task, when one is set.
    posture: DVector<f64>,
    posture_on: bool,
    /// The last outputs.
    pub out: ImpedanceOutput,
}

/// Symmetric positive (semi)definite square root via eigen-decomposition (static size, no
/// allocation).
fn sqrt_spd(a: &Matrix6<f64>) -> Matrix6<f64> {
    let e = nalgebra::SymmetricEigen::new(*a);
    let mut d = Matrix6::zeros();
    for i in 0..6 {
        d[(i, i)] = e.eigenvalues[i].max(0.0).sqrt();
    }
    e.eigenvectors * d * e.eigenvectors.transpose()
}

/// Rotation vector of a rotation matrix (angle · axis), robust near 0 and π and for a
/// matrix a few ulps off orthonormal (targets composed tick after tick): through the unit
/// quaternion (Shepperd's method) and an atan2 angle. The trace formula's acos returns NaN
/// there — it did, for a whole-body target integrated in the floor frame.
pub fn rotation_vector(r: &Matrix3<f64>) -> Vector3<f64> {
    nalgebra::UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(*r)).scaled_axis()
}

#[cfg(test)]
mod rotation_vector_tests {
    use super::*;

    #[test]
    fn finite_and_exact_for_near_identity_non_orthonormal_and_half_turns() {
        // The matrix of the failing tick: R_ee · R_dᵀ a few ulps from the identity.
        let r = Matrix3::new(1.0 + 2.2e-16, 0.0, -3.3e-16, 0.0, 1.0, 3.2e-19, 3.3e-16, -3.2e-19, 1.0 + 4.4e-16);
        let v = rotation_vector(&r);
        assert!(v.iter().all(|x| x.is_finite()) && v.norm() < 1e-15, "{v}");
        for (axis, angle) in
            [(Vector3::x(), 0.3), (Vector3::new(1.0, -2.0, 0.5).normalize(), 2.9), (Vector3::z(), std::f64::consts::PI - 1e-9)]
        {
            let m = *nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle).matrix();
            assert!((rotation_vector(&m) - axis * angle).norm() < 1e-12);
        }
    }
}

impl WholeBodyImpedance {
    /// For `model` (the arm model, 8 joints) with end-effector and elbow frames.
    pub fn new(model: &Model, cfg: ImpedanceConfig, ee: FrameIndex, elbow: FrameIndex) -> Self {
        let n = model.nv();
        WholeBodyImpedance {
            cfg,
            ee,
            elbow,
            data: Data::new(model),
            j: Matrix6xX::zeros(n),
            j_elbow: Matrix6xX::zeros(n),
            minv: DMatrix::zeros(n, n),
            chol_buf: DMatrix::zeros(n, n),
            tmp_n: DVector::zeros(n),
            posture: DVector::zeros(n),
            posture_on: false,
            minv_jt: DMatrix::zeros(n, 6),
            nullspace: DMatrix::zeros(n, n),
            out: ImpedanceOutput {
                tau_imp: DVector::zeros(n),
                tau_null: DVector::zeros(n),
                tau_g: DVector::zeros(n),
                tau: DVector::zeros(n),
                x_err: Vector6::zeros(),
                potential: 0.0,
                potential_elbow: 0.0,
            },
        }
    }

    /// Stiffness matrix `K = diag(k_t I, k_r I)`.
    pub fn stiffness(&self) -> Matrix6<f64> {
        let mut k = Matrix6::zeros();
        for i in 0..3 {
            k[(i, i)] = self.cfg.k_trans;
            k[(i + 3, i + 3)] = self.cfg.k_rot;
        }
        k
    }

    /// One update at measured `(q, q̇)` towards `target`. Returns `false` (and zero torque
    /// apart from gravity) if the inertia matrix cannot be inverted.
    pub fn update(&mut self, model: &Model, q: &[f64], v: &[f64], target: &ImpedanceTarget) -> bool {
        let n = model.nv();
        compute_all_terms(model, &mut self.data, q, v);
        let x = update_frame_placement(model, &mut self.data, self.ee);
        compute_frame_jacobian(model, &mut self.data, self.ee, ReferenceFrame::LocalWorldAligned, &mut self.j);
        compute_frame_jacobian(model, &mut self.data, self.elbow, ReferenceFrame::LocalWorldAligned, &mut self.j_elbow);
        let xdot = frame_velocity(model, &mut self.data, self.ee, ReferenceFrame::LocalWorldAligned);
        // Pose error on SO(3): the rotation vector of R R_dᵀ (in C).
        let e_p = x.trans - target.x_ee_d.trans;
        let e_r = rotation_vector(&(x.rot * target.x_ee_d.rot.transpose()));
        let x_err = Vector6::new(e_p.x, e_p.y, e_p.z, e_r.x, e_r.y, e_r.z);
        self.out.tau_g.copy_from(&self.data.g);
        // M⁻¹ by Cholesky, in preallocated buffers (Cholesky::new consumes its matrix: lend
        // it the scratch buffer and take it back).
        self.chol_buf.copy_from(&self.data.m);
        let Some(chol) = nalgebra::Cholesky::new(std::mem::take(&mut self.chol_buf)) else {
            self.chol_buf = DMatrix::zeros(n, n); // (only on failure)
            self.out.tau_imp.fill(0.0);
            self.out.tau_null.fill(0.0);
            self.out.tau.copy_from(&self.data.g);
            return false;
        };
        self.minv.fill_with_identity();
        chol.solve_mut(&mut self.minv);
        self.chol_buf = chol.unpack();
        // Λ = (J M⁻¹ Jᵀ)⁻¹
        // (loops: a transpose would allocate, and nalgebra's dynamic gemm allocates packing
        // buffers)
        for r in 0..n {
            for c in 0..6 {
                let mut acc = 0.0;
                for k in 0..n {
                    acc += self.minv[(r, k)] * self.j[(c, k)];
                }
                self.minv_jt[(r, c)] = acc;
            }
        }
        let mut lambda_inv = Matrix6::zeros();
        for r in 0..6 {
            for c in 0..6 {
                let mut acc = 0.0;
                for k in 0..n {
                    acc += self.j[(r, k)] * self.minv_jt[(k, c)];
                }
                lambda_inv[(r, c)] = acc;
            }
        }
        let lambda = lambda_inv.try_inverse().unwrap_or_else(Matrix6::zeros);
        let k = self.stiffness();
        let a = sqrt_spd(&lambda);
        let k1 = sqrt_spd(&k);
        let d = (a * k1 + k1 * a) * self.cfg.zeta; // factorization damping design
        let f = k * x_err + d * xdot;
        // τ_imp = −Jᵀ (K x̃ + D ẋ), Eq. (19)
        for c in 0..n {
            let mut acc = 0.0;
            for r in 0..6 {
                acc += self.j[(r, c)] * f[r];
            }
            self.out.tau_imp[c] = -acc;
        }
        // Elbow wrench (translational) and N = I − Jᵀ Λ J M⁻¹, Eq. (20)
        let pe = update_frame_placement(model, &mut self.data, self.elbow).trans;
        let ve = frame_velocity(model, &mut self.data, self.elbow, ReferenceFrame::LocalWorldAligned);
        let fe = (pe - target.p_elbow_d) * self.cfg.k_elbow + Vector3::new(ve[0], ve[1], ve[2]) * self.cfg.d_elbow;
        let t_e = &mut self.tmp_n;
        for c in 0..n {
            t_e[c] = self.j_elbow[(0, c)] * fe.x + self.j_elbow[(1, c)] * fe.y + self.j_elbow[(2, c)] * fe.z;
        }
        if self.posture_on {
            for c in 0..n {
                t_e[c] += self.cfg.k_posture * (q[c] - self.posture[c]) + self.cfg.d_posture * v[c];
            }
        }
        // Jᵀ Λ J M⁻¹ (n×n), built from minv_jt = M⁻¹ Jᵀ: (M⁻¹ Jᵀ Λ J)ᵀ.
        for r in 0..n {
            for c in 0..n {
                let mut acc = 0.0;
                for i in 0..6 {
                    let mut lj = 0.0;
                    for l in 0..6 {
                        lj += lambda[(i, l)] * self.minv_jt[(c, l)];
                    }
                    acc += self.j[(i, r)] * lj;
                }
                self.nullspace[(r, c)] = if r == c { 1.0 - acc } else { -acc };
            }
        }
        for r in 0..n {
            let mut acc = 0.0;
            for c in 0..n {
                acc += self.nullspace[(r, c)] * self.tmp_n[c];
            }
            self.out.tau_null[r] = -acc;
        }
        for r in 0..n {
            self.out.tau[r] = self.out.tau_imp[r] + self.out.tau_null[r] + self.out.tau_g[r]; // Eq. (18)
        }
        self.out.x_err = x_err;
        self.out.potential = 0.5 * (self.cfg.k_trans * e_p.norm_squared() + self.cfg.k_rot * e_r.norm_squared());
        self.out.potential_elbow = 0.5 * self.cfg.k_elbow * (pe - target.p_elbow_d).norm_squared();
        true
    }

    /// Move the reference `q_p` of the null-space joint task one tick of `dt` toward the
    /// posture `goal` (rad, one per joint), at most `posture_rate · dt` per joint, from the
    /// measured `q` when no posture was set before; `None` clears it (as does a goal of
    /// another length or not finite).
    pub fn set_posture(&mut self, goal: Option<&[f64]>, q: &[f64], dt: f64) {
        let n = self.posture.len();
        match goal {
            Some(g) if g.len() == n && q.len() == n && g.iter().chain(q).all(|x| x.is_finite()) => {
                if !self.posture_on {
                    self.posture.as_mut_slice().copy_from_slice(q);
                    self.posture_on = true;
                }
                let step = (self.cfg.posture_rate * dt).max(0.0);
                for (p, g) in self.posture.iter_mut().zip(g) {
                    *p += (g - *p).clamp(-step, step);
                }
            }
            _ => self.posture_on = false,
        }
    }

    /// The posture of the null-space joint task, if one is set.
    pub fn posture(&self) -> Option<&[f64]> {
        self.posture_on.then(|| self.posture.as_slice())
    }

    /// The last computed null-space projector `N` (n×n).
    pub fn nullspace(&self) -> &DMatrix<f64> {
        &self.nullspace
    }

    /// The last computed `M⁻¹`.
    pub fn minv(&self) -> &DMatrix<f64> {
        &self.minv
    }

    /// The last end-effector Jacobian (rows `[linear; angular]`, in C).
    pub fn jacobian(&self) -> &Matrix6xX<f64> {
        &self.j
    }
}
