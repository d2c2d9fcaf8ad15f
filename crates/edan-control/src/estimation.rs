//! Platform velocity from the wheel encoders: the change of the two wheel angles over a
//! sliding window of ticks, through the wheel matrix of Eq. (6). At 4096 counts per turn
//! one count is 1.5 mrad, so a single-tick difference is useless; a 20-tick window gives
//! 13 mm/s forward and 26 mrad/s angular resolution with 10 ms delay.

use edan_model::platform::PlatformParams;

/// Largest window, ticks.
pub const MAX_WINDOW: usize = 100;

/// Sliding-window wheel velocity estimator (fixed storage, no allocation).
#[derive(Clone, Copy, Debug)]
pub struct WheelVelocity {
    params: PlatformParams,
    window: usize,
    hist: [[f64; 2]; MAX_WINDOW],
    count: usize,
    /// Latest estimate `η = (v, ω)`.
    pub eta: [f64; 2],
}

impl WheelVelocity {
    /// A window of `window` ticks (clamped to 1..=[`MAX_WINDOW`]).
    pub fn new(params: PlatformParams, window: usize) -> Self {
        WheelVelocity { params, window: window.clamp(1, MAX_WINDOW), hist: [[0.0; 2]; MAX_WINDOW], count: 0, eta: [0.0; 2] }
    }

    /// Take the wheel angles `φ1, φ2` (rad) of this tick; `dt` the tick period, s. Until the
    /// window has filled, the estimate is zero.
    pub fn update(&mut self, phi: [f64; 2], dt: f64) -> [f64; 2] {
        let slot = self.count % self.window;
        let old = self.hist[slot];
        self.hist[slot] = phi;
        self.count += 1;
        if self.count > self.window && dt > 0.0 && phi.iter().all(|x| x.is_finite()) {
            let t = self.window as f64 * dt;
            let e = self.params.eta_from_wheel_rates((phi[0] - old[0]) / t, (phi[1] - old[1]) / t);
            self.eta = [e[0], e[1]];
        }
        self.eta
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use edan_model::platform::Caster;

    #[test]
    fn constant_wheel_rates_give_the_exact_velocity_after_the_window() {
        let c = Caster { px: -0.48, py: 0.24, trail: 0.05, radius: 0.1 };
        let p = PlatformParams { wheel_radius: 0.175, track: 0.52, casters: [c, c] };
        let mut w = WheelVelocity::new(p, 20);
        let (r1, r2) = (4.0, 3.0);
        for k in 0..20 {
            assert_eq!(w.update([r1 * k as f64 * 1e-3, r2 * k as f64 * 1e-3], 1e-3), [0.0, 0.0]);
        }
        let e = w.update([r1 * 0.020, r2 * 0.020], 1e-3);
        let expect = p.eta_from_wheel_rates(r1, r2);
        assert!((e[0] - expect[0]).abs() < 1e-12 && (e[1] - expect[1]).abs() < 1e-12, "{e:?}");
    }
}
