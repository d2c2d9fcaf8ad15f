//! The chair's own power module behind the analog port (what a Permobil F5's R-net does):
//! deadband, input shaping, acceleration/deceleration ramps on forward and yaw rate, turn
//! reduction at speed, wheel speed loops whose gain falls with speed (so the chair answers
//! more sluggishly when fast: the reason the paper schedules its PI gains), motor torque
//! limits, and a latched fault stop when an input leaves the valid voltage band.

use crate::scene::PowerModuleConfig;
use edan_hw::{AnalogPortConfig, AnalogStatus};

/// State of the power module.
#[derive(Clone, Debug)]
pub struct PowerModule {
    /// Parameters.
    pub cfg: PowerModuleConfig,
    /// The analog port it reads.
    pub port: AnalogPortConfig,
    /// Wheel radius and track it assumes (nominal), m.
    pub wheel_radius: f64,
    /// Track, m.
    pub track: f64,
    /// Ramped forward reference, m/s.
    pub v_ref: f64,
    /// Ramped yaw-rate reference, rad/s.
    pub w_ref: f64,
    /// Latched fault stop.
    pub fault: bool,
    /// The inhibit line: stop on the normal deceleration ramp, whatever the port says.
    pub inhibit: bool,
    /// Last per-axis port status.
    pub last_status: [AnalogStatus; 2],
    /// Last wheel torques, N·m (right, left).
    pub torques: [f64; 2],
    /// True when a torque hit the limit in the last update.
    pub saturated: bool,
}

impl PowerModule {
    /// A power module at rest.
    pub fn new(cfg: PowerModuleConfig, port: AnalogPortConfig, wheel_radius: f64, track: f64) -> Self {
        PowerModule {
            cfg,
            port,
            wheel_radius,
            track,
            v_ref: 0.0,
            w_ref: 0.0,
            fault: false,
            inhibit: false,
            last_status: [AnalogStatus::Ok; 2],
            torques: [0.0; 2],
            saturated: false,
        }
    }

    /// Deadband and shaping of one normalized axis (the chair's input map).
    pub fn shape(&self, x: f64) -> f64 {
        self.cfg.input_map.shape(x)
    }

    /// One update: read the port volts, produce the wheel motor torques (right, left) from
    /// the measured wheel rates (rad/s). `dt` in s.
    pub fn update(&mut self, volts: [f64; 2], wheel_rates: [f64; 2], dt: f64) -> [f64; 2] {
        let (u, status) = self.port.volts_to_command(volts);
        self.last_status = status;
        if status.contains(&AnalogStatus::Fault) {
            self.fault = true;
        }
        let c = &self.cfg;
        let stop = self.fault || self.inhibit;
        let (v_target, w_target) = if stop {
            (0.0, 0.0)
        } else {
            let m = &c.input_map;
            let sv = m.shape(u[0]);
            let v = if sv >= 0.0 { sv * m.max_forward } else { sv * m.max_reverse };
            (v, m.shape(u[1]) * m.max_turn * m.turn_scale(self.v_ref))
        };
        let ramp = |r: f64, t: f64, up: f64, down: f64| -> f64 {
            // Speeding up (same sign, growing) uses the acceleration ramp, all else decelerates.
            let rate = if t * r >= 0.0 && t.abs() > r.abs() { up } else { down };
            let step = rate * dt;
            if (t - r).abs() <= step { t } else { r + step * (t - r).signum() }
        };
        let (vd, wd) = if self.fault { (c.fault_decel, c.turn_decel) } else { (c.decel, c.turn_decel) };
        self.v_ref = ramp(self.v_ref, v_target, c.accel, vd);
        self.w_ref = ramp(self.w_ref, w_target, c.turn_accel, wd);
        // Wheel speed loops; the gain falls linearly with the measured forward speed.
        let (r, l) = (self.wheel_radius, self.track);
        let refs = [(self.v_ref + 0.5 * l * self.w_ref) / r, (self.v_ref - 0.5 * l * self.w_ref) / r];
        let v_meas = 0.5 * r * (wheel_rates[0] + wheel_rates[1]);
        let frac = (v_meas.abs() / c.input_map.max_forward).min(1.0);
        let gain = c.gain_low + (c.gain_high - c.gain_low) * frac;
        self.saturated = false;
        for k in 0..2 {
            let t = gain * (refs[k] - wheel_rates[k]);
            let lim = c.torque_limit;
            if t.abs() > lim {
                self.saturated = true;
            }
            self.torques[k] = if t.is_finite() { t.clamp(-lim, lim) } else { 0.0 };
        }
        self.torques
    }

    /// Clear a fault stop (the real chair needs a power cycle).
    pub fn reset_fault(&mut self) {
        self.fault = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pm() -> PowerModule {
        PowerModule::new(PowerModuleConfig::default(), AnalogPortConfig::default(), 0.175, 0.52)
    }

    #[test]
    fn deadband_and_shaping() {
        let p = pm();
        assert_eq!(p.shape(0.05), 0.0);
        assert_eq!(p.shape(-0.08), 0.0);
        assert!((p.shape(1.0) - 1.0).abs() < 1e-12);
        let half = p.shape(0.54);
        assert!((half - 0.5f64.powf(1.5)).abs() < 1e-12, "{half}");
        assert!(p.shape(-0.54) == -half);
    }

    #[test]
    fn ramps_limit_the_reference_and_a_fault_latches() {
        let mut p = pm();
        let full = [6.0 + 1.2, 6.0];
        for _ in 0..500 {
            p.update(full, [0.0; 2], 1e-3);
        }
        assert!((p.v_ref - 0.4).abs() < 1e-9, "0.5 s at 0.8 m/s² gives 0.4 m/s, got {}", p.v_ref);
        p.update([9.5, 6.0], [0.0; 2], 1e-3);
        assert!(p.fault);
        for _ in 0..1000 {
            p.update(full, [0.0; 2], 1e-3);
        }
        assert_eq!(p.v_ref, 0.0, "fault stop holds until reset");
        p.reset_fault();
        p.update(full, [0.0; 2], 1e-3);
        assert!(p.v_ref > 0.0);
    }

    #[test]
    fn torques_are_limited_and_nan_safe() {
        let mut p = pm();
        p.v_ref = 1.0;
        let t = p.update([7.2, 6.0], [-50.0, -50.0], 1e-3);
        assert_eq!(t, [60.0, 60.0]);
        assert!(p.saturated);
        let t = p.update([f64::NAN, 6.0], [0.0, 0.0], 1e-3);
        assert!(t.iter().all(|x| x.is_finite()) && p.fault);
    }
}
