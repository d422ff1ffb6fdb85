//! STL reader (ASCII and binary, via `stl_io`).
//!
//! STL stores every triangle with its own three corners; `stl_io` merges bit-identical
//! positions, so vertex `i` is the `i`-th distinct position in file order and face `f` is the
//! file's `f`-th triangle. Facet normals are ignored (winding defines orientation).

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use glam::Vec3;

use super::{io_error, parse_error, report_for, FaceBuilder};
use crate::{LoadReport, Mesh, MeshError};

/// Reads an STL file as stored (not validated; see [`super::load`]).
pub(crate) fn read(path: &Path) -> Result<(Mesh, LoadReport), MeshError> {
    let file = File::open(path).map_err(|e| io_error(path, e))?;
    let mut reader = BufReader::with_capacity(1 << 20, file);
    let indexed = stl_io::read_stl(&mut reader).map_err(|e| match e.kind() {
        std::io::ErrorKind::InvalidData | std::io::ErrorKind::UnexpectedEof => parse_error(
            path,
            "triangles",
            format!("not a valid ASCII or binary STL (truncated?): {e}"),
        ),
        _ => io_error(path, e),
    })?;
    let mut report = report_for(path, "stl");
    let positions = indexed
        .vertices
        .iter()
        .map(|v| Vec3::from_array(v.0))
        .collect();
    let mut faces = FaceBuilder::with_capacity(indexed.faces.len());
    for t in &indexed.faces {
        let c = t.vertices.map(|i| u32::try_from(i).unwrap_or(u32::MAX));
        faces.push_polygon(&c);
    }
    let faces = faces.finish(&mut report);
    let mesh = Mesh {
        positions,
        faces,
        ..Mesh::default()
    };
    Ok((mesh, report))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_util::write;
    use crate::io::{load, LoadOptions};

    /// The unit quad as two triangles (0,1,2) and (0,2,3) over corners
    /// (0,0,0) (1,0,0) (1,1,0) (0,1,0).
    const QUAD: [[[f32; 3]; 3]; 2] = [
        [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]],
        [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
    ];

    fn binary(tris: &[[[f32; 3]; 3]]) -> Vec<u8> {
        let mut b = vec![0u8; 80];
        b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
        for t in tris {
            b.extend([0.0f32, 0.0, 1.0].iter().flat_map(|x| x.to_le_bytes()));
            for v in t {
                b.extend(v.iter().flat_map(|x| x.to_le_bytes()));
            }
            b.extend_from_slice(&[0, 0]);
        }
        b
    }

    fn ascii(tris: &[[[f32; 3]; 3]]) -> String {
        let mut s = String::from("solid quad\n");
        for t in tris {
            s.push_str("  facet normal 0 0 1\n    outer loop\n");
            for v in t {
                s.push_str(&format!("      vertex {} {} {}\n", v[0], v[1], v[2]));
            }
            s.push_str("    endloop\n  endfacet\n");
        }
        s.push_str("endsolid quad\n");
        s
    }

    fn check_quad(m: &Mesh, r: &LoadReport) {
        assert_eq!(m.vertex_count(), 4);
        assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(m.positions[2], Vec3::new(1.0, 1.0, 0.0));
        assert_eq!(m.positions[3], Vec3::Y);
        assert_eq!(r.format, "stl");
        assert_eq!(r.source_faces, 2);
    }

    #[test]
    fn binary_and_ascii_quads() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(&dir, "b.stl", &binary(&QUAD));
        let (m, r) = load(&p, &LoadOptions::default()).unwrap();
        check_quad(&m, &r);
        let p = write(&dir, "a.stl", ascii(&QUAD).as_bytes());
        let (m, r) = load(&p, &LoadOptions::default()).unwrap();
        check_quad(&m, &r);
    }

    #[test]
    fn truncated_binary_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let mut b = binary(&QUAD);
        b.truncate(b.len() - 20);
        let p = write(&dir, "t.stl", &b);
        assert!(matches!(
            load(&p, &LoadOptions::default()),
            Err(MeshError::Parse { .. })
        ));
    }
}
