//! The simulated EDAN and its world on Rapier, behind the same traits as real drivers.
//!
//! Not written yet: this crate is filled by the simulation issue (rapier3d-f64).
