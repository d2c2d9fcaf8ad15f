//! The one error type of edan-control: a refused configuration, task or solver setting,
//! or a failed perception, each naming what was wrong and where.

use crate::config::ConfigError;
use crate::perception::PerceptionError;

/// Errors of the control laws and tasks.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Error {
    /// A control-law configuration value out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A task file is malformed or inconsistent: `origin` names the file (or text), `what`
    /// the key and what was expected.
    #[error("{origin}{sep}{what}", sep = if origin.is_empty() { "" } else { ": " })]
    Task {
        /// The file or text it came from (empty until the caller that knows it fills it in).
        origin: String,
        /// Key and expectation.
        what: String,
    },
    /// The safety filter's solver refused its settings.
    #[error("safety filter: {what}")]
    Safety {
        /// clarabel's message.
        what: String,
    },
    /// No door found in an image.
    #[error(transparent)]
    Perception(#[from] PerceptionError),
}

impl Error {
    /// A task error of `origin`.
    pub fn task(origin: &str, what: impl Into<String>) -> Error {
        Error::Task { origin: origin.into(), what: what.into() }
    }

    /// This error with its task origin set (a task error without one gets `origin`).
    pub fn in_origin(self, origin: &str) -> Error {
        match self {
            Error::Task { origin: o, what } if o.is_empty() => Error::Task { origin: origin.into(), what },
            e => e,
        }
    }
}

impl From<String> for Error {
    /// A task check's message (key = value: expected), origin not yet known.
    fn from(what: String) -> Error {
        Error::Task { origin: String::new(), what }
    }
}

impl From<&str> for Error {
    fn from(what: &str) -> Error {
        Error::Task { origin: String::new(), what: what.into() }
    }
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
