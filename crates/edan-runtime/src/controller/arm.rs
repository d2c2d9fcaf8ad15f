//! Stage 4, the arm: the whole-body impedance torque τ_m = τ_imp + τ_null + g_m of
//! Eq. (18), Eq. (19), Eq. (20) toward the stage-3 target plus the protection's barrier, the
//! momentum observer on it, and the stop on unexpected contact that its fast residual shows.

use super::{Controller, Estimate, UserCommand};
use crate::messages::Mode;
use edan_hw::{ARM_DOF, GraspCommand, GraspState, SensorFrame};
use nalgebra::Vector3;

/// Why a task ended on a contact stop (the task's `error`).
pub const CONTACT_STOP_REASON: &str = "an unexpected contact with the world stopped the robot";

/// The gravity trim learns only while every arm joint is slower than this, rad/s, ...
const TRIM_ARM_SPEED: f64 = 0.2;
/// ... and the chair slower than this, m/s and rad/s.
const TRIM_CHAIR_SPEED: f64 = 0.01;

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

    /// Add the running task's gravity trim (nothing outside a task), its part that acts on
    /// the hand only, `(I − N) τ_trim = J_mᵀ Λ J_m M⁻¹ τ_trim` with the impedance's null-space
    /// projector of this tick: the hand reaches its target, and a trim that is partly
    /// friction does not drive the arm's self-motion (the null space has no stiffness of its
    /// own beyond the elbow's and the posture's).
    pub(super) fn add_trim(&self, tau: &mut [f64; ARM_DOF]) {
        if self.mode != Mode::Task {
            return;
        }
        let n = self.impedance.nullspace();
        for (r, t) in tau.iter_mut().enumerate() {
            let mut acc = self.trim[r];
            for c in 0..ARM_DOF {
                acc -= n[(r, c)] * self.trim[c];
            }
            *t += acc;
        }
    }

    /// Learn the gravity trim from this tick's slow residual: in a running task's state that
    /// expects no contact (no `contact_force`) and keeps the chair still, with the hand not
    /// holding, the arm slow (the fixed-base model's residual carries the chair's and the
    /// arm's accelerations) and no contact stop,
    /// `τ_trim` follows `−r` (the torque the gravity model misses: with the commanded torque
    /// in the observer, `r = g_m − g + τ_ext` whatever the trim adds), bounded per joint.
    fn learn_trim(&mut self, s: &SensorFrame) {
        let rate = self.cfg.impedance.trim_rate;
        let slow = s.arm.dq.iter().all(|v| v.abs() < TRIM_ARM_SPEED) && self.state.eta.iter().all(|v| v.abs() < TRIM_CHAIR_SPEED);
        let free = self.mode == Mode::Task
            && slow
            && self.contact_stop.is_none()
            && s.hand.state != GraspState::Holding as u8
            && self.active_task.is_some_and(|i| self.tasks[i].outcome.is_none() && self.tasks[i].contact_force().is_none());
        if !(free && rate > 0.0) {
            return;
        }
        let a = (rate * self.hw.dt).min(1.0);
        for k in 0..ARM_DOF {
            let r = self.observer.r[k];
            if r.is_finite() {
                self.trim[k] = (self.trim[k] - a * (r + self.trim[k])).clamp(-self.trim_max[k], self.trim_max[k]);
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
            self.add_trim(&mut tau);
            self.add_protection(&mut tau);
        }
        // Momentum observer (for following mode and telemetry) on the commanded torques, with
        // the impedance's M, C and g at this (q, q̇).
        let observed = est.arm_ok && tau.iter().all(|t| t.is_finite());
        if observed {
            self.observer.update_with_terms(&self.impedance.data, q, dq, &tau, self.hw.dt);
            self.learn_trim(s);
        }
        ArmTorque { tau, observed }
    }
}

impl Controller {
    /// The unexpected-contact check on this tick's fast residual (after [`Self::arm_torque`]):
    /// a contact beyond what the mode or task state expects stops the chair, backs the hand's
    /// target off along the push by `contact.retreat` and, in a task, fails the task with its
    /// hand open; the arm's torque is recomputed toward the backed-off target in this tick.
    /// Nothing runs in hold or while a stop is in force.
    pub(super) fn check_contact(&mut self, s: &SensorFrame, est: &Estimate, user: &UserCommand, tau: &mut ArmTorque) {
        let c = self.cfg.contact;
        if !(c.enabled && tau.observed && self.contact_stop.is_none() && self.mode != Mode::Hold) {
            return;
        }
        let task = self.active_task.filter(|_| self.mode == Mode::Task);
        if task.is_some_and(|i| self.tasks[i].outcome.is_some()) {
            // An ended task holds still, nothing of it moves into anything; a failed one's
            // hand yields to what it senses (the task's `back_off`).
            self.contact.sense(&s.arm.q, self.observer.r_fast.as_slice(), self.impedance.jacobian(), c.force);
            return;
        }
        let force = match (self.mode, task) {
            (Mode::Following, _) => c.following_force,
            (_, Some(i)) => self.tasks[i].contact_force().unwrap_or(c.force),
            _ => c.force,
        };
        let q = &s.arm.q;
        let half = 0.5 * self.odometry.params.track * est.eta[1];
        let rims = [est.eta[0] + half, est.eta[0] - half];
        let chair_held = self.contact.check_chair(rims, self.state.eta_cmd[0], self.hw.dt);
        let r = self.observer.r_fast.as_slice();
        let check = self.contact.check(q, r, self.impedance.jacobian(), force);
        // The joint whose residual tripped, or ARM_DOF for the chair held by something.
        let Some(joint) = check.joint.or(chair_held.then_some(ARM_DOF)) else { return };
        // Back off: the hand's target moves along J dq for dq along the residual (the push).
        let d = self.contact.retreat_direction(q, r);
        let j = self.impedance.jacobian();
        let dx = Vector3::from_fn(|row, _| (0..ARM_DOF).map(|k| j[(row, k)] * d[k]).sum::<f64>());
        let step = if dx.norm() > 1e-9 { dx * (c.retreat / dx.norm()) } else { Vector3::zeros() };
        let mut at = est.x_ee;
        at.trans += step;
        match task {
            Some(i) => {
                self.tasks[i].abort(CONTACT_STOP_REASON, user.x_chair_in_floor.act_point(&at.trans));
                self.grasp_cmd = GraspCommand::Open as u8;
                self.hold_here();
            }
            None => self.enter(Mode::Hold),
        }
        self.contact_stop = Some((s.stamp.tick, joint));
        self.target.x_ee_d = at;
        self.target_in_floor = user.x_chair_in_floor.mul(&at);
        if est.arm_ok {
            self.impedance.update(&self.model, q, &s.arm.dq, &self.target);
            tau.tau.copy_from_slice(self.impedance.out.tau.as_slice());
            self.add_trim(&mut tau.tau);
            self.add_protection(&mut tau.tau);
        }
    }
}
