//! EDAN's runtime: the robot program that would run on the real EDAN. The composed
//! controller, the tick executor, the daemon with its iceoryx2 services, MCAP recording
//! and bit-exact replay, configuration and access. It knows the robot's devices only
//! through the [`backend::Backend`] trait and the robot only through its configuration and
//! URDF: no simulator, no scene. A hardware driver, the simulator (edan-scenario builds it)
//! and the [`loopback::LoopbackBackend`] plug in from the caller. The `edan` binary
//! (edan-cli) and the Python bindings are thin layers over it.

#![warn(missing_docs)]

pub mod access;
pub mod backend;
pub mod cdr;
pub mod config;
pub mod controller;
pub mod daemon;
pub mod error;
pub mod executor;
pub mod live;
pub mod loopback;
pub mod messages;
pub mod perception;
pub mod record;
pub mod replay;
pub mod ros2;
pub mod services;
pub mod viz;

pub use config::EdanConfig;
pub use controller::{Controller, HardwareInfo};
pub use error::{Error, Result};
pub use messages::*;
