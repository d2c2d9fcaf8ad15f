//! Fixed-size `#[repr(C)]` message payloads, each stamped with the tick and time it
//! belongs to. Plain data only (numbers and fixed arrays, no pointers), so they can be
//! placed in shared memory and sent zero-copy over iceoryx2. Enumerations travel as `u8`
//! codes with checked conversions, so a corrupt byte cannot become an invalid enum.

use iceoryx2::prelude::ZeroCopySend;

/// Arm joints (A0..A7).
pub const ARM_DOF: usize = 8;
/// Largest depth image carried (640×480, the Xtion's VGA mode).
pub const DEPTH_MAX_PIXELS: usize = 640 * 480;

/// When a sample belongs: the control tick and the time in nanoseconds since start
/// (simulated time in lockstep, monotonic clock on hardware).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("edan::Stamp")]
#[repr(C)]
pub struct Stamp {
    /// Control tick (1 kHz).
    pub tick: u64,
    /// Time since start, ns.
    pub time_ns: u64,
}

impl Stamp {
    /// Stamp of tick `k` at `period_ns`.
    pub fn at_tick(tick: u64, period_ns: u64) -> Stamp {
        Stamp { tick, time_ns: tick * period_ns }
    }
    /// Time in seconds.
    pub fn secs(&self) -> f64 {
        self.time_ns as f64 * 1e-9
    }
}

/// Raw wheel encoder counters (wrapping 32-bit), `φ1` right and `φ2` left.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::EncoderFrame")]
#[repr(C)]
pub struct EncoderFrame {
    /// Stamp.
    pub stamp: Stamp,
    /// Counter values.
    pub counts: [u32; 2],
}

/// Volts written to the chair's analog joystick port: axis 0 forward, axis 1 turn (left
/// positive).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::AnalogCommand")]
#[repr(C)]
pub struct AnalogCommand {
    /// Stamp.
    pub stamp: Stamp,
    /// Volts per axis.
    pub volts: [f64; 2],
    /// The power module's inhibit line (1: stop the chair whatever the volts say).
    pub inhibit: u8,
    /// Padding.
    pub reserved: [u8; 7],
}

/// Status bits of the arm.
pub mod arm_status {
    /// Brakes engaged (after a fault or while inactive).
    pub const BRAKED: u32 = 1;
    /// The last command was clamped to the torque limits.
    pub const CLAMPED: u32 = 2;
    /// The last command was rejected (non-finite value).
    pub const REJECTED: u32 = 4;
}

/// Measured arm state: link-side angles, velocities and joint torque sensors.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::ArmState")]
#[repr(C)]
pub struct ArmState {
    /// Stamp.
    pub stamp: Stamp,
    /// Joint angles, rad.
    pub q: [f64; ARM_DOF],
    /// Joint velocities, rad/s.
    pub dq: [f64; ARM_DOF],
    /// Sensed joint torques, N·m.
    pub tau_sensed: [f64; ARM_DOF],
    /// [`arm_status`] bits.
    pub status: u32,
    /// Padding (zero).
    pub reserved: u32,
}

/// Joint torque command, N·m.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::ArmCommand")]
#[repr(C)]
pub struct ArmCommand {
    /// Stamp.
    pub stamp: Stamp,
    /// Joint torques, N·m.
    pub tau: [f64; ARM_DOF],
    /// 1: engage the brakes (the controller is blind: no fresh arm state); 0: run.
    pub brake: u8,
    /// Padding.
    pub reserved: [u8; 7],
}

/// Hand command codes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u8)]
pub enum GraspCommand {
    /// Open the hand.
    #[default]
    Open = 0,
    /// Close the hand (grasp what is between the fingers).
    Close = 1,
}

/// Hand state codes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u8)]
pub enum GraspState {
    /// Open, nothing held.
    #[default]
    Open = 0,
    /// Closed on an object.
    Holding = 1,
    /// Closed on nothing.
    ClosedEmpty = 2,
}

impl GraspCommand {
    /// From a wire byte.
    pub fn from_u8(b: u8) -> Option<Self> {
        match b {
            0 => Some(Self::Open),
            1 => Some(Self::Close),
            _ => None,
        }
    }
}

impl GraspState {
    /// From a wire byte.
    pub fn from_u8(b: u8) -> Option<Self> {
        match b {
            0 => Some(Self::Open),
            1 => Some(Self::Holding),
            2 => Some(Self::ClosedEmpty),
            _ => None,
        }
    }
}

/// Hand command.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::HandCommand")]
#[repr(C)]
pub struct HandCommand {
    /// Stamp.
    pub stamp: Stamp,
    /// [`GraspCommand`] code.
    pub grasp: u8,
    /// Padding (zero).
    pub reserved: [u8; 7],
}

/// Hand state.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::HandState")]
#[repr(C)]
pub struct HandState {
    /// Stamp.
    pub stamp: Stamp,
    /// [`GraspState`] code.
    pub state: u8,
    /// Padding (zero).
    pub reserved: [u8; 7],
}

/// A raw digital input (the head switch), before debouncing.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::DigitalInput")]
#[repr(C)]
pub struct DigitalInput {
    /// Stamp.
    pub stamp: Stamp,
    /// 1 when the contact is closed.
    pub level: u8,
    /// Padding (zero).
    pub reserved: [u8; 7],
}

/// Source of a 3D velocity command.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u8)]
pub enum InputSource {
    /// A 3-axis joystick.
    #[default]
    Joystick = 0,
    /// The EMG interface.
    Emg = 1,
}

/// The 3D velocity input device: three normalized axes in [−1, 1].
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::InputFrame")]
#[repr(C)]
pub struct InputFrame {
    /// Stamp.
    pub stamp: Stamp,
    /// Normalized axes.
    pub axes: [f64; 3],
    /// [`InputSource`] code.
    pub source: u8,
    /// 1 when the device reports a valid reading.
    pub valid: u8,
    /// Padding (zero).
    pub reserved: [u8; 6],
}

/// Pinhole intrinsics of a depth image, pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::Intrinsics")]
#[repr(C)]
pub struct Intrinsics {
    /// Focal length x.
    pub fx: f64,
    /// Focal length y.
    pub fy: f64,
    /// Principal point x.
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
}

impl Intrinsics {
    /// From an image size and horizontal/vertical fields of view (rad).
    pub fn from_fov(width: u32, height: u32, hfov: f64, vfov: f64) -> Intrinsics {
        Intrinsics {
            fx: 0.5 * width as f64 / (0.5 * hfov).tan(),
            fy: 0.5 * height as f64 / (0.5 * vfov).tan(),
            cx: 0.5 * (width as f64 - 1.0),
            cy: 0.5 * (height as f64 - 1.0),
        }
    }
}

/// A depth image (metres along the optical axis z; 0 = no return), row-major, with the
/// pose of the camera's optical frame K in the chair frame C (column-major 4×4).
#[derive(Clone, Debug, PartialEq, ZeroCopySend)]
#[type_name("edan::DepthImage")]
#[repr(C)]
pub struct DepthImage {
    /// Stamp.
    pub stamp: Stamp,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Intrinsics.
    pub intrinsics: Intrinsics,
    /// Pose of K in C, column-major homogeneous matrix.
    pub x_camera_in_chair: [f64; 16],
    /// Depth per pixel, m; only the first `width·height` entries are used.
    pub depth_m: [f32; DEPTH_MAX_PIXELS],
}

impl DepthImage {
    /// A zeroed image on the heap (it is 1.2 MB: never on the stack of a control thread).
    pub fn boxed() -> Box<DepthImage> {
        // SAFETY: every field is a number or an array of numbers, for which all-zero bytes
        // are a valid value (0, 0.0), so the zeroed allocation is a valid `DepthImage`.
        unsafe { Box::<DepthImage>::new_zeroed().assume_init() }
    }

    /// Depth at pixel (u, v), m.
    pub fn at(&self, u: u32, v: u32) -> f32 {
        self.depth_m[(v * self.width + u) as usize]
    }
}

/// Everything the backend measures in one tick, sent to the controller.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::SensorFrame")]
#[repr(C)]
pub struct SensorFrame {
    /// Stamp.
    pub stamp: Stamp,
    /// Wheel encoders.
    pub encoders: EncoderFrame,
    /// Arm.
    pub arm: ArmState,
    /// Hand.
    pub hand: HandState,
    /// Head switch (raw).
    pub head_switch: DigitalInput,
}

/// Everything the controller commands in one tick.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::CommandFrame")]
#[repr(C)]
pub struct CommandFrame {
    /// Stamp.
    pub stamp: Stamp,
    /// Arm torques.
    pub arm: ArmCommand,
    /// Analog port volts.
    pub analog: AnalogCommand,
    /// Hand.
    pub hand: HandCommand,
}

/// What an independent measurement knows of the world and the robot in it: the simulator's
/// state, or on the real robot an external system such as motion capture. Recorded for the
/// run's metrics and for plots; the controller never reads it.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::GroundTruth")]
#[repr(C)]
pub struct GroundTruth {
    /// Stamp.
    pub stamp: Stamp,
    /// Pose of C in the floor frame: x, y (m), θ (rad).
    pub chair: [f64; 3],
    /// Chair forward velocity (m/s) and yaw rate (rad/s).
    pub chair_eta: [f64; 2],
    /// Caster swivel angles β3, β4, rad.
    pub beta: [f64; 2],
    /// End-effector (tcp) position in the floor frame, m.
    pub ee: [f64; 3],
    /// Door opening angle, rad (0 closed).
    pub door_angle: f64,
    /// Handle lever angle, rad (0 at rest).
    pub handle_angle: f64,
    /// Sum of contact force magnitudes between the robot (wheels included) and the world
    /// (walls, door), N.
    pub contact_force: f64,
    /// The part of it between the robot and the door (its leaf and its lever), N.
    pub door_contact_force: f64,
    /// The part of that between the hand (the last arm body: flange and hand) and the door, N.
    pub hand_door_contact_force: f64,
    /// Force the hand transmits to the handle through the grasp, N (0 when not holding).
    pub hand_force: f64,
    /// Signed distance of C beyond the closed door's plane in the push direction, m (0
    /// without a door).
    pub chair_past_door: f64,
    /// Latch engaged (1) or not (0).
    pub latched: u8,
    /// Padding (zero).
    pub reserved: [u8; 7],
    /// Smallest signed distance between the arm and the person in the seat, m (+∞ with
    /// nobody in it; NaN in recordings made before the seated body existed).
    pub user_distance: f64,
    /// Sum of contact force magnitudes between the arm and the person, N.
    pub user_contact_force: f64,
    /// Sum of contact force magnitudes between the arm and the chair's own volumes, N.
    pub chair_contact_force: f64,
    /// Torque the hand transmits to the handle through the grasp, across the lever, N·m (0
    /// when not holding; NaN in recordings made before the grasp carried torque).
    pub hand_torque: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_plain<T: Copy + Send + Sync + 'static>() {}

    #[test]
    fn payloads_are_plain_fixed_size_data() {
        assert_plain::<SensorFrame>();
        assert_plain::<CommandFrame>();
        assert_plain::<InputFrame>();
        // Sizes are part of the wire format: a change here is a protocol change.
        assert_eq!(std::mem::size_of::<Stamp>(), 16);
        assert_eq!(std::mem::size_of::<ArmState>(), 16 + 3 * 64 + 8);
        assert_eq!(std::mem::size_of::<SensorFrame>(), 16 + 24 + 216 + 24 + 24);
        // Arm: torques + brake flag; analog: volts + inhibit line; hand.
        assert_eq!(std::mem::size_of::<CommandFrame>(), 16 + 88 + 40 + 24);
        assert_eq!(std::mem::size_of::<DepthImage>(), 16 + 8 + 32 + 128 + 4 * DEPTH_MAX_PIXELS);
    }

    #[test]
    fn enum_codes_are_checked() {
        assert_eq!(GraspCommand::from_u8(1), Some(GraspCommand::Close));
        assert_eq!(GraspCommand::from_u8(7), None);
        assert_eq!(GraspState::from_u8(2), Some(GraspState::ClosedEmpty));
        assert_eq!(GraspState::from_u8(255), None);
    }

    #[test]
    fn boxed_depth_image_is_zeroed() {
        let d = DepthImage::boxed();
        assert!(d.depth_m.iter().all(|x| *x == 0.0));
        let k = Intrinsics::from_fov(320, 240, 58f64.to_radians(), 45f64.to_radians());
        assert!((k.fx - 288.6).abs() < 0.5 && (k.cx - 159.5).abs() < 1e-12);
    }
}
