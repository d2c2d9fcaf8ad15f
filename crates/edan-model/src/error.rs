//! The one error type of edan-model.

use thiserror::Error;

/// Everything that can go wrong when loading or using a model. Each variant names the
/// element (link, joint, frame) and what was expected.
#[derive(Debug, Error)]
pub enum ModelError {
    /// The URDF file could not be read.
    #[error("cannot read URDF file {path}: {source}")]
    Io {
        /// The path given.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The packaged assets (the default URDF) could not be found.
    #[error(transparent)]
    Assets(#[from] crate::assets::AssetError),
    /// The URDF is not well-formed XML or does not follow the URDF schema.
    #[error("URDF parse error: {0}")]
    Parse(String),
    /// A link is malformed (mass, inertia, geometry).
    #[error("link '{link}': {what}")]
    Link {
        /// Link name.
        link: String,
        /// What is wrong.
        what: String,
    },
    /// A joint is malformed (missing parent/child, axis, limits, type).
    #[error("joint '{joint}': {what}")]
    Joint {
        /// Joint name.
        joint: String,
        /// What is wrong.
        what: String,
    },
    /// The links and joints do not form a tree with one root.
    #[error("kinematic tree: {0}")]
    Tree(String),
    /// A frame or joint name that the model does not have.
    #[error("no {kind} named '{name}' in model '{model}'")]
    UnknownName {
        /// "frame" or "joint".
        kind: &'static str,
        /// The name asked for.
        name: String,
        /// The model's name.
        model: String,
    },
    /// A vector or matrix of the wrong size was given.
    #[error("{what}: expected length {expected}, got {got}")]
    Dimension {
        /// Which argument.
        what: String,
        /// Expected size.
        expected: usize,
        /// Size given.
        got: usize,
    },
    /// A matrix that must be positive definite is not (a degenerate inertia).
    #[error("{0}")]
    Singular(&'static str),
    /// A parameter out of its valid range.
    #[error("invalid parameter {name}: {what}")]
    Parameter {
        /// Parameter name.
        name: String,
        /// What is wrong.
        what: String,
    },
}

/// `Result` with [`ModelError`].
pub type Result<T> = std::result::Result<T, ModelError>;
