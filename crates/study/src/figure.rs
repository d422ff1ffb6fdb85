//! The qualitative figure of a study mesh, as in the paper: the truth, the baseline
//! (SRS + Euclidean) and the proposed pipeline (VCS + HCD), one row each, same cameras.

use std::path::Path;

use meshgaze_render::{figure, save_png, RenderParams};

use meshgaze_mesh::Mesh;

use crate::ablation::MeshMaps;
use crate::StudyError;

/// The rows of the figure: (title, pipeline name or `truth`).
pub const ROWS: [(&str, &str); 3] = [
    ("truth", "truth"),
    ("SRS + Euclidean", "srs_euclidean"),
    ("VCS + HCD", "vcs_hcd"),
];

/// Renders the truth, SRS + Euclidean and VCS + HCD maps of `maps` on `mesh` into `path`.
pub fn qualitative(
    mesh: &Mesh,
    maps: &MeshMaps,
    params: &RenderParams,
    path: &Path,
) -> Result<(), StudyError> {
    let mut panels: Vec<(&str, &[f32])> = Vec::new();
    for (title, name) in ROWS {
        let map = if name == "truth" {
            Some(maps.truth.as_slice())
        } else {
            maps.pipelines
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, m)| m.as_slice())
        };
        if let Some(m) = map {
            panels.push((title, m));
        }
    }
    let image = figure(mesh, &panels, params)
        .map_err(|e| StudyError::Output(format!("{}: {e}", path.display())))?;
    save_png(path, &image).map_err(|e| StudyError::Output(e.to_string()))
}
