//! Binary PLY point clouds with optional edges (`element edge`, `vertex1 vertex2`): points and
//! line segments that MeshLab, CloudCompare and Open3D show without faces.

use std::io::Write;
use std::path::Path;

use crate::{write_atomic, ExportError};

/// Writes `points` with per-point RGB and `edges` between them as a binary little-endian PLY
/// (atomically). Every edge must index two points.
pub fn write_points_ply(
    path: &Path,
    points: &[[f32; 3]],
    colors: &[[u8; 3]],
    edges: &[[u32; 2]],
    comments: &[String],
) -> Result<(), ExportError> {
    let n = points.len();
    let format = |message: String| ExportError::Format {
        path: path.to_path_buf(),
        message,
    };
    if colors.len() != n {
        return Err(format(format!("{} colours for {n} points", colors.len())));
    }
    if let Some(e) = edges.iter().find(|e| e.iter().any(|&i| i as usize >= n)) {
        return Err(format(format!("edge {e:?} past the {n} points")));
    }
    let mut out: Vec<u8> = Vec::with_capacity(n * 15 + edges.len() * 8 + 512);
    (|| -> std::io::Result<()> {
        writeln!(out, "ply\nformat binary_little_endian 1.0")?;
        for c in comments {
            writeln!(out, "comment {}", c.replace('\n', " "))?;
        }
        writeln!(
            out,
            "element vertex {n}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue"
        )?;
        if !edges.is_empty() {
            writeln!(
                out,
                "element edge {}\nproperty int vertex1\nproperty int vertex2",
                edges.len()
            )?;
        }
        writeln!(out, "end_header")?;
        for (p, c) in points.iter().zip(colors) {
            for v in p {
                out.write_all(&v.to_le_bytes())?;
            }
            out.write_all(c)?;
        }
        for e in edges {
            for &i in e {
                out.write_all(&(i as i32).to_le_bytes())?;
            }
        }
        Ok(())
    })()
    .map_err(ExportError::io(path))?;
    write_atomic(path, &out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_and_body_by_hand() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("marks.ply");
        let points = [[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]];
        write_points_ply(
            &p,
            &points,
            &[[1, 2, 3], [4, 5, 6]],
            &[[0, 1]],
            &["two".into()],
        )
        .unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let end = b"end_header\n";
        let at = bytes.windows(end.len()).position(|w| w == end).unwrap() + end.len();
        let header = std::str::from_utf8(&bytes[..at]).unwrap();
        assert!(header.contains("comment two\nelement vertex 2\n"));
        assert!(header.contains("element edge 1\nproperty int vertex1\nproperty int vertex2\n"));
        let body = &bytes[at..];
        // 2 x (12 + 3) vertex bytes, 8 edge bytes.
        assert_eq!(body.len(), 38);
        assert_eq!(&body[12..15], &[1, 2, 3]);
        assert_eq!(f32::from_le_bytes(body[15..19].try_into().unwrap()), 3.0);
        assert_eq!(&body[30..], &[0, 0, 0, 0, 1, 0, 0, 0]);
    }

    #[test]
    fn bad_colours_and_edges_are_errors_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.ply");
        let e = write_points_ply(&p, &[[0.0; 3]], &[], &[], &[]).unwrap_err();
        assert!(e.to_string().contains("bad.ply"));
        assert!(write_points_ply(&p, &[[0.0; 3]], &[[0; 3]], &[[0, 1]], &[]).is_err());
        assert!(!p.exists());
        // No edges: a plain point cloud, without an edge element.
        write_points_ply(&p, &[[0.0; 3]], &[[0; 3]], &[], &[]).unwrap();
        let text = String::from_utf8_lossy(&std::fs::read(&p).unwrap()).into_owned();
        assert!(!text.contains("element edge"));
    }
}
