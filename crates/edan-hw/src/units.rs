//! The one place where raw device units become SI and back: encoder counts to radians,
//! analog-port volts to a normalized command. Everything past these functions is SI.

use serde::Deserialize;
use std::f64::consts::TAU;

/// Wheel encoder parameters.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderConfig {
    /// Counts per wheel revolution (EDAN's magnetic ring encoders: 4096).
    pub counts_per_rev: u32,
    /// +1 or −1 per wheel, so that positive angles roll the chair forward.
    pub sign: [i8; 2],
}

impl Default for EncoderConfig {
    fn default() -> Self {
        EncoderConfig { counts_per_rev: 4096, sign: [1, 1] }
    }
}

/// Turns wrapping 32-bit encoder counters into continuous wheel angles (rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EncoderDecoder {
    cfg: EncoderConfig,
    last: Option<[u32; 2]>,
    total: [i64; 2],
}

impl EncoderDecoder {
    /// A decoder; the first reading defines angle zero.
    pub fn new(cfg: EncoderConfig) -> Self {
        EncoderDecoder { cfg, last: None, total: [0; 2] }
    }

    /// Take raw counters, return the wheel angles `φ1, φ2` in rad. Counter wrap-around
    /// (u32) is handled as long as a wheel turns less than 2³¹ counts between reads.
    pub fn update(&mut self, counts: [u32; 2]) -> [f64; 2] {
        if let Some(last) = self.last {
            for k in 0..2 {
                self.total[k] += counts[k].wrapping_sub(last[k]) as i32 as i64;
            }
        }
        self.last = Some(counts);
        self.angles()
    }

    /// Current wheel angles in rad.
    pub fn angles(&self) -> [f64; 2] {
        let per = TAU / self.cfg.counts_per_rev as f64;
        [self.total[0] as f64 * per * self.cfg.sign[0] as f64, self.total[1] as f64 * per * self.cfg.sign[1] as f64]
    }
}

/// The counter reading for a wheel angle (used by simulated encoders): quantized down to
/// whole counts, wrapping like the real 32-bit counter.
pub fn angle_to_counts(angle: f64, cfg: &EncoderConfig, wheel: usize) -> u32 {
    let counts = (angle * cfg.sign[wheel] as f64 * cfg.counts_per_rev as f64 / TAU).floor();
    (counts as i64) as u32
}

/// The wheelchair's analog joystick port (R-net Omni-style input): each axis swings
/// `±swing_volts` around `reference_volts`; farther than `fault_volts` from the reference
/// is a fault that stops the chair.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalogPortConfig {
    /// Neutral voltage, V (typical 6.0).
    pub reference_volts: f64,
    /// Full-scale deflection, V (typical 1.2).
    pub swing_volts: f64,
    /// Distance from the reference beyond which the chair faults, V (typical 3.0).
    pub fault_volts: f64,
}

impl Default for AnalogPortConfig {
    fn default() -> Self {
        AnalogPortConfig { reference_volts: 6.0, swing_volts: 1.2, fault_volts: 3.0 }
    }
}

/// What happened to an analog value on its way through the port.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum AnalogStatus {
    /// Within range.
    Ok = 0,
    /// Outside full scale but inside the fault band: clamped to full scale.
    Clamped = 1,
    /// Outside the fault band or not a number: the chair stops.
    Fault = 2,
}

impl AnalogPortConfig {
    /// Check the configuration: positive swing, fault band beyond the swing.
    pub fn validate(&self) -> crate::Result<()> {
        let bad = |key, value, expected| Err(crate::HwError::Config { device: "analog port", key, value, expected });
        if !(self.reference_volts.is_finite() && self.reference_volts > 0.0) {
            return bad("reference_volts", self.reference_volts, "a positive voltage");
        }
        if !(self.swing_volts.is_finite() && self.swing_volts > 0.0) {
            return bad("swing_volts", self.swing_volts, "a positive voltage");
        }
        if !(self.fault_volts.is_finite() && self.fault_volts > self.swing_volts) {
            return bad("fault_volts", self.fault_volts, "larger than swing_volts");
        }
        Ok(())
    }

    /// Normalized command (forward, turn) in [−1, 1] to the volts written on the port.
    /// Values beyond ±1 are clamped (reported `Clamped`); a non-finite value gives the
    /// neutral voltage on that axis (reported `Fault`), never a NaN on the wire.
    pub fn command_to_volts(&self, u: [f64; 2]) -> ([f64; 2], [AnalogStatus; 2]) {
        let mut v = [self.reference_volts; 2];
        let mut s = [AnalogStatus::Ok; 2];
        for k in 0..2 {
            if !u[k].is_finite() {
                s[k] = AnalogStatus::Fault;
                continue;
            }
            let c = u[k].clamp(-1.0, 1.0);
            if c != u[k] {
                s[k] = AnalogStatus::Clamped;
            }
            v[k] = self.reference_volts + c * self.swing_volts;
        }
        (v, s)
    }

    /// Volts read on the port to the normalized command the chair's power module sees:
    /// inside full scale linear, between full scale and the fault band clamped to ±1,
    /// beyond the fault band (or NaN) a fault with command 0.
    pub fn volts_to_command(&self, v: [f64; 2]) -> ([f64; 2], [AnalogStatus; 2]) {
        let mut u = [0.0; 2];
        let mut s = [AnalogStatus::Ok; 2];
        for k in 0..2 {
            let d = v[k] - self.reference_volts;
            if !d.is_finite() || d.abs() > self.fault_volts {
                s[k] = AnalogStatus::Fault;
            } else if d.abs() > self.swing_volts * (1.0 + 1e-9) {
                // (the tolerance keeps exact full scale, 6.0 − 1.2 V, from reading as clamped)
                s[k] = AnalogStatus::Clamped;
                u[k] = d.signum();
            } else {
                u[k] = (d / self.swing_volts).clamp(-1.0, 1.0);
            }
        }
        (u, s)
    }
}

/// The chair's static input map: what its power module makes of a normalized joystick
/// command (deadband, shaping exponent, full-scale speeds, turn reduction with speed).
/// The simulated power module applies it forward ([`Self::shape`]); the controller inverts
/// it ([`Self::to_normalized`]) as the velocity feed-forward that makes a command mean
/// "this velocity" to the open-loop chair. On the real chair its numbers are the power
/// module's programmed settings; the controller reads them from its own configuration.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChairInputMap {
    /// Deadband of the chair's input, normalized (≈ 0.08).
    pub deadband: f64,
    /// Input shaping exponent: shaped = x^exponent after the deadband (1 = linear).
    pub shaping_exponent: f64,
    /// Forward speed at full deflection, m/s.
    pub max_forward: f64,
    /// Reverse speed at full deflection, m/s.
    pub max_reverse: f64,
    /// Yaw rate at full deflection, standing still, rad/s.
    pub max_turn: f64,
    /// Fraction of `max_turn` left at full forward speed (turn reduction with speed).
    pub turn_at_max_speed: f64,
}

impl Default for ChairInputMap {
    fn default() -> Self {
        ChairInputMap { deadband: 0.08, shaping_exponent: 1.5, max_forward: 1.0, max_reverse: 0.5, max_turn: 1.2, turn_at_max_speed: 0.5 }
    }
}

impl ChairInputMap {
    /// The chair's curve on one normalized axis: zero inside the deadband, then
    /// `((|x| − db)/(1 − db))^exponent` with the sign of `x`, at most 1.
    pub fn shape(&self, x: f64) -> f64 {
        let db = self.deadband;
        let a = x.abs();
        if a <= db {
            return 0.0;
        }
        x.signum() * ((a - db) / (1.0 - db)).min(1.0).powf(self.shaping_exponent)
    }

    /// The factor the yaw rate at full deflection is scaled by at forward speed `v`.
    pub fn turn_scale(&self, v: f64) -> f64 {
        1.0 - (1.0 - self.turn_at_max_speed) * (v.abs() / self.max_forward).min(1.0)
    }

    fn inv(&self, frac: f64) -> f64 {
        let a = frac.abs().min(1.0);
        if a < 1e-9 {
            return 0.0;
        }
        frac.signum() * (self.deadband + (1.0 - self.deadband) * a.powf(1.0 / self.shaping_exponent))
    }

    /// Normalized command (forward, turn) in [−1, 1] for the velocity command `u` (m/s,
    /// rad/s) at the current forward speed `v`: the inverse of the chair's map.
    pub fn to_normalized(&self, u: [f64; 2], v: f64) -> [f64; 2] {
        let fwd = if u[0] >= 0.0 { u[0] / self.max_forward } else { u[0] / self.max_reverse };
        [self.inv(fwd), self.inv(u[1] / (self.max_turn * self.turn_scale(v)))]
    }

    /// Check the numbers; the error names the field.
    pub fn validate(&self) -> crate::Result<()> {
        let bad = |key, value, expected| Err(crate::HwError::Config { device: "chair input map", key, value, expected });
        if !(self.deadband >= 0.0 && self.deadband < 0.5) {
            return bad("deadband", self.deadband, "a fraction in [0, 0.5)");
        }
        if !(self.turn_at_max_speed > 0.0 && self.turn_at_max_speed <= 1.0) {
            return bad("turn_at_max_speed", self.turn_at_max_speed, "a fraction in (0, 1]");
        }
        for (k, v) in [
            ("shaping_exponent", self.shaping_exponent),
            ("max_forward", self.max_forward),
            ("max_reverse", self.max_reverse),
            ("max_turn", self.max_turn),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(k, v, "a positive number");
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encoder_counts_to_radians_and_wraparound() {
        let cfg = EncoderConfig::default();
        let mut d = EncoderDecoder::new(cfg);
        assert_eq!(d.update([u32::MAX - 10, 100]), [0.0, 0.0]);
        // +4096 counts across the u32 wrap on wheel 1, −2048 on wheel 2.
        let a = d.update([(u32::MAX - 10).wrapping_add(4096), 100u32.wrapping_sub(2048)]);
        assert!((a[0] - TAU).abs() < 1e-12 && (a[1] + TAU / 2.0).abs() < 1e-12, "{a:?}");
        let cfg2 = EncoderConfig { sign: [1, -1], ..cfg };
        let mut d2 = EncoderDecoder::new(cfg2);
        d2.update([0, 0]);
        assert!((d2.update([1024, 1024])[1] + TAU / 4.0).abs() < 1e-12);
    }

    #[test]
    fn simulated_counts_quantize_and_round_trip() {
        let cfg = EncoderConfig::default();
        let mut d = EncoderDecoder::new(cfg);
        d.update([angle_to_counts(0.0, &cfg, 0), angle_to_counts(0.0, &cfg, 1)]);
        for &ang in &[0.001, 1.0, -3.0, 250.0, -1000.0] {
            let a = d.update([angle_to_counts(ang, &cfg, 0), angle_to_counts(-ang, &cfg, 1)]);
            let q = TAU / 4096.0;
            assert!((a[0] - ang).abs() <= q && a[0] <= ang + 1e-12, "{ang}: {a:?}");
            assert!((a[1] + ang).abs() <= q);
        }
    }

    #[test]
    fn analog_port_range_clamp_and_fault() {
        let p = AnalogPortConfig::default();
        p.validate().unwrap();
        let (v, s) = p.command_to_volts([0.5, -1.0]);
        assert_eq!(v, [6.6, 4.8]);
        assert_eq!(s, [AnalogStatus::Ok; 2]);
        let (v, s) = p.command_to_volts([3.0, f64::NAN]);
        assert_eq!(v, [7.2, 6.0]);
        assert_eq!(s, [AnalogStatus::Clamped, AnalogStatus::Fault]);
        let (u, s) = p.volts_to_command([6.6, 4.8]);
        assert!((u[0] - 0.5).abs() < 1e-12 && (u[1] + 1.0).abs() < 1e-12 && s == [AnalogStatus::Ok; 2]);
        let (u, s) = p.volts_to_command([8.0, 2.0]);
        assert_eq!(u, [1.0, 0.0]);
        assert_eq!(s, [AnalogStatus::Clamped, AnalogStatus::Fault]);
        let (_, s) = p.volts_to_command([f64::NAN, 8.9]);
        assert_eq!(s, [AnalogStatus::Fault, AnalogStatus::Clamped]);
        let bad = AnalogPortConfig { fault_volts: 1.0, ..p };
        assert!(bad.validate().unwrap_err().to_string().contains("fault_volts"));
    }

    #[test]
    fn chair_input_map_inverts_deadband_and_shaping() {
        let m = ChairInputMap {
            deadband: 0.08,
            shaping_exponent: 1.5,
            max_forward: 1.0,
            max_reverse: 0.5,
            max_turn: 1.2,
            turn_at_max_speed: 0.5,
        };
        let n = m.to_normalized([0.5, 0.0], 0.0);
        // Forward through the chair's curve: ((n − db)/(1 − db))^1.5 · 1.0 = 0.5.
        let back = ((n[0] - 0.08) / 0.92).powf(1.5);
        assert!((back - 0.5).abs() < 1e-12 && n[1] == 0.0);
        assert!((m.shape(n[0]) - 0.5).abs() < 1e-12, "shape is the inverse's inverse");
        assert!((m.to_normalized([-0.5, 0.0], 0.0)[0] + 1.0).abs() < 1e-12);
        // At full speed half the yaw rate is left: the same ω needs twice the deflection's share.
        let w = m.to_normalized([1.0, 0.3], 1.0)[1];
        assert!((m.shape(w) * 1.2 * 0.5 - 0.3).abs() < 1e-12);
        assert!(ChairInputMap { deadband: 0.7, ..m }.validate().unwrap_err().to_string().contains("deadband"));
    }
}
