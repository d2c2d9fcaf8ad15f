//! The robot's own articulated dynamics, integrated by edan-model (the design of the
//! simulator: Rapier is the world, this is the robot).
//!
//! State `(q, q̇)` in edan-model's coordinates (with a planar root: world x, y, θ of the
//! chair first, then every URDF joint). The dynamics are
//! `M̃(q) q̈ = τ + τ_c − C(q, q̇)q̇ − g(q) − d q̇ − k (q − q₀)`, `M̃ = M + diag(armature)`
//! (rotor inertias), with `τ` the joint torques plus every external force mapped through its
//! body's Jacobian (`Jᵀ F`, [`RobotDynamics::add_point_force`]), held over the step. One step
//! of length `h`:
//!
//! 1. `M̃(q)` (CRBA), `C q̇ + g` (RNEA), the free acceleration `a₀` and the predicted velocity
//!    `q̇* = q̇ + h a₀`;
//! 2. the joint constraints on single DoFs as impulses `λ`, with `q̇⁺ = q̇* + M̃⁻¹ Σ e_j λ_j`:
//!    Coulomb friction and brakes (`q̇⁺_j = 0`, `|λ_j| ≤ h f_j`) and position limits (the
//!    predicted `q_j + h q̇⁺_j` may reach the limit, not pass it; `λ` one-sided: an impact is
//!    perfectly inelastic). Solved exactly by active sets (the held rows by a small dense
//!    solve on the Delassus matrix `M̃⁻¹`, the saturated ones at their bounds: a sliding
//!    wheel beside a stuck joint), else (no convergence in a few passes, or one DoF with two
//!    rows) by projected Gauss–Seidel;
//! 3. the constraint torques `τ_c = λ / h` join `τ`, and classical Runge–Kutta (RK4)
//!    integrates the step: a conservative system keeps its energy to 1e-3 over 10 s at 1 ms,
//!    where semi-implicit Euler gained energy without bound on this arm's light wrist;
//! 4. a joint the step still carried past a limit (the curvature within the step) is put on
//!    it and stopped by an inelastic impulse on that DoF.
//!
//! Nothing here allocates after construction.

use edan_model::{Data, Model, ModelError, factorize_mass, mass_inverse_column, mass_matrix_and_bias, solve_mass};
use nalgebra::{DMatrix, DVector, Vector3, Vector6};

/// Active-set passes of the exact joint-constraint solve before PGS takes over.
pub const ACTIVE_SET_PASSES: usize = 6;

/// Velocity (rad/s or m/s) by which a saturated row may pass its target before it is held
/// again (rounding).
pub const ACTIVE_SET_TOLERANCE: f64 = 1e-9;

/// Projected Gauss–Seidel sweeps per step (warm-started from the last step's impulses), when
/// some row is at a bound (slipping friction, a separating limit).
pub const PGS_ITERATIONS: usize = 20;

/// A sweep whose largest velocity correction of any row's DoF is at most this (rad/s or
/// m/s) ends the iteration: the impulses have converged to rounding.
pub const PGS_TOLERANCE: f64 = 1e-12;

#[derive(Clone, Copy)]
enum Stage {
    Start,
    Trial,
}

/// Joint constraint of one DoF this step.
#[derive(Clone, Copy, Debug, Default)]
struct Row {
    dof: usize,
    /// Target velocity (0 for friction and brakes, the limit's closing velocity for a limit).
    target: f64,
    lo: f64,
    hi: f64,
}

/// The robot's articulated dynamics.
#[derive(Clone, Debug)]
pub struct RobotDynamics {
    /// The body structure (edan-model; with a planar root for the chair).
    pub model: Model,
    /// Kinematics and dynamics at the current state (placements `o_mi`, twists `ov`,
    /// motion subspaces `s` are valid after [`Self::update_kinematics`] or a step).
    pub data: Data,
    /// Configuration.
    pub q: DVector<f64>,
    /// Velocity.
    pub v: DVector<f64>,
    /// Generalized forces of this step (joint torques plus `Jᵀ F`); cleared by [`Self::step`].
    pub tau: DVector<f64>,
    /// Rotor inertia per DoF, kg·m².
    pub armature: Vec<f64>,
    /// Viscous damping per DoF, N·m·s/rad.
    pub viscous: Vec<f64>,
    /// Joint spring stiffness per DoF, N·m/rad (a conservative element of the plant; 0 on
    /// EDAN, used by the integrator's energy tests).
    pub spring: Vec<f64>,
    /// Rest position of the joint springs.
    pub spring_rest: Vec<f64>,
    /// Coulomb friction per DoF, N·m.
    pub coulomb: Vec<f64>,
    /// Holding torque of an engaged brake per DoF, N·m (0: released).
    pub brake: Vec<f64>,
    /// Position limits per DoF (±∞: none).
    pub lower: Vec<f64>,
    /// Upper limits.
    pub upper: Vec<f64>,
    /// Constraint torque of the last step per DoF (friction, brake, limit), N·m.
    pub constraint_tau: Vec<f64>,
    /// The part of it from friction and brakes (the drive side of a joint), N·m.
    pub drive_tau: Vec<f64>,
    rhs: DVector<f64>,
    col: DVector<f64>,
    qs: DVector<f64>,
    vs: DVector<f64>,
    kv: DMatrix<f64>,
    ka: DMatrix<f64>,
    /// Columns of `M̃⁻¹` for the constrained DoFs (column `r` for row `r`).
    w: DMatrix<f64>,
    rows: Vec<Row>,
    lambda: Vec<f64>,
    dense: Vec<f64>,
    /// Last step's impulse per (DoF, kind): 0 stiction, 1 limit; the warm start.
    warm: Vec<[f64; 2]>,
    kinds: Vec<u8>,
    /// Per row: held (0), at its lower (1) or upper (2) bound, in the active-set solve.
    active: Vec<u8>,
    /// The held rows, and their impulses while solving.
    held: Vec<usize>,
    sol: Vec<f64>,
}

impl RobotDynamics {
    /// At `q = 0`, at rest, no friction, damping, armature, brakes; limits from the model.
    pub fn new(model: Model) -> RobotDynamics {
        let n = model.nv();
        let lower = model.joints.iter().skip(1).map(|j| j.lower).collect();
        let upper = model.joints.iter().skip(1).map(|j| j.upper).collect();
        let data = Data::new(&model);
        RobotDynamics {
            model,
            data,
            q: DVector::zeros(n),
            v: DVector::zeros(n),
            tau: DVector::zeros(n),
            armature: vec![0.0; n],
            viscous: vec![0.0; n],
            spring: vec![0.0; n],
            spring_rest: vec![0.0; n],
            coulomb: vec![0.0; n],
            brake: vec![0.0; n],
            lower,
            upper,
            constraint_tau: vec![0.0; n],
            drive_tau: vec![0.0; n],
            rhs: DVector::zeros(n),
            col: DVector::zeros(n),
            qs: DVector::zeros(n),
            vs: DVector::zeros(n),
            kv: DMatrix::zeros(n, 4),
            ka: DMatrix::zeros(n, 4),
            w: DMatrix::zeros(n, 2 * n),
            rows: Vec::with_capacity(2 * n),
            lambda: vec![0.0; 2 * n],
            dense: vec![0.0; 4 * n * n],
            warm: vec![[0.0; 2]; n],
            kinds: Vec::with_capacity(2 * n),
            active: Vec::with_capacity(2 * n),
            held: Vec::with_capacity(2 * n),
            sol: vec![0.0; 2 * n],
        }
    }

    /// Forward kinematics with velocities at the current state: body placements and twists
    /// for the forces of this step.
    pub fn update_kinematics(&mut self) {
        edan_model::forward_kinematics_vel(&self.model, &mut self.data, self.q.as_slice(), self.v.as_slice());
    }

    /// World pose of body `i` (after [`Self::update_kinematics`]).
    pub fn body_pose(&self, i: usize) -> edan_model::Se3 {
        if i == 0 { edan_model::Se3::identity() } else { self.data.o_mi[i] }
    }

    /// Velocity of the world point `p` fixed to body `i`.
    pub fn point_velocity(&self, i: usize, p: &Vector3<f64>) -> Vector3<f64> {
        let t = &self.data.ov[i];
        Vector3::new(t[0], t[1], t[2]) + Vector3::new(t[3], t[4], t[5]).cross(p)
    }

    /// Add the world force `f` acting at world point `p` on body `i`: `τ += Jᵀ_p f`, i.e.
    /// the wrench `[f; p × f]` (at the world origin) projected on every supporting joint.
    pub fn add_point_force(&mut self, i: usize, p: &Vector3<f64>, f: &Vector3<f64>) {
        let m = p.cross(f);
        let w = Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z);
        let mut k = i;
        while k > 0 {
            self.tau[k - 1] += self.data.s[k].dot(&w);
            k = self.model.joints[k].parent;
        }
    }

    /// Add the world torque `m` (a pure couple) on body `i`: the wrench `[0; m]` projected on
    /// every supporting joint.
    pub fn add_body_torque(&mut self, i: usize, m: &Vector3<f64>) {
        let w = Vector6::new(0.0, 0.0, 0.0, m.x, m.y, m.z);
        let mut k = i;
        while k > 0 {
            self.tau[k - 1] += self.data.s[k].dot(&w);
            k = self.model.joints[k].parent;
        }
    }

    /// Angular velocity of body `i` (world axes).
    pub fn angular_velocity(&self, i: usize) -> Vector3<f64> {
        let t = &self.data.ov[i];
        Vector3::new(t[3], t[4], t[5])
    }

    /// Kinetic energy `½ q̇ᵀ M q̇` plus the rotors' (after a step or `mass_matrix_and_bias`).
    pub fn kinetic_energy(&self) -> f64 {
        let n = self.v.len();
        let mut e = 0.0;
        for i in 0..n {
            let mut s = 0.0;
            for j in 0..n {
                s += self.data.m[(i, j)] * self.v[j];
            }
            e += self.v[i] * (s + self.armature[i] * self.v[i]);
        }
        0.5 * e
    }

    /// `q̈ = M̃(q)⁻¹ (τ − C(q, q̇)q̇ − g(q) − d q̇)` with `M̃ = M + diag(armature)`, into `out`;
    /// leaves the factor of `M̃(q)` in `data`.
    fn accel(&mut self, which: Stage, out_k: usize) -> Result<(), ModelError> {
        let n = self.v.len();
        let (q, v) = match which {
            Stage::Start => (&self.q, &self.v),
            Stage::Trial => (&self.qs, &self.vs),
        };
        mass_matrix_and_bias(&self.model, &mut self.data, q.as_slice(), v.as_slice());
        factorize_mass(&self.model, &mut self.data, &self.armature)?;
        for k in 0..n {
            self.rhs[k] = self.tau[k] - self.data.nle[k] - self.viscous[k] * v[k] - self.spring[k] * (q[k] - self.spring_rest[k]);
        }
        solve_mass(&self.model, &self.data, &mut self.rhs);
        for k in 0..n {
            self.ka[(k, out_k)] = self.rhs[k];
            self.kv[(k, out_k)] = v[k];
        }
        Ok(())
    }

    /// One step of length `h` under the generalized forces accumulated in `tau` (held over
    /// the step; see the module doc); clears `tau`. Fails only on a degenerate inertia (a bad
    /// URDF), leaving the state unchanged.
    pub fn step(&mut self, h: f64) -> Result<(), ModelError> {
        let r = self.integrate(h);
        // This step's forces are spent either way (a failed step leaves the state as it was).
        self.tau.fill(0.0);
        r
    }

    /// The step itself; `q` and `q̇` change only once every stage has succeeded.
    fn integrate(&mut self, h: f64) -> Result<(), ModelError> {
        let n = self.v.len();
        self.accel(Stage::Start, 0)?;
        // Predicted velocity, then the constraint impulses on it (with the factor at q).
        for k in 0..n {
            self.rhs[k] = self.v[k] + h * self.ka[(k, 0)];
            self.vs[k] = self.rhs[k];
        }
        self.solve_constraints(h);
        // τ_c joins τ; the first stage's acceleration moves by M̃⁻¹ τ_c = (q̇⁺ − q̇*) / h.
        for k in 0..n {
            self.tau[k] += self.constraint_tau[k];
            self.ka[(k, 0)] += (self.rhs[k] - self.vs[k]) / h;
        }
        for (stage, c) in [(1usize, 0.5 * h), (2, 0.5 * h), (3, h)] {
            for k in 0..n {
                self.qs[k] = self.q[k] + c * self.kv[(k, stage - 1)];
                self.vs[k] = self.v[k] + c * self.ka[(k, stage - 1)];
            }
            self.accel(Stage::Trial, stage)?;
        }
        for k in 0..n {
            let dq = (self.kv[(k, 0)] + 2.0 * self.kv[(k, 1)] + 2.0 * self.kv[(k, 2)] + self.kv[(k, 3)]) / 6.0;
            let dv = (self.ka[(k, 0)] + 2.0 * self.ka[(k, 1)] + 2.0 * self.ka[(k, 2)] + self.ka[(k, 3)]) / 6.0;
            self.q[k] += h * dq;
            self.v[k] += h * dv;
            self.tau[k] = 0.0;
        }
        // A joint the step carried past a limit is put on it, and an inelastic impulse on that
        // DoF alone (through M̃⁻¹, factor of the last stage) stops it there: zeroing the one
        // velocity component instead would change the others' kinetic energy by M's coupling,
        // and could add energy.
        for k in 0..n {
            let out = if self.q[k] < self.lower[k] {
                self.q[k] = self.lower[k];
                self.v[k] < 0.0
            } else if self.q[k] > self.upper[k] {
                self.q[k] = self.upper[k];
                self.v[k] > 0.0
            } else {
                false
            };
            if out {
                self.col.fill(0.0);
                self.col[k] = 1.0;
                solve_mass(&self.model, &self.data, &mut self.col);
                let l = -self.v[k] / self.col[k];
                for i in 0..n {
                    self.v[i] += self.col[i] * l;
                }
                self.v[k] = 0.0;
            }
        }
        Ok(())
    }

    fn solve_constraints(&mut self, h: f64) {
        let n = self.v.len();
        self.rows.clear();
        self.kinds.clear();
        for k in 0..n {
            let hold = self.coulomb[k].max(self.brake[k]);
            if hold > 0.0 {
                let b = h * hold;
                self.rows.push(Row { dof: k, target: 0.0, lo: -b, hi: b });
                self.kinds.push(0);
            }
            // A limit row when the predicted motion passes the limit within the step: the
            // velocity may bring the joint onto the limit, never past it, and a joint already
            // on or past it is stopped, not pushed back (no energy is injected).
            let qn = self.q[k] + h * self.rhs[k];
            if qn < self.lower[k] {
                let target = ((self.lower[k] - self.q[k]) / h).min(0.0);
                self.rows.push(Row { dof: k, target, lo: 0.0, hi: f64::INFINITY });
                self.kinds.push(1);
            } else if qn > self.upper[k] {
                let target = ((self.upper[k] - self.q[k]) / h).max(0.0);
                self.rows.push(Row { dof: k, target, lo: f64::NEG_INFINITY, hi: 0.0 });
                self.kinds.push(1);
            }
        }
        self.constraint_tau.fill(0.0);
        self.drive_tau.fill(0.0);
        if self.rows.is_empty() {
            for w in &mut self.warm {
                *w = [0.0; 2];
            }
            return;
        }
        // Columns of M̃⁻¹ for the constrained DoFs.
        let nr = self.rows.len();
        for r in 0..nr {
            mass_inverse_column(&self.data, self.rows[r].dof, &mut self.col);
            self.w.column_mut(r).copy_from(&self.col);
        }
        if !self.solve_exact(nr) {
            self.solve_pgs(nr);
        }
        for w in &mut self.warm {
            *w = [0.0; 2];
        }
        for (r, row) in self.rows.iter().enumerate() {
            self.warm[row.dof][self.kinds[r] as usize] = self.lambda[r];
            self.constraint_tau[row.dof] += self.lambda[r] / h;
            if self.kinds[r] == 0 {
                self.drive_tau[row.dof] += self.lambda[r] / h;
            }
        }
    }

    /// The box-constrained problem `v = q̇*_C + W_CC λ`, each row either held at its target
    /// (`v_r = t_r`, `λ_r` inside its bounds) or saturated (`λ_r` at a bound, `v_r` short of
    /// the target on that side), by active sets: solve the held rows exactly (Cholesky on
    /// their Delassus block, the saturated rows' impulses on the right-hand side), saturate a
    /// held row whose impulse leaves its bounds, hold again a saturated row its bound
    /// overshoots, until nothing changes (then it is the exact solution: a sliding wheel, a
    /// slipping joint and a stuck one in the same step). Gives up (PGS follows) after
    /// `ACTIVE_SET_PASSES` or on a singular block: rows on one DoF twice (friction and limit).
    fn solve_exact(&mut self, nr: usize) -> bool {
        let n = self.v.len();
        for r in 0..nr {
            for s in 0..r {
                if self.rows[s].dof == self.rows[r].dof {
                    return false;
                }
            }
        }
        // 0: held, 1: at lo, 2: at hi.
        self.active.clear();
        self.active.resize(nr, 0);
        for _ in 0..ACTIVE_SET_PASSES {
            self.held.clear();
            for r in 0..nr {
                match self.active[r] {
                    0 => self.held.push(r),
                    1 => self.lambda[r] = self.rows[r].lo,
                    _ => self.lambda[r] = self.rows[r].hi,
                }
            }
            let nh = self.held.len();
            let a = &mut self.dense;
            for (i, &r) in self.held.iter().enumerate() {
                let dof = self.rows[r].dof;
                for (j, &c) in self.held.iter().enumerate() {
                    a[i * nh + j] = self.w[(dof, c)];
                }
                let mut b = self.rows[r].target - self.rhs[dof];
                for c in 0..nr {
                    if self.active[c] != 0 {
                        b -= self.w[(dof, c)] * self.lambda[c];
                    }
                }
                self.sol[i] = b;
            }
            // In-place Cholesky (lower) of the held rows' block, then two triangular solves.
            for j in 0..nh {
                let mut d = a[j * nh + j];
                for k in 0..j {
                    d -= a[j * nh + k] * a[j * nh + k];
                }
                if !(d > 1e-300) {
                    return false;
                }
                let d = d.sqrt();
                a[j * nh + j] = d;
                for i in j + 1..nh {
                    let mut s = a[i * nh + j];
                    for k in 0..j {
                        s -= a[i * nh + k] * a[j * nh + k];
                    }
                    a[i * nh + j] = s / d;
                }
            }
            let l = &mut self.sol;
            for i in 0..nh {
                let mut s = l[i];
                for k in 0..i {
                    s -= a[i * nh + k] * l[k];
                }
                l[i] = s / a[i * nh + i];
            }
            for i in (0..nh).rev() {
                let mut s = l[i];
                for k in i + 1..nh {
                    s -= a[k * nh + i] * l[k];
                }
                l[i] = s / a[i * nh + i];
            }
            let mut changed = false;
            for (i, &r) in self.held.iter().enumerate() {
                let (lam, row) = (self.sol[i], self.rows[r]);
                self.lambda[r] = lam;
                if !lam.is_finite() {
                    return false;
                }
                if lam < row.lo {
                    self.active[r] = 1;
                    changed = true;
                } else if lam > row.hi {
                    self.active[r] = 2;
                    changed = true;
                }
            }
            if !changed {
                // A saturated row whose bound carries it past its target is held again.
                for r in 0..nr {
                    if self.active[r] == 0 {
                        continue;
                    }
                    let dof = self.rows[r].dof;
                    let mut v = self.rhs[dof];
                    for c in 0..nr {
                        v += self.w[(dof, c)] * self.lambda[c];
                    }
                    let past = v - self.rows[r].target;
                    if (self.active[r] == 2 && past > ACTIVE_SET_TOLERANCE) || (self.active[r] == 1 && past < -ACTIVE_SET_TOLERANCE) {
                        self.active[r] = 0;
                        changed = true;
                    }
                }
            }
            if !changed {
                for r in 0..nr {
                    let lr = self.lambda[r];
                    if lr != 0.0 {
                        let col = &self.w.as_slice()[r * n..(r + 1) * n];
                        for (x, wk) in self.rhs.iter_mut().zip(col) {
                            *x += wk * lr;
                        }
                    }
                }
                return true;
            }
        }
        false
    }

    /// Projected Gauss–Seidel, warm-started from the last step's impulses.
    fn solve_pgs(&mut self, nr: usize) {
        let n = self.v.len();
        for (r, row) in self.rows.iter().enumerate() {
            let l = self.warm[row.dof][self.kinds[r] as usize].clamp(row.lo, row.hi);
            self.lambda[r] = l;
            if l != 0.0 {
                for k in 0..n {
                    self.rhs[k] += self.w[(k, r)] * l;
                }
            }
        }
        for _ in 0..PGS_ITERATIONS {
            // The largest velocity correction of the sweep: converged when no row moves its
            // own DoF by more than PGS_TOLERANCE.
            let mut moved = 0.0f64;
            for r in 0..nr {
                let row = self.rows[r];
                let wjj = self.w[(row.dof, r)];
                if wjj <= 0.0 {
                    continue;
                }
                let dl = (row.target - self.rhs[row.dof]) / wjj;
                let l_new = (self.lambda[r] + dl).clamp(row.lo, row.hi);
                let d = l_new - self.lambda[r];
                if d != 0.0 {
                    self.lambda[r] = l_new;
                    let col = &self.w.as_slice()[r * n..(r + 1) * n];
                    for (x, wk) in self.rhs.iter_mut().zip(col) {
                        *x += wk * d;
                    }
                    moved = moved.max((wjj * d).abs());
                }
            }
            if moved <= PGS_TOLERANCE {
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use edan_model::edan;

    /// The active-set solve against the complementarity conditions it must meet (not against
    /// itself): after it, every held row moves at its target with its impulse inside its
    /// bounds, every saturated row sits at a bound with its velocity short of the target on
    /// that side. The arm's joints braked weakly and driven hard, some slip and some stick.
    #[test]
    fn the_active_set_solve_meets_the_complementarity_conditions() {
        let model = Model::from_urdf_file_with(edan::default_urdf_path().unwrap(), &edan::whole_body_options()).unwrap();
        let n = model.nv();
        let mut dy = RobotDynamics::new(model);
        let h = 1e-3;
        let (mut held, mut saturated) = (0, 0);
        for case in 0..20u32 {
            // Friction on every DoF but the planar root; velocities and torques that make some
            // rows stick and some slide, differently in each case.
            for k in 0..n {
                let s = ((case * 31 + k as u32 * 17) % 13) as f64 / 13.0 - 0.5;
                dy.coulomb[k] = if k < 3 { 0.0 } else { 2.0 + 3.0 * s.abs() };
                dy.v[k] = if k < 3 { 0.0 } else { 0.02 * s };
                dy.tau[k] = if k < 3 { 0.0 } else { 40.0 * s };
                dy.q[k] = 0.1 * s;
            }
            dy.accel(Stage::Start, 0).unwrap();
            for k in 0..n {
                dy.rhs[k] = dy.v[k] + h * dy.ka[(k, 0)];
                dy.vs[k] = dy.rhs[k];
            }
            dy.solve_constraints(h);
            let nr_rows = dy.rows.len();
            assert!(nr_rows > 0);
            // rhs now holds the velocity after the impulses.
            for r in 0..nr_rows {
                let (row, l) = (dy.rows[r], dy.lambda[r]);
                let v = dy.rhs[row.dof];
                assert!(l >= row.lo - 1e-12 && l <= row.hi + 1e-12, "case {case} row {r}: impulse {l} outside [{}, {}]", row.lo, row.hi);
                if l > row.lo + 1e-12 && l < row.hi - 1e-12 {
                    assert!((v - row.target).abs() < 1e-9, "case {case} row {r}: held at {v}, target {}", row.target);
                    held += 1;
                } else if (l - row.hi).abs() <= 1e-12 {
                    assert!(v <= row.target + 1e-9, "case {case} row {r}: at its upper bound yet past the target ({v})");
                    saturated += 1;
                } else {
                    assert!(v >= row.target - 1e-9, "case {case} row {r}: at its lower bound yet past the target ({v})");
                    saturated += 1;
                }
            }
            dy.tau.fill(0.0);
        }
        assert!(held > 20 && saturated > 20, "both kinds of row were exercised: {held} held, {saturated} saturated");
    }
}
