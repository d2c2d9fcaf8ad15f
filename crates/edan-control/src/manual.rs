//! EDAN's manual modes (paper Sec. II-B): the user's 3D velocity input drives either the
//! end-effector's translation, its rotation, or the chair (forward and angular velocity);
//! the head switch steps through them.

use edan_model::Se3;
use nalgebra::{Matrix3, Vector3, Vector6};
use serde::Deserialize;

/// What the 3D input currently drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ManualTarget {
    /// End-effector translation (x, y, z in C).
    ArmTranslation,
    /// End-effector rotation (about x, y, z of C).
    ArmRotation,
    /// The chair: axis 0 forward, axis 1 turn.
    Chair,
}

impl ManualTarget {
    /// The next target on a head-switch press.
    pub fn next(self) -> ManualTarget {
        match self {
            ManualTarget::ArmTranslation => ManualTarget::ArmRotation,
            ManualTarget::ArmRotation => ManualTarget::Chair,
            ManualTarget::Chair => ManualTarget::ArmTranslation,
        }
    }
}

/// Scaling of the 3D input.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManualConfig {
    /// Deadband on each normalized axis (typical 0.05–0.15).
    pub deadband: f64,
    /// End-effector speed at full deflection, m/s (typical 0.05–0.2).
    pub v_trans_max: f64,
    /// End-effector angular speed at full deflection, rad/s (typical 0.2–0.6).
    pub w_rot_max: f64,
    /// Chair speed at full deflection, m/s.
    pub v_chair_max: f64,
    /// Chair yaw rate at full deflection, rad/s.
    pub w_chair_max: f64,
}

/// The command a manual mode produces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ManualCommand {
    /// End-effector twist `[v; ω]` in C (zero when driving the chair).
    pub ee_twist: Vector6<f64>,
    /// Chair velocity `η_d` (zero when driving the arm).
    pub eta_d: [f64; 2],
}

/// The manual mode state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ManualMode {
    /// Configuration.
    pub cfg: ManualConfig,
    /// Current target.
    pub target: ManualTarget,
}

impl ManualMode {
    /// Starting on the arm's translation.
    pub fn new(cfg: ManualConfig) -> Self {
        ManualMode { cfg, target: ManualTarget::ArmTranslation }
    }

    /// A head-switch press.
    pub fn on_head_switch(&mut self) {
        self.target = self.target.next();
    }

    fn shape(&self, x: f64) -> f64 {
        if !x.is_finite() {
            return 0.0;
        }
        let x = x.clamp(-1.0, 1.0);
        let db = self.cfg.deadband;
        if x.abs() <= db { 0.0 } else { x.signum() * (x.abs() - db) / (1.0 - db) }
    }

    /// Map the normalized 3D input to a command.
    pub fn update(&self, axes: [f64; 3]) -> ManualCommand {
        let a = [self.shape(axes[0]), self.shape(axes[1]), self.shape(axes[2])];
        let mut c = ManualCommand { ee_twist: Vector6::zeros(), eta_d: [0.0; 2] };
        match self.target {
            ManualTarget::ArmTranslation => {
                for k in 0..3 {
                    c.ee_twist[k] = a[k] * self.cfg.v_trans_max;
                }
            }
            ManualTarget::ArmRotation => {
                for k in 0..3 {
                    c.ee_twist[3 + k] = a[k] * self.cfg.w_rot_max;
                }
            }
            ManualTarget::Chair => {
                c.eta_d = [a[0] * self.cfg.v_chair_max, a[1] * self.cfg.w_chair_max];
            }
        }
        c
    }
}

/// Move a pose target by a twist `[v; ω]` (in the target's reference axes) over `dt`:
/// translation by `v dt`, rotation by `exp(ω dt)` applied on the left.
pub fn integrate_target(x: &mut Se3, twist: &Vector6<f64>, dt: f64) {
    x.trans += Vector3::new(twist[0], twist[1], twist[2]) * dt;
    let w = Vector3::new(twist[3], twist[4], twist[5]) * dt;
    if w.norm() > 0.0 {
        let r: Matrix3<f64> = *nalgebra::Rotation3::from_scaled_axis(w).matrix();
        x.rot = r * x.rot;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m() -> ManualMode {
        ManualMode::new(ManualConfig { deadband: 0.1, v_trans_max: 0.1, w_rot_max: 0.4, v_chair_max: 0.8, w_chair_max: 0.8 })
    }

    #[test]
    fn head_switch_cycles_translation_rotation_chair() {
        let mut mm = m();
        let full = [1.0, -0.55, 0.05];
        let c = mm.update(full);
        assert!((c.ee_twist - Vector6::new(0.1, -0.05, 0.0, 0.0, 0.0, 0.0)).amax() < 1e-12);
        mm.on_head_switch();
        let c = mm.update(full);
        assert!((c.ee_twist[3] - 0.4).abs() < 1e-12 && (c.ee_twist[4] + 0.2).abs() < 1e-12 && c.ee_twist[0] == 0.0);
        mm.on_head_switch();
        let c = mm.update(full);
        assert_eq!(c.ee_twist, Vector6::zeros());
        assert!((c.eta_d[0] - 0.8).abs() < 1e-12 && (c.eta_d[1] + 0.4).abs() < 1e-12);
        mm.on_head_switch();
        assert_eq!(mm.target, ManualTarget::ArmTranslation);
    }

    #[test]
    fn garbage_input_is_zero_and_beyond_full_scale_is_clamped() {
        let mm = m();
        assert_eq!(mm.update([f64::NAN, f64::INFINITY, -7.0]).ee_twist, Vector6::new(0.0, 0.0, -0.1, 0.0, 0.0, 0.0));
    }

    #[test]
    fn target_integration_translates_and_rotates_on_so3() {
        let mut x = Se3::identity();
        for _ in 0..1000 {
            integrate_target(&mut x, &Vector6::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.5), 1e-3);
        }
        assert!((x.trans.x - 0.1).abs() < 1e-12);
        let expect = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.5);
        assert!((x.rot - expect.matrix()).amax() < 1e-12);
        assert!((x.rot.transpose() * x.rot - Matrix3::identity()).amax() < 1e-12, "stays a rotation");
    }
}
