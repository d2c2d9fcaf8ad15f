//! The simulated EDAN and its world, on Rapier (rapier3d-f64), behind the same hardware
//! traits a real driver implements.
//!
//! The robot's articulated dynamics are edan-model's ([`dynamics`]: RK4 on CRBA and the
//! sparse factor of the joint-space inertia, joint friction, brakes and limits as impulses),
//! built from `assets/edan.urdf` with the same body structure the controller's model has, so
//! the two agree on every mass and frame by construction and disagree only where physics does.
//! The world (floor, walls, door leaf and lever, their joints) is Rapier's; the robot is in it
//! as kinematic bodies carrying its colliders ([`robot`]), and robot–world contacts are
//! compliant forces applied to both sides ([`contact`]). The tests check it against physics
//! and other simulators: Pinocchio's forward dynamics, MuJoCo's RK4 on the same swing, energy
//! of a conservative swing, limit impacts, statics of a door resting on the chair, odometry.

#![warn(missing_docs)]

pub mod arm_bench;
pub mod backend;
pub mod camera;
pub mod contact;
pub mod convert;
pub mod door;
pub mod dynamics;
pub mod error;
pub mod faults;
pub mod plant;
pub mod power_module;
pub mod rng;
pub mod robot;
pub mod scene;
pub mod tyre;
pub mod world;

pub use error::{Result, SimError};
/// The Rapier crate this simulator is built on (for tests and tools that poke the world).
pub use rapier3d_f64 as rapier;
