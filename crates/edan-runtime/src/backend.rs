//! What the tick executor needs from hardware: read a sensor frame and the input device,
//! write a command frame, advance one period, and a depth camera's images — behind one
//! trait, so a hardware driver, the simulator in this process or in another and the
//! loopback backend are interchangeable. The trait names devices only: what a simulator
//! knows beyond them (ground truth) reaches the recorder through the caller, never through
//! the controller's interface (see [`crate::executor::TruthFn`]).

use edan_hw::{CommandFrame, DepthImage, HwError, InputFrame, SensorFrame};

/// Why a backend read or write failed.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// A device refused the call or reports a fault.
    #[error(transparent)]
    Device(#[from] HwError),
    /// The link to the process behind the devices failed or timed out (the devices may be
    /// fine; the frame is late or lost).
    #[error("{peer}: {what}")]
    Link {
        /// Who is on the other side (process and namespace).
        peer: String,
        /// What happened.
        what: String,
    },
    /// The process behind the devices is gone: every later call fails at once.
    #[error("{peer}: {what} (the process is gone)")]
    Gone {
        /// Who was on the other side.
        peer: String,
        /// The last failure.
        what: String,
    },
}

/// What a backend says about its depth camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraInfo {
    /// Frame rate, Hz.
    pub rate_hz: f64,
}

/// A backend of the tick executor: the robot's devices.
pub trait Backend {
    /// This tick's sensor frame and input-device frame.
    fn read(&mut self, sensor: &mut SensorFrame, input: &mut InputFrame) -> Result<(), BackendError>;
    /// Write the tick's command.
    fn write(&mut self, cmd: &CommandFrame) -> Result<(), BackendError>;
    /// Advance one control period: a simulator steps its world; hardware, which advances by
    /// itself, does nothing.
    fn step(&mut self) {}
    /// The depth camera, if the robot has one.
    fn camera(&self) -> Option<CameraInfo> {
        None
    }
    /// Whether a new depth image is ready (a driver: a frame has arrived; a simulator: one
    /// is due at this tick), so the caller loans an image buffer only then.
    fn depth_ready(&self) -> bool {
        false
    }
    /// Read the ready depth image into `out`; false when none is ready.
    fn read_depth(&mut self, _out: &mut DepthImage) -> Result<bool, BackendError> {
        Ok(false)
    }
    /// Whether the devices publish their sensor frames and the commands themselves (a
    /// backend in another process on the same services); the daemon publishes them otherwise.
    fn publishes_frames(&self) -> bool {
        false
    }
}
