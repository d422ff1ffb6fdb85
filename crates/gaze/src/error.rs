//! Errors reading recordings and scene files.

use std::path::PathBuf;

/// A recording or scene problem. Row errors name the file, the 1-based line and the column.
#[derive(Debug, thiserror::Error)]
pub enum GazeError {
    #[error("{path}: cannot read file: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: line {line}: {message}")]
    Csv {
        path: PathBuf,
        line: u64,
        message: String,
    },
    #[error("{path}: header: missing column(s) {missing}; a recording needs `subject`, `t` and either head pose + gaze ({head}) or a world ray ({world})")]
    MissingColumns {
        path: PathBuf,
        missing: String,
        head: String,
        world: String,
    },
    #[error("{path}: line {line}, column `{column}`: cannot read {value:?} as {expected}")]
    Field {
        path: PathBuf,
        line: u64,
        column: String,
        value: String,
        expected: &'static str,
    },
    #[error("{path}: {message}")]
    Scene { path: PathBuf, message: String },
    /// A log profile that cannot be read: TOML syntax, an unknown key, a bad value.
    #[error("{path}: line {line}: {message}")]
    Profile {
        path: String,
        line: usize,
        message: String,
    },
    /// A log that does not match its profile: names the profile's line and the log's line and
    /// column.
    #[error("{log}: line {log_line}, column `{column}`: {message} (profile {profile}, line {profile_line})")]
    Mismatch {
        profile: String,
        profile_line: usize,
        log: PathBuf,
        log_line: u64,
        column: String,
        message: String,
    },
    /// A conversion whose self-check failed under `--strict`.
    #[error("{path}: {message}")]
    Check { path: PathBuf, message: String },
    /// A malformed XDF file (naming the byte offset) or streams that do not fit.
    #[error("{path}: {message}")]
    Xdf { path: PathBuf, message: String },
}
