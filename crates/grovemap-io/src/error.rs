//! The error type of the I/O crate.

use std::path::PathBuf;

/// Everything that can go wrong reading or writing grovemap files.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The operating system refused a read or write.
    #[error("{action} {path}: {source}")]
    Io {
        /// What was being done (`"reading"`, `"writing"`, ...).
        action: &'static str,
        /// The error from the operating system.
        source: std::io::Error,
        /// The file.
        path: PathBuf,
    },
    /// A line of a CSV file could not be understood.
    #[error("{path}:{line}: {message}")]
    Csv {
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        message: String,
        /// The file (`-` for text not read from a file).
        path: PathBuf,
    },
    /// A record (line) of a dataset file could not be understood, or breaks an ordering the
    /// format promises (for example time stamps that go backwards).
    #[error("{path}:{line}: {message}")]
    Record {
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        message: String,
        /// The file.
        path: PathBuf,
    },
    /// A value cannot be drawn or written (for example an empty grid).
    #[error("{what}: {message}")]
    Invalid {
        /// What was being written.
        what: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The PNG encoder failed.
    #[error("encoding PNG {path}: {message}")]
    Png {
        /// The encoder's message.
        message: String,
        /// The file.
        path: PathBuf,
    },
}

/// Shorthand for results of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
