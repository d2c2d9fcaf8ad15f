//! Recursive Newton-Euler: inverse dynamics, gravity and nonlinear effects.

use crate::data::Data;
use crate::kinematics::{forward_kinematics, forward_kinematics_vel};
use crate::model::Model;
use crate::spatial::{force_cross, stack};
use nalgebra::{DVector, Vector3, Vector6};

/// The spatial acceleration that stands for gravity: the root accelerating upwards.
#[inline]
pub(crate) fn gravity_bias(model: &Model) -> Vector6<f64> {
    stack(&(-model.gravity), &Vector3::zeros())
}

/// Body inertias in the world frame from the current placements.
#[inline]
pub(crate) fn world_inertias(model: &Model, data: &mut Data) {
    for i in 1..model.joints.len() {
        data.oinertia[i] = model.inertias[i].transformed(&data.o_mi[i]);
    }
}

/// Inverse dynamics `τ = M(q)a + C(q, v)v + g(q)` [Featherstone 2008, Table 5.1], in the
/// world frame; result in `data.tau`.
pub fn rnea<'a>(model: &Model, data: &'a mut Data, q: &[f64], v: &[f64], a: &[f64]) -> &'a DVector<f64> {
    debug_assert_eq!(a.len(), model.nv());
    forward_kinematics_vel(model, data, q, v);
    world_inertias(model, data);
    data.oa[0] = gravity_bias(model);
    for i in 1..model.joints.len() {
        let p = model.joints[i].parent;
        data.oa[i] = data.oa[p] + data.sdot[i] * v[i - 1] + data.s[i] * a[i - 1];
        let y = &data.oinertia[i];
        data.of[i] = y.apply(&data.oa[i]) + force_cross(&data.ov[i], &y.apply(&data.ov[i]));
    }
    for i in (1..model.joints.len()).rev() {
        data.tau[i - 1] = data.s[i].dot(&data.of[i]);
        let p = model.joints[i].parent;
        if p > 0 {
            let f = data.of[i];
            data.of[p] += f;
        }
    }
    &data.tau
}

/// Composite inertias `ycrb` from the world inertias (backward pass).
#[inline]
pub(crate) fn composite_inertias(model: &Model, data: &mut Data) {
    let nb = model.joints.len();
    data.ycrb[1..nb].copy_from_slice(&data.oinertia[1..nb]);
    for i in (1..nb).rev() {
        let p = model.joints[i].parent;
        if p > 0 {
            let yi = data.ycrb[i];
            data.ycrb[p] = data.ycrb[p].add(&yi);
        }
    }
}

/// Gravity torques from the composite inertias: `g_i = s_iᵀ (Y^C_i · a_g)`.
#[inline]
pub(crate) fn gravity_from_composites(model: &Model, data: &mut Data) {
    let ag = gravity_bias(model);
    for i in 1..model.joints.len() {
        data.g[i - 1] = data.s[i].dot(&data.ycrb[i].apply(&ag));
    }
}

/// Generalized gravity `g(q)`; result in `data.g`.
pub fn gravity<'a>(model: &Model, data: &'a mut Data, q: &[f64]) -> &'a DVector<f64> {
    forward_kinematics(model, data, q);
    world_inertias(model, data);
    composite_inertias(model, data);
    gravity_from_composites(model, data);
    &data.g
}

/// Nonlinear effects `C(q, v)·v + g(q)` (RNEA with zero acceleration); result in `data.nle`.
pub fn nonlinear_effects<'a>(model: &Model, data: &'a mut Data, q: &[f64], v: &[f64]) -> &'a DVector<f64> {
    forward_kinematics_vel(model, data, q, v);
    world_inertias(model, data);
    data.oa[0] = gravity_bias(model);
    for i in 1..model.joints.len() {
        let p = model.joints[i].parent;
        data.oa[i] = data.oa[p] + data.sdot[i] * v[i - 1];
        let y = &data.oinertia[i];
        data.of[i] = y.apply(&data.oa[i]) + force_cross(&data.ov[i], &y.apply(&data.ov[i]));
    }
    for i in (1..model.joints.len()).rev() {
        data.nle[i - 1] = data.s[i].dot(&data.of[i]);
        let p = model.joints[i].parent;
        if p > 0 {
            let f = data.of[i];
            data.of[p] += f;
        }
    }
    &data.nle
}
