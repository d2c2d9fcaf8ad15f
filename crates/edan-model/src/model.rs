//! The immutable kinematic tree: joints, bodies, frames (Pinocchio's `Model`).

use crate::error::{ModelError, Result};
use crate::spatial::{Inertia, Se3};
use nalgebra::Vector3;

/// Index of a joint in [`Model::joints`]; 0 is the universe (the fixed root body).
pub type JointIndex = usize;
/// Index of a frame in [`Model::frames`].
pub type FrameIndex = usize;

/// The motion a one-degree-of-freedom joint allows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about `axis` by `q` rad (URDF `revolute` and `continuous`).
    Revolute,
    /// Translation along `axis` by `q` m (URDF `prismatic`).
    Prismatic,
}

/// A movable joint. Joint `i` moves body `i`; its velocity index is `i - 1`.
#[derive(Clone, Debug)]
pub struct Joint {
    /// Name (from the URDF, or `root_x`/`root_y`/`root_theta` for the planar root).
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// The parent joint (0 for the universe).
    pub parent: JointIndex,
    /// Pose of this joint's frame at `q = 0` in the parent joint's frame.
    pub placement: Se3,
    /// Unit axis, in this joint's frame.
    pub axis: Vector3<f64>,
    /// Lower position limit (rad or m; −∞ when unbounded).
    pub lower: f64,
    /// Upper position limit (rad or m; +∞ when unbounded).
    pub upper: f64,
    /// Velocity limit (rad/s or m/s; +∞ when not given).
    pub velocity_limit: f64,
    /// Effort limit (N·m or N; +∞ when not given).
    pub effort_limit: f64,
}

/// What a frame stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameKind {
    /// A URDF link's frame.
    Link,
    /// A URDF joint's frame (movable, fixed, or locked), or a virtual root joint.
    Joint,
}

/// An operational frame rigidly attached to a joint's body.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Name (the URDF link or joint name).
    pub name: String,
    /// Link or joint.
    pub kind: FrameKind,
    /// The joint whose body carries this frame (0 = the fixed root).
    pub parent: JointIndex,
    /// Pose of the frame in the parent joint's frame.
    pub placement: Se3,
}

/// How the URDF's root link is attached to the world.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RootJoint {
    /// The root link is the world (an arm on a fixed base, or the chair's frame C).
    #[default]
    Fixed,
    /// The root link moves in the horizontal plane: virtual joints `root_x`, `root_y`
    /// (prismatic along world x, y) and `root_theta` (revolute about z), massless, in this
    /// order, so that their velocities are `ξ̇ = (ẋ, ẏ, θ̇)` of paper Eq. (4).
    Planar,
}

/// Options for loading a URDF into a [`Model`].
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// How the root link is attached.
    pub root_joint: RootJoint,
    /// Movable joints to lock at zero (they become fixed joints). Each must exist and be
    /// movable.
    pub lock_joints: Vec<String>,
}

/// The immutable robot model: a tree of one-degree-of-freedom joints in depth-first order
/// (a parent's index is always smaller than its children's), each carrying a body.
#[derive(Clone, Debug)]
pub struct Model {
    /// Robot name.
    pub name: String,
    /// Joints; index 0 is the universe placeholder.
    pub joints: Vec<Joint>,
    /// Inertia of body `i` (the links rigidly attached to joint `i`), in joint `i`'s frame.
    /// Index 0 is the fixed root body (it does not enter the dynamics).
    pub inertias: Vec<Inertia>,
    /// Operational frames (every link and joint of the URDF).
    pub frames: Vec<Frame>,
    /// Gravity acceleration in the world frame, m/s².
    pub gravity: Vector3<f64>,
    /// How the root is attached.
    pub root_joint: RootJoint,
    /// Name of the URDF's root link.
    pub root_link: String,
    /// The links' collision primitives, each in its body's frame (distance checks; see
    /// [`crate::body`]).
    pub collision: Vec<crate::body::BodyVolume>,
    /// Links with collision geometry the distance checks cannot use (meshes), by name.
    pub collision_skipped: Vec<String>,
}

impl Model {
    /// Number of velocity (and configuration) coordinates.
    #[inline]
    pub fn nv(&self) -> usize {
        self.joints.len() - 1
    }

    /// Index of the joint named `name`.
    pub fn joint_id(&self, name: &str) -> Result<JointIndex> {
        self.joints.iter().skip(1).position(|j| j.name == name).map(|p| p + 1).ok_or_else(|| ModelError::UnknownName {
            kind: "joint",
            name: name.into(),
            model: self.name.clone(),
        })
    }

    /// Index of the frame named `name` (links first, then joints, as in URDF order).
    pub fn frame_id(&self, name: &str) -> Result<FrameIndex> {
        self.frames
            .iter()
            .position(|f| f.name == name && f.kind == FrameKind::Link)
            .or_else(|| self.frames.iter().position(|f| f.name == name))
            .ok_or_else(|| ModelError::UnknownName { kind: "frame", name: name.into(), model: self.name.clone() })
    }

    /// Lower position limits, one per velocity index.
    pub fn lower_limits(&self) -> Vec<f64> {
        self.joints.iter().skip(1).map(|j| j.lower).collect()
    }

    /// Upper position limits, one per velocity index.
    pub fn upper_limits(&self) -> Vec<f64> {
        self.joints.iter().skip(1).map(|j| j.upper).collect()
    }

    /// True when joint `anc` is `j` or one of its ancestors.
    #[inline]
    pub fn supports(&self, anc: JointIndex, mut j: JointIndex) -> bool {
        while j > anc {
            j = self.joints[j].parent;
        }
        j == anc
    }

    /// Total mass of all bodies, including the fixed root body, kg.
    pub fn total_mass(&self) -> f64 {
        self.inertias.iter().map(|i| i.mass).sum()
    }

    /// Check that a vector has `nv` entries (setup-time check; tick code uses `debug_assert`).
    pub fn check_len(&self, what: &str, got: usize) -> Result<()> {
        if got != self.nv() {
            return Err(ModelError::Dimension { what: what.into(), expected: self.nv(), got });
        }
        Ok(())
    }
}
