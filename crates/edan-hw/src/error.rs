//! The one error type of edan-hw.

use thiserror::Error;

/// Hardware errors: lifecycle misuse, values outside what a device accepts, device faults.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum HwError {
    /// A call that the device's lifecycle state does not allow.
    #[error("{device}: cannot {action} while {state:?}")]
    Lifecycle {
        /// Device name.
        device: &'static str,
        /// What was asked.
        action: &'static str,
        /// The state it is in.
        state: crate::LifecycleState,
    },
    /// A configuration value out of range.
    #[error("{device}: configuration {key} = {value}: {expected}")]
    Config {
        /// Device name.
        device: &'static str,
        /// The key.
        key: &'static str,
        /// The value given.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// A command the device rejects (non-finite, wrong size).
    #[error("{device}: command rejected: {what}")]
    Rejected {
        /// Device name.
        device: &'static str,
        /// What is wrong.
        what: String,
    },
    /// The device reports a fault.
    #[error("{device}: fault: {what}")]
    Fault {
        /// Device name.
        device: &'static str,
        /// What happened.
        what: String,
    },
}

/// `Result` with [`HwError`].
pub type Result<T> = std::result::Result<T, HwError>;
