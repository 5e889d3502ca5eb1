//! The crate's error type for a broken harness (bad file, bad config, bad model).
//!
//! What can happen *inside* a trial is not an error but an [`crate::exec::Outcome`].
//! Every variant names the file and, where one applies, the field and what was expected.

use std::path::PathBuf;

/// A harness error: the message names the file, the field and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// A file was read but its content is not what was expected.
    #[error("{path}: field `{field}`: {expected}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The field (dotted path, or a line/byte position for binary formats).
        field: String,
        /// What was expected, and what was found.
        expected: String,
    },
    /// Anything MuJoCo reports (model compile errors, renderer failures).
    #[error("MuJoCo: {0}")]
    Mujoco(String),
}

impl Error {
    /// Shorthand for [`Error::Invalid`].
    pub fn invalid(path: impl Into<PathBuf>, field: impl Into<String>, expected: impl Into<String>) -> Self {
        Error::Invalid {
            path: path.into(),
            field: field.into(),
            expected: expected.into(),
        }
    }

    /// Shorthand for [`Error::Io`].
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Reads a whole text file, naming it in the error.
pub fn read_text(path: &std::path::Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}

/// Parses TOML into `T`, turning serde's message into an [`Error::Invalid`] that names the file
/// and the field serde complained about.
pub fn parse_toml<T: serde::de::DeserializeOwned>(path: &std::path::Path, text: &str) -> Result<T> {
    toml::from_str(text).map_err(|e: toml::de::Error| {
        let field = e
            .span()
            .map(|span| {
                let line = text[..span.start.min(text.len())].lines().count().max(1);
                format!("line {line}")
            })
            .unwrap_or_else(|| "document".into());
        Error::invalid(path, field, e.message().to_string())
    })
}
