//! The simulated EDAN and its world, on Rapier (rapier3d-f64), behind the same hardware
//! traits a real driver implements.
//!
//! The robot is one Rapier multibody built from `assets/edan.urdf` with edan-model's body
//! structure ([`robot`]), so the simulator and the controller's model agree on every mass
//! and frame by construction, and disagree only where physics does (contacts, friction,
//! integration). The tests check that agreement against physics: model gravity torques hold
//! the simulated arm still, the unforced arm conserves energy, odometry matches ground truth.

#![warn(missing_docs)]

pub mod arm_bench;
pub mod contact;
pub mod dynamics;
pub mod backend;
pub mod camera;
pub mod convert;
pub mod door;
pub mod error;
pub mod faults;
pub mod power_module;
pub mod rng;
pub mod robot;
pub mod scene;
pub mod tyre;
pub mod world;

pub use error::{Result, SimError};
/// The Rapier crate this simulator is built on (for tests and tools that poke the world).
pub use rapier3d_f64 as rapier;
