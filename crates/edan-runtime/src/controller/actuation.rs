//! Stage 6, actuation: the safety filter (velocity, acceleration, the user-distance
//! barrier), the supervisor on the measurements and the command about to go out (a newly
//! latched fault holds the arm where it is), the velocity PI of Eq. (8) and the chair's
//! inverted input map to analog volts, the final torque saturation (a non-finite torque
//! never leaves), and the command frame with its two stop channels.

use super::{Controller, Estimate, PlatformReference};
use crate::messages::Mode;
use edan_control::{FaultReason, FilterOutcome, Source};
use edan_hw::*;

/// What actuation decided, for the state.
#[derive(Clone, Copy, Debug)]
pub(super) struct Actuation {
    /// The filtered velocity command η_cmd.
    pub eta_cmd: [f64; 2],
    /// What the safety filter did.
    pub outcome: FilterOutcome,
    /// Whether the chair is stopped (fault, emergency stop or hold).
    pub stop: bool,
    /// The normalized analog command.
    pub u: [f64; 2],
}

impl Controller {
    /// Stage 6. Inputs: the sensor frame, the estimate, the platform reference, the arm
    /// torque (replaced by the hold torque when a fault latches now, then saturated).
    /// Writes `self.command`.
    pub(super) fn actuate(&mut self, s: &SensorFrame, est: &Estimate, platform: &PlatformReference, tau: &mut [f64; ARM_DOF]) -> Actuation {
        let tick = s.stamp.tick;
        let dt = self.hw.dt;
        let (q, dq) = (&s.arm.q, &s.arm.dq);
        let held = s.hand.state == GraspState::Holding as u8;
        // The chair stops before the hand comes too close to the user (paper Sec. IV-C) while the
        // hand is held in the world: grasping, or its target kept in the floor frame (whole-body
        // mode; a task holds the hand in the world by grasping).
        let in_world = held || self.mode == Mode::WholeBody;
        let (eta_cmd, outcome) = if self.protection.cfg.enabled {
            let h = &self.protection.out.hand_user.sep;
            let p = [h.on_a.x, h.on_a.y];
            self.safety.filter_distance(platform.eta_ref, self.state.eta_cmd, p, h.distance, [h.normal.x, h.normal.y], in_world, dt)
        } else {
            let p_hand = [est.x_ee.trans.x, est.x_ee.trans.y];
            let p_user = [self.p_user_in_chair.x, self.p_user_in_chair.y];
            self.safety.filter(platform.eta_ref, self.state.eta_cmd, p_hand, p_user, held, dt)
        };
        if outcome == FilterOutcome::Failed {
            self.supervisor.qp_failed(tick);
        }
        // The supervisor: measurements and the command about to go out.
        let had_fault = self.supervisor.fault.is_some();
        let ok = self.supervisor.check(tick, q, dq, &s.arm.tau_sensed, self.last_input_tick, tau, &eta_cmd);
        if !ok && !had_fault && est.arm_ok {
            // Newly latched: hold the arm where it is, from this tick on.
            self.enter(Mode::Hold);
            self.impedance.update(&self.model, q, dq, &self.target);
            tau.copy_from_slice(self.impedance.out.tau.as_slice());
            self.add_protection(tau);
        }
        let stop = !ok || self.estop || self.mode == Mode::Hold || self.contact_stop.is_some();
        // Velocity PI, Eq. (8) → the chair's inverted input map → analog volts.
        let u = if stop {
            self.velocity_pi.reset();
            [0.0; 2]
        } else {
            let u = self.velocity_pi.update(eta_cmd, est.eta, dt); // Eq. (8)
            self.hw.chair_map.to_normalized(u, est.eta[0])
        };
        let u = if u.iter().all(|x| x.is_finite()) { u } else { [0.0; 2] };
        let (volts, _) = self.hw.analog_port.command_to_volts(u);
        // Final torque saturation; a non-finite torque never reaches the arm.
        let limits = self.cfg.supervisor.tau_max;
        if tau.iter().all(|t| t.is_finite()) {
            for k in 0..ARM_DOF {
                tau[k] = tau[k].clamp(-limits[k], limits[k]);
            }
            self.last_finite_tau = *tau;
        } else {
            *tau = self.last_finite_tau;
        }
        let stamp = s.stamp;
        self.command = CommandFrame {
            stamp,
            // Blind (no finite or no fresh arm state): brake rather than hold by impedance.
            arm: ArmCommand {
                stamp,
                tau: *tau,
                brake: (!est.arm_ok || self.supervisor.fault == Some(FaultReason::Stale(Source::Sensors))) as u8,
                reserved: [0; 7],
            },
            // Two channels stop the chair: the analog neutral and, on a fault or an
            // emergency stop, the power module's inhibit line (which still holds when the
            // analog output is stuck).
            analog: AnalogCommand { stamp, volts, inhibit: (self.supervisor.fault.is_some() || self.estop) as u8, reserved: [0; 7] },
            hand: HandCommand { stamp, grasp: self.grasp_cmd, reserved: [0; 7] },
        };
        Actuation { eta_cmd, outcome, stop, u }
    }
}
