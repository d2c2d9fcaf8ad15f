//! The whole-body virtual boundaries of paper Eq. (21), Eq. (22), Eq. (23): dead-zone functions of the
//! end-effector position in the arm base frame W, and the platform force/torque they
//! produce through the stiffness `K_WB`. Parameters may change while running (the shared
//! control scheme sets them per task state).

use serde::Deserialize;

/// Boundary parameters (m) and stiffness.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundaryConfig {
    /// Forward circular boundary radius `r_x`, m (paper: 0.8).
    pub r_x: f64,
    /// Backward boundary `x_min`, m.
    pub x_min: f64,
    /// Lateral boundaries `y_min < y_max`, m.
    pub y_min: f64,
    /// Lateral boundary, m.
    pub y_max: f64,
    /// `K_WB` diagonal: N/m (forward) and N·m/m (rotational, per metre of lateral excess).
    pub k_wb: [f64; 2],
}

/// `h1(x, y)` of Eq. (21).
pub fn h1(c: &BoundaryConfig, x: f64, y: f64) -> f64 {
    let r = x.hypot(y);
    if r >= c.r_x {
        r - c.r_x // Eq. (21), first case
    } else if x < c.x_min {
        x - c.x_min // Eq. (21), second case
    } else {
        0.0
    }
}

/// `h2(y)` of Eq. (22).
pub fn h2(c: &BoundaryConfig, y: f64) -> f64 {
    if y >= c.y_max {
        y - c.y_max
    } else if y < c.y_min {
        y - c.y_min
    } else {
        0.0
    }
}

/// The platform force/torque `τ_b = K_WB (h1, h2)` of Eq. (23) for the end-effector at
/// `(x, y)` in W. Non-finite positions give zero (no motion).
pub fn platform_wrench(c: &BoundaryConfig, x: f64, y: f64) -> [f64; 2] {
    if !(x.is_finite() && y.is_finite()) {
        return [0.0; 2];
    }
    [c.k_wb[0] * h1(c, x, y), c.k_wb[1] * h2(c, y)] // Eq. (23)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c() -> BoundaryConfig {
        BoundaryConfig { r_x: 0.8, x_min: 0.1, y_min: -0.5, y_max: 0.3, k_wb: [200.0, 50.0] }
    }

    #[test]
    fn h1_on_and_around_every_case() {
        let c = c();
        assert_eq!(h1(&c, 0.5, 0.0), 0.0); // inside
        assert!((h1(&c, 0.9, 0.0) - 0.1).abs() < 1e-15); // beyond r_x ahead
        assert!((h1(&c, 0.6, 0.6) - (0.72f64.sqrt() - 0.8)).abs() < 1e-15); // beyond r_x diagonally
        assert_eq!(h1(&c, 0.8, 0.0), 0.0); // exactly on r_x: continuous
        assert!((h1(&c, 0.0, 0.0) + 0.1).abs() < 1e-15); // behind x_min
        assert_eq!(h1(&c, 0.1, 0.2), 0.0); // exactly on x_min
        assert!((h1(&c, -0.9, 0.0) - 0.1).abs() < 1e-15, "the circle case comes first in Eq. (21)");
        // Continuity across both edges.
        for eps in [1e-6, 1e-9] {
            assert!(h1(&c, 0.8 + eps, 0.0).abs() < 2.0 * eps && h1(&c, 0.1 - eps, 0.0).abs() < 2.0 * eps);
        }
    }

    #[test]
    fn h2_and_the_wrench_of_eq23() {
        let c = c();
        assert_eq!(h2(&c, 0.0), 0.0);
        assert!((h2(&c, 0.4) - 0.1).abs() < 1e-15);
        assert_eq!(h2(&c, 0.3), 0.0);
        assert!((h2(&c, -0.7) + 0.2).abs() < 1e-15);
        assert_eq!(h2(&c, -0.5), 0.0);
        let w = platform_wrench(&c, 1.0, 0.35);
        assert!((w[0] - 200.0 * (1.0f64.hypot(0.35) - 0.8)).abs() < 1e-12 && (w[1] - 50.0 * 0.05).abs() < 1e-12);
        assert_eq!(platform_wrench(&c, f64::NAN, 0.0), [0.0, 0.0]);
        // Parameters change while running: a new r_x takes effect at once.
        let mut c2 = c;
        c2.r_x = 1.2;
        assert_eq!(platform_wrench(&c2, 1.0, 0.0)[0], 0.0);
    }
}
