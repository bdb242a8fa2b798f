//! The crate's error type. Every variant quotes the offending value, so the binary can report
//! it in one line that names the field, the value and what was expected.

use std::path::PathBuf;

/// Errors returned by the library. Physics kernels are infallible; errors arise only at the
/// boundaries: parameter validation, files and the store.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A parameter is outside its valid range.
    #[error("{name} = {value}: expected {expected}")]
    InvalidParameter {
        /// The parameter's name, as spelled on the command line and in files; list entries
        /// carry their 0-based index (`sieves_mm[3]`).
        name: String,
        /// The offending value, with its unit.
        value: String,
        /// What a valid value looks like.
        expected: String,
    },
    /// A file's content could not be understood.
    #[error("{}:{line}: {message}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// The 1-based line (0 if unknown).
        line: usize,
        /// What was wrong.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file involved.
        path: PathBuf,
        /// The underlying error.
        /// (Not a `source`: the message already says it, and error chains would repeat it.)
        cause: std::io::Error,
    },
    /// Reading or writing a Parquet table failed.
    #[error("{}: parquet: {message}", path.display())]
    Parquet {
        /// The file involved.
        path: PathBuf,
        /// The library's message.
        message: String,
    },
    /// Encoding a PNG picture failed.
    #[error("{}: png: {message}", path.display())]
    Png {
        /// The file involved.
        path: PathBuf,
        /// The encoder's message.
        message: String,
    },
    /// The catalog database failed.
    #[error("catalog: {0}")]
    Sqlite(#[from] rusqlite::Error),
    /// No object has this id or prefix.
    #[error("id {0}: no object with this id or prefix in the store")]
    NotFound(String),
    /// An id prefix matches several objects.
    #[error("id {prefix}: ambiguous prefix, matches {count} objects; give more characters")]
    Ambiguous {
        /// The prefix given.
        prefix: String,
        /// How many objects it matches.
        count: usize,
    },
    /// A simulation became unstable (NaN, or particles moving too far per step).
    #[error("unstable: {0}")]
    Unstable(String),
    /// The store is not in the state an operation needs.
    #[error("store: {0}")]
    Store(String),
    /// The cluster's scheduler is missing or refused a job.
    #[error("slurm: {0}")]
    Cluster(String),
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An [`Error::InvalidParameter`] for `name`, whose value is `value`, with `expected` saying
    /// what a valid value is.
    pub fn invalid(name: impl Into<String>, value: impl ToString, expected: impl ToString) -> Self {
        Self::InvalidParameter { name: name.into(), value: value.to_string(), expected: expected.to_string() }
    }

    /// An [`Error::InvalidParameter`] for entry `index` (0-based) of the list `name`.
    pub fn invalid_at(name: &str, index: usize, value: impl ToString, expected: impl ToString) -> Self {
        Self::invalid(format!("{name}[{index}]"), value, expected)
    }

    /// Whether this error is a full disk.
    pub(crate) fn is_disk_full(&self) -> bool {
        match self {
            Self::Io { cause, .. } => {
                cause.kind() == std::io::ErrorKind::StorageFull || cause.raw_os_error() == Some(28)
            }
            Self::Sqlite(e) => e.sqlite_error_code() == Some(rusqlite::ErrorCode::DiskFull),
            Self::Parquet { message, .. } => message.contains("No space left"),
            _ => false,
        }
    }

    /// This error, met while storing object `id`, as one line that says nothing was stored
    /// (and that the disk is full, when it is).
    pub(crate) fn on_write(self, id: &str) -> Self {
        let why = if self.is_disk_full() { " because the disk is full" } else { "" };
        Self::Store(format!(
            "storing object {} failed{why}: {self}; nothing was stored",
            &id[..id.len().min(12)]
        ))
    }

    /// This error, met while merging `source` into a store, as one line that says nothing of
    /// it was merged (and that the disk is full, when it is).
    pub(crate) fn on_merge(self, source: &std::path::Path) -> Self {
        let why = if self.is_disk_full() { " because the disk is full" } else { "" };
        Self::Store(format!(
            "merging {} failed{why}: {self}; nothing of it was merged, the store is as it was",
            source.display()
        ))
    }

    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), cause: source }
    }
}
