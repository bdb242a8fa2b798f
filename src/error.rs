//! The crate's error type. Every variant quotes the offending value, so the binary can report
//! it in one line that names the field, the value and what was expected.

use std::path::PathBuf;

/// Errors returned by the library. Physics kernels are infallible; errors arise only at the
/// boundaries: parameter validation and I/O.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A parameter is outside its valid range.
    #[error("{name} = {value}: expected {expected}")]
    InvalidParameter {
        /// The parameter's name, as spelled on the command line and in config files.
        name: &'static str,
        /// The offending value, with its unit.
        value: String,
        /// What a valid value looks like.
        expected: String,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file involved.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Writing a Parquet table failed.
    #[error("{path}: parquet: {message}")]
    Parquet {
        /// The file involved.
        path: PathBuf,
        /// The writer's message.
        message: String,
    },
    /// Encoding a PNG picture failed.
    #[error("{path}: png: {message}")]
    Png {
        /// The file involved.
        path: PathBuf,
        /// The encoder's message.
        message: String,
    },
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An [`Error::InvalidParameter`] for `name`, whose value is `value`, with `expected` saying
    /// what a valid value is.
    pub fn invalid(name: &'static str, value: impl ToString, expected: impl ToString) -> Self {
        Self::InvalidParameter { name, value: value.to_string(), expected: expected.to_string() }
    }

    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), source }
    }
}
