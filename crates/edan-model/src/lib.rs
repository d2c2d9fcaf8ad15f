//! EDAN's kinematics and dynamics.
//!
//! The design follows Pinocchio's Model/Data split: [`Model::from_urdf_file`] validates a
//! URDF and builds an immutable tree of one-degree-of-freedom joints; [`Data::new`]
//! allocates every buffer once; the algorithms are free functions
//! `(&model, &mut data, q, v, ...)` that write named `Data` fields and never allocate, so
//! they can run in a 1 kHz control tick. All spatial quantities use the `[linear; angular]`
//! row order and world-frame recursions (as Pinocchio's world-frame algorithms do), which
//! lets one forward sweep serve the frame Jacobians, `M`, `C` and `g` of a tick
//! ([`compute_all_terms`]).
//!
//! The mobile platform is modelled twice, on purpose: kinematically as the (2,0) platform of
//! paper Eq. (6) with its casters ([`platform`]), which is what odometry and the reduced
//! coordinates need, and dynamically by loading the same URDF with a planar root
//! ([`RootJoint::Planar`]), whose 17 coordinates are the paper's `y` of Eq. (3). The two meet
//! in [`whole_body`], which builds `S` of Eq. (10) and the reduced dynamics of Eq. (11), Eq. (12), Eq. (13), Eq. (14), Eq. (15), Eq. (16), Eq. (17).

#![warn(missing_docs)]

pub mod assets;
pub mod body;
pub mod coriolis;
pub mod crba;
pub mod data;
pub mod edan;
pub mod error;
pub mod forward_dynamics;
pub mod kinematics;
pub mod model;
pub mod platform;
pub mod rnea;
pub mod spatial;
pub mod urdf;
pub mod whole_body;

pub use coriolis::{compute_all_terms, coriolis_matrix};
pub use crba::crba;
pub use data::Data;
pub use error::{ModelError, Result};
pub use forward_dynamics::{factorize_mass, forward_dynamics, mass_inverse_column, mass_matrix_and_bias, solve_mass};
pub use kinematics::{
    ReferenceFrame, compute_frame_jacobian, compute_frame_jacobian_time_variation, forward_kinematics, forward_kinematics_vel,
    frame_velocity, update_frame_placement, update_frame_placements,
};
pub use model::{Frame, FrameIndex, FrameKind, Joint, JointIndex, JointKind, LoadOptions, Model, RootJoint};
pub use rnea::{gravity, nonlinear_effects, rnea};
pub use spatial::{Inertia, Se3, rot_z, wrap_angle};
