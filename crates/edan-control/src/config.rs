//! Every law's configuration in one table set (the `[control]` part of `assets/edan.toml`),
//! with the cross-law consistency checks the laws document.

use crate::*;
use serde::Deserialize;

/// Following mode: the momentum observer's gain and the map of Eq. (24).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FollowingConfig {
    /// Observer gain `K_O`, 1/s (typical 20–100).
    pub observer_gain: f64,
    /// Damping of the pseudo-inverse of `J_mᵀ`, m (typical 0.01–0.05).
    pub pinv_damping: f64,
    /// Deadband on the platform force and torque, N and N·m.
    pub deadband: [f64; 2],
}

/// The configuration of every control law.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// Platform velocity PI, Eq. (8).
    pub velocity: VelocityControlConfig,
    /// Admittance, Eq. (9).
    pub admittance: AdmittanceConfig,
    /// Whole-body boundaries, Eq. (21), Eq. (22), Eq. (23).
    pub boundaries: BoundaryConfig,
    /// Cartesian impedance and elbow task, Eq. (18), Eq. (19), Eq. (20).
    pub impedance: ImpedanceConfig,
    /// Manual modes.
    pub manual: ManualConfig,
    /// QP safety filter.
    pub safety: SafetyConfig,
    /// Supervisor limits.
    pub supervisor: SupervisorConfig,
    /// Following mode, Eq. (24).
    pub following: FollowingConfig,
    /// Protection of the user and the chair from the arm. The table is required (its keys
    /// default: a standard adult, 5 cm), so a configuration written before it existed is
    /// refused rather than run without it, and a recording without it is known to be older.
    pub protection: ProtectionConfig,
    /// The stop on unexpected contact between the arm and the world. Required like the
    /// protection (a recording without it is from before the check and replays without it).
    pub contact: ContactConfig,
}

/// A value of the configuration that is out of its range: the dotted key (under `control.`),
/// the value and what was expected.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("control.{key} = {value}: expected {expected}")]
pub struct ConfigError {
    /// Dotted key.
    pub key: String,
    /// The value found.
    pub value: String,
    /// What would be valid.
    pub expected: String,
}

impl ControlConfig {
    /// Check every value's range and the consistency between laws.
    pub fn validate(&self) -> std::result::Result<(), ConfigError> {
        let err = |key: &str, value: f64, expected: &str| {
            Err(ConfigError { key: key.into(), value: format!("{value}"), expected: expected.into() })
        };
        let pos = |key: &str, v: f64| if v.is_finite() && v > 0.0 { Ok(()) } else { err(key, v, "a finite number > 0") };
        let nonneg = |key: &str, v: f64| if v.is_finite() && v >= 0.0 { Ok(()) } else { err(key, v, "a finite number ≥ 0") };
        let pos2 = |key: &str, v: [f64; 2]| {
            pos(&format!("{key}[0]"), v[0])?;
            pos(&format!("{key}[1]"), v[1])
        };
        let v = &self.velocity;
        for (name, g) in [("low", v.low), ("high", v.high)] {
            for k in 0..2 {
                nonneg(&format!("velocity.{name}.kp[{k}]"), g.kp[k])?;
                nonneg(&format!("velocity.{name}.ki[{k}]"), g.ki[k])?;
            }
        }
        nonneg("velocity.v_min", v.v_min)?;
        if !(v.v_max.is_finite() && v.v_max > v.v_min) {
            return err("velocity.v_max", v.v_max, "a speed above velocity.v_min");
        }
        pos2("velocity.u_max", v.u_max)?;
        pos2("velocity.i_max", v.i_max)?;
        let a = &self.admittance;
        pos2("admittance.m_adm", a.m_adm)?;
        pos2("admittance.d_adm", a.d_adm)?;
        pos2("admittance.eta_max", a.eta_max)?;
        pos2("admittance.rate_max", a.rate_max)?;
        let b = &self.boundaries;
        pos("boundaries.r_x", b.r_x)?;
        if !(b.x_min.is_finite() && b.x_min < b.r_x) {
            return err("boundaries.x_min", b.x_min, "a finite number below boundaries.r_x");
        }
        if !(b.y_min.is_finite() && b.y_max.is_finite() && b.y_min < b.y_max) {
            return err("boundaries.y_max", b.y_max, "a finite number above boundaries.y_min");
        }
        nonneg("boundaries.k_wb[0]", b.k_wb[0])?;
        nonneg("boundaries.k_wb[1]", b.k_wb[1])?;
        let i = &self.impedance;
        pos("impedance.k_trans", i.k_trans)?;
        pos("impedance.k_rot", i.k_rot)?;
        pos("impedance.zeta", i.zeta)?;
        nonneg("impedance.k_elbow", i.k_elbow)?;
        nonneg("impedance.d_elbow", i.d_elbow)?;
        nonneg("impedance.k_posture", i.k_posture)?;
        nonneg("impedance.d_posture", i.d_posture)?;
        pos("impedance.posture_rate", i.posture_rate)?;
        nonneg("impedance.trim_rate", i.trim_rate)?;
        if !(i.trim_share.is_finite() && (0.0..=0.2).contains(&i.trim_share)) {
            return err("impedance.trim_share", i.trim_share, "a share of the effort limit in [0, 0.2]");
        }
        let m = &self.manual;
        if !(m.deadband.is_finite() && (0.0..0.9).contains(&m.deadband)) {
            return err("manual.deadband", m.deadband, "a fraction in [0, 0.9)");
        }
        pos("manual.v_trans_max", m.v_trans_max)?;
        pos("manual.w_rot_max", m.w_rot_max)?;
        pos("manual.v_chair_max", m.v_chair_max)?;
        pos("manual.w_chair_max", m.w_chair_max)?;
        let s = &self.safety;
        pos2("safety.eta_max", s.eta_max)?;
        pos2("safety.accel_max", s.accel_max)?;
        nonneg("safety.user_distance_min", s.user_distance_min)?;
        pos("safety.gamma", s.gamma)?;
        if s.gamma * s.eta_max[0] > s.accel_max[0] {
            return err(
                "safety.gamma",
                s.gamma,
                "gamma · safety.eta_max[0] ≤ safety.accel_max[0] (the barrier's stop needs no more deceleration than allowed)",
            );
        }
        if a.eta_max[0] > s.eta_max[0] || a.eta_max[1] > s.eta_max[1] {
            return err("admittance.eta_max[0]", a.eta_max[0], "at most safety.eta_max");
        }
        let sv = &self.supervisor;
        pos("supervisor.dq_max", sv.dq_max)?;
        pos("supervisor.tau_sensed_max", sv.tau_sensed_max)?;
        for (k, t) in sv.tau_max.iter().enumerate() {
            pos(&format!("supervisor.tau_max[{k}]"), *t)?;
        }
        pos("supervisor.wheel_rate_max", sv.wheel_rate_max)?;
        pos("supervisor.moving_wheel_rate", sv.moving_wheel_rate)?;
        pos("supervisor.tracking_band[0]", sv.tracking_band[0])?;
        pos("supervisor.tracking_band[1]", sv.tracking_band[1])?;
        let f = &self.following;
        pos("following.observer_gain", f.observer_gain)?;
        pos("following.pinv_damping", f.pinv_damping)?;
        nonneg("following.deadband[0]", f.deadband[0])?;
        nonneg("following.deadband[1]", f.deadband[1])?;
        let p = &self.protection;
        nonneg("protection.user_margin", p.user_margin)?;
        nonneg("protection.chair_margin", p.chair_margin)?;
        pos("protection.influence", p.influence)?;
        pos("protection.chair_influence", p.chair_influence)?;
        pos("protection.force_at_margin", p.force_at_margin)?;
        nonneg("protection.damping", p.damping)?;
        pos("protection.gamma", p.gamma)?;
        if p.gamma * 1e-3 > 1.0 {
            return err("protection.gamma", p.gamma, "at most 1000 1/s (γ dt ≤ 1 at 1 kHz)");
        }
        if let Some((key, value, expected)) = self.contact.check() {
            return Err(ConfigError { key: format!("contact.{key}"), value: value.to_string(), expected: expected.into() });
        }
        edan_model::body::SeatedUser::new(&p.user_size()).map_err(|e| ConfigError {
            key: "protection.user_stature_m".into(),
            value: format!("{} m, girth {}", p.user_stature_m, p.user_girth),
            expected: e.to_string(),
        })?;
        Ok(())
    }
}
