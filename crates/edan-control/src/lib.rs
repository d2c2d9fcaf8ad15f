//! EDAN's control laws, each a plain struct: a documented `Config`, its state, and an update
//! that takes time as an input (no I/O, clocks or allocation), following ros2_controllers'
//! admittance rule and rapier's PID controller in shape.

#![warn(missing_docs)]

pub mod admittance;
pub mod boundaries;
pub mod config;
pub mod contact;
pub mod error;
pub mod estimation;
pub mod impedance;
pub mod manual;
pub mod observer;
pub mod perception;
pub mod protection;
pub mod safety;
pub mod task;
pub mod velocity_control;

pub use admittance::{Admittance, AdmittanceConfig};
pub use boundaries::{BoundaryConfig, h1, h2, platform_wrench};
pub use config::{ConfigError, ControlConfig, FollowingConfig};
pub use contact::{ContactCheck, ContactConfig, ContactMonitor};
pub use error::{Error, Result};
pub use estimation::WheelVelocity;
pub use impedance::{ImpedanceConfig, ImpedanceTarget, WholeBodyImpedance};
pub use manual::{ManualCommand, ManualConfig, ManualMode, ManualTarget, integrate_target};
pub use observer::{FollowingMap, MomentumObserver};
pub use perception::{DoorDetection, DoorFrames, DoorModel, HingeSide, PerceptionConfig, PerceptionError, Pinhole, detect_door};
pub use protection::{Protection, ProtectionConfig, ProtectionError, ProtectionOutput, Proximity};
pub use safety::{FaultReason, FilterOutcome, PlatformCheck, SafetyConfig, SafetyFilter, Source, Supervisor, SupervisorConfig};
pub use task::{Condition, Grasp, HandSpec, OrientSpec, Outcome, PlatformCmd, TaskInput, TaskOutput, TaskRun, TaskSpec};
pub use velocity_control::{PiGains, VelocityControlConfig, VelocityController};
