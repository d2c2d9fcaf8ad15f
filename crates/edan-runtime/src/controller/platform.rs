//! Stage 5, the platform's reference: by mode, zero (hold), the manual command, the
//! virtual-boundary wrench τ_b of Eq. (23) or the following wrench of Eq. (24) through the
//! admittance of Eq. (9), or what the running task asks of the chair.

use super::{Controller, Estimate, TargetOutput, UserCommand};
use crate::messages::Mode;
use edan_control::task::{self, PlatformCmd};
use edan_control::{h1, h2, platform_wrench};
use edan_hw::SensorFrame;

/// The platform's reference before the safety filter.
#[derive(Clone, Copy, Debug)]
pub struct PlatformReference {
    /// η_ref = (v, ω), m/s and rad/s.
    pub eta_ref: [f64; 2],
    /// The platform wrench τ_b (N, N·m) the admittance took, zero where none.
    pub tau_b: [f64; 2],
    /// The boundary functions h1, h2 of Eq. (21), Eq. (22) at the hand.
    pub h: [f64; 2],
}

impl Controller {
    /// Stage 5. Inputs: the sensor frame (q, for Eq. (24)), the estimate (the hand in C), the
    /// user's command, the target stage's task output, whether the observer ran this tick.
    pub(super) fn platform_reference(
        &mut self,
        s: &SensorFrame,
        est: &Estimate,
        user: &UserCommand,
        targets: &TargetOutput,
        observed: bool,
    ) -> PlatformReference {
        let dt = self.hw.dt;
        let p_w = self.x_mount_in_chair.inverse().act_point(&est.x_ee.trans);
        let bounds = task::boundaries_with(&self.cfg.boundaries, targets.boundaries);
        let h = [h1(&bounds, p_w.x, p_w.y), h2(&bounds, p_w.y)]; // Eq. (21), Eq. (22)
        let mut tau_b = [0.0; 2];
        let eta_ref = match self.mode {
            Mode::Hold => [0.0; 2],
            Mode::ManualArm | Mode::ManualBase => user.manual.eta_d,
            Mode::WholeBody => {
                tau_b = platform_wrench(&self.cfg.boundaries, p_w.x, p_w.y); // Eq. (23)
                self.admittance.update(tau_b, dt) // Eq. (9)
            }
            Mode::Following => {
                if observed {
                    tau_b = self.following.platform_wrench(&self.model, &s.arm.q, &self.observer.r).0; // Eq. (24)
                }
                self.admittance.update(tau_b, dt) // Eq. (9)
            }
            Mode::Task => match targets.platform {
                PlatformCmd::Stop => {
                    self.admittance.reset();
                    [0.0; 2]
                }
                PlatformCmd::Wbc => {
                    tau_b = platform_wrench(&bounds, p_w.x, p_w.y); // Eq. (23)
                    self.admittance.update(tau_b, dt) // Eq. (9)
                }
                PlatformCmd::Forward(w, v_max) => {
                    // One degree of freedom from the whole-body controller, the heading from
                    // the task's absolute orientation controller; the forward speed within
                    // the state's limit, the admittance's own state held to it (no windup).
                    tau_b = [platform_wrench(&bounds, p_w.x, p_w.y)[0], 0.0]; // Eq. (23)
                    [self.admittance.update_within(tau_b, dt, [v_max, f64::INFINITY])[0], w]
                }
                PlatformCmd::Drive(eta) => {
                    self.admittance.reset();
                    eta
                }
            },
        };
        PlatformReference { eta_ref, tau_b, h }
    }
}
