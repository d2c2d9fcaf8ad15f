//! The Coriolis/centrifugal matrix, and all dynamic terms in one pass.

use crate::crba::mass_matrix_from_composites;
use crate::data::Data;
use crate::kinematics::forward_kinematics_vel;
use crate::model::Model;
use crate::rnea::{composite_inertias, gravity_from_composites, world_inertias};
use nalgebra::DMatrix;

/// Body Coriolis factors and their composites `bcrb` (after world inertias and velocities).
#[inline]
fn composite_coriolis_factors(model: &Model, data: &mut Data) {
    let nb = model.joints.len();
    for i in 1..nb {
        data.bcrb[i] = data.oinertia[i].coriolis_factor(&data.ov[i]);
    }
    for i in (1..nb).rev() {
        let p = model.joints[i].parent;
        if p > 0 {
            let b = data.bcrb[i];
            data.bcrb[p] += b;
        }
    }
}

#[inline]
fn coriolis_from_composites(model: &Model, data: &mut Data) {
    data.c.fill(0.0);
    for j in 1..model.joints.len() {
        let (s, sd) = (data.s[j], data.sdot[j]);
        let y = &data.ycrb[j];
        let b = &data.bcrb[j];
        // f1 = Y^C_j ṡ_j + B^C_j s_j ;  f2 = Y^C_j s_j ;  f3 = B^C_jᵀ s_j
        let f1 = y.apply(&sd) + b * s;
        let f2 = y.apply(&s);
        let f3 = b.tr_mul(&s);
        data.c[(j - 1, j - 1)] = s.dot(&f1);
        let mut i = model.joints[j].parent;
        while i > 0 {
            data.c[(i - 1, j - 1)] = data.s[i].dot(&f1);
            data.c[(j - 1, i - 1)] = data.sdot[i].dot(&f2) + data.s[i].dot(&f3);
            i = model.joints[i].parent;
        }
    }
}

/// The Christoffel-consistent Coriolis/centrifugal matrix `C(q, v)`, with `C·v` the
/// velocity-product torques and `Ṁ = C + Cᵀ` [Echeandia & Wensing 2021, Alg. 1]. Each body
/// contributes `Jᵀ(I J̇ + B(I, v) J)`; result in `data.c`.
pub fn coriolis_matrix<'a>(model: &Model, data: &'a mut Data, q: &[f64], v: &[f64]) -> &'a DMatrix<f64> {
    forward_kinematics_vel(model, data, q, v);
    world_inertias(model, data);
    composite_inertias(model, data);
    composite_coriolis_factors(model, data);
    coriolis_from_composites(model, data);
    &data.c
}

/// Everything a whole-body controller needs from the dynamics in one pass sharing the
/// forward sweep: joint and frame-ready placements, velocities, `M`, `C`, `g` and
/// `nle = C·v + g` (in `data.m`, `data.c`, `data.g`, `data.nle`).
pub fn compute_all_terms(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    forward_kinematics_vel(model, data, q, v);
    world_inertias(model, data);
    composite_inertias(model, data);
    mass_matrix_from_composites(model, data);
    gravity_from_composites(model, data);
    composite_coriolis_factors(model, data);
    coriolis_from_composites(model, data);
    let n = model.nv();
    for r in 0..n {
        let mut acc = data.g[r];
        for k in 0..n {
            acc += data.c[(r, k)] * v[k];
        }
        data.nle[r] = acc;
    }
}
