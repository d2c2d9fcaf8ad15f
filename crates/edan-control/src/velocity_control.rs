//! Platform velocity control, paper Eq. (8): a PI controller with velocity feed-forward on
//! `η = (v, ω)`, gains scheduled linearly in the forward speed between two design points,
//! with anti-windup and output saturation. A fixed-gain PI of the same structure is the same
//! struct with equal design points, so the benefit of scheduling can be measured.

use serde::Deserialize;

/// Gains at one design point.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PiGains {
    /// Proportional gains (forward, angular), 1 (velocity command per velocity error;
    /// typical 0.2–2).
    pub kp: [f64; 2],
    /// Integral gains (forward, angular), 1/s (typical 0.5–5).
    pub ki: [f64; 2],
}

/// Configuration of [`VelocityController`].
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VelocityControlConfig {
    /// Gains at the minimum operating forward speed `v_min`.
    pub low: PiGains,
    /// Gains at the maximum operating forward speed `v_max`.
    pub high: PiGains,
    /// Lower design point, m/s (typical 0.1).
    pub v_min: f64,
    /// Upper design point, m/s (typical 1.0).
    pub v_max: f64,
    /// Output saturation |u| per axis (m/s, rad/s).
    pub u_max: [f64; 2],
    /// Integrator clamp per axis (m/s, rad/s of output contribution).
    pub i_max: [f64; 2],
}

impl VelocityControlConfig {
    /// The same structure with fixed gains (both design points equal).
    pub fn fixed(gains: PiGains, u_max: [f64; 2], i_max: [f64; 2]) -> Self {
        VelocityControlConfig { low: gains, high: gains, v_min: 0.1, v_max: 1.0, u_max, i_max }
    }
}

/// State of the controller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VelocityController {
    /// Configuration.
    pub cfg: VelocityControlConfig,
    /// `∫ η̃ dt` per axis.
    pub integral: [f64; 2],
    /// Last output was saturated (per axis).
    pub saturated: [bool; 2],
}

impl VelocityController {
    /// A controller at rest.
    pub fn new(cfg: VelocityControlConfig) -> Self {
        VelocityController { cfg, integral: [0.0; 2], saturated: [false; 2] }
    }

    /// The scheduled gains at measured forward speed `v` (linear between the design points,
    /// held constant outside them).
    pub fn gains(&self, v: f64) -> PiGains {
        let c = &self.cfg;
        let s = if c.v_max > c.v_min { ((v.abs() - c.v_min) / (c.v_max - c.v_min)).clamp(0.0, 1.0) } else { 0.0 };
        let lerp = |a: f64, b: f64| a + (b - a) * s;
        PiGains {
            kp: [lerp(c.low.kp[0], c.high.kp[0]), lerp(c.low.kp[1], c.high.kp[1])],
            ki: [lerp(c.low.ki[0], c.high.ki[0]), lerp(c.low.ki[1], c.high.ki[1])],
        }
    }

    /// Reset the integrators (mode change, fault).
    pub fn reset(&mut self) {
        self.integral = [0.0; 2];
    }

    /// One update: `u = η_d − K_p(η) η̃ − K_I(η) ∫η̃ dt`, `η̃ = η − η_d` (Eq. (8)). Non-finite
    /// inputs give a zero command and leave the state unchanged.
    pub fn update(&mut self, eta_d: [f64; 2], eta: [f64; 2], dt: f64) -> [f64; 2] {
        if !(eta_d.iter().chain(eta.iter()).all(|x| x.is_finite()) && dt.is_finite() && dt > 0.0) {
            return [0.0; 2];
        }
        let g = self.gains(eta[0]);
        let mut u = [0.0; 2];
        for k in 0..2 {
            let err = eta[k] - eta_d[k];
            let ki = g.ki[k];
            let i_lim = if ki > 0.0 { self.cfg.i_max[k] / ki } else { 0.0 };
            // Conditional integration (anti-windup): do not integrate further into saturation.
            let candidate = (self.integral[k] + err * dt).clamp(-i_lim, i_lim);
            let raw = eta_d[k] - g.kp[k] * err - ki * candidate; // Eq. (8)
            let lim = self.cfg.u_max[k];
            let sat = raw.clamp(-lim, lim);
            self.saturated[k] = sat != raw;
            if !self.saturated[k] || (raw - sat).signum() != (-err).signum() {
                self.integral[k] = candidate;
            }
            u[k] = sat;
        }
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> VelocityControlConfig {
        VelocityControlConfig {
            low: PiGains { kp: [1.0, 1.0], ki: [2.0, 2.0] },
            high: PiGains { kp: [3.0, 2.0], ki: [6.0, 4.0] },
            v_min: 0.2,
            v_max: 1.0,
            u_max: [1.2, 1.5],
            i_max: [0.3, 0.5],
        }
    }

    #[test]
    fn gains_are_linear_between_the_design_points_and_held_outside() {
        let c = VelocityController::new(cfg());
        assert_eq!(c.gains(0.0).kp, [1.0, 1.0]);
        assert_eq!(c.gains(0.6).kp, [2.0, 1.5]);
        assert_eq!(c.gains(-0.6).ki, [4.0, 3.0]);
        assert_eq!(c.gains(5.0).kp, [3.0, 2.0]);
    }

    #[test]
    fn feed_forward_proportional_and_integral_terms() {
        let mut c = VelocityController::new(cfg());
        // No error: the command is the feed-forward.
        assert_eq!(c.update([0.5, 0.1], [0.5, 0.1], 1e-3), [0.5, 0.1]);
        // A constant error: u = η_d − Kp η̃ − Ki ∫η̃, with ∫ growing by η̃ dt per tick.
        let mut c = VelocityController::new(cfg());
        let u = c.update([0.1, 0.0], [0.0, 0.0], 0.01);
        assert!((u[0] - (0.1 + 1.0 * 0.1 + 2.0 * 0.1 * 0.01)).abs() < 1e-12, "{u:?}");
    }

    #[test]
    fn output_saturates_and_the_integrator_does_not_wind_up() {
        let mut c = VelocityController::new(cfg());
        for _ in 0..10_000 {
            let u = c.update([5.0, 0.0], [0.0, 0.0], 1e-3);
            assert!(u[0] <= 1.2);
        }
        assert!(c.saturated[0]);
        // The integral term stays within its clamp, so recovery is immediate.
        assert!(c.integral[0].abs() * 2.0 <= 0.3 + 1e-12);
        let u = c.update([0.2, 0.0], [0.2, 0.0], 1e-3);
        assert!((u[0] - 0.2).abs() <= 0.3 + 1e-9);
    }

    #[test]
    fn non_finite_input_gives_zero_command() {
        let mut c = VelocityController::new(cfg());
        assert_eq!(c.update([f64::NAN, 0.0], [0.0, 0.0], 1e-3), [0.0, 0.0]);
        assert_eq!(c.integral, [0.0, 0.0]);
    }
}
