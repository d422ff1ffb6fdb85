//! Mesh file readers. [`load`] picks the reader from the extension, then validates the result.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{LoadReport, Mesh, MeshError};

/// Options for [`load`].
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct LoadOptions {
    /// Merge vertices closer than this fraction of the AABB diagonal (e.g. `1e-6`); `None` keeps
    /// the file's vertices as they are.
    pub weld_tolerance: Option<f32>,
}

/// Loads an OBJ, PLY, OFF, STL or glTF/GLB file, triangulating polygons (see [`Mesh`] for the
/// face order), and rejects empty meshes, non-finite coordinates and out-of-range indices.
pub fn load(path: &Path, options: &LoadOptions) -> Result<(Mesh, LoadReport), MeshError> {
    todo!("dispatch on extension")
}
