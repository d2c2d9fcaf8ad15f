//! The lifecycle every device follows (ros2_control's hardware interface states).

use crate::error::{HwError, Result};

/// Lifecycle states: `Unconfigured --configure--> Inactive --activate--> Active
/// --deactivate--> Inactive`. Reads are allowed when Inactive or Active; writes only when
/// Active (an inactive actuator holds its safe output).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum LifecycleState {
    /// Created, not configured.
    #[default]
    Unconfigured = 0,
    /// Configured, outputs at their safe value.
    Inactive = 1,
    /// Commands are applied.
    Active = 2,
}

/// The lifecycle of a device, shared by every capability trait.
pub trait Lifecycle {
    /// Device name, for errors and status.
    fn name(&self) -> &'static str;
    /// The current state.
    fn state(&self) -> LifecycleState;
    /// Unconfigured → Inactive: check parameters, open the device.
    fn configure(&mut self) -> Result<()>;
    /// Inactive → Active: start applying commands.
    fn activate(&mut self) -> Result<()>;
    /// Active → Inactive: go to the safe output (zero torque, analog neutral).
    fn deactivate(&mut self) -> Result<()>;
}

/// A reusable lifecycle state machine for device implementations.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LifecycleMachine {
    /// Current state.
    pub state: LifecycleState,
}

impl LifecycleMachine {
    /// Transition for `configure`.
    pub fn configure(&mut self, device: &'static str) -> Result<()> {
        match self.state {
            LifecycleState::Unconfigured => {
                self.state = LifecycleState::Inactive;
                Ok(())
            }
            s => Err(HwError::Lifecycle { device, action: "configure", state: s }),
        }
    }
    /// Transition for `activate`.
    pub fn activate(&mut self, device: &'static str) -> Result<()> {
        match self.state {
            LifecycleState::Inactive => {
                self.state = LifecycleState::Active;
                Ok(())
            }
            s => Err(HwError::Lifecycle { device, action: "activate", state: s }),
        }
    }
    /// Transition for `deactivate`.
    pub fn deactivate(&mut self, device: &'static str) -> Result<()> {
        match self.state {
            LifecycleState::Active => {
                self.state = LifecycleState::Inactive;
                Ok(())
            }
            s => Err(HwError::Lifecycle { device, action: "deactivate", state: s }),
        }
    }
    /// Reads need a configured device.
    pub fn check_read(&self, device: &'static str) -> Result<()> {
        match self.state {
            LifecycleState::Unconfigured => Err(HwError::Lifecycle { device, action: "read", state: self.state }),
            LifecycleState::Inactive | LifecycleState::Active => Ok(()),
        }
    }
    /// Writes need an active device.
    pub fn check_write(&self, device: &'static str) -> Result<()> {
        match self.state {
            LifecycleState::Active => Ok(()),
            LifecycleState::Unconfigured | LifecycleState::Inactive => {
                Err(HwError::Lifecycle { device, action: "write", state: self.state })
            }
        }
    }
}
