//! The one error type of edan-runtime: what went wrong, and where (file, key, service,
//! namespace), so a caller can tell a busy namespace from a bad file from a device gone.

use crate::backend::BackendError;
use crate::config::ConfigError;
use crate::record::RecordError;

/// Errors of the robot program.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The configuration file (or a recorded one) is unreadable or invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The URDF could not be loaded into a model.
    #[error("{file}: {source}")]
    Model {
        /// The URDF file (or "recorded URDF").
        file: String,
        /// What the model loader said.
        source: edan_model::ModelError,
    },
    /// The robot description does not fit the controller.
    #[error("{file}: {what}")]
    Robot {
        /// The URDF file (or "recorded URDF").
        file: String,
        /// What does not fit.
        what: String,
    },
    /// An iceoryx2 service, port or node could not be made or listed.
    #[error("{what}: {cause}")]
    Ipc {
        /// What was being made (service and topic).
        what: String,
        /// iceoryx2's error.
        cause: String,
    },
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// Recording failed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A recording cannot be read or does not say what replay needs.
    #[error("{path}: {what}")]
    Recording {
        /// File (or a name for bytes).
        path: String,
        /// What is wrong.
        what: String,
    },
    /// The backend failed.
    #[error(transparent)]
    Backend(#[from] BackendError),
    /// Another daemon runs on the namespace.
    #[error(
        "a daemon is already running on namespace '{namespace}' (pid {pid}): stop it with `edan shutdown --namespace {namespace}` or choose another namespace"
    )]
    AlreadyRunning {
        /// Namespace.
        namespace: String,
        /// Its process.
        pid: u32,
    },
    /// The daemon's key file could not be made or read.
    #[error("{path}: {what}")]
    Access {
        /// Key file.
        path: String,
        /// What failed.
        what: String,
    },
    /// The control laws refused their configuration or a task.
    #[error(transparent)]
    Control(#[from] edan_control::Error),
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
