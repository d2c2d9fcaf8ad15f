//! Admittance interface to the platform, paper Eq. (9):
//! `M_adm η̇_d + D_adm η_d = τ_b + τ_b^ext`, per axis (forward, angular), discretized
//! exactly for a force held constant over the tick (zero-order hold), then limited in rate
//! and magnitude.

use serde::Deserialize;

/// Configuration of [`Admittance`].
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdmittanceConfig {
    /// Virtual inertia `M_adm` per axis: kg (forward), kg·m² (angular). Typical 50–300, 10–60.
    pub m_adm: [f64; 2],
    /// Virtual damping `D_adm` per axis: N·s/m, N·m·s/rad. Typical 100–600, 20–120.
    pub d_adm: [f64; 2],
    /// Largest |η_d| per axis (m/s, rad/s).
    pub eta_max: [f64; 2],
    /// Largest |η̇_d| per axis (m/s², rad/s²).
    pub rate_max: [f64; 2],
}

/// State: the desired platform velocity `η_d`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Admittance {
    /// Configuration.
    pub cfg: AdmittanceConfig,
    /// Desired velocity `η_d` (m/s, rad/s).
    pub eta_d: [f64; 2],
}

impl Admittance {
    /// At rest.
    pub fn new(cfg: AdmittanceConfig) -> Self {
        Admittance { cfg, eta_d: [0.0; 2] }
    }

    /// Advance by `dt` under the generalized force `tau` (N, N·m) = `τ_b + τ_b^ext`.
    /// Non-finite input stops the platform command (η_d → 0 at the rate limit).
    pub fn update(&mut self, tau: [f64; 2], dt: f64) -> [f64; 2] {
        let ok = tau.iter().all(|t| t.is_finite()) && dt.is_finite() && dt > 0.0;
        for k in 0..2 {
            let (m, d) = (self.cfg.m_adm[k], self.cfg.d_adm[k]);
            let prev = self.eta_d[k];
            let next = if !ok {
                0.0
            } else if d > 0.0 {
                // Exact solution of m η̇ + d η = τ over dt with τ constant:     Eq. (9)
                let a = (-d * dt / m).exp();
                prev * a + tau[k] / d * (1.0 - a)
            } else {
                prev + tau[k] * dt / m
            };
            let step = self.cfg.rate_max[k] * dt;
            let limited = prev + (next - prev).clamp(-step, step);
            self.eta_d[k] = limited.clamp(-self.cfg.eta_max[k], self.cfg.eta_max[k]);
        }
        self.eta_d
    }

    /// [`Admittance::update`] with the speeds also held within `±limit` (a state's own limit
    /// below the configuration's `eta_max`), the admittance's state with them: when the
    /// wrench falls, the speed falls from the limit at once, not from where an unlimited
    /// state would have wound up to.
    pub fn update_within(&mut self, tau: [f64; 2], dt: f64, limit: [f64; 2]) -> [f64; 2] {
        self.update(tau, dt);
        for k in 0..2 {
            let l = if limit[k] >= 0.0 { limit[k] } else { 0.0 };
            self.eta_d[k] = self.eta_d[k].clamp(-l, l);
        }
        self.eta_d
    }

    /// Back to rest (mode change).
    pub fn reset(&mut self) {
        self.eta_d = [0.0; 2];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn adm() -> Admittance {
        Admittance::new(AdmittanceConfig { m_adm: [120.0, 30.0], d_adm: [240.0, 45.0], eta_max: [10.0, 10.0], rate_max: [100.0, 100.0] })
    }

    #[test]
    fn step_response_is_the_closed_form_first_order_solution_at_any_step() {
        // η(t) = τ/D (1 − e^{−t D/M}), exact at every sample whatever the tick length.
        for &dt in &[1e-3, 0.05, 0.3] {
            let mut a = adm();
            let mut t = 0.0;
            for _ in 0..(3.0 / dt) as usize {
                a.update([60.0, -9.0], dt);
                t += dt;
                let ev = 60.0 / 240.0 * (1.0 - (-t * 240.0 / 120.0f64).exp());
                let ew = -9.0 / 45.0 * (1.0 - (-t * 45.0 / 30.0f64).exp());
                assert!((a.eta_d[0] - ev).abs() < 1e-12 && (a.eta_d[1] - ew).abs() < 1e-12, "dt {dt}, t {t}");
            }
        }
    }

    #[test]
    fn ramp_response_matches_the_closed_form_solution() {
        // τ = c t (piecewise constant per tick): compare with the exact solution of the
        // sampled input, and with the continuous one within O(dt).
        let mut a = adm();
        let (c, dt) = (40.0, 1e-3);
        let (m, d) = (120.0, 240.0);
        for k in 0..2000 {
            a.update([c * k as f64 * dt, 0.0], dt);
        }
        let t = 2.0;
        let tau = m / d;
        let cont = c / d * (t - tau * (1.0 - (-t / tau).exp()));
        assert!((a.eta_d[0] - cont).abs() < c / d * dt * 1.01, "{} vs {cont}", a.eta_d[0]);
    }

    #[test]
    fn limits_on_velocity_and_rate_and_safe_on_nan() {
        let mut a = Admittance::new(AdmittanceConfig { m_adm: [10.0, 10.0], d_adm: [1.0, 1.0], eta_max: [0.5, 0.3], rate_max: [0.8, 1.0] });
        a.update([1e6, -1e6], 0.01);
        assert!((a.eta_d[0] - 0.008).abs() < 1e-12 && (a.eta_d[1] + 0.01).abs() < 1e-12, "rate limited: {:?}", a.eta_d);
        for _ in 0..1000 {
            a.update([1e6, -1e6], 0.01);
        }
        assert_eq!(a.eta_d, [0.5, -0.3]);
        a.update([f64::NAN, 0.0], 0.01);
        assert!(a.eta_d.iter().all(|x| x.is_finite()) && a.eta_d[0] < 0.5);
    }

    #[test]
    fn a_limit_within_holds_the_state_too_so_the_speed_falls_from_it_at_once() {
        // EDAN's values (assets/edan.toml): a 61 N boundary spring drives 0.41 m/s unlimited.
        let cfg = AdmittanceConfig { m_adm: [60.0, 15.0], d_adm: [150.0, 30.0], eta_max: [0.6, 0.6], rate_max: [0.8, 1.5] };
        let (mut free, mut held) = (Admittance::new(cfg), Admittance::new(cfg));
        let dt = 1e-3;
        for _ in 0..3000 {
            free.update([61.0, 0.0], dt);
            held.update_within([61.0, 0.0], dt, [0.15, f64::INFINITY]);
            assert!(held.eta_d[0] <= 0.15);
        }
        assert!((free.eta_d[0] - 61.0 / 150.0).abs() < 1e-3, "{:?}", free.eta_d);
        assert_eq!(held.eta_d[0], 0.15);
        // The spring lets go: the held speed falls from its limit on the first tick.
        held.update_within([0.0, 0.0], dt, [0.15, f64::INFINITY]);
        assert!(held.eta_d[0] < 0.15);
        // A limit that is not a number stops that axis.
        held.update_within([61.0, 0.0], dt, [f64::NAN, f64::INFINITY]);
        assert_eq!(held.eta_d[0], 0.0);
    }
}
