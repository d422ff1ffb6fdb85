//! The study's error type, below every module that returns it.

/// Why a study could not run.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A missing or malformed input; the message names the file.
    #[error("{0}")]
    Input(String),
    #[error("{0}")]
    Output(String),
    #[error(transparent)]
    Export(#[from] meshgaze_export::ExportError),
    #[error(transparent)]
    Metrics(#[from] meshgaze_metrics::MetricsError),
}
