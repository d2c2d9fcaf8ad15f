//! Stage 7, the state: everything the tick decided, as the published [`RobotState`] (a
//! function of the recorded inputs only, so replay reproduces it bit for bit).

use super::actuation::Actuation;
use super::{Controller, Estimate, PlatformReference, UserCommand, pose6};
use crate::messages::*;
use edan_control::{FaultReason, Outcome};
use edan_hw::{ARM_DOF, SensorFrame};

impl Controller {
    /// Stage 7. Inputs: every earlier stage's output and the saturated torque. Writes `self.state`.
    pub(super) fn publish_state(
        &mut self,
        s: &SensorFrame,
        est: &Estimate,
        user: &UserCommand,
        platform: &PlatformReference,
        act: &Actuation,
        tau: &[f64; ARM_DOF],
    ) {
        let (fault, fault_source) = match self.supervisor.fault {
            None => (fault_code::NONE, 0),
            Some(FaultReason::NonFinite(src)) => (fault_code::NON_FINITE, src as u8),
            Some(FaultReason::OutOfRange(src)) => (fault_code::OUT_OF_RANGE, src as u8),
            Some(FaultReason::Stale(src)) => (fault_code::STALE, src as u8),
            Some(FaultReason::TorqueLimit) => (fault_code::TORQUE_LIMIT, 0),
            Some(FaultReason::QpFailed) => (fault_code::QP_FAILED, 0),
            Some(FaultReason::Overrun) => (fault_code::OVERRUN, 0),
            Some(FaultReason::Tracking) => (fault_code::TRACKING, 0),
        };
        let mut tau_ext = [0.0; ARM_DOF];
        tau_ext.copy_from_slice(self.observer.r.as_slice());
        let task = self.active_task.map(|i| &self.tasks[i]);
        self.state = RobotState {
            stamp: s.stamp,
            chair_pose: user.xi,
            eta: est.eta,
            eta_ref: platform.eta_ref,
            eta_cmd: if act.stop { [0.0; 2] } else { act.eta_cmd },
            tau_b: platform.tau_b,
            analog_u: act.u,
            ee_pose: pose6(&est.x_ee),
            ee_target: pose6(&self.target.x_ee_d),
            tau_cmd: *tau,
            tau_ext,
            h: platform.h,
            user_distance: if self.protection.cfg.enabled {
                self.protection.out.user.sep.distance
            } else {
                (est.x_ee.trans - self.p_user_in_chair).xy().norm()
            },
            fault_tick: if self.supervisor.fault.is_some() { self.supervisor.fault_tick } else { 0 },
            head_switch_presses: self.head_switch_presses,
            mode: self.mode as u8,
            manual_target: self.manual.target as u8,
            fault,
            fault_source,
            estop: self.estop as u8,
            safety: act.outcome as u8,
            grasp: s.hand.state,
            task: self.active_task.map_or(0, |i| i as u8 + 1),
            task_state: task.map_or(0, |t| t.state as u8 + 1),
            task_outcome: match task.and_then(|t| t.outcome) {
                None => 0,
                Some(Outcome::Success) => 1,
                Some(Outcome::Failure) => 2,
            },
            contact_stop: self.contact_stop.map_or(0, |(_, k)| k as u8 + 1),
            reserved: [0; 4],
            task_progress: task.map_or(0.0, |t| t.progress),
            door: match &self.door_in_floor {
                Some(d) => [d.door.trans.x, d.door.trans.y, d.door.rot[(1, 1)].atan2(d.door.rot[(0, 1)])],
                None => [0.0; 3],
            },
        };
    }
}
