//! Triangle meshes: the first stage of the meshgaze pipeline.
//!
//! A [`Mesh`] is loaded from a file ([`io::load`]), checked (`Mesh::validate`), given a
//! [`Topology`] (face adjacency across shared edges, vertex-face incidence, connected
//! components), consistently oriented per component (unless
//! [`io::LoadOptions::keep_orientation`]) and
//! normalized to a unit AABB diagonal ([`Normalization`], METHOD step 1).

mod error;
pub mod io;
mod mesh;
mod normalize;
mod orient;
pub mod procedural;
mod subdivide;
mod topology;

use std::path::Path;

use serde::Serialize;

pub use error::MeshError;
pub use mesh::{LoadReport, Mesh};
pub use normalize::Normalization;
pub use orient::OrientReport;
pub use subdivide::{subdivide_midpoint, Subdivision};
pub use topology::{Csr, FaceNeighbor, Topology, TopologyStats};

/// A mesh ready for the pipeline: loaded, oriented, with its topology and normalization.
#[derive(Debug, Clone)]
pub struct PreparedMesh {
    /// In the file's own units, faces in file order, winding made consistent.
    pub mesh: Mesh,
    pub topology: Topology,
    pub normalization: Normalization,
    pub report: MeshReport,
}

/// Everything loading and preparation found, for summaries and the terminal.
#[derive(Debug, Clone, Serialize)]
pub struct MeshReport {
    pub load: LoadReport,
    pub topology: TopologyStats,
    pub orientation: OrientReport,
    pub aabb_diagonal: f32,
    /// FNV-1a hash of positions and faces after orientation, as in every output's summary.
    pub hash: String,
}

impl PreparedMesh {
    /// A mesh built in code (`procedural`), prepared as a loaded file would be, with a load
    /// report of its own counts.
    pub fn procedural(mesh: Mesh) -> PreparedMesh {
        let load = LoadReport {
            format: "procedural".into(),
            vertices: mesh.positions.len(),
            faces: mesh.faces.len(),
            source_faces: mesh.faces.len(),
            ..Default::default()
        };
        PreparedMesh::new(mesh, load, false)
    }

    /// Builds topology, orients components (unless `keep_orientation`) and normalization.
    pub fn new(mut mesh: Mesh, load: LoadReport, keep_orientation: bool) -> PreparedMesh {
        // The hash of the mesh as the file winds it is computed while the topology is built:
        // orientation often changes no face.
        let (topology, file_hash) = rayon::join(|| Topology::build(&mesh), || mesh.content_hash());
        let orientation = if keep_orientation {
            orient::OrientReport::default()
        } else {
            orient::orient_consistently(&mut mesh, &topology)
        };
        let hash = if orientation.faces_flipped == 0 {
            file_hash
        } else {
            mesh.content_hash()
        };
        let normalization = Normalization::of(&mesh);
        let report = MeshReport {
            load,
            topology: topology.stats.clone(),
            orientation,
            aabb_diagonal: mesh.aabb_diagonal(),
            hash: format!("{hash:016x}"),
        };
        PreparedMesh {
            mesh,
            topology,
            normalization,
            report,
        }
    }

    /// Loads `path` ([`io::load`]) and prepares it.
    pub fn open(path: &Path, options: &io::LoadOptions) -> Result<PreparedMesh, MeshError> {
        let (mesh, load) = io::load(path, options)?;
        Ok(PreparedMesh::new(mesh, load, options.keep_orientation))
    }
}
