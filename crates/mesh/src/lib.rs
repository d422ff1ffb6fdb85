//! Triangle meshes: the first stage of the meshgaze pipeline.
//!
//! A [`Mesh`] is loaded from a file ([`io::load`]), checked ([`Mesh::validate`]), given a
//! [`Topology`] (face adjacency across shared edges, vertex-face incidence, connected
//! components), consistently oriented per component ([`orient::orient_consistently`]) and
//! normalized to a unit AABB diagonal ([`Normalization`], METHOD step 1).

pub mod error;
pub mod io;
pub mod mesh;
pub mod normalize;
pub mod orient;
pub mod procedural;
pub mod topology;

pub use error::MeshError;
pub use mesh::{LoadReport, Mesh};
pub use normalize::Normalization;
pub use topology::Topology;
