//! Errors raised while loading or checking a mesh.

use std::path::PathBuf;

/// Why a mesh could not be loaded. Every variant names the file; parse errors name the line
/// (text formats) or element (binary formats) where known.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("{path}: cannot read file: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "{path}: unknown mesh extension {ext:?} (expected .obj, .ply, .off, .stl, .gltf or .glb)"
    )]
    UnknownExtension { path: PathBuf, ext: String },
    #[error("{path}: {location}: {message}")]
    Parse {
        path: PathBuf,
        /// e.g. "line 12" or "face 3041".
        location: String,
        message: String,
    },
    #[error("{path}: mesh is empty ({vertices} vertices, {faces} faces)")]
    Empty {
        path: PathBuf,
        vertices: usize,
        faces: usize,
    },
    #[error(
        "{path}: vertex {index} has a non-finite {} coordinate ({x}, {y}, {z})",
        first_non_finite(*x, *y, *z)
    )]
    NonFinite {
        path: PathBuf,
        index: usize,
        x: f32,
        y: f32,
        z: f32,
    },
    #[error("{path}: face {face} refers to vertex {index}, but the mesh has {vertices} vertices")]
    IndexOutOfRange {
        path: PathBuf,
        face: usize,
        index: u64,
        vertices: usize,
    },
}

/// The name of the first non-finite of `x`, `y`, `z` (for the message).
fn first_non_finite(x: f32, y: f32, z: f32) -> &'static str {
    [(x, "x"), (y, "y"), (z, "z")]
        .into_iter()
        .find(|(v, _)| !v.is_finite())
        .map_or("", |(_, name)| name)
}
