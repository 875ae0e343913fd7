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
    /// `inner`, with what it happened to: the shot, the frame, what was already written.
    /// The inner error's message is part of this one (not a separate `source`), so printing
    /// the chain names it once; whether it is bad input is the inner error's
    /// ([`Error::is_bad_input`]).
    #[error("{context}: {inner}")]
    Context { context: String, inner: Box<Error> },
    /// Work was abandoned because a stop was asked (a signal): not a failure; the caller
    /// reports what was done.
    #[error("stopped before it was done")]
    Stopped,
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

    /// This error, said of `context` (the shot, the frame: "shot.ron:3:12: world sequence
    /// frame 2").
    pub fn context(self, context: impl Into<String>) -> Self {
        Error::Context {
            context: context.into(),
            inner: Box::new(self),
        }
    }

    /// Whether the error is the input's fault (a shot, sequence or option that does not
    /// validate, an input that does not decode, a size over the limits), so that running
    /// again cannot help; else it is the run's (a file that could not be read or written),
    /// and a retry may succeed. The command line exits 2 for the first, 1 for the second.
    pub fn is_bad_input(&self) -> bool {
        match self {
            Error::Shot { .. }
            | Error::Invalid(_)
            | Error::TooLarge { .. }
            | Error::Decode { .. } => true,
            Error::Context { inner, .. } => inner.is_bad_input(),
            Error::Io { .. } | Error::Encode { .. } | Error::Stopped => false,
        }
    }
}
