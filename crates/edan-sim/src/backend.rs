//! The simulated EDAN behind edan-hw's traits: exactly what a real driver provides, with
//! the real devices' raw units and limits — encoder counts, analog-port volts, link-side
//! angles quantized to the encoder resolution, joint torque sensor noise, torque limits
//! (clamped) and non-finite commands (rejected: brakes engage until released).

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
}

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
        }
    }

    /// Advance one control period.
    pub fn step(&mut self) {
        self.sim.arm_tau = if self.braked { [0.0; ARM_DOF] } else { self.applied_tau };
        self.sim.step();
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

    fn brake(&mut self, on: bool) {
        self.braked = on;
        let arm = self.sim.map.arm;
        self.sim.robot.set_brakes(&mut self.sim.world, &arm, on);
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
        let a = [self.sim.joint(self.sim.map.wheels[0]).0, self.sim.joint(self.sim.map.wheels[1]).0];
        Ok(EncoderFrame { stamp: self.stamp(), counts: [angle_to_counts(a[0], &cfg, 0), angle_to_counts(a[1], &cfg, 1)] })
    }
}

impl AnalogPort for SimRobot {
    fn write_analog(&mut self, cmd: &AnalogCommand) -> Result<[AnalogStatus; 2]> {
        self.life.check_write(NAME)?;
        // Volts go on the wire as given: the chair's power module decides (clamps, or
        // faults beyond the band). A NaN on the wire reads as a fault.
        self.sim.analog_volts = cmd.volts;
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
        let res = self.sim.scene.robot.encoder_resolution_deg.to_radians();
        let sigma = self.sim.scene.robot.torque_noise_std;
        let mut s = ArmState { stamp: self.stamp(), status: self.arm_status, ..Default::default() };
        for k in 0..ARM_DOF {
            let (q, dq) = self.sim.joint(self.sim.map.arm[k]);
            s.q[k] = if res > 0.0 { (q / res).round() * res } else { q };
            s.dq[k] = dq;
            let applied = if self.braked { 0.0 } else { self.applied_tau[k] };
            s.tau_sensed[k] = applied + sigma * self.sim.rng.gaussian();
        }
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
        Ok(HandState { stamp: self.stamp(), state: self.sim.grasp as u8, reserved: [0; 7] })
    }
    fn write_hand(&mut self, cmd: &HandCommand) -> Result<WriteReport> {
        self.life.check_write(NAME)?;
        match GraspCommand::from_u8(cmd.grasp) {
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
        Ok(DigitalInput { stamp: self.stamp(), level: self.head_switch as u8, reserved: [0; 7] })
    }
}

impl InputDevice3d for SimRobot {
    fn read_input(&mut self) -> Result<InputFrame> {
        self.life.check_read(NAME)?;
        Ok(InputFrame { stamp: self.stamp(), axes: self.input, source: InputSource::Joystick as u8, valid: 1, reserved: [0; 6] })
    }
}

impl DepthCamera for SimRobot {
    fn read_depth(&mut self, out: &mut DepthImage) -> Result<bool> {
        self.life.check_read(NAME)?;
        Ok(self.sim.render_depth_if_due(out))
    }
}
