//! Names of EDAN's joints and frames in `assets/edan.urdf`, and the load options of its two
//! models. Numbers live in the URDF; only identifiers are here.

use crate::model::{LoadOptions, RootJoint};

/// Arm joints A0..A7, in chain order (the manipulator coordinates `q_m` of Eq. (3)).
pub const ARM_JOINTS: [&str; 8] =
    ["arm_joint_0", "arm_joint_1", "arm_joint_2", "arm_joint_3", "arm_joint_4", "arm_joint_5", "arm_joint_6", "arm_joint_7"];
/// Right drive wheel, `φ1` (the wheel whose faster rotation turns the chair left).
pub const WHEEL_1: &str = "wheel_right_joint";
/// Left drive wheel, `φ2`.
pub const WHEEL_2: &str = "wheel_left_joint";
/// Right caster swivel `β3` and wheel `φ3`.
pub const CASTER_3: (&str, &str) = ("caster_right_swivel_joint", "caster_right_wheel_joint");
/// Left caster swivel `β4` and wheel `φ4`.
pub const CASTER_4: (&str, &str) = ("caster_left_swivel_joint", "caster_left_wheel_joint");
/// Palm/tool frame E (end-effector of Eq. (5), Eq. (7), Eq. (19)).
pub const FRAME_EE: &str = "tcp";
/// Elbow frame (Eq. (20)).
pub const FRAME_ELBOW: &str = "elbow";
/// Arm mount, the manipulator base frame W of Eq. (21), Eq. (22), Eq. (23), Eq. (24).
pub const FRAME_ARM_BASE: &str = "arm_mount";
/// Chair frame C.
pub const FRAME_CHAIR: &str = "base_link";
/// Camera optical frame K.
pub const FRAME_CAMERA: &str = "camera_optical";
/// Seat/user frame.
pub const FRAME_USER: &str = "user";
/// Hand link (the rigid load on the flange).
pub const FRAME_HAND: &str = "hand";

/// The arm model: fixed root at the chair frame C, wheels and casters locked, so its 8
/// coordinates are A0..A7.
pub fn arm_options() -> LoadOptions {
    LoadOptions {
        root_joint: RootJoint::Fixed,
        lock_joints: [WHEEL_1, WHEEL_2, CASTER_3.0, CASTER_3.1, CASTER_4.0, CASTER_4.1].iter().map(|s| s.to_string()).collect(),
    }
}

/// The whole-body model: planar root, every joint free (17 coordinates, the `y` of Eq. (3)
/// up to ordering).
pub fn whole_body_options() -> LoadOptions {
    LoadOptions { root_joint: RootJoint::Planar, lock_joints: Vec::new() }
}

/// Path of the packaged URDF (`edan.urdf` of the packaged assets, [`crate::assets`]).
pub fn default_urdf_path() -> Result<std::path::PathBuf, crate::assets::AssetError> {
    crate::assets::path("edan.urdf")
}
