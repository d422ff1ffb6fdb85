//! The dataset batch's per-item entry point (`meshgaze_batch`), for drivers that schedule the
//! items themselves (the Ray driver, `meshgaze.ray_batch`): run one item, rebuild the index.

use std::path::{Path, PathBuf};

use meshgaze_batch::{rebuild_index, run_item, Manifest, RunStatus};
use pyo3::prelude::*;

use crate::errors;

fn manifest(path: &Path) -> PyResult<Manifest> {
    Manifest::load(path).map_err(|e| errors::BatchError::new_err(e.to_string()))
}

/// The item names of a manifest, in its order (the manifest is read and checked).
#[pyfunction]
pub fn batch_items(py: Python<'_>, manifest_path: PathBuf) -> PyResult<Vec<String>> {
    let m = py.detach(|| manifest(&manifest_path))?;
    Ok(m.items.iter().map(|i| i.name.clone()).collect())
}

/// Runs item `index` of the manifest into `out` as `meshgaze batch` runs it (skipped when done
/// with the same parameter hash unless `force`): its outcome as JSON, `{"status": "built" |
/// "skipped" | "failed", "row": <its index row>}`. A failing item is an outcome, not an error.
#[pyfunction]
#[pyo3(signature = (manifest_path, index, out, force = false))]
pub fn batch_run_item(
    py: Python<'_>,
    manifest_path: PathBuf,
    index: usize,
    out: PathBuf,
    force: bool,
) -> PyResult<String> {
    let m = manifest(&manifest_path)?;
    if index >= m.items.len() {
        return Err(errors::input(format!(
            "{}: no item {index} (the manifest has {})",
            manifest_path.display(),
            m.items.len()
        )));
    }
    let outcome = py.detach(|| run_item(&m, index, &out, force));
    let status = match outcome.status {
        RunStatus::Built => "built",
        RunStatus::Skipped => "skipped",
        RunStatus::Failed => "failed",
    };
    crate::pipeline::to_json(&serde_json::json!({ "status": status, "row": outcome.row }))
}

/// Rebuilds `index.csv` and `index.json` in `out` from the item folders, as `meshgaze batch`
/// does when it finishes; returns the index as JSON.
#[pyfunction]
pub fn batch_rebuild_index(
    py: Python<'_>,
    manifest_path: PathBuf,
    out: PathBuf,
) -> PyResult<String> {
    let m = manifest(&manifest_path)?;
    let index = py
        .detach(|| rebuild_index(&m, &out))
        .map_err(|e| errors::BatchError::new_err(e.to_string()))?;
    crate::pipeline::to_json(&index)
}
