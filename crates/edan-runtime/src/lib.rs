//! EDAN's runtime: the composed controller, the tick executor and its iceoryx2 services,
//! MCAP recording, replay and report, and scenarios. The `edan` binary (edan-cli) and the
//! Python bindings are thin layers over it.

#![warn(missing_docs)]

pub mod access;
pub mod backend;
pub mod cdr;
pub mod config;
pub mod controller;
pub mod daemon;
pub mod executor;
pub mod messages;
pub mod metrics;
pub mod record;
pub mod replay;
pub mod scenario;
pub mod services;
pub mod sim_process;
pub mod soak;
pub mod sweep;
pub mod viz;

pub use config::EdanConfig;
pub use controller::{Controller, HardwareInfo};
pub use messages::*;
