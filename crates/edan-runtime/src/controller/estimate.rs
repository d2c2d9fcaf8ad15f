//! Stage 1, estimation: the wheel encoders → wheel angles → odometry, Eq. (6), and the
//! chair's velocity η; the encoder checks of the supervisor; the arm's forward kinematics and
//! its distances to the user's body and the chair (the protection).

use super::Controller;
use edan_control::PlatformCheck;
use edan_hw::SensorFrame;
use edan_model::{Se3, forward_kinematics, update_frame_placement};
use nalgebra::Vector2;

/// What the tick knows of the robot after estimation.
#[derive(Clone, Copy, Debug)]
pub struct Estimate {
    /// The chair's velocity estimate η = (v, ω), m/s and rad/s.
    pub eta: [f64; 2],
    /// Whether the arm state is finite (no NaN or infinity in q or q̇).
    pub arm_ok: bool,
    /// The end-effector pose in C (the current target when the arm state is not finite).
    pub x_ee: Se3,
}

impl Controller {
    /// Stage 1. Inputs: the sensor frame. Updates the odometry, the velocity window, the
    /// supervisor's freshness and platform checks, the arm's kinematics (and, on the first
    /// finite arm state, the hold target).
    pub(super) fn estimate(&mut self, s: &SensorFrame) -> Estimate {
        let tick = s.stamp.tick;
        let dt = self.hw.dt;
        // Wheel angles as angles of the URDF's wheel: each scaled by its calibrated rolling
        // radius over the URDF's (the distance its tyre rolls is r·s·φ).
        let phi = {
            let p = self.encoders.update(s.encoders.counts);
            let k = self.hw.odometry.wheel_radius_scale;
            [p[0] * k[0], p[1] * k[1]]
        };
        // An implausible jump (a failing encoder; the supervisor latches it below) is not
        // integrated: the casters' sub-stepped integration of a huge path would take
        // milliseconds (found by the controller's fuzz target).
        let rates = self.wheels_prev.map(|(p0, _)| [(phi[0] - p0[0]) / dt, (phi[1] - p0[1]) / dt]);
        let rate_max = self.cfg.supervisor.wheel_rate_max;
        if rates.is_some_and(|r| r.iter().any(|w| w.abs() > rate_max)) {
            self.odometry.qb[5] = phi[0];
            self.odometry.qb[6] = phi[1];
        } else {
            self.odometry.update(phi[0], phi[1], dt); // Eq. (6); the first call latches the angles
        }
        let eta = self.wheel_velocity.update(phi, dt);
        // The devices' own stamps (a hung driver repeats its last frame under a new frame stamp).
        let fresh = self.supervisor.check_fresh(tick, s.encoders.stamp.tick.min(s.arm.stamp.tick));
        if fresh {
            // Encoders against physics, the chair against its command (a frame repeated by a
            // hung driver is not a stuck encoder: the freshness check owns that case).
            if let (Some((_, c0)), Some(wheel_rates)) = (self.wheels_prev, rates) {
                let pc = PlatformCheck {
                    wheel_rates,
                    counts_changed: [s.encoders.counts[0] != c0[0], s.encoders.counts[1] != c0[1]],
                    wheel_cmd_prev: {
                        let w = self.odometry.params.wheel_rates_from_eta(&Vector2::new(self.state.eta_cmd[0], self.state.eta_cmd[1]));
                        [w[0], w[1]]
                    },
                    eta,
                    eta_cmd_prev: self.state.eta_cmd,
                };
                self.supervisor.check_platform(tick, &pc);
            }
            self.wheels_prev = Some((phi, s.encoders.counts));
        }
        let (q, dq) = (&s.arm.q, &s.arm.dq);
        let arm_ok = q.iter().chain(dq).all(|x| x.is_finite());
        if arm_ok {
            forward_kinematics(&self.model, &mut self.data, q);
            // The arm's distances to the user's body and to the chair, and the barrier.
            self.protection.update(&self.model, &self.data, dq);
        }
        let x_ee = if arm_ok { update_frame_placement(&self.model, &mut self.data, self.ee) } else { self.target.x_ee_d };
        if !self.started {
            self.started = arm_ok;
            self.last_input_tick = tick;
            if arm_ok {
                self.hold_here();
            }
        }
        Estimate { eta, arm_ok, x_ee }
    }
}
