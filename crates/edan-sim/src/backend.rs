//! The simulated EDAN behind edan-hw's traits: exactly what a real driver provides, with
//! the real devices' raw units and limits — encoder counts, analog-port volts, link-side
//! angles quantized to the encoder resolution, joint velocities from the motor encoders'
//! differences (filtered), joint torque sensors that measure what the drive transmits (with
//! friction and brakes, and noise), torque limits
//! (clamped) and non-finite commands (rejected: brakes engage until released).

use crate::faults::{FaultKind, Faults, FrozenFrames};
use crate::world::SimWorld;
use edan_hw::units::angle_to_counts;
use edan_hw::*;

/// The simulated robot: a [`SimWorld`] plus device state.
pub struct SimRobot {
    /// The world.
    pub sim: SimWorld,
    life: LifecycleMachine,
    arm_status: u32,
    braked: bool,
    head_switch: bool,
    input: [f64; 3],
    /// Torques the arm applies (after limits), N·m.
    pub applied_tau: [f64; ARM_DOF],
    limits: [f64; ARM_DOF],
    /// Injected faults (none by default).
    pub faults: Faults,
    /// The last frames delivered before a `sensor_stop`.
    last: FrozenFrames,
    /// Brakes engaged by a command's brake flag (not by a rejected command).
    brake_cmd: bool,
    /// Motor-side angle of each arm joint at the last step, quantized (link-side rad).
    motor_prev: [f64; ARM_DOF],
    /// Joint velocity from the motor encoders' differences, low-pass filtered, rad/s.
    dq_est: [f64; ARM_DOF],
}

/// Cut-off of the joint velocity filter, Hz (the drive electronics' differentiating filter).
pub const VELOCITY_FILTER_HZ: f64 = 200.0;

const NAME: &str = "sim EDAN";

impl SimRobot {
    /// Wrap a world; the arm starts braked and the analog port at neutral.
    pub fn new(sim: SimWorld) -> SimRobot {
        let mut limits = [0.0; ARM_DOF];
        for k in 0..ARM_DOF {
            limits[k] = sim.robot.model.joints[sim.map.arm[k]].effort_limit;
        }
        SimRobot {
            sim,
            life: LifecycleMachine::default(),
            arm_status: arm_status::BRAKED,
            braked: true,
            head_switch: false,
            input: [0.0; 3],
            applied_tau: [0.0; ARM_DOF],
            limits,
            faults: Faults::default(),
            last: FrozenFrames::default(),
            brake_cmd: false,
            motor_prev: [0.0; ARM_DOF],
            dq_est: [0.0; ARM_DOF],
        }
        .with_velocity_estimate()
    }

    fn motor_angle(&self, k: usize) -> f64 {
        let res = self.sim.scene.robot.motor_encoder_resolution_deg.to_radians();
        let q = self.sim.joint(self.sim.map.arm[k]).0;
        if res > 0.0 { (q / res).round() * res } else { q }
    }

    fn with_velocity_estimate(mut self) -> SimRobot {
        for k in 0..ARM_DOF {
            self.motor_prev[k] = self.motor_angle(k);
            self.dq_est[k] = self.sim.joint(self.sim.map.arm[k]).1;
        }
        self
    }

    /// The drive's velocity estimate after a step: the motor encoder's difference over the
    /// period, through a first-order low-pass.
    fn update_velocity_estimate(&mut self) {
        let dt = self.sim.scene.sim.dt;
        let a = 1.0 - (-2.0 * std::f64::consts::PI * VELOCITY_FILTER_HZ * dt).exp();
        for k in 0..ARM_DOF {
            let m = self.motor_angle(k);
            let raw = (m - self.motor_prev[k]) / dt;
            self.motor_prev[k] = m;
            self.dq_est[k] += a * (raw - self.dq_est[k]);
        }
    }

    fn tick(&self) -> u64 {
        self.sim.steps
    }

    fn stopped(&self) -> bool {
        self.faults.any(FaultKind::SensorStop, self.tick())
    }

    /// Advance one control period.
    pub fn step(&mut self) {
        self.sim.arm_tau = if self.braked { [0.0; ARM_DOF] } else { self.applied_tau };
        if !self.faults.specs.is_empty() {
            self.apply_world_faults();
        }
        self.sim.step();
        self.update_velocity_estimate();
    }

    /// Stamp of the current tick.
    pub fn stamp(&self) -> Stamp {
        Stamp::at_tick(self.sim.steps, (self.sim.scene.sim.dt * 1e9).round() as u64)
    }

    /// Scripted user input: the head switch contact.
    pub fn set_head_switch(&mut self, closed: bool) {
        self.head_switch = closed;
    }

    /// Scripted user input: the 3D input device's axes (clamped to [−1, 1] like the device).
    pub fn set_input(&mut self, axes: [f64; 3]) {
        for k in 0..3 {
            self.input[k] = if axes[k].is_finite() { axes[k].clamp(-1.0, 1.0) } else { 0.0 };
        }
    }

    /// Faults that act on the world rather than on a signal: tyre friction, the hinge.
    fn apply_world_faults(&mut self) {
        let k = self.tick();
        for w in 0..2 {
            self.sim.tyres.mu_scale[w] = self.faults.active(FaultKind::WheelSlip, w, k).map_or(1.0, |f| f.value.unwrap_or(0.05));
        }
        let jam = self.faults.active(FaultKind::DoorJam, 0, k).map(|f| f.value.unwrap_or(500.0));
        if let Some(d) = &mut self.sim.door {
            match (jam, self.faults.hinge_friction) {
                (Some(f), None) => {
                    self.faults.hinge_friction = Some(d.cfg.hinge_friction);
                    d.set_hinge_friction(&mut self.sim.world, f);
                }
                (None, Some(f0)) => {
                    self.faults.hinge_friction = None;
                    d.set_hinge_friction(&mut self.sim.world, f0);
                }
                _ => {}
            }
        }
        if self.faults.any(FaultKind::GraspLost, k) {
            self.sim.lose_grasp();
        }
    }

    fn brake(&mut self, on: bool) {
        self.braked = on;
        let arm = self.sim.map.arm;
        self.sim.robot.set_brakes(&arm, on);
        if on {
            self.arm_status |= arm_status::BRAKED;
        } else {
            self.arm_status &= !arm_status::BRAKED;
        }
    }
}

impl Lifecycle for SimRobot {
    fn name(&self) -> &'static str {
        NAME
    }
    fn state(&self) -> LifecycleState {
        self.life.state
    }
    fn configure(&mut self) -> Result<()> {
        self.life.configure(NAME)
    }
    fn activate(&mut self) -> Result<()> {
        self.life.activate(NAME)?;
        self.brake(false);
        Ok(())
    }
    fn deactivate(&mut self) -> Result<()> {
        self.life.deactivate(NAME)?;
        self.brake(true);
        self.applied_tau = [0.0; ARM_DOF];
        self.sim.analog_volts = [self.sim.scene.analog_port.reference_volts; 2];
        Ok(())
    }
}

impl WheelEncoders for SimRobot {
    fn read_encoders(&mut self) -> Result<EncoderFrame> {
        self.life.check_read(NAME)?;
        let cfg = self.sim.scene.encoders;
        if self.stopped() {
            return Ok(self.last.encoders);
        }
        if let Some(f) = self.faults.active(FaultKind::SlowTick, 0, self.tick()) {
            std::thread::sleep(std::time::Duration::from_secs_f64(f.value.unwrap_or(3.0) * 1e-3));
        }
        let a = [self.sim.joint(self.sim.map.wheels[0]).0, self.sim.joint(self.sim.map.wheels[1]).0];
        let mut counts = [angle_to_counts(a[0], &cfg, 0), angle_to_counts(a[1], &cfg, 1)];
        let k = self.tick();
        for w in 0..2 {
            if self.faults.active(FaultKind::EncoderStuck, w, k).is_some() {
                counts[w] = *self.faults.stuck_counts[w].get_or_insert(counts[w]);
            } else {
                self.faults.stuck_counts[w] = None;
            }
            if let Some(f) = self.faults.active(FaultKind::EncoderJump, w, k) {
                counts[w] = counts[w].wrapping_add(f.value.unwrap_or(20_000.0) as i64 as u32);
            }
        }
        self.last.encoders = EncoderFrame { stamp: self.stamp(), counts };
        Ok(self.last.encoders)
    }
}

impl AnalogPort for SimRobot {
    fn write_analog(&mut self, cmd: &AnalogCommand) -> Result<[AnalogStatus; 2]> {
        self.life.check_write(NAME)?;
        // Volts go on the wire as given: the chair's power module decides (clamps, or
        // faults beyond the band). A NaN on the wire reads as a fault.
        self.sim.power.inhibit = cmd.inhibit != 0;
        if self.faults.any(FaultKind::AnalogStuck, self.tick()) {
            let v = self.sim.analog_volts;
            self.sim.analog_volts = *self.faults.stuck_volts.get_or_insert(v);
        } else {
            self.faults.stuck_volts = None;
            self.sim.analog_volts = cmd.volts;
        }
        Ok(self.sim.scene.analog_port.volts_to_command(cmd.volts).1)
    }
    fn faulted(&self) -> bool {
        self.sim.power.fault
    }
    fn reset_fault(&mut self) -> Result<()> {
        self.sim.power.reset_fault();
        Ok(())
    }
}

impl TorqueArm for SimRobot {
    fn read_arm(&mut self) -> Result<ArmState> {
        self.life.check_read(NAME)?;
        if self.stopped() {
            return Ok(self.last.arm);
        }
        let res = self.sim.scene.robot.encoder_resolution_deg.to_radians();
        let sigma = self.sim.scene.robot.torque_noise_std;
        let mut s = ArmState { stamp: self.stamp(), status: self.arm_status, ..Default::default() };
        for k in 0..ARM_DOF {
            let (q, _) = self.sim.joint(self.sim.map.arm[k]);
            s.q[k] = if res > 0.0 { (q / res).round() * res } else { q };
            s.dq[k] = self.dq_est[k];
            // The joint torque sensor sits between the drive (motor, gear, brake) and the link:
            // it measures what the drive transmits, the motor's torque plus the gear's
            // friction and the brake's holding torque (external loads and the arm's dynamics
            // reach it through them), with noise.
            let applied = if self.braked { 0.0 } else { self.applied_tau[k] };
            let drive = self.sim.robot.dynamics.drive_tau[self.sim.map.arm[k] - 1];
            // The sensor's own gain and offset error (the plant's; nominal: 1 and 0).
            let (gain, offset) = (self.sim.plant.torque_scale[k], self.sim.plant.torque_offset[k]);
            s.tau_sensed[k] = gain * (applied + drive) + offset + sigma * self.sim.rng.gaussian();
            if let Some(f) = self.faults.active(FaultKind::TorqueSpike, k, self.sim.steps) {
                s.tau_sensed[k] += f.value.unwrap_or(400.0);
            }
            if self.faults.active(FaultKind::TorqueNan, k, self.sim.steps).is_some() {
                s.tau_sensed[k] = f64::NAN;
            }
        }
        self.last.arm = s;
        Ok(s)
    }
    fn write_arm(&mut self, cmd: &ArmCommand) -> Result<WriteReport> {
        self.life.check_write(NAME)?;
        self.arm_status &= !(arm_status::CLAMPED | arm_status::REJECTED);
        if cmd.tau.iter().any(|t| !t.is_finite()) {
            // The LWR refuses a non-finite command and brakes.
            self.arm_status |= arm_status::REJECTED;
            self.applied_tau = [0.0; ARM_DOF];
            self.brake(true);
            return Ok(WriteReport { clamped: false, rejected: true });
        }
        if cmd.brake != 0 {
            // Braked on command; the next command without the flag releases them.
            self.applied_tau = [0.0; ARM_DOF];
            self.brake(true);
            self.brake_cmd = true;
            return Ok(WriteReport::default());
        }
        if self.brake_cmd {
            self.brake_cmd = false;
            self.brake(false);
        }
        let mut clamped = false;
        for k in 0..ARM_DOF {
            let lim = self.limits[k];
            let t = cmd.tau[k].clamp(-lim, lim);
            clamped |= t != cmd.tau[k];
            self.applied_tau[k] = t;
        }
        if clamped {
            self.arm_status |= arm_status::CLAMPED;
        }
        Ok(WriteReport { clamped, rejected: false })
    }
    fn torque_limits(&self) -> [f64; ARM_DOF] {
        self.limits
    }
    fn release_brakes(&mut self) -> Result<()> {
        self.life.check_write(NAME)?;
        self.brake(false);
        Ok(())
    }
}

impl Hand for SimRobot {
    fn read_hand(&mut self) -> Result<HandState> {
        self.life.check_read(NAME)?;
        if self.stopped() {
            return Ok(self.last.hand);
        }
        self.last.hand = HandState { stamp: self.stamp(), state: self.sim.grasp as u8, reserved: [0; 7] };
        Ok(self.last.hand)
    }
    fn write_hand(&mut self, cmd: &HandCommand) -> Result<WriteReport> {
        self.life.check_write(NAME)?;
        match GraspCommand::from_u8(cmd.grasp) {
            Some(GraspCommand::Close) if self.faults.any(FaultKind::GraspLost, self.tick()) => self.sim.lose_grasp(),
            Some(GraspCommand::Close) => self.sim.set_hand(true),
            Some(GraspCommand::Open) => self.sim.set_hand(false),
            None => return Ok(WriteReport { clamped: false, rejected: true }),
        }
        Ok(WriteReport::default())
    }
}

impl HeadSwitch for SimRobot {
    fn read_switch(&mut self) -> Result<DigitalInput> {
        self.life.check_read(NAME)?;
        if self.stopped() {
            return Ok(self.last.switch);
        }
        let k = self.tick();
        let level = if self.faults.any(FaultKind::HeadSwitchBounce, k) {
            // Contact chatter: a level that changes at random from tick to tick.
            (crate::rng::SimRng::new(k ^ 0x9e37_79b9_7f4a_7c15).next_u64() & 1) as u8
        } else {
            self.head_switch as u8
        };
        self.last.switch = DigitalInput { stamp: self.stamp(), level, reserved: [0; 7] };
        Ok(self.last.switch)
    }
}

impl InputDevice3d for SimRobot {
    fn read_input(&mut self) -> Result<InputFrame> {
        self.life.check_read(NAME)?;
        if self.stopped() {
            return Ok(self.last.input);
        }
        self.last.input =
            InputFrame { stamp: self.stamp(), axes: self.input, source: InputSource::Joystick as u8, valid: 1, reserved: [0; 6] };
        Ok(self.last.input)
    }
}

impl DepthCamera for SimRobot {
    fn read_depth(&mut self, out: &mut DepthImage) -> Result<bool> {
        self.life.check_read(NAME)?;
        let k = self.tick();
        if self.faults.any(FaultKind::CameraDrop, k) || self.stopped() {
            return Ok(false);
        }
        let got = self.sim.render_depth_if_due(out);
        if got && self.faults.any(FaultKind::CameraGarbage, k) {
            let mut g = crate::rng::SimRng::new(k);
            let n = (out.width * out.height) as usize;
            for d in out.depth_m[..n].iter_mut() {
                *d = if g.uniform() < 0.1 { f32::NAN } else { (g.uniform() * 10.0) as f32 };
            }
        }
        Ok(got)
    }
}
