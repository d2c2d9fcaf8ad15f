//! Forward dynamics `q̈ = M(q)⁻¹ (τ − C(q, q̇) q̇ − g(q))` by CRBA and a Cholesky factorization
//! of the joint-space inertia [Featherstone 2008, §6.1]: for a tree of 17 one-DoF joints the
//! dense factor (n³/6 ≈ 800 multiply-adds) costs less than the articulated-body recursion's
//! 6×6 work per body, and the factor is reused by the simulator for its joint constraints.

use crate::crba::mass_matrix_from_composites;
use crate::data::Data;
use crate::error::{ModelError, Result};
use crate::model::Model;
use crate::rnea::{composite_inertias, nonlinear_effects};
use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

/// Factorize `data.m + diag(extra)` in place into `data.mfac` (lower Cholesky factor).
/// `extra` (armature, implicit damping `dt·d`) may be empty. Fails, leaving the factor
/// unusable, if the matrix is not positive definite.
pub fn factorize_mass(data: &mut Data, extra: &[f64]) -> Result<()> {
    let n = data.m.nrows();
    let mut f = std::mem::replace(&mut data.mfac, DMatrix::zeros(0, 0));
    f.copy_from(&data.m);
    for (k, e) in extra.iter().enumerate().take(n) {
        f[(k, k)] += e;
    }
    match Cholesky::<f64, Dyn>::new(f) {
        Some(c) => {
            data.mfac = c.unpack_dirty();
            data.mfac_ok = true;
            Ok(())
        }
        None => {
            data.mfac = DMatrix::zeros(n, n);
            data.mfac_ok = false;
            Err(ModelError::Singular("joint-space inertia is not positive definite"))
        }
    }
}

/// Solve `(M + diag(extra)) x = b` in place with the factor of the last [`factorize_mass`].
pub fn solve_mass(data: &Data, b: &mut DVector<f64>) {
    let l = &data.mfac;
    let n = l.nrows();
    // L y = b (forward), then Lᵀ x = y (backward); the strict upper triangle of the unpacked
    // factor holds stale values and is never read.
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

/// Forward dynamics at `(q, v)` under joint torques `tau`; result in `data.ddq` (also
/// leaves `M` in `data.m`, `C q̇ + g` in `data.nle` and the factor in `data.mfac`).
pub fn forward_dynamics<'a>(model: &Model, data: &'a mut Data, q: &[f64], v: &[f64], tau: &[f64]) -> Result<&'a DVector<f64>> {
    model.check_len("tau", tau.len())?;
    // `nonlinear_effects` runs the forward sweep at (q, v) and leaves the world inertias
    // the composites need.
    nonlinear_effects(model, data, q, v);
    composite_inertias(model, data);
    mass_matrix_from_composites(model, data);
    factorize_mass(data, &[])?;
    for k in 0..tau.len() {
        data.ddq[k] = tau[k] - data.nle[k];
    }
    let mut x = std::mem::replace(&mut data.ddq, DVector::zeros(0));
    solve_mass(data, &mut x);
    data.ddq = x;
    Ok(&data.ddq)
}
