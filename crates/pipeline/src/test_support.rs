//! Fixtures of the pipeline's tests: procedural meshes, prepared as a loaded file would be.

use meshgaze_mesh::{LoadReport, Mesh, PreparedMesh};

/// `mesh` prepared with a load report of its own counts.
pub fn prepared(mesh: Mesh) -> PreparedMesh {
    let load = LoadReport {
        format: "procedural".into(),
        vertices: mesh.positions.len(),
        faces: mesh.faces.len(),
        source_faces: mesh.faces.len(),
        ..Default::default()
    };
    PreparedMesh::new(mesh, load, false)
}
