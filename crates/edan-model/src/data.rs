//! Preallocated scratch and result buffers for one [`Model`] (Pinocchio's `Data`).

use crate::model::Model;
use crate::spatial::{Inertia, Se3};
use nalgebra::{DMatrix, DVector, Matrix6, Matrix6xX, Vector6};

/// Every buffer an algorithm writes, sized once by [`Data::new`]. After construction no
/// algorithm allocates. Quantities prefixed `o` are expressed in the world frame, at the
/// world origin, in the `[linear; angular]` convention.
#[derive(Clone, Debug)]
pub struct Data {
    /// Pose of joint `i`'s frame in its parent joint's frame, at the current `q`.
    pub li_mi: Vec<Se3>,
    /// Pose of joint `i`'s frame in the world.
    pub o_mi: Vec<Se3>,
    /// Pose of every frame in the world (see [`crate::update_frame_placements`]).
    pub o_mf: Vec<Se3>,
    /// Motion subspace (the joint's unit twist) of joint `i`, world frame.
    pub s: Vec<Vector6<f64>>,
    /// Spatial velocity of body `i`, world frame.
    pub ov: Vec<Vector6<f64>>,
    /// Time derivative of `s[i]`: `ṡ_i = v_i × s_i`.
    pub sdot: Vec<Vector6<f64>>,
    /// Spatial acceleration of body `i` (world frame; in RNEA it includes −gravity).
    pub oa: Vec<Vector6<f64>>,
    /// Spatial force transmitted by joint `i` (world frame).
    pub of: Vec<Vector6<f64>>,
    /// Inertia of body `i`, world frame.
    pub oinertia: Vec<Inertia>,
    /// Composite rigid-body inertia of the subtree of `i`, world frame.
    pub ycrb: Vec<Inertia>,
    /// Composite Coriolis factor `Σ B(I_k, v_k)` of the subtree of `i`, world frame.
    pub bcrb: Vec<Matrix6<f64>>,
    /// Joint-space inertia matrix `M(q)` (full, symmetric), from [`crate::crba`].
    pub m: DMatrix<f64>,
    /// Coriolis/centrifugal matrix `C(q, v)` with `Ṁ − 2C` skew-symmetric, from
    /// [`crate::coriolis_matrix`].
    pub c: DMatrix<f64>,
    /// Gravity torques `g(q)`, from [`crate::gravity`].
    pub g: DVector<f64>,
    /// Joint torques from [`crate::rnea`].
    pub tau: DVector<f64>,
    /// Nonlinear effects `C(q, v)·v + g(q)`, from [`crate::nonlinear_effects`].
    pub nle: DVector<f64>,
    /// The sparse factor `L` (`LᵀL = M + diag(extra)`) from [`crate::factorize_mass`]
    /// (entries outside the tree's pattern are scratch).
    pub mfac: DMatrix<f64>,
    /// The DoF of each DoF's parent joint ([`crate::forward_dynamics::NO_DOF`] at the
    /// universe): the tree's sparsity pattern for the factorization.
    pub parent_dof: Vec<usize>,
    /// Whether `mfac` holds a valid factor.
    pub mfac_ok: bool,
    /// The reciprocals of the factor's diagonal (the solves multiply by them).
    pub mfac_dinv: Vec<f64>,
    /// Joint accelerations from [`crate::forward_dynamics`].
    pub ddq: DVector<f64>,
    /// Frame Jacobian output buffer of [`crate::compute_frame_jacobian`] users.
    pub j: Matrix6xX<f64>,
}

impl Data {
    /// Allocate every buffer for `model`.
    pub fn new(model: &Model) -> Data {
        let nb = model.joints.len();
        let nv = model.nv();
        Data {
            li_mi: vec![Se3::identity(); nb],
            o_mi: vec![Se3::identity(); nb],
            o_mf: vec![Se3::identity(); model.frames.len()],
            s: vec![Vector6::zeros(); nb],
            ov: vec![Vector6::zeros(); nb],
            sdot: vec![Vector6::zeros(); nb],
            oa: vec![Vector6::zeros(); nb],
            of: vec![Vector6::zeros(); nb],
            oinertia: vec![Inertia::zero(); nb],
            ycrb: vec![Inertia::zero(); nb],
            bcrb: vec![Matrix6::zeros(); nb],
            m: DMatrix::zeros(nv, nv),
            c: DMatrix::zeros(nv, nv),
            g: DVector::zeros(nv),
            tau: DVector::zeros(nv),
            nle: DVector::zeros(nv),
            mfac: DMatrix::zeros(nv, nv),
            mfac_ok: false,
            mfac_dinv: vec![0.0; nv],
            parent_dof: (1..nb)
                .map(|i| if model.joints[i].parent == 0 { crate::forward_dynamics::NO_DOF } else { model.joints[i].parent - 1 })
                .collect(),
            ddq: DVector::zeros(nv),
            j: Matrix6xX::zeros(nv),
        }
    }
}
