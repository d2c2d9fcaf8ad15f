//! EDAN on the simulator: everything that knows a scene. The simulated backends behind
//! edan-runtime's `Backend` trait (in this process, [`sim_backend`]; in its own process,
//! [`sim_process`]), scenarios with a scripted user and expectations ([`scenario`]),
//! seeded sweeps of the door ([`sweep`]), the hour-long soak ([`soak`]), the metrics that
//! need ground truth ([`metrics`]) and the report of a recording ([`report`]), the
//! simulator's room in recordings ([`world_view`]), and the conversion of recordings made
//! before they carried the robot's description ([`legacy`]).
//!
//! The line it draws: the robot program (edan-runtime) is the same one that would run on
//! the real EDAN; this crate replaces its sources and sinks only, and reads ground truth
//! for metrics, never for the controller.

#![warn(missing_docs)]

pub mod calibrate;
pub mod chair_calibration;
pub mod error;
pub mod legacy;
pub mod metrics;
pub mod report;
pub mod scenario;
pub mod sim_backend;
pub mod sim_process;
pub mod soak;
pub mod sweep;
pub mod world_view;

pub use error::{Error, Result};
pub use scenario::{LoadedScenario, RunOutcome};
pub use sim_backend::SimBackend;
