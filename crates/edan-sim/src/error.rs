//! The one error type of edan-sim.

use thiserror::Error;

/// Errors building or running the simulated world. Scene errors name the file and the key.
#[derive(Debug, Error)]
pub enum SimError {
    /// A scene file could not be read.
    #[error("cannot read scene file {path}: {source}")]
    Io {
        /// Path.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// A scene file is not valid TOML or does not match the schema.
    #[error("scene file {path}: {what}")]
    Parse {
        /// Path.
        path: String,
        /// What serde/toml said (it names the key and the expected type).
        what: String,
    },
    /// A scene value out of its valid range.
    #[error("scene file {path}: key `{key}` = {value}: expected {expected}")]
    Invalid {
        /// Path.
        path: String,
        /// Dotted key.
        key: String,
        /// The value.
        value: String,
        /// What was expected.
        expected: String,
    },
    /// The scene's robot (`robot.urdf`, or the packaged URDF) cannot be read or loaded.
    #[error("the scene's robot (robot.urdf) {path}: {what}")]
    Urdf {
        /// The URDF file.
        path: String,
        /// What failed.
        what: String,
    },
    /// The robot description is unusable for simulation.
    #[error("robot description: {0}")]
    Model(#[from] edan_model::ModelError),
    /// A URDF element the simulator cannot build.
    #[error("URDF link '{link}': {what}")]
    Geometry {
        /// Link.
        link: String,
        /// What is wrong.
        what: String,
    },
    /// An injected fault's specification out of range: `key` is `fault[i].<field>` once the
    /// list it came from is known, `path` the file once that is known.
    #[error("{path}{sep}{key} = {what}", sep = if path.is_empty() { "" } else { ": " })]
    Fault {
        /// The file (empty for text).
        path: String,
        /// The field.
        key: String,
        /// The value and what was expected.
        what: String,
    },
    /// A fault file is not valid TOML or does not match the schema.
    #[error("{path}: {what}")]
    FaultFile {
        /// The file.
        path: String,
        /// What toml or the file system said.
        what: String,
    },
    /// A hardware-level error (lifecycle, command rejected).
    #[error(transparent)]
    Hw(#[from] edan_hw::HwError),
}

/// `Result` with [`SimError`].
pub type Result<T> = std::result::Result<T, SimError>;
