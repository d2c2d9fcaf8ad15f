//! Stage 4, the arm: the whole-body impedance torque τ_m = τ_imp + τ_null + g_m of
//! Eq. (18), Eq. (19), Eq. (20) toward the stage-3 target plus the protection's barrier, and
//! the momentum observer on it.

use super::{Controller, Estimate};
use edan_hw::{ARM_DOF, SensorFrame};

/// The arm's torque before supervision and saturation.
#[derive(Clone, Copy, Debug)]
pub(super) struct ArmTorque {
    /// τ_m, N·m (zero when the arm state is not finite).
    pub tau: [f64; ARM_DOF],
    /// Whether the observer ran (finite state and torque): its τ_ext is this tick's.
    pub observed: bool,
}

impl Controller {
    /// Add the protection's repulsive torque (nothing at all while no volume is in a zone).
    pub(super) fn add_protection(&self, tau: &mut [f64; ARM_DOF]) {
        if self.protection.out.active > 0 {
            for (t, p) in tau.iter_mut().zip(&self.protection.out.tau) {
                *t += p;
            }
        }
    }

    /// Stage 4. Inputs: the sensor frame's arm state and the target.
    pub(super) fn arm_torque(&mut self, s: &SensorFrame, est: &Estimate) -> ArmTorque {
        let (q, dq) = (&s.arm.q, &s.arm.dq);
        let mut tau = [0.0; ARM_DOF];
        if est.arm_ok {
            self.impedance.update(&self.model, q, dq, &self.target); // Eq. (18), Eq. (19), Eq. (20)
            tau.copy_from_slice(self.impedance.out.tau.as_slice());
            self.add_protection(&mut tau);
        }
        // Momentum observer (for following mode and telemetry) on the commanded torques.
        let observed = est.arm_ok && tau.iter().all(|t| t.is_finite());
        if observed {
            self.observer.update(&self.model, q, dq, &tau, self.hw.dt);
        }
        ArmTorque { tau, observed }
    }
}
