//! The loopback backend: commands echoed as states, as ros2_control's mock hardware does,
//! so the daemon, the CLI and recordings can run without a robot or a simulator. The chair
//! does exactly what its input map says of the analog command (the ideal chair: no ramps,
//! no slip; the inhibit line or a port fault stops it), its wheel angles become encoder
//! counts; the arm stays where it started and its torque sensors read the commanded
//! torques; the hand's state follows its command (closing on nothing). No physics: this
//! checks the program's plumbing, not its control.

use crate::backend::{Backend, BackendError};
use crate::controller::HardwareInfo;
use edan_hw::units::angle_to_counts;
use edan_hw::*;
use edan_model::platform::PlatformParams;
use nalgebra::Vector2;

/// Commands echoed as states.
pub struct LoopbackBackend {
    hw: HardwareInfo,
    params: PlatformParams,
    period_ns: u64,
    tick: u64,
    wheel_angles: [f64; 2],
    wheel_rates: [f64; 2],
    arm_q: [f64; ARM_DOF],
    tau: [f64; ARM_DOF],
    grasp: u8,
}

impl LoopbackBackend {
    /// A loopback robot with the controller's own hardware description and platform
    /// parameters (from its URDF), the arm standing at `arm_q`.
    pub fn new(hw: HardwareInfo, params: PlatformParams, arm_q: [f64; ARM_DOF]) -> LoopbackBackend {
        LoopbackBackend {
            hw,
            params,
            period_ns: (hw.dt * 1e9).round() as u64,
            tick: 0,
            wheel_angles: [0.0; 2],
            wheel_rates: [0.0; 2],
            arm_q,
            tau: [0.0; ARM_DOF],
            grasp: GraspState::Open as u8,
        }
    }

    /// The loopback robot of a configuration: its hardware, the platform of its URDF
    /// (`params`), the arm standing at `[backend.loopback] arm_q` (rad, A0..A7); the error
    /// names the key.
    pub fn from_config(
        cfg: &crate::EdanConfig,
        params: PlatformParams,
    ) -> std::result::Result<LoopbackBackend, crate::config::ConfigError> {
        let bad = |what: String| crate::config::ConfigError::Invalid { path: cfg.name(), what };
        let q = cfg
            .backend_table("loopback")
            .and_then(|t| t.get("arm_q"))
            .ok_or_else(|| bad("no backend.loopback.arm_q (the pose the loopback arm stands in)".into()))?;
        let q: Vec<f64> = q
            .as_array()
            .map(|a| a.iter().filter_map(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64))).collect())
            .unwrap_or_default();
        if q.len() != ARM_DOF || q.iter().any(|x| !x.is_finite()) {
            return Err(bad(format!("backend.loopback.arm_q: expected {ARM_DOF} finite joint angles in rad")));
        }
        let mut arm_q = [0.0; ARM_DOF];
        arm_q.copy_from_slice(&q);
        Ok(LoopbackBackend::new(HardwareInfo::from_config(cfg), params, arm_q))
    }

    /// The chair's velocity now (forward m/s, yaw rad/s): what the last command asked for.
    pub fn eta(&self) -> [f64; 2] {
        let e = self.params.eta_from_wheel_rates(self.wheel_rates[0], self.wheel_rates[1]);
        [e[0], e[1]]
    }
}

impl Backend for LoopbackBackend {
    fn read(&mut self, s: &mut SensorFrame, input: &mut InputFrame) -> std::result::Result<(), BackendError> {
        let stamp = Stamp::at_tick(self.tick, self.period_ns);
        let e = &self.hw.encoders;
        s.stamp = stamp;
        s.encoders =
            EncoderFrame { stamp, counts: [angle_to_counts(self.wheel_angles[0], e, 0), angle_to_counts(self.wheel_angles[1], e, 1)] };
        s.arm = ArmState { stamp, q: self.arm_q, dq: [0.0; ARM_DOF], tau_sensed: self.tau, ..Default::default() };
        s.hand = HandState { stamp, state: self.grasp, ..Default::default() };
        s.head_switch = DigitalInput { stamp, ..Default::default() };
        *input = InputFrame { stamp, ..Default::default() };
        Ok(())
    }

    fn write(&mut self, c: &CommandFrame) -> std::result::Result<(), BackendError> {
        if c.arm.tau.iter().any(|t| !t.is_finite()) {
            return Err(HwError::Rejected { device: "loopback arm", what: "a non-finite torque".into() }.into());
        }
        self.tau = if c.arm.brake != 0 { [0.0; ARM_DOF] } else { c.arm.tau };
        let (u, status) = self.hw.analog_port.volts_to_command(c.analog.volts);
        let stop = c.analog.inhibit != 0 || status.contains(&AnalogStatus::Fault);
        let eta = if stop {
            [0.0; 2]
        } else {
            let m = &self.hw.chair_map;
            let sv = m.shape(u[0]);
            let v = if sv >= 0.0 { sv * m.max_forward } else { sv * m.max_reverse };
            [v, m.shape(u[1]) * m.max_turn * m.turn_scale(v)]
        };
        let w = self.params.wheel_rates_from_eta(&Vector2::new(eta[0], eta[1]));
        self.wheel_rates = [w[0], w[1]];
        self.grasp = match GraspCommand::from_u8(c.hand.grasp) {
            Some(GraspCommand::Close) => GraspState::ClosedEmpty as u8,
            _ => GraspState::Open as u8,
        };
        Ok(())
    }

    fn step(&mut self) {
        let dt = self.period_ns as f64 * 1e-9;
        for k in 0..2 {
            self.wheel_angles[k] += self.wheel_rates[k] * dt;
        }
        self.tick += 1;
    }
}
