//! The error type of the shared crate: one enum, each variant naming the thing that failed.

use std::path::PathBuf;

/// Errors raised by the shared crate.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A configuration value is out of range; names the field, its value and the rule.
    #[error("{field} = {value}: {expected}")]
    Config {
        /// Dotted path of the field, as written in the TOML file (`orca.radius`).
        field: &'static str,
        /// The offending value, as text.
        value: String,
        /// What was expected instead.
        expected: &'static str,
    },
    /// A `--set KEY=VALUE` override could not be applied.
    #[error("--set {key}: {message}")]
    Override {
        /// The key (or the keys, when the result as a whole was refused).
        key: String,
        /// Why.
        message: String,
    },
    /// A configuration file could not be parsed.
    #[error("cannot parse config {path}: {message}")]
    ConfigParse {
        /// The file (or `<inline>`).
        path: PathBuf,
        /// The parser's explanation, with line and column.
        message: String,
    },
    /// A point file is malformed.
    #[error("point file {path}: {message}")]
    Points {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// Drones could not be paired with target points.
    #[error("assigning drones to {origin}: {source}")]
    Assign {
        /// The target, as the show names it.
        origin: String,
        /// Why.
        #[source]
        source: crate::assign::AssignError,
    },
    /// A file could not be read or written.
    #[error("{action} {path}: {source}")]
    Io {
        /// What was being done (`reading`, `writing`).
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// An iceoryx2 operation failed.
    #[error("iceoryx2: {what}: {detail}")]
    Ipc {
        /// The operation (`open service genswarms/run/state`).
        what: String,
        /// iceoryx2's error, formatted.
        detail: String,
    },
    /// A received frame is inconsistent (its header and payload disagree).
    #[error("malformed frame on {topic}: {message}")]
    Frame {
        /// The topic it arrived on.
        topic: &'static str,
        /// What is inconsistent.
        message: String,
    },
}

/// Result alias of the shared crate.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Wraps an iceoryx2 error with the operation that raised it.
    pub fn ipc(what: impl Into<String>, detail: impl std::fmt::Debug) -> Self {
        Error::Ipc {
            what: what.into(),
            detail: format!("{detail:?}"),
        }
    }
}
