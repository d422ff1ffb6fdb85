//! Wavefront OBJ reader (hand-written: keeps the file's vertex order and reports line numbers).
//!
//! * Vertex `i` of the mesh is the `i`-th `v` line of the file, whatever the `vt`/`vn` indices
//!   of the faces are (per-vertex data kept beside a mesh is in file order).
//! * `v x y z [w]` and `v x y z r g b` (colours, as written by MeshLab and others) are read;
//!   colours end up in 0..1 (a file whose components exceed 1 is taken to store 0..255); a `v`
//!   line without colour in a file that has them gets white.
//! * `f` corners `a`, `a/b`, `a//c`, `a/b/c` with 1-based or negative (relative) indices; all
//!   objects and groups are merged into one mesh, faces in file order, polygons fan-triangulated.
//! * UVs are per corner in OBJ but per vertex in [`Mesh`]: each vertex gets the average of the
//!   `vt` of all corners that use it (exact except on texture seams); a vertex no face gives a
//!   `vt` gets (0, 0).
//! * `vn`, `mtllib`, `usemtl`, `o`, `g`, `s`, `l`, `p` and unknown statements are ignored:
//!   materials and textures are not part of a [`Mesh`], so a missing or broken MTL file can
//!   never fail a load.

use std::path::Path;

use glam::Vec3;

use super::{io_error, normalize_colors, parse_error, report_for, FaceBuilder};
use crate::{LoadReport, Mesh, MeshError};

/// Reads an OBJ file as stored (not validated; see [`super::load`]).
pub(crate) fn read(path: &Path) -> Result<(Mesh, LoadReport), MeshError> {
    let data = std::fs::read(path).map_err(|e| io_error(path, e))?;
    parse(path, &data)
}

/// One corner's `vt` reference, resolved to a 0-based index, checked once all `vt` are known.
struct CornerUv {
    vertex: u32,
    uv: u32,
    line: usize,
}

/// Parses OBJ text; `path` only names the source in errors.
pub(crate) fn parse(path: &Path, data: &[u8]) -> Result<(Mesh, LoadReport), MeshError> {
    let mut report = report_for(path, "obj");
    let mut positions: Vec<Vec3> = Vec::new();
    let mut colors: Vec<[f32; 3]> = Vec::new();
    let mut has_colors = false;
    // Vertices without a colour in a file that has colours: made white after scaling.
    let mut uncolored: Vec<usize> = Vec::new();
    let mut uvs: Vec<[f32; 2]> = Vec::new();
    let mut corner_uvs: Vec<CornerUv> = Vec::new();
    let mut faces = FaceBuilder::default();
    let mut corners: Vec<u32> = Vec::with_capacity(8);

    let mut lines = data.split(|&b| b == b'\n').enumerate();
    while let Some((index, raw)) = lines.next() {
        let line_no = index + 1;
        // A trailing backslash continues the statement on the next line.
        let mut line = strip_line(raw);
        let mut joined: Vec<u8> = Vec::new();
        if line.ends_with(b"\\") {
            joined.extend_from_slice(&line[..line.len() - 1]);
            for (_, more) in lines.by_ref() {
                let more = strip_line(more);
                joined.push(b' ');
                if let Some(rest) = more.strip_suffix(b"\\") {
                    joined.extend_from_slice(rest);
                } else {
                    joined.extend_from_slice(more);
                    break;
                }
            }
            line = &joined;
        }
        let mut tokens = line
            .split(|b| b.is_ascii_whitespace())
            .filter(|t| !t.is_empty());
        let Some(keyword) = tokens.next() else {
            continue;
        };
        let at = || format!("line {line_no}");
        match keyword {
            b"v" => {
                // x y z, then optionally r g b (a fourth value alone is the weight w).
                let mut args: [&[u8]; 6] = [&[]; 6];
                let mut n = 0;
                for (slot, t) in args.iter_mut().zip(tokens.by_ref()) {
                    *slot = t;
                    n += 1;
                }
                if n < 3 {
                    return Err(parse_error(
                        path,
                        at(),
                        format!("`v` needs 3 coordinates, found {n}"),
                    ));
                }
                let mut xyz = [0.0f32; 3];
                for (k, t) in args[..3].iter().enumerate() {
                    xyz[k] = parse_f32(t).ok_or_else(|| {
                        parse_error(path, at(), format!("bad coordinate {:?}", lossy(t)))
                    })?;
                }
                positions.push(Vec3::from_array(xyz));
                if n == 6 {
                    let mut rgb = [0.0f32; 3];
                    for (k, t) in args[3..6].iter().enumerate() {
                        rgb[k] = parse_f32(t).ok_or_else(|| {
                            parse_error(path, at(), format!("bad colour {:?}", lossy(t)))
                        })?;
                    }
                    if !has_colors {
                        has_colors = true;
                        uncolored.extend(0..positions.len() - 1);
                        colors.resize(positions.len() - 1, [1.0; 3]);
                    }
                    colors.push(rgb);
                } else if has_colors {
                    uncolored.push(positions.len() - 1);
                    colors.push([1.0; 3]);
                }
            }
            b"vt" => {
                let (Some(u), v) = (tokens.next(), tokens.next()) else {
                    return Err(parse_error(path, at(), "`vt` needs at least 1 coordinate"));
                };
                let parse = |t: &[u8]| {
                    parse_f32(t).ok_or_else(|| {
                        parse_error(path, at(), format!("bad texture coordinate {:?}", lossy(t)))
                    })
                };
                let u = parse(u)?;
                let v = match v {
                    Some(v) => parse(v)?,
                    None => 0.0,
                };
                uvs.push([u, v]);
            }
            b"f" | b"fo" => {
                corners.clear();
                for t in tokens {
                    let mut parts = t.split(|&b| b == b'/');
                    let v = parts.next().unwrap_or_default();
                    let vertex = resolve(v, positions.len()).map_err(|m| {
                        parse_error(path, at(), format!("corner {:?}: {m}", lossy(t)))
                    })?;
                    if let Some(vt) = parts.next().filter(|s| !s.is_empty()) {
                        let uv = resolve(vt, uvs.len()).map_err(|m| {
                            parse_error(path, at(), format!("corner {:?}: {m}", lossy(t)))
                        })?;
                        corner_uvs.push(CornerUv {
                            vertex,
                            uv,
                            line: line_no,
                        });
                    }
                    corners.push(vertex);
                }
                faces.push_polygon(&corners);
            }
            _ => {}
        }
    }

    let vertex_uvs = if corner_uvs.is_empty() {
        None
    } else {
        let mut sum = vec![[0.0f64; 2]; positions.len()];
        let mut count = vec![0u32; positions.len()];
        for c in &corner_uvs {
            let Some(uv) = uvs.get(c.uv as usize) else {
                return Err(parse_error(
                    path,
                    format!("line {}", c.line),
                    format!(
                        "texture coordinate {} does not exist (the file has {})",
                        c.uv as u64 + 1,
                        uvs.len()
                    ),
                ));
            };
            // A bad vertex index is reported by `Mesh::validate`.
            if let (Some(s), Some(n)) = (
                sum.get_mut(c.vertex as usize),
                count.get_mut(c.vertex as usize),
            ) {
                s[0] += f64::from(uv[0]);
                s[1] += f64::from(uv[1]);
                *n += 1;
            }
        }
        Some(
            sum.iter()
                .zip(&count)
                .map(|(s, &n)| {
                    if n == 0 {
                        [0.0, 0.0]
                    } else {
                        [(s[0] / f64::from(n)) as f32, (s[1] / f64::from(n)) as f32]
                    }
                })
                .collect(),
        )
    };
    let vertex_colors = has_colors.then(|| {
        normalize_colors(&mut colors);
        for &i in &uncolored {
            if let Some(c) = colors.get_mut(i) {
                *c = [1.0; 3];
            }
        }
        colors
    });
    let faces = faces.finish(&mut report);
    let mesh = Mesh {
        positions,
        faces,
        vertex_colors,
        uvs: vertex_uvs,
        vertex_quality: None,
    };
    Ok((mesh, report))
}

/// The line without its comment, `\r` and surrounding whitespace.
fn strip_line(raw: &[u8]) -> &[u8] {
    let line = match raw.iter().position(|&b| b == b'#') {
        Some(i) => &raw[..i],
        None => raw,
    };
    line.trim_ascii()
}

fn lossy(t: &[u8]) -> String {
    String::from_utf8_lossy(t).into_owned()
}

/// Parses a number; `nan` and `inf` parse (and are rejected later by validation).
fn parse_f32(t: &[u8]) -> Option<f32> {
    std::str::from_utf8(t).ok()?.parse().ok()
}

/// Resolves a 1-based (or negative, relative to the `count` elements so far) OBJ index to a
/// 0-based one. Positive indices beyond `count` are allowed here (forward references) and
/// checked once the whole file is read.
fn resolve(t: &[u8], count: usize) -> Result<u32, String> {
    let i: i64 = std::str::from_utf8(t)
        .ok()
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| "index is not an integer".to_string())?;
    let zero_based = match i {
        0 => return Err("index 0 is invalid (OBJ indices start at 1)".to_string()),
        i if i > 0 => i - 1,
        i => {
            let r = count as i64 + i;
            if r < 0 {
                return Err(format!(
                    "relative index {i} points before the first element ({count} so far)"
                ));
            }
            r
        }
    };
    u32::try_from(zero_based).map_err(|_| format!("index {i} is too large"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_util::write;
    use crate::io::{load, LoadOptions};

    fn load_str(name: &str, text: &str) -> Result<(Mesh, LoadReport), MeshError> {
        let dir = tempfile::tempdir().unwrap();
        let p = write(&dir, name, text.as_bytes());
        load(&p, &LoadOptions::default())
    }

    #[test]
    fn quad_and_pentagon_are_fanned_in_order() {
        let text = "# test\nmtllib missing.mtl\no quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n\
                    v 2 0 0\nv 3 0 0\nv 3 1 0\nv 2.5 2 0\nv 2 1 0\n\
                    usemtl nothing\nf 1 2 3 4\ng second\nf 5 6 7 8 9\n";
        let (m, r) = load_str("a.obj", text).unwrap();
        assert_eq!(m.vertex_count(), 9);
        assert_eq!(m.positions[7], Vec3::new(2.5, 2.0, 0.0));
        assert_eq!(
            m.faces,
            vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7], [4, 7, 8]]
        );
        assert_eq!(r.source_faces, 2);
        assert_eq!(r.polygons_triangulated, 2);
        assert_eq!(r.source_face, Some(vec![0, 0, 1, 1, 1]));
        assert_eq!(r.faces, 5);
        assert!(m.vertex_colors.is_none() && m.uvs.is_none());
    }

    #[test]
    fn negative_indices_slashes_and_uv_averaging() {
        // Vertex 2 (index 1) is used with vt 1 and vt 3: its UV is their average.
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n\
                    vt 0 0\nvt 1 0\nvt 0.5 1\nvt 1 1\nvn 0 0 1\n\
                    f -4/1/1 -3/-3/1 -2/3/1\nf 2/3 4/4 3//1\nf 1 2\n";
        let (m, r) = load_str("b.obj", text).unwrap();
        assert_eq!(m.faces, vec![[0, 1, 2], [1, 3, 2]]);
        let uvs = m.uvs.unwrap();
        assert_eq!(uvs.len(), 4);
        assert_eq!(uvs[0], [0.0, 0.0]);
        assert_eq!(uvs[1], [0.75, 0.5]);
        assert_eq!(uvs[2], [0.5, 1.0]);
        assert_eq!(uvs[3], [1.0, 1.0]);
        assert_eq!(r.polygons_skipped, 1);
        assert_eq!(r.source_faces, 3);
        assert_eq!(r.source_face, Some(vec![0, 1]));
    }

    #[test]
    fn vertex_colors_are_read_and_scaled() {
        let text = "v 0 0 0 1 0 0.5\nv 1 0 0 0 1 0\nv 0 1 0 0.25 0.5 1\nf 1 2 3\n";
        let (m, _) = load_str("c.obj", text).unwrap();
        assert_eq!(
            m.vertex_colors.unwrap(),
            vec![[1.0, 0.0, 0.5], [0.0, 1.0, 0.0], [0.25, 0.5, 1.0]]
        );
        let text = "v 0 0 0\nv 1 0 0 255 0 51\nv 0 1 0 0 255 0\nf 1 2 3\n";
        let (m, _) = load_str("d.obj", text).unwrap();
        assert_eq!(
            m.vertex_colors.unwrap(),
            vec![[1.0, 1.0, 1.0], [1.0, 0.0, 0.2], [0.0, 1.0, 0.0]]
        );
    }

    #[test]
    fn continuation_lines_crlf_and_comments() {
        let text = "v 0 0 0 # origin\r\nv 1 0 0\r\nv 0 1 \\\r\n 0\r\nf 1 2 \\\n3\n";
        let (m, _) = load_str("e.obj", text).unwrap();
        assert_eq!(m.positions[2], Vec3::Y);
        assert_eq!(m.faces, vec![[0, 1, 2]]);
    }

    #[test]
    fn empty_obj_is_empty_error() {
        assert!(matches!(
            load_str("empty.obj", "# nothing\n"),
            Err(MeshError::Empty {
                vertices: 0,
                faces: 0,
                ..
            })
        ));
        assert!(matches!(
            load_str("points.obj", "v 0 0 0\nv 1 0 0\n"),
            Err(MeshError::Empty {
                vertices: 2,
                faces: 0,
                ..
            })
        ));
    }

    #[test]
    fn nan_vertex_is_non_finite() {
        let text = "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n";
        match load_str("nan.obj", text) {
            Err(MeshError::NonFinite { index, x, .. }) => {
                assert_eq!(index, 1);
                assert_eq!(x, 1.0);
            }
            other => panic!("expected NonFinite, got {other:?}"),
        }
    }

    #[test]
    fn malformed_lines_name_the_line() {
        let cases = [
            ("v 0 0 0\nv 1 0 0\n\nv 0 x 0\nf 1 2 3\n", "line 4"),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n", "line 4"),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\n# c\nf 1 -5 3\n", "line 5"),
            ("v 0 0 0\nv 1 0\n", "line 2"),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/7 2 3\n", "line 4"),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt a b\n", "line 4"),
        ];
        for (text, want) in cases {
            match load_str("bad.obj", text) {
                Err(MeshError::Parse { location, .. }) => assert_eq!(location, want, "{text:?}"),
                other => panic!("{text:?}: expected Parse, got {other:?}"),
            }
        }
    }

    #[test]
    fn out_of_range_face_index_is_reported() {
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n";
        assert!(matches!(
            load_str("oor.obj", text),
            Err(MeshError::IndexOutOfRange {
                face: 1,
                index: 8,
                vertices: 3,
                ..
            })
        ));
    }
}
