//! Composite rigid-body algorithm: the joint-space inertia matrix.

use crate::data::Data;
use crate::kinematics::forward_kinematics;
use crate::model::Model;
use crate::rnea::{composite_inertias, world_inertias};
use nalgebra::DMatrix;

/// `M_ij = s_iᵀ Y^C_j s_j` for `i` an ancestor of (or equal to) `j`, zero between
/// branches; both triangles filled.
#[inline]
pub(crate) fn mass_matrix_from_composites(model: &Model, data: &mut Data) {
    data.m.fill(0.0);
    for j in 1..model.joints.len() {
        let f = data.ycrb[j].apply(&data.s[j]);
        let mut i = j;
        while i > 0 {
            let mij = data.s[i].dot(&f);
            data.m[(i - 1, j - 1)] = mij;
            data.m[(j - 1, i - 1)] = mij;
            i = model.joints[i].parent;
        }
    }
}

/// Joint-space inertia matrix `M(q)` [Featherstone 2008, Table 6.2]; result in `data.m`.
pub fn crba<'a>(model: &Model, data: &'a mut Data, q: &[f64]) -> &'a DMatrix<f64> {
    forward_kinematics(model, data, q);
    world_inertias(model, data);
    composite_inertias(model, data);
    mass_matrix_from_composites(model, data);
    &data.m
}
