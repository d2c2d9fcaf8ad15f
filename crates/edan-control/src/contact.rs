//! Unexpected contact between the arm and the world: a check on the momentum observer's fast
//! residual that tells a contact beyond the expected force from friction, model error and the
//! contact a task or mode expects, and the joint-space direction that backs off it.
//!
//! The residual `r ≈ τ_ext` [De Luca et al. 2006; Haddadin et al. 2017, "Robot collisions: a
//! survey on detection, isolation, and identification"] holds the joint torque of every
//! external force on the arm, plus what the model does not know (joint friction, inertia
//! errors, the chair's acceleration under a fixed-base model) and the joint limits' stops.
//! The check asks whether `r` is explained by something allowed:
//! - joint `k` inside `limit_zone` of a limit: its component is the limit stop's, left out
//!   (a limit torque acts on its own joint alone, so this is exact);
//! - every other component within `torque_floor[k]` of `J_kᵀ w` for a hand wrench
//!   `w = [f; n]` with `|f| ≤ F` and `|n| ≤ F ℓ` (`F` the bound of the mode or task state,
//!   `ℓ` = `moment_arm`).
//!
//! `w` is the weighted least-squares hand wrench (weights `1/torque_floor²`, with the bounds as
//! a ridge's scale), each part clipped to its bound. With `w = 0` that is the floor alone, so
//! friction below the floor never trips, and a pure hand force `f` trips once `|f|` exceeds `F`
//! by about `torque_floor / lever`. The ridge keeps the fit small along directions that move
//! hardly any joint torque (near a singularity), so clipping does not leave residual on every
//! joint: a singular arm is not a false contact (a sweep door's `close` state was, without
//! it). A contact on a link other than the hand is a torque pattern no bounded hand wrench
//! explains, and trips.
//!
//! The chair's own body is not on the arm's residual: [`ContactMonitor::check_chair`] calls
//! the chair held by something when it slows on both wheels while falling further behind its
//! forward command.

use nalgebra::{Matrix6, Matrix6xX, Vector6};
use serde::Deserialize;

/// The check's bounds.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactConfig {
    /// Whether unexpected contact stops the robot. `false` only for recordings made before
    /// the check existed.
    pub enabled: bool,
    /// The fast residual's gain, 1/s (its time constant `1/K` is the detection's lag; typical
    /// 100–300, at most 1000 at 1 kHz).
    pub observer_gain: f64,
    /// Hand force the free modes (manual arm, whole-body, task states without a bound of
    /// their own) never see on purpose, N: a contact beyond it is unexpected.
    pub force: f64,
    /// The same in following mode, where the user's push on the hand is the command, N.
    pub following_force: f64,
    /// Moment bound per newton of force bound, m: `|n| ≤ force · moment_arm` (a grip's lever).
    pub moment_arm: f64,
    /// Residual per joint that friction and model error leave without any contact, N·m.
    pub torque_floor: [f64; 8],
    /// A joint this close to a limit leaves its residual to the limit's stop, rad.
    pub limit_zone: f64,
    /// How far the hand's target backs off along the contact's push on a stop, m.
    pub retreat: f64,
    /// Consecutive ticks the residual must stay unexplained before it is a contact (a
    /// joint's impact on its limit stop leaves a one-tick spike on its neighbours in the
    /// discrete-time residual; a contact persists).
    pub persist_ticks: u32,
    /// The chair's check: held by something when it falls behind its forward command by more
    /// than `chair_gap` (m/s), the gap growing faster than `chair_decel` (m/s²) while the chair
    /// itself slows by at least 0.6 `chair_decel` (each wheel by 0.3), over [`CHAIR_WINDOW`]
    /// ticks.
    pub chair_gap: f64,
    /// See `chair_gap`, m/s².
    pub chair_decel: f64,
}

impl Default for ContactConfig {
    fn default() -> Self {
        ContactConfig {
            enabled: true,
            observer_gain: 200.0,
            force: 40.0,
            following_force: 100.0,
            moment_arm: 0.15,
            torque_floor: [4.0, 4.0, 4.0, 4.0, 2.5, 2.5, 2.5, 2.5],
            limit_zone: 0.02,
            retreat: 0.02,
            persist_ticks: 3,
            chair_gap: 0.03,
            chair_decel: 0.5,
        }
    }
}

impl ContactConfig {
    /// The first out-of-range value: its key under `contact.` and what was expected.
    pub fn check(&self) -> Option<(String, f64, &'static str)> {
        let pos = |k: &str, v: f64| (!(v > 0.0 && v.is_finite())).then(|| (k.to_string(), v, "positive and finite"));
        let nonneg = |k: &str, v: f64| (!(v >= 0.0 && v.is_finite())).then(|| (k.to_string(), v, "non-negative and finite"));
        if self.observer_gain > 1000.0 {
            return Some(("observer_gain".into(), self.observer_gain, "at most 1000 1/s (K dt ≤ 1 at 1 kHz)"));
        }
        pos("observer_gain", self.observer_gain)
            .or_else(|| pos("force", self.force))
            .or_else(|| pos("following_force", self.following_force))
            .or_else(|| nonneg("moment_arm", self.moment_arm))
            .or_else(|| self.torque_floor.iter().enumerate().find_map(|(k, t)| pos(&format!("torque_floor[{k}]"), *t)))
            .or_else(|| nonneg("limit_zone", self.limit_zone))
            .or_else(|| nonneg("retreat", self.retreat))
            .or_else(|| pos("chair_gap", self.chair_gap))
            .or_else(|| pos("chair_decel", self.chair_decel))
            .or_else(|| {
                (self.persist_ticks == 0 || self.persist_ticks > 100)
                    .then(|| ("persist_ticks".into(), self.persist_ticks as f64, "1 to 100 ticks"))
            })
    }
}

/// The ridge's weight relative to the bounds (see [`ContactMonitor::check`]).
const RIDGE: f64 = 0.01;

/// What the check found at a tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactCheck {
    /// The joint whose residual is least explained, once the residual has stayed
    /// unexplained for `persist_ticks`.
    pub joint: Option<usize>,
    /// Consecutive ticks the residual has been unexplained (0: explained).
    pub ticks: u32,
    /// Its unexplained torque, N·m (beyond the explained part, before the floor).
    pub excess: f64,
    /// The fitted hand force's magnitude, N (before clipping).
    pub force: f64,
    /// The fitted hand force, N, in the Jacobian's frame (before clipping): what the world
    /// pushes the hand with, as far as the residual tells it (zero below the floors).
    pub hand_force: [f64; 3],
}

impl ContactCheck {
    /// Whether the contact is unexpected (and has persisted).
    pub fn tripped(&self) -> bool {
        self.joint.is_some()
    }
}

/// The check; allocation-free after construction.
#[derive(Clone, Debug)]
pub struct ContactMonitor {
    /// Its bounds.
    pub cfg: ContactConfig,
    /// The joints' limits `[lower, upper]`, rad.
    limits: [[f64; 2]; 8],
    /// The last check.
    pub last: ContactCheck,
    /// Consecutive unexplained ticks so far.
    run: u32,
    /// The chair's last rim speeds (right, left) and forward commands, a ring of
    /// [`CHAIR_WINDOW`], and how many are in; consecutive ticks the chair has looked held.
    speeds: [[f64; 3]; CHAIR_WINDOW],
    n_speeds: usize,
    chair_run: u32,
}

/// Ticks over which the chair's check measures (50 ms at 1 kHz: the speed from the encoders
/// jitters by about 7 mm/s, 0.14 m/s² over the window).
pub const CHAIR_WINDOW: usize = 50;

impl ContactMonitor {
    /// For the arm with joint `limits` (the URDF's).
    pub fn new(cfg: ContactConfig, limits: [[f64; 2]; 8]) -> Self {
        ContactMonitor { cfg, limits, last: ContactCheck::default(), run: 0, speeds: [[0.0; 3]; CHAIR_WINDOW], n_speeds: 0, chair_run: 0 }
    }

    /// Forget the run of unexplained ticks (after a stop).
    pub fn reset(&mut self) {
        self.run = 0;
        self.n_speeds = 0;
        self.chair_run = 0;
        self.last = ContactCheck::default();
    }

    /// Check residual `r` at `q` against the hand-wrench bound `force` (N), with the hand's
    /// Jacobian `j` (6×8, rows `[v; ω]`, in any one frame).
    pub fn check(&mut self, q: &[f64; 8], r: &[f64], j: &Matrix6xX<f64>, force: f64) -> ContactCheck {
        let Some((used, mut w)) = self.fit(q, r, j, force) else {
            self.run = 0;
            self.last = ContactCheck::default();
            return self.last;
        };
        let c = &self.cfg;
        let n = r.len().min(8).min(j.ncols());
        let fitted = w.fixed_rows::<3>(0).norm();
        let hand_force = [w[0], w[1], w[2]];
        for (at, max) in [(0, force), (3, force * c.moment_arm)] {
            let m = w.fixed_rows::<3>(at).norm();
            if m > max {
                w.fixed_rows_mut::<3>(at).scale_mut(max / m);
            }
        }
        let mut out = ContactCheck { joint: None, ticks: 0, excess: 0.0, force: fitted, hand_force };
        let mut worst = (1.0, None);
        for k in (0..n).filter(|&k| used[k]) {
            let explained: f64 = (0..6).map(|row| j[(row, k)] * w[row]).sum();
            let e = (r[k] - explained).abs();
            if e / c.torque_floor[k] > worst.0 {
                worst = (e / c.torque_floor[k], Some(k));
                out.excess = e;
            }
        }
        self.run = if worst.1.is_some() { self.run.saturating_add(1) } else { 0 };
        out.ticks = self.run;
        if self.run >= c.persist_ticks {
            out.joint = worst.1;
        }
        self.last = out;
        out
    }

    /// The hand force the residual tells, without judging it (an ended task's hand yields to
    /// it): [`Self::check`]'s fit, in `last` as a check that found nothing unexpected.
    pub fn sense(&mut self, q: &[f64; 8], r: &[f64], j: &Matrix6xX<f64>, force: f64) -> ContactCheck {
        self.run = 0;
        self.last = match self.fit(q, r, j, force) {
            Some((_, w)) => ContactCheck { force: w.fixed_rows::<3>(0).norm(), hand_force: [w[0], w[1], w[2]], ..ContactCheck::default() },
            None => ContactCheck::default(),
        };
        self.last
    }

    /// The weighted least-squares hand wrench of the residual (unclipped) and the joints it
    /// used; none when every used joint's residual is within its floor.
    fn fit(&self, q: &[f64; 8], r: &[f64], j: &Matrix6xX<f64>, force: f64) -> Option<([bool; 8], Vector6<f64>)> {
        let c = &self.cfg;
        let n = r.len().min(8).min(j.ncols());
        // Joints at a limit: the stop's torque, not the world's.
        let mut used = [false; 8];
        for k in 0..n {
            let [lo, hi] = self.limits[k];
            used[k] = q[k] > lo + c.limit_zone && q[k] < hi - c.limit_zone && r[k].is_finite();
        }
        // Only a residual beyond a floor can be a contact (w = 0 explains the rest).
        if !(0..n).any(|k| used[k] && r[k].abs() > c.torque_floor[k]) {
            return None;
        }
        // Weighted least squares: w = (J W Jᵀ + λ I)⁻¹ J W r, W = diag(1/floor²).
        let mut a = Matrix6::<f64>::zeros();
        let mut b = Vector6::<f64>::zeros();
        for k in (0..n).filter(|&k| used[k]) {
            let wk = 1.0 / (c.torque_floor[k] * c.torque_floor[k]);
            for row in 0..6 {
                b[row] += j[(row, k)] * wk * r[k];
                for col in 0..6 {
                    a[(row, col)] += j[(row, k)] * wk * j[(col, k)];
                }
            }
        }
        // The bounds as the prior scale of the wrench (a ridge): along directions that move
        // hardly any joint torque (near a singularity) the fit stays near zero instead of
        // growing until its clipping leaves residual on every joint.
        // A wrench at its bound costs a tenth of a floor of residual: along directions where a
        // wrench at its bound moves a floor's worth of torque or more the fit is within 1 %;
        // where it moves less than a tenth (near a singularity) it is shrunk by half or more.
        let (fb, nb) = (force.max(1e-6), (force * c.moment_arm).max(1e-6));
        for d in 0..6 {
            a[(d, d)] += RIDGE * if d < 3 { 1.0 / (fb * fb) } else { 1.0 / (nb * nb) };
        }
        let w = a.cholesky().map(|ch| ch.solve(&b)).unwrap_or_else(Vector6::zeros);
        Some((used, w))
    }

    /// The chair's check, once per tick with its measured wheel rim speeds `rims` (right,
    /// left; m/s), the forward command `v_cmd` that went out last tick (m/s), and the tick `dt`
    /// (s): true once the chair has looked held for `persist_ticks` (see
    /// `ContactConfig::chair_gap`). A chair faster than its command and slowing toward it, or
    /// lagging a command that grows, is following its command on its power module's ramps;
    /// one that slows while it falls further behind, on both wheels, is held by something. (One
    /// wheel alone slowing is a stuck or slipping encoder: the supervisor's case.)
    pub fn check_chair(&mut self, rims: [f64; 2], v_cmd: f64, dt: f64) -> bool {
        if !(rims.iter().all(|r| r.is_finite()) && v_cmd.is_finite()) {
            return false;
        }
        let slot = self.n_speeds % CHAIR_WINDOW;
        let [old_r, old_l, old_cmd] = self.speeds[slot]; // CHAIR_WINDOW ticks ago, once the ring is full
        self.speeds[slot] = [rims[0], rims[1], v_cmd];
        self.n_speeds = self.n_speeds.saturating_add(1);
        if self.n_speeds <= CHAIR_WINDOW {
            return false;
        }
        let c = &self.cfg;
        let (old, v) = (0.5 * (old_r + old_l), 0.5 * (rims[0] + rims[1]));
        let (sign, t) = (old.signum(), CHAIR_WINDOW as f64 * dt);
        let (gap, gap_old) = ((v_cmd - v) * sign, (old_cmd - old) * sign);
        let slowed = |a: f64, b: f64| (a - b) * sign / t;
        let held = old.abs() > 0.05
            && gap > c.chair_gap
            && (gap - gap_old) / t > c.chair_decel
            && slowed(old, v) > 0.6 * c.chair_decel
            && slowed(old_r, rims[0]).min(slowed(old_l, rims[1])) > 0.3 * c.chair_decel;
        self.chair_run = if held { self.chair_run + 1 } else { 0 };
        self.chair_run >= c.persist_ticks
    }

    /// The joint-space direction that backs off a contact: the residual itself (the external
    /// torque does positive work on a motion along it, so the arm yields to the push), without
    /// the joints at a limit. Zero when there is nothing to back off.
    pub fn retreat_direction(&self, q: &[f64; 8], r: &[f64]) -> [f64; 8] {
        let mut d = [0.0; 8];
        for k in 0..r.len().min(8) {
            let [lo, hi] = self.limits[k];
            if q[k] > lo + self.cfg.limit_zone && q[k] < hi - self.cfg.limit_zone && r[k].is_finite() {
                d[k] = r[k] / self.cfg.torque_floor[k];
            }
        }
        d
    }
}
