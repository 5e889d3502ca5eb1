//! The crate's error type for a broken harness (bad file, bad config, bad model).
//!
//! What can happen *inside* a trial is not an error but an `Outcome` (`exec::Outcome`, with the `sim` feature).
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
    /// A failure of a simulator layer that is neither a bad file nor MuJoCo's: that layer's own
    /// typed error, kept whole (`world::robot_index::RobotIndexError`, `sensor::SensorError`,
    /// `exec::ExecError`, `campaign::CampaignError`, with the `sim` feature), its message shown
    /// as it is. Downcast the box to match on it. Each layer's `From` conversion puts a file
    /// error it carries back into [`Error::Io`] / [`Error::Invalid`], so only the simulator's own
    /// failures land here.
    #[error(transparent)]
    Simulator(Box<dyn std::error::Error + Send + Sync + 'static>),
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

impl Error {
    /// Wraps a simulator layer's own error (see [`Error::Simulator`]).
    pub fn simulator(e: impl std::error::Error + Send + Sync + 'static) -> Self {
        Error::Simulator(Box::new(e))
    }
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The default largest input file graspsim reads: 2 GiB. The largest real input, a PCD of a full
/// 1280 × 960 stereo view with colour and normals, is under 40 MB; 2 GiB leaves fifty times that
/// while keeping a runaway input (`/dev/zero` behind a link, a wrong file) from exhausting memory.
pub(crate) const DEFAULT_MAX_INPUT_BYTES: u64 = 2 << 30;

/// The environment variable that replaces [`DEFAULT_MAX_INPUT_BYTES`] (a whole number of bytes).
pub(crate) const MAX_INPUT_BYTES_ENV: &str = "GRASPSIM_MAX_INPUT_BYTES";

/// The largest input file graspsim reads, in bytes: `GRASPSIM_MAX_INPUT_BYTES` when set, else
/// [`DEFAULT_MAX_INPUT_BYTES`].
///
/// # Errors
/// [`Error::Invalid`] naming the variable when it is set but not a whole number of bytes above 0.
pub(crate) fn max_input_bytes() -> Result<u64> {
    match std::env::var(MAX_INPUT_BYTES_ENV) {
        Err(_) => Ok(DEFAULT_MAX_INPUT_BYTES),
        Ok(text) => text.trim().parse::<u64>().ok().filter(|&n| n > 0).ok_or_else(|| {
            Error::invalid(
                format!("${MAX_INPUT_BYTES_ENV}"),
                MAX_INPUT_BYTES_ENV,
                format!("a whole number of bytes above 0, found `{text}`"),
            )
        }),
    }
}

/// What kind of file system entry `meta` describes, for an error message.
fn kind_of(meta: &std::fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = meta.file_type();
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO (named pipe)"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// Reads a whole input file, naming it in the error. Only a regular file (or a link to one) is
/// read: a directory, FIFO, device or socket is refused before it is opened, so reading can never
/// block or run without end; a file larger than [`max_input_bytes`] is refused with its size
/// (and a file that grows past the limit while it is read is refused too).
///
/// # Errors
/// [`Error::Io`] when the file cannot be opened or read; [`Error::Invalid`] when it is not a
/// regular file or is too large.
pub(crate) fn read_bytes(path: &std::path::Path) -> Result<Vec<u8>> {
    read_bytes_at_most(path, max_input_bytes()?, MAX_INPUT_BYTES_ENV)
}

/// [`read_bytes`] with the size limit `limit` (bytes); the error names `env`, the variable that
/// raises it.
///
/// # Errors
/// As [`read_bytes`].
pub(crate) fn read_bytes_at_most(path: &std::path::Path, limit: u64, env: &str) -> Result<Vec<u8>> {
    use std::io::Read;
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(Error::invalid(
            path,
            "file",
            format!("a regular file, found {}", kind_of(&meta)),
        ));
    }
    let too_large = |size: u64| {
        Error::invalid(
            path,
            "file size",
            format!("at most {limit} bytes (set ${env} to read larger inputs), found {size} bytes"),
        )
    };
    if meta.len() > limit {
        return Err(too_large(meta.len()));
    }
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut bytes = Vec::with_capacity(usize::try_from(meta.len()).unwrap_or(0));
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// Reads a whole text file (UTF-8) through [`read_bytes`], naming it in the error.
pub(crate) fn read_text(path: &std::path::Path) -> Result<String> {
    let bytes = read_bytes(path)?;
    String::from_utf8(bytes).map_err(|e| {
        Error::invalid(
            path,
            "text",
            format!(
                "UTF-8 text, found a non-text byte at byte {}",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}

/// Parses TOML into `T`, turning serde's message into an [`Error::Invalid`] that names the file
/// and the field serde complained about.
pub(crate) fn parse_toml<T: serde::de::DeserializeOwned>(path: &std::path::Path, text: &str) -> Result<T> {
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

/// Longest text [`short_detail`] keeps, in characters (the `detail` column of `trials.csv`, error
/// messages quoting input).
pub(crate) const DETAIL_MAX_CHARS: usize = 200;

/// `text` on one line (control characters and runs of whitespace become one space), trimmed,
/// at most [`DETAIL_MAX_CHARS`] characters (an ellipsis marks a cut).
pub(crate) fn short_detail(text: &str) -> String {
    let one_line = text
        .split(|c: char| c.is_whitespace() || c.is_control())
        .filter(|w| !w.is_empty());
    let joined = one_line.collect::<Vec<_>>().join(" ");
    if joined.chars().count() <= DETAIL_MAX_CHARS {
        joined
    } else {
        let mut cut: String = joined.chars().take(DETAIL_MAX_CHARS - 1).collect();
        cut.push('…');
        cut
    }
}
