//! Capability traits: what a driver (real or simulated) provides. Every capability is a
//! [`Lifecycle`]; reads return SI or raw-but-stamped payloads, writes report what the
//! device did with the command (applied, clamped, rejected).

use crate::error::Result;
use crate::lifecycle::Lifecycle;
use crate::messages::*;
use crate::units::AnalogStatus;

/// What a device did with a command.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WriteReport {
    /// At least one value was clamped to the device's range.
    pub clamped: bool,
    /// The command was refused (non-finite values); the device went to its safe output.
    pub rejected: bool,
}

/// Wheel encoders φ1 (right), φ2 (left).
pub trait WheelEncoders: Lifecycle {
    /// Latest raw counters.
    fn read_encoders(&mut self) -> Result<EncoderFrame>;
}

/// The wheelchair's analog joystick port.
pub trait AnalogPort: Lifecycle {
    /// Put volts on the port. Per axis: what the power module made of them.
    fn write_analog(&mut self, cmd: &AnalogCommand) -> Result<[AnalogStatus; 2]>;
    /// True while the chair's power module is in its fault stop (until reset).
    fn faulted(&self) -> bool;
    /// Clear a fault stop (the real chair needs its power cycled; the sim takes this).
    fn reset_fault(&mut self) -> Result<()>;
}

/// The torque-controlled arm.
pub trait TorqueArm: Lifecycle {
    /// Measured angles, velocities, torques.
    fn read_arm(&mut self) -> Result<ArmState>;
    /// Joint torque command; values beyond the per-joint limits are clamped, non-finite
    /// commands rejected (brakes engage).
    fn write_arm(&mut self, cmd: &ArmCommand) -> Result<WriteReport>;
    /// Per-joint torque limits, N·m.
    fn torque_limits(&self) -> [f64; ARM_DOF];
    /// Release the brakes after a rejected command.
    fn release_brakes(&mut self) -> Result<()>;
}

/// The hand: grasp and release.
pub trait Hand: Lifecycle {
    /// Grasp state.
    fn read_hand(&mut self) -> Result<HandState>;
    /// Grasp command (an unknown code is rejected).
    fn write_hand(&mut self, cmd: &HandCommand) -> Result<WriteReport>;
}

/// The head switch, raw (debounce with [`crate::Debouncer`]).
pub trait HeadSwitch: Lifecycle {
    /// Raw contact level.
    fn read_switch(&mut self) -> Result<DigitalInput>;
}

/// The 3D velocity input device (joystick or EMG).
pub trait InputDevice3d: Lifecycle {
    /// Latest normalized axes.
    fn read_input(&mut self) -> Result<InputFrame>;
}

/// The RGB-D camera's depth stream.
pub trait DepthCamera: Lifecycle {
    /// Fill `out` with the newest frame if one arrived since the last call (returns true).
    fn read_depth(&mut self, out: &mut DepthImage) -> Result<bool>;
}
