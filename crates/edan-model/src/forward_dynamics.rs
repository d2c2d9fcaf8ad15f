//! Forward dynamics `q̈ = M(q)⁻¹ (τ − C(q, q̇) q̇ − g(q))` by CRBA and the sparse `LᵀL`
//! factorization of the joint-space inertia [Featherstone 2008, §6.5, Table 6.3]: in a
//! kinematic tree `M_ij = 0` unless one of `i`, `j` supports the other, and factoring from the
//! leaves up (`M = LᵀL`, `L_ij ≠ 0` only for `j` an ancestor of `i`) fills nothing in. Factor
//! and solves cost `O(n d²)` and `O(n d)` for tree depth `d` (EDAN's 17 DoF: depth ≤ 11, a
//! solve a third of the dense one), and the factor is reused by the simulator for its
//! joint constraints.

use crate::crba::mass_matrix_from_composites;
use crate::data::Data;
use crate::error::{ModelError, Result};
use crate::model::Model;
use crate::rnea::{composite_inertias, nonlinear_effects};
use nalgebra::DVector;

/// No parent DoF (the universe) in [`Data::parent_dof`].
pub const NO_DOF: usize = usize::MAX;

/// Factorize `data.m + diag(extra)` into `data.mfac = L` with `LᵀL = M + diag(extra)`,
/// `L_ij ≠ 0` only for `j` an ancestor (or `i` itself) of `i` in the tree; entries outside
/// that pattern are not read. `extra` (armature, implicit damping `h·d`) may be empty. Fails,
/// leaving the factor unusable, if the matrix is not positive definite.
pub fn factorize_mass(_model: &Model, data: &mut Data, extra: &[f64]) -> Result<()> {
    let n = data.m.nrows();
    data.mfac.copy_from(&data.m);
    let par = &data.parent_dof;
    // Column-major storage: entry (r, c) at r + c n.
    let a = data.mfac.as_mut_slice();
    for (k, e) in extra.iter().enumerate().take(n) {
        a[k + k * n] += e;
    }
    data.mfac_ok = false;
    for k in (0..n).rev() {
        let d = a[k + k * n];
        if !(d > 0.0 && d.is_finite()) {
            return Err(ModelError::Singular("joint-space inertia is not positive definite"));
        }
        let d = d.sqrt();
        a[k + k * n] = d;
        let dinv = 1.0 / d;
        data.mfac_dinv[k] = dinv;
        let mut i = par[k];
        while i != NO_DOF {
            a[k + i * n] *= dinv;
            i = par[i];
        }
        let mut i = par[k];
        while i != NO_DOF {
            let lki = a[k + i * n];
            let mut j = i;
            while j != NO_DOF {
                a[i + j * n] -= lki * a[k + j * n];
                j = par[j];
            }
            i = par[i];
        }
    }
    data.mfac_ok = true;
    Ok(())
}

/// Solve `(M + diag(extra)) x = b` in place with the factor of the last [`factorize_mass`]:
/// `Lᵀ y = b` from the leaves up, then `L x = y` from the root down.
pub fn solve_mass(_model: &Model, data: &Data, b: &mut DVector<f64>) {
    let n = data.mfac.nrows();
    let l = data.mfac.as_slice();
    let par = &data.parent_dof;
    let dinv = &data.mfac_dinv;
    let b = b.as_mut_slice();
    for k in (0..n).rev() {
        let y = b[k] * dinv[k];
        b[k] = y;
        let mut i = par[k];
        while i != NO_DOF {
            b[i] -= l[k + i * n] * y;
            i = par[i];
        }
    }
    root_down(l, dinv, par, n, b);
}

/// `L x = y` in place, from the root down (the factor's second triangular solve).
#[inline]
fn root_down(l: &[f64], dinv: &[f64], par: &[usize], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        let mut j = par[i];
        while j != NO_DOF {
            s -= l[i + j * n] * b[j];
            j = par[j];
        }
        b[i] = s * dinv[i];
    }
}

/// `M(q)` into `data.m` and `C(q, q̇) q̇ + g(q)` into `data.nle` from one forward sweep
/// (which also leaves the joint placements, motion subspaces and body velocities at (q, q̇)).
pub fn mass_matrix_and_bias(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    // `nonlinear_effects` runs the forward sweep at (q, v) and leaves the world inertias
    // the composites need.
    nonlinear_effects(model, data, q, v);
    composite_inertias(model, data);
    mass_matrix_from_composites(model, data);
}

/// Column `j` of `(M + diag(extra))⁻¹` into `out` with the factor of the last
/// [`factorize_mass`]: the first triangular solve touches only `j`'s ancestors.
pub fn mass_inverse_column(data: &Data, j: usize, out: &mut DVector<f64>) {
    let n = data.mfac.nrows();
    let l = data.mfac.as_slice();
    let par = &data.parent_dof;
    let dinv = &data.mfac_dinv;
    let b = out.as_mut_slice();
    b.fill(0.0);
    b[j] = 1.0;
    // Lᵀ y = e_j: y is non-zero on j's ancestors only, visited from j up.
    let mut k = j;
    while k != NO_DOF {
        let y = b[k] * dinv[k];
        b[k] = y;
        let mut i = par[k];
        while i != NO_DOF {
            b[i] -= l[k + i * n] * y;
            i = par[i];
        }
        k = par[k];
    }
    root_down(l, dinv, par, n, b);
}

/// Forward dynamics at `(q, v)` under joint torques `tau`; result in `data.ddq` (also
/// leaves `M` in `data.m`, `C q̇ + g` in `data.nle` and the factor in `data.mfac`).
pub fn forward_dynamics<'a>(model: &Model, data: &'a mut Data, q: &[f64], v: &[f64], tau: &[f64]) -> Result<&'a DVector<f64>> {
    model.check_len("tau", tau.len())?;
    mass_matrix_and_bias(model, data, q, v);
    factorize_mass(model, data, &[])?;
    for k in 0..tau.len() {
        data.ddq[k] = tau[k] - data.nle[k];
    }
    let mut x = std::mem::replace(&mut data.ddq, DVector::zeros(0));
    solve_mass(model, data, &mut x);
    data.ddq = x;
    Ok(&data.ddq)
}
