//! The one error type of edan-scenario.

/// Errors of scenario runs and the simulated backends.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A scenario file is unreadable or invalid: the file, the key, what was expected.
    #[error("{path}: {what}")]
    Scenario {
        /// File (or a name for text).
        path: String,
        /// Key and expectation.
        what: String,
    },
    /// The simulator refused its scene or a fault.
    #[error(transparent)]
    Sim(#[from] edan_sim::SimError),
    /// The robot program failed (configuration, recording, services).
    #[error(transparent)]
    Runtime(#[from] edan_runtime::Error),
    /// The simulator failed during a run.
    #[error("the simulator failed {count} times during the run; the last: {last}")]
    Backend {
        /// Failures.
        count: u64,
        /// The last one.
        last: String,
    },
    /// A sweep variation could not be made or run.
    #[error("sweep: {what}")]
    Sweep {
        /// What.
        what: String,
    },
}

impl From<edan_runtime::config::ConfigError> for Error {
    fn from(e: edan_runtime::config::ConfigError) -> Error {
        Error::Runtime(e.into())
    }
}

impl From<edan_runtime::backend::BackendError> for Error {
    fn from(e: edan_runtime::backend::BackendError) -> Error {
        Error::Runtime(e.into())
    }
}

impl From<edan_runtime::record::RecordError> for Error {
    fn from(e: edan_runtime::record::RecordError) -> Error {
        Error::Runtime(e.into())
    }
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
