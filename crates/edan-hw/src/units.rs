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
}
