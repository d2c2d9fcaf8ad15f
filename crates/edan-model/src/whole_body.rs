//! The whole body: end-effector twist of Eq. (5) and Eq. (7), and the reduced dynamics of
//! Eq. (10), Eq. (11), Eq. (12), Eq. (13), Eq. (14), Eq. (15), Eq. (16), Eq. (17) in the coordinates `(η, q̇_m)`.
//!
//! Two models of the same URDF meet here. The arm model (fixed root at C, see
//! [`crate::edan::arm_options`]) gives `J_m`; the platform enters through the adjoint of
//! the C-to-E transform. The whole-body model (planar root, [`crate::edan::whole_body_options`])
//! has the paper's 17 coordinates `y = (ξ, β, φ, q_m)` of Eq. (3), in tree order;
//! [`WholeBody::paper_to_tree`] maps them.

use crate::data::Data;
use crate::error::{ModelError, Result};
use crate::kinematics::{ReferenceFrame, compute_frame_jacobian, update_frame_placement};
use crate::model::{FrameIndex, Model, RootJoint};
use crate::platform::{PlatformParams, platform_s, platform_s_dot, sigma};
use crate::spatial::skew;
use nalgebra::{DMatrix, DVector, Matrix2, Matrix6, Matrix6xX, SMatrix, Vector2};
use std::path::Path;

/// Number of whole-body coordinates `y` (Eq. (3)): 9 platform + 8 arm.
pub const NY: usize = 17;
/// Number of reduced velocities `(η, q̇_m)` (Eq. (10)).
pub const NR: usize = 10;

/// 6×10 whole-body Jacobian: `ẋ = J_wb (η, q̇_m)`.
pub type WholeBodyJacobian = SMatrix<f64, 6, NR>;

/// The planar-platform velocity lifted to a chair twist `ν_b` (`[linear; angular]`, in C):
/// `P Σ η = (v, 0, 0, 0, 0, ω)`.
#[inline]
fn lift_sigma() -> SMatrix<f64, 6, 2> {
    let s = sigma();
    let mut p = SMatrix::<f64, 6, 2>::zeros();
    for c in 0..2 {
        p[(0, c)] = s[(0, c)];
        p[(1, c)] = s[(1, c)];
        p[(5, c)] = s[(2, c)];
    }
    p
}

/// The whole-body Jacobian of Eq. (5)/(7) from the arm model (root at C): columns
/// `[Ad_{g_CE⁻¹} P Σ | J_m]`, so that `ẋ = J_wb · (η, q̇_m)` is the twist of frame `ee`
/// relative to the floor. `rf = Local` gives the body twist of Eq. (7) (rows in E);
/// `LocalWorldAligned` gives it in C's axes at E's origin (the arm model's world is C).
/// `jm` is a 6×8 scratch buffer for `J_m`. Needs [`crate::forward_kinematics`] on `arm`.
pub fn whole_body_jacobian(
    arm: &Model,
    data: &mut Data,
    ee: FrameIndex,
    rf: ReferenceFrame,
    jm: &mut Matrix6xX<f64>,
    out: &mut WholeBodyJacobian,
) {
    debug_assert_eq!(arm.nv(), NR - 2);
    let x_e_in_c = update_frame_placement(arm, data, ee);
    let ad = match rf {
        // Ad_{g_CE⁻¹}: a twist in C to the same twist in E.
        ReferenceFrame::Local => x_e_in_c.inverse().adjoint(),
        // Shift the reference point from C's origin to E's origin, axes of C.
        ReferenceFrame::LocalWorldAligned => {
            let mut a = Matrix6::identity();
            a.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(&x_e_in_c.trans)));
            a
        }
        ReferenceFrame::World => Matrix6::identity(),
    };
    let jb = ad * lift_sigma(); // Eq. (7)
    compute_frame_jacobian(arm, data, ee, rf, jm);
    out.fixed_view_mut::<6, 2>(0, 0).copy_from(&jb);
    for c in 0..NR - 2 {
        for r in 0..6 {
            out[(r, 2 + c)] = jm[(r, c)];
        }
    }
}

/// The whole-body model: the 17-coordinate tree and the platform's kinematic map.
#[derive(Clone, Debug)]
pub struct WholeBody {
    /// The URDF on a planar root (17 coordinates, tree order).
    pub model: Model,
    /// Platform parameters read off the URDF.
    pub params: PlatformParams,
    /// `paper_to_tree[k]` is the tree velocity index of paper coordinate `k` of
    /// `y = (x, y, θ, β3, β4, φ1, φ2, φ3, φ4, q_m0..q_m7)`.
    pub paper_to_tree: [usize; NY],
}

/// Buffers for [`WholeBody::reduced_dynamics`].
#[derive(Clone, Debug)]
pub struct WholeBodyData {
    /// Buffers of the 17-coordinate model (its `m`, `c`, `g` hold the full dynamics).
    pub data: Data,
    /// `y` in tree order.
    pub y_tree: Vec<f64>,
    /// `ẏ = S (η, q̇_m)` in tree order.
    pub ydot_tree: Vec<f64>,
    /// `S` of Eq. (10), tree-ordered rows, 17×10.
    pub s: DMatrix<f64>,
    /// `Ṡ`, 17×10.
    pub sdot: DMatrix<f64>,
    /// Scratch 17×10.
    pub tmp: DMatrix<f64>,
    /// Scratch 17×10.
    pub tmp2: DMatrix<f64>,
    /// `M̄ = Sᵀ M S`, Eq. (12).
    pub mbar: DMatrix<f64>,
    /// `C̄ = Sᵀ (M Ṡ + C S)`, Eq. (13).
    pub cbar: DMatrix<f64>,
    /// `ḡ = Sᵀ g`, Eq. (14).
    pub gbar: DVector<f64>,
    /// `M̄` shaped by the admittance, Eq. (15).
    pub mbar_shaped: DMatrix<f64>,
    /// `C̄` shaped by the admittance, Eq. (16).
    pub cbar_shaped: DMatrix<f64>,
    /// `ḡ` shaped, Eq. (17).
    pub gbar_shaped: DVector<f64>,
}

impl WholeBody {
    /// Load EDAN's URDF on a planar root.
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<WholeBody> {
        let model = Model::from_urdf_file_with(path, &crate::edan::whole_body_options())?;
        Self::from_model(model)
    }

    /// From a model loaded with a planar root.
    pub fn from_model(model: Model) -> Result<WholeBody> {
        use crate::edan::*;
        if model.root_joint != RootJoint::Planar || model.nv() != NY {
            return Err(ModelError::Parameter {
                name: "whole-body model".into(),
                what: format!("expected a planar root and {NY} coordinates, got {:?} and {}", model.root_joint, model.nv()),
            });
        }
        let params = PlatformParams::from_model(&model)?;
        let names = ["root_x", "root_y", "root_theta", CASTER_3.0, CASTER_4.0, WHEEL_1, WHEEL_2, CASTER_3.1, CASTER_4.1];
        let mut map = [0usize; NY];
        for (k, n) in names.iter().chain(ARM_JOINTS.iter()).enumerate() {
            map[k] = model.joint_id(n)? - 1;
        }
        Ok(WholeBody { model, params, paper_to_tree: map })
    }

    /// Allocate the buffers.
    pub fn data(&self) -> WholeBodyData {
        WholeBodyData {
            data: Data::new(&self.model),
            y_tree: vec![0.0; NY],
            ydot_tree: vec![0.0; NY],
            s: DMatrix::zeros(NY, NR),
            sdot: DMatrix::zeros(NY, NR),
            tmp: DMatrix::zeros(NY, NR),
            tmp2: DMatrix::zeros(NY, NR),
            mbar: DMatrix::zeros(NR, NR),
            cbar: DMatrix::zeros(NR, NR),
            gbar: DVector::zeros(NR),
            mbar_shaped: DMatrix::zeros(NR, NR),
            cbar_shaped: DMatrix::zeros(NR, NR),
            gbar_shaped: DVector::zeros(NR),
        }
    }

    /// `S` and `Ṡ` of Eq. (10) at `y` (paper order) moving with `nu = (η, q̇_m)`, tree-ordered rows.
    pub fn selection(&self, wd: &mut WholeBodyData, y: &[f64; NY], nu: &[f64; NR]) {
        let mut qb = [0.0; 9];
        qb.copy_from_slice(&y[..9]);
        let eta = Vector2::new(nu[0], nu[1]);
        let s = platform_s(&self.params, &qb);
        let sd = platform_s_dot(&self.params, &qb, &eta);
        wd.s.fill(0.0);
        wd.sdot.fill(0.0);
        for k in 0..9 {
            let r = self.paper_to_tree[k];
            for c in 0..2 {
                wd.s[(r, c)] = s[(k, c)];
                wd.sdot[(r, c)] = sd[(k, c)];
            }
        }
        for k in 0..8 {
            wd.s[(self.paper_to_tree[9 + k], 2 + k)] = 1.0;
        }
    }

    /// The reduced dynamics of Eq. (11), Eq. (12), Eq. (13), Eq. (14) at `y` (paper order) and `nu = (η, q̇_m)`:
    /// `M̄ = SᵀMS`, `C̄ = Sᵀ(MṠ + CS)`, `ḡ = Sᵀg` into `wd.mbar`, `wd.cbar`, `wd.gbar`.
    /// Allocation-free.
    pub fn reduced_dynamics(&self, wd: &mut WholeBodyData, y: &[f64; NY], nu: &[f64; NR]) {
        self.selection(wd, y, nu);
        for k in 0..NY {
            wd.y_tree[self.paper_to_tree[k]] = y[k];
        }
        for r in 0..NY {
            let mut acc = 0.0;
            for c in 0..NR {
                acc += wd.s[(r, c)] * nu[c];
            }
            wd.ydot_tree[r] = acc; // Eq. (10)
        }
        crate::compute_all_terms(&self.model, &mut wd.data, &wd.y_tree, &wd.ydot_tree);
        let d = &wd.data;
        // Plain loops: nalgebra's dynamic `mul_to` goes through matrixmultiply, which
        // allocates packing buffers on every call.
        // tmp = M S ; mbar = Sᵀ tmp                                  Eq. (12)
        mul_into(&d.m, &wd.s, &mut wd.tmp);
        tr_mul_into(&wd.s, &wd.tmp, &mut wd.mbar);
        // tmp = M Ṡ + C S ; cbar = Sᵀ tmp                             Eq. (13)
        mul_into(&d.m, &wd.sdot, &mut wd.tmp);
        mul_into(&d.c, &wd.s, &mut wd.tmp2);
        wd.tmp += &wd.tmp2;
        tr_mul_into(&wd.s, &wd.tmp, &mut wd.cbar);
        for c in 0..NR {
            wd.gbar[c] = wd.s.column(c).dot(&d.g); // Eq. (14)
        }
    }

    /// The admittance-shaped form of Eq. (15), Eq. (16), Eq. (17): the platform rows of `M̄`, `C̄`, `ḡ`
    /// replaced by `[M_adm 0]`, `[D_adm 0]`, `0` (an ideal velocity controller, `η ≈ η_d`),
    /// the arm rows kept. Call after [`Self::reduced_dynamics`].
    pub fn admittance_shaped(&self, wd: &mut WholeBodyData, m_adm: &Matrix2<f64>, d_adm: &Matrix2<f64>) {
        wd.mbar_shaped.copy_from(&wd.mbar);
        wd.cbar_shaped.copy_from(&wd.cbar);
        wd.gbar_shaped.copy_from(&wd.gbar);
        for r in 0..2 {
            for c in 0..NR {
                let (m, d) = if c < 2 { (m_adm[(r, c)], d_adm[(r, c)]) } else { (0.0, 0.0) };
                wd.mbar_shaped[(r, c)] = m; // Eq. (15)
                wd.cbar_shaped[(r, c)] = d; // Eq. (16)
            }
            wd.gbar_shaped[r] = 0.0; // Eq. (17)
        }
    }
}

/// `out = a · b` without allocating.
fn mul_into(a: &DMatrix<f64>, b: &DMatrix<f64>, out: &mut DMatrix<f64>) {
    debug_assert!(a.ncols() == b.nrows() && out.nrows() == a.nrows() && out.ncols() == b.ncols());
    out.fill(0.0);
    for c in 0..b.ncols() {
        for k in 0..a.ncols() {
            let bkc = b[(k, c)];
            if bkc != 0.0 {
                for r in 0..a.nrows() {
                    out[(r, c)] += a[(r, k)] * bkc;
                }
            }
        }
    }
}

/// `out = aᵀ · b` without allocating.
fn tr_mul_into(a: &DMatrix<f64>, b: &DMatrix<f64>, out: &mut DMatrix<f64>) {
    debug_assert!(a.nrows() == b.nrows() && out.nrows() == a.ncols() && out.ncols() == b.ncols());
    for r in 0..a.ncols() {
        for c in 0..b.ncols() {
            out[(r, c)] = a.column(r).dot(&b.column(c));
        }
    }
}
