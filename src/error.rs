//! The library's error type.
//!
//! Every error that can reach a user names what it is about (a file, a shot field, an option)
//! and the cause, in one sentence; the CLI prints the whole chain.

use std::path::PathBuf;

/// Errors from reading, writing, validating and rendering.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be opened, read or written.
    /// The cause is part of the message (not a separate `source`), so printing the error
    /// chain names it once.
    #[error("{}: {cause}", path.display())]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    /// A file was read but its content is not a valid image, shot or model.
    #[error("{}: {msg}", path.display())]
    Decode { path: PathBuf, msg: String },
    /// An output could not be encoded and written in its format.
    #[error("{}: {msg}", path.display())]
    Encode { path: PathBuf, msg: String },
    /// A shot file did not parse or did not validate; `line:col` point at the place.
    #[error("{}:{line}:{col}: {msg}", path.display())]
    Shot {
        path: PathBuf,
        line: usize,
        col: usize,
        msg: String,
    },
    /// A parameter (option, shot value, image size) is out of range or inconsistent.
    #[error("{0}")]
    Invalid(String),
    /// A requested size would need more memory than the configured limit allows.
    #[error("{what} of {width}x{height} is too large ({limit})")]
    TooLarge {
        what: String,
        width: u64,
        height: u64,
        /// The limit it breaks, in words.
        limit: String,
    },
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub fn io(path: impl Into<PathBuf>, cause: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            cause,
        }
    }

    pub fn decode(path: impl Into<PathBuf>, msg: impl Into<String>) -> Self {
        Error::Decode {
            path: path.into(),
            msg: msg.into(),
        }
    }

    pub fn encode(path: impl Into<PathBuf>, msg: impl Into<String>) -> Self {
        Error::Encode {
            path: path.into(),
            msg: msg.into(),
        }
    }

    pub fn invalid(msg: impl Into<String>) -> Self {
        Error::Invalid(msg.into())
    }
}
