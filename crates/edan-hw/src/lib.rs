//! What EDAN's hardware is, independent of whether it is real or simulated.
//!
//! In the spirit of ros2_control's hardware interfaces: capability traits
//! ([`WheelEncoders`], [`AnalogPort`], [`TorqueArm`], [`Hand`], [`HeadSwitch`],
//! [`InputDevice3d`], [`DepthCamera`]) that all follow one [`Lifecycle`]; fixed-size
//! `#[repr(C)]` payloads ([`messages`]) stamped with tick and time, ready for zero-copy
//! shared memory; and [`units`], the one place where raw device units (encoder counts,
//! analog-port volts) become SI and back. A simulated backend implements exactly these
//! traits, so the controller cannot tell it from the real chair.

#![warn(missing_docs)]

pub mod debounce;
pub mod error;
pub mod lifecycle;
pub mod messages;
pub mod traits;
pub mod units;

pub use debounce::{Debouncer, Edge};
pub use error::{HwError, Result};
pub use lifecycle::{Lifecycle, LifecycleMachine, LifecycleState};
pub use messages::*;
pub use traits::*;
pub use units::{AnalogPortConfig, AnalogStatus, ChairInputMap, EncoderConfig, EncoderDecoder};
