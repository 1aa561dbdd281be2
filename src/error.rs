//! Errors that reach the user.
//!
//! Every error says *where* (file and line when there is one), *what* was expected, and, when the
//! cause is a parameter, which value would work. The CLI prints them to stderr and exits non-zero.

use std::path::{Path, PathBuf};

/// The crate-wide error type.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Malformed input at a known place in a file.
    #[error("{}:{line}: {msg}", path.display())]
    Parse {
        path: PathBuf,
        line: u64,
        msg: String,
    },
    /// The operating system refused a read or write.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A parameter outside the range where the method is defined or stable. The message names the
    /// parameter, its value, the limit and the fix.
    #[error("{0}")]
    Param(String),
    /// A geometric impossibility: a cell that is not a cell, particles that cannot be placed.
    #[error("{0}")]
    Geometry(String),
    /// An external program (LAMMPS) failed or is missing.
    #[error("{0}")]
    External(String),
    /// A numerical run left its domain of validity (blow-up, non-finite values).
    #[error("{0}")]
    Unstable(String),
}

/// Shorthand used throughout the crate.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An I/O error attached to the path it concerns.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }

    /// A parse error at `path:line`.
    pub fn parse(path: impl AsRef<Path>, line: u64, msg: impl Into<String>) -> Self {
        Error::Parse {
            path: path.as_ref().to_path_buf(),
            line,
            msg: msg.into(),
        }
    }
}

/// Builds an [`Error::Param`] with `format!` syntax.
#[macro_export]
macro_rules! param_error {
    ($($arg:tt)*) => { $crate::error::Error::Param(format!($($arg)*)) };
}
