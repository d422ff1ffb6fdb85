//! Binary PLY output for MeshLab and friends: positions, faces, and optional per-vertex RGB and
//! `quality`.

use std::io::Write;
use std::path::Path;

use crate::{write_atomic, ExportError};

/// A mesh to write: borrowed arrays in the file's own units.
pub struct PlyMesh<'a> {
    pub positions: &'a [[f32; 3]],
    pub faces: &'a [[u32; 3]],
    /// Per-vertex colours, 0-255.
    pub colors: Option<&'a [[u8; 3]]>,
    /// Per-vertex scalar, written as `property float quality` (MeshLab's vertex quality).
    pub quality: Option<&'a [f32]>,
    /// Header comments (one line each).
    pub comments: &'a [String],
}

/// Writes `mesh` (in its own units) as a binary PLY, with optional per-vertex colours and
/// quality: [`write_ply`] for the project's mesh type.
pub fn write_mesh_ply(
    path: &Path,
    mesh: &meshgaze_mesh::Mesh,
    colors: Option<&[[u8; 3]]>,
    quality: Option<&[f32]>,
    comments: &[String],
) -> Result<(), ExportError> {
    let positions: Vec<[f32; 3]> = mesh.positions.iter().map(|p| p.to_array()).collect();
    write_ply(
        path,
        &PlyMesh {
            positions: &positions,
            faces: &mesh.faces,
            colors,
            quality,
            comments,
        },
    )
}

/// Writes a binary little-endian PLY atomically.
pub fn write_ply(path: &Path, mesh: &PlyMesh) -> Result<(), ExportError> {
    let nv = mesh.positions.len();
    let bad = |what: &str, n: usize| ExportError::Format {
        path: path.to_path_buf(),
        message: format!("{what} has {n} values for {nv} vertices"),
    };
    if let Some(c) = mesh.colors {
        if c.len() != nv {
            return Err(bad("colors", c.len()));
        }
    }
    if let Some(q) = mesh.quality {
        if q.len() != nv {
            return Err(bad("quality", q.len()));
        }
    }
    let mut out: Vec<u8> = Vec::with_capacity(nv * 19 + mesh.faces.len() * 13 + 512);
    let io = ExportError::io(path);
    (|| -> std::io::Result<()> {
        writeln!(out, "ply\nformat binary_little_endian 1.0")?;
        for c in mesh.comments {
            writeln!(out, "comment {}", c.replace('\n', " "))?;
        }
        writeln!(
            out,
            "element vertex {nv}\nproperty float x\nproperty float y\nproperty float z"
        )?;
        if mesh.colors.is_some() {
            writeln!(
                out,
                "property uchar red\nproperty uchar green\nproperty uchar blue"
            )?;
        }
        if mesh.quality.is_some() {
            writeln!(out, "property float quality")?;
        }
        writeln!(
            out,
            "element face {}\nproperty list uchar int vertex_indices\nend_header",
            mesh.faces.len()
        )?;
        for (i, p) in mesh.positions.iter().enumerate() {
            for c in p {
                out.write_all(&c.to_le_bytes())?;
            }
            if let Some(c) = mesh.colors {
                out.write_all(&c[i])?;
            }
            if let Some(q) = mesh.quality {
                out.write_all(&q[i].to_le_bytes())?;
            }
        }
        for f in mesh.faces {
            out.push(3);
            for &i in f {
                out.write_all(&(i as i32).to_le_bytes())?;
            }
        }
        Ok(())
    })()
    .map_err(io)?;
    write_atomic(path, &out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_and_size() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.ply");
        let pos = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let faces = [[0, 1, 2]];
        let colors = [[255, 0, 0], [0, 255, 0], [0, 0, 255]];
        let q = [0.0, 0.5, 1.0];
        let m = PlyMesh {
            positions: &pos,
            faces: &faces,
            colors: Some(&colors),
            quality: Some(&q),
            comments: &["made by a test".to_string()],
        };
        write_ply(&p, &m).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        let end = text.find("end_header\n").unwrap() + "end_header\n".len();
        assert!(text[..end].contains("property float quality"));
        assert!(text[..end].contains("comment made by a test"));
        assert_eq!(bytes.len() - end, 3 * (12 + 3 + 4) + (1 + 12));
        let short = PlyMesh {
            quality: Some(&q[..2]),
            ..m
        };
        assert!(write_ply(&p, &short).is_err());
    }
}
