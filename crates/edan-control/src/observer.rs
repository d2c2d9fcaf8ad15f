//! The momentum-based disturbance observer [De Luca et al. 2006] and the following-mode
//! mapping of paper Eq. (24).
//!
//! Observer: `r = K_O (M(q) q̇ − ∫ (τ + C(q, q̇)ᵀ q̇ − g(q) + r) dt − p(0))`, so that
//! `ṙ = K_O (τ_ext − r)`: each component of `r` follows the external joint torque as a
//! first-order lag of time constant `1/K_O`. It needs only measured `q, q̇` and the commanded
//! (or sensed) `τ`, no acceleration.

use edan_model::{Data, FrameIndex, Model, ReferenceFrame, compute_all_terms, compute_frame_jacobian, update_frame_placement};
use nalgebra::{DVector, Matrix6, Matrix6xX, Vector3, Vector6};

/// The observer with its buffers.
#[derive(Clone, Debug)]
pub struct MomentumObserver {
    /// Gain `K_O`, 1/s (typical 20–100).
    pub gain: f64,
    /// Estimated external joint torque `τ_ext`, N·m.
    pub r: DVector<f64>,
    integral: DVector<f64>,
    /// Gain of a second, faster residual on the same terms, 1/s (0: none): the contact
    /// check's, whose lag `1/K` is the detection's.
    pub fast_gain: f64,
    /// The fast residual, N·m.
    pub r_fast: DVector<f64>,
    integral_fast: DVector<f64>,
    p0: DVector<f64>,
    started: bool,
    data: Data,
}

impl MomentumObserver {
    /// An observer for `model` with gain `K_O`.
    pub fn new(model: &Model, gain: f64) -> Self {
        let n = model.nv();
        MomentumObserver {
            gain,
            r: DVector::zeros(n),
            integral: DVector::zeros(n),
            fast_gain: 0.0,
            r_fast: DVector::zeros(n),
            integral_fast: DVector::zeros(n),
            p0: DVector::zeros(n),
            started: false,
            data: Data::new(model),
        }
    }

    /// One update with measured `q, q̇`, the joint torque `tau` acting this tick, step `dt`.
    /// Non-finite inputs leave the estimate unchanged.
    pub fn update(&mut self, model: &Model, q: &[f64], v: &[f64], tau: &[f64], dt: f64) -> &DVector<f64> {
        if !(q.iter().chain(v).chain(tau).all(|x| x.is_finite()) && dt > 0.0) {
            return &self.r;
        }
        compute_all_terms(model, &mut self.data, q, v);
        let MomentumObserver { gain, r, integral, fast_gain, r_fast, integral_fast, p0, started, data } = self;
        advance(data, v, tau, dt, [*gain, *fast_gain], [r, integral, r_fast, integral_fast, p0], started);
        &self.r
    }

    /// The same update on `M`, `C` and `g` already computed at the measured `(q, q̇)` into
    /// `terms` (`compute_all_terms` on the same model: the impedance controller's, so that a
    /// tick computes them once).
    pub fn update_with_terms(&mut self, terms: &Data, q: &[f64], v: &[f64], tau: &[f64], dt: f64) -> &DVector<f64> {
        if !(q.iter().chain(v).chain(tau).all(|x| x.is_finite()) && dt > 0.0) {
            return &self.r;
        }
        let MomentumObserver { gain, r, integral, fast_gain, r_fast, integral_fast, p0, started, data: _ } = self;
        advance(terms, v, tau, dt, [*gain, *fast_gain], [r, integral, r_fast, integral_fast, p0], started);
        &self.r
    }
}

/// One observer step on the terms in `d`: `gains` are (slow, fast), `s` holds
/// (r, its integral, r_fast, its integral, p(0)).
fn advance(d: &Data, v: &[f64], tau: &[f64], dt: f64, gains: [f64; 2], s: [&mut DVector<f64>; 5], started: &mut bool) {
    let n = v.len();
    let [r, integral, r_fast, integral_fast, p0] = s;
    if !*started {
        for i in 0..n {
            p0[i] = (0..n).map(|k| d.m[(i, k)] * v[k]).sum();
        }
        *started = true;
    }
    for i in 0..n {
        // β = g − Cᵀ q̇ ; integrate τ − β + r
        let ct_v: f64 = (0..n).map(|k| d.c[(k, i)] * v[k]).sum();
        integral[i] += (tau[i] + ct_v - d.g[i] + r[i]) * dt;
        integral_fast[i] += (tau[i] + ct_v - d.g[i] + r_fast[i]) * dt;
    }
    for i in 0..n {
        let p: f64 = (0..n).map(|k| d.m[(i, k)] * v[k]).sum();
        r[i] = gains[0] * (p - integral[i] - p0[i]);
        r_fast[i] = gains[1] * (p - integral_fast[i] - p0[i]);
    }
}

/// Paper Eq. (24): the platform force/torque from the external joint torques, through the
/// damped pseudo-inverse of `J_mᵀ` (the end-effector wrench) and the transform of that
/// wrench to the chair: returns `(f_x, n_z)`, the forward force and the yaw torque about C,
/// and the end-effector wrench `[f; n]` in C's axes at E. `damping` regularizes the
/// pseudo-inverse near singularities (m, typical 0.01–0.05).
#[derive(Clone, Debug)]
pub struct FollowingMap {
    j: Matrix6xX<f64>,
    data: Data,
    /// End-effector frame.
    pub ee: FrameIndex,
    /// Pseudo-inverse damping.
    pub damping: f64,
    /// Deadband on the platform force and torque (N, N·m): the observer also sees the arm's
    /// own inertia when the chair accelerates, and sensor noise; below these the chair
    /// does not follow (typical 3–8 N, 1–3 N·m).
    pub deadband: [f64; 2],
}

impl FollowingMap {
    /// For the arm `model`.
    pub fn new(model: &Model, ee: FrameIndex, damping: f64) -> Self {
        FollowingMap { j: Matrix6xX::zeros(model.nv()), data: Data::new(model), ee, damping, deadband: [0.0; 2] }
    }

    /// `τ_b` of Eq. (24) at configuration `q` for external joint torques `tau_ext`.
    pub fn platform_wrench(&mut self, model: &Model, q: &[f64], tau_ext: &DVector<f64>) -> ([f64; 2], Vector6<f64>) {
        edan_model::forward_kinematics(model, &mut self.data, q);
        let p = update_frame_placement(model, &mut self.data, self.ee).trans;
        compute_frame_jacobian(model, &mut self.data, self.ee, ReferenceFrame::LocalWorldAligned, &mut self.j);
        // F = (J Jᵀ + λ² I)⁻¹ J τ_ext  (the damped pseudo-inverse of Jᵀ)
        let n = model.nv();
        let mut jjt = Matrix6::identity() * (self.damping * self.damping);
        let mut jt = Vector6::zeros();
        for r in 0..6 {
            for c in 0..6 {
                jjt[(r, c)] += (0..n).map(|k| self.j[(r, k)] * self.j[(c, k)]).sum::<f64>();
            }
            jt[r] = (0..n).map(|k| self.j[(r, k)] * tau_ext[k]).sum();
        }
        let w = jjt.cholesky().map(|c| c.solve(&jt)).unwrap_or_else(Vector6::zeros);
        let f = Vector3::new(w[0], w[1], w[2]);
        let m = Vector3::new(w[3], w[4], w[5]);
        // The same wrench about C's origin: n_C = n + p × f.                      Eq. (24)
        let n_c = m + p.cross(&f);
        let db = |x: f64, d: f64| if x.abs() <= d { 0.0 } else { x - d * x.signum() };
        ([db(f.x, self.deadband[0]), db(n_c.z, self.deadband[1])], w)
    }
}
