//! Exports: the last stage of the pipeline. Output folders appear whole or not at all
//! ([`OutputDir`]); arrays are NumPy `.npy` / `.npz` for NumPy and PyTorch users; summaries
//! are pretty-printed JSON.

mod npy;
mod output;
mod ply;
mod ply_points;

pub use npy::{
    read_array, read_npy_f32, read_npy_u32, read_npz_arrays, read_npz_u32, read_values, write_npy,
    write_npz, Array, Values,
};
pub use output::{write_atomic, write_atomic_with, Existing, OutputDir};
pub use ply::{write_mesh_ply, write_ply, PlyMesh};
pub use ply_points::write_points_ply;

/// An export problem, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("{path}: {source}")]
    Io {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// An output folder that already holds `entries` (sorted; folders end in `/`).
    #[error("{} is not empty (it holds {})", path.display(), list_entries(entries))]
    NotEmpty {
        path: std::path::PathBuf,
        entries: Vec<String>,
    },
    #[error("{path}: {message}")]
    Format {
        path: std::path::PathBuf,
        message: String,
    },
}

/// The first few of `entries`, then "..." for the rest.
fn list_entries(entries: &[String]) -> String {
    const SHOWN: usize = 4;
    let mut s = entries[..entries.len().min(SHOWN)].join(", ");
    if entries.len() > SHOWN {
        s += ", ...";
    }
    s
}

impl ExportError {
    pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> ExportError + '_ {
        move |source| ExportError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Writes `value` as pretty JSON to `path` (atomically).
pub fn write_json<T: serde::Serialize>(
    path: &std::path::Path,
    value: &T,
) -> Result<(), ExportError> {
    let mut text = serde_json::to_string_pretty(value).map_err(|e| ExportError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}
