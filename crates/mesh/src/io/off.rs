//! OFF reader (ASCII `OFF`, `COFF`, `NOFF`, `STOFF` and combinations such as `STCNOFF`).
//!
//! One vertex or face per line after the counts; `#` starts a comment. Vertex lines are
//! `x y z [nx ny nz] [r g b [a]] [s t]` as the header letters announce (normals are ignored,
//! colours in 0..255 are scaled to 0..1, `ST` gives UVs). Face lines are `n i1 .. in [colour]`;
//! polygons are fan-triangulated and a face colour is ignored. Binary OFF and 4D OFF are
//! refused with a parse error.

use std::path::Path;

use glam::Vec3;

use super::{io_error, normalize_colors, parse_error, report_for, FaceBuilder};
use crate::{LoadReport, Mesh, MeshError};

/// Reads an OFF file as stored (not validated; see [`super::load`]).
pub(crate) fn read(path: &Path) -> Result<(Mesh, LoadReport), MeshError> {
    let data = std::fs::read(path).map_err(|e| io_error(path, e))?;
    parse(path, &data)
}

/// What the header keyword announces.
#[derive(Debug, Default, Clone, Copy)]
struct Layout {
    texcoords: bool,
    colors: bool,
    normals: bool,
}

/// Parses the header keyword (`[ST][C][N]OFF`), or `None` if `t` is not one.
fn layout(t: &str) -> Option<Result<Layout, String>> {
    let mut rest = t.strip_suffix("OFF")?;
    let mut l = Layout::default();
    if let Some(r) = rest.strip_prefix("ST") {
        l.texcoords = true;
        rest = r;
    }
    if let Some(r) = rest.strip_prefix('C') {
        l.colors = true;
        rest = r;
    }
    if let Some(r) = rest.strip_prefix('N') {
        l.normals = true;
        rest = r;
    }
    match rest {
        "" => Some(Ok(l)),
        r if r.contains('4') || r.contains('n') => Some(Err(format!(
            "{t}: OFF with 4D or n-dimensional vertices is not supported"
        ))),
        _ => None,
    }
}

/// Parses OFF text; `path` only names the source in errors.
pub(crate) fn parse(path: &Path, data: &[u8]) -> Result<(Mesh, LoadReport), MeshError> {
    let mut report = report_for(path, "off");
    // Meaningful lines as (1-based line number, tokens).
    let mut lines = data
        .split(|&b| b == b'\n')
        .enumerate()
        .map(|(i, raw)| {
            let line = match raw.iter().position(|&b| b == b'#') {
                Some(k) => &raw[..k],
                None => raw,
            };
            (i + 1, line)
        })
        .filter(|(_, l)| !l.trim_ascii().is_empty());
    let Some((first_no, first)) = lines.next() else {
        return Ok((Mesh::default(), report));
    };
    let mut head = tokens(path, first_no, first)?;
    let lay = match head.first().and_then(|t| layout(t)) {
        Some(Ok(l)) => {
            head.remove(0);
            l
        }
        Some(Err(m)) => return Err(parse_error(path, format!("line {first_no}"), m)),
        None if head.first().is_some_and(|t| t.parse::<u64>().is_ok()) => Layout::default(),
        None => {
            return Err(parse_error(
                path,
                format!("line {first_no}"),
                format!(
                    "expected an OFF header (OFF, COFF, NOFF, STOFF, ...), found {:?}",
                    head.first().copied().unwrap_or_default()
                ),
            ))
        }
    };
    if head
        .first()
        .is_some_and(|t| t.eq_ignore_ascii_case("BINARY"))
    {
        return Err(parse_error(
            path,
            format!("line {first_no}"),
            "binary OFF is not supported",
        ));
    }
    // The counts may follow the keyword on the same line.
    let (counts_no, counts) = if head.is_empty() {
        match lines.next() {
            Some((n, l)) => (n, tokens(path, n, l)?),
            None => {
                return Err(parse_error(
                    path,
                    format!("line {first_no}"),
                    "file ends before the vertex and face counts",
                ))
            }
        }
    } else {
        (first_no, head)
    };
    let count = |k: usize, what: &str| -> Result<usize, MeshError> {
        counts
            .get(k)
            .and_then(|t| t.parse::<usize>().ok())
            .ok_or_else(|| {
                parse_error(
                    path,
                    format!("line {counts_no}"),
                    format!("expected the {what} count, found {:?}", counts.get(k)),
                )
            })
    };
    let nv = count(0, "vertex")?;
    let nf = count(1, "face")?;

    // Capacities are capped by the file size so that a bogus header cannot exhaust memory.
    let cap = |n: usize| n.min(data.len() / 4);
    let mut positions = Vec::with_capacity(cap(nv));
    let mut colors: Vec<[f32; 3]> = Vec::with_capacity(if lay.colors { cap(nv) } else { 0 });
    let mut uvs: Vec<[f32; 2]> = Vec::with_capacity(if lay.texcoords { cap(nv) } else { 0 });
    let mut last_line = counts_no;
    for v in 0..nv {
        let Some((no, line)) = lines.next() else {
            return Err(parse_error(
                path,
                format!("vertex {v}"),
                format!("file ends after line {last_line}, but the header announces {nv} vertices"),
            ));
        };
        last_line = no;
        let at = || format!("line {no}");
        let t = tokens(path, no, line)?;
        let num = |k: usize, what: &str| -> Result<f32, MeshError> {
            let s = t
                .get(k)
                .ok_or_else(|| parse_error(path, at(), format!("vertex {v}: missing {what}")))?;
            s.parse::<f32>()
                .map_err(|_| parse_error(path, at(), format!("vertex {v}: bad {what} {s:?}")))
        };
        positions.push(Vec3::new(num(0, "x")?, num(1, "y")?, num(2, "z")?));
        let mut k = if lay.normals { 6 } else { 3 };
        if lay.colors {
            colors.push([num(k, "red")?, num(k + 1, "green")?, num(k + 2, "blue")?]);
            k += 3;
        }
        if lay.texcoords {
            // After an optional alpha: the last two numbers.
            let s = t.len().saturating_sub(2).max(k);
            uvs.push([num(s, "s")?, num(s + 1, "t")?]);
        }
    }

    let mut faces = FaceBuilder::with_capacity(cap(nf));
    let mut corners: Vec<u32> = Vec::with_capacity(8);
    for f in 0..nf {
        let Some((no, line)) = lines.next() else {
            return Err(parse_error(
                path,
                format!("face {f}"),
                format!("file ends after line {last_line}, but the header announces {nf} faces"),
            ));
        };
        last_line = no;
        let at = || format!("line {no}");
        let t = tokens(path, no, line)?;
        let n: usize = t.first().and_then(|s| s.parse().ok()).ok_or_else(|| {
            parse_error(path, at(), format!("face {f}: expected the corner count"))
        })?;
        if t.len() < n + 1 {
            return Err(parse_error(
                path,
                at(),
                format!("face {f}: {n} corners announced, {} given", t.len() - 1),
            ));
        }
        corners.clear();
        for s in &t[1..=n] {
            let i: u32 = s.parse().map_err(|_| {
                parse_error(path, at(), format!("face {f}: bad vertex index {s:?}"))
            })?;
            corners.push(i);
        }
        faces.push_polygon(&corners);
    }

    if lay.colors {
        normalize_colors(&mut colors);
    }
    let faces = faces.finish(&mut report);
    let mesh = Mesh {
        positions,
        faces,
        vertex_colors: lay.colors.then_some(colors),
        uvs: lay.texcoords.then_some(uvs),
        vertex_quality: None,
    };
    Ok((mesh, report))
}

/// The whitespace-separated tokens of line `no`, which must be UTF-8 (ASCII in practice).
fn tokens<'a>(path: &Path, no: usize, line: &'a [u8]) -> Result<Vec<&'a str>, MeshError> {
    std::str::from_utf8(line)
        .map(|s| s.split_ascii_whitespace().collect())
        .map_err(|_| parse_error(path, format!("line {no}"), "not valid text"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_util::write;
    use crate::io::{load, LoadOptions};

    fn load_str(text: &str) -> Result<(Mesh, LoadReport), MeshError> {
        let dir = tempfile::tempdir().unwrap();
        let p = write(&dir, "m.off", text.as_bytes());
        load(&p, &LoadOptions::default())
    }

    #[test]
    fn quad_and_pentagon() {
        let text = "OFF\n# comment\n9 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n\
                    2 0 0\n3 0 0\n3 1 0\n2.5 2 0 # apex\n2 1 0\n\n4 0 1 2 3\n5 4 5 6 7 8 255 0 0\n";
        let (m, r) = load_str(text).unwrap();
        assert_eq!(m.vertex_count(), 9);
        assert_eq!(m.positions[7], Vec3::new(2.5, 2.0, 0.0));
        assert_eq!(
            m.faces,
            vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7], [4, 7, 8]]
        );
        assert_eq!(r.source_faces, 2);
        assert_eq!(r.polygons_triangulated, 2);
        assert_eq!(r.source_face, Some(vec![0, 0, 1, 1, 1]));
        assert!(m.vertex_colors.is_none());
    }

    #[test]
    fn coff_colors_and_counts_on_header_line() {
        let text = "COFF 3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 51 255\n3 0 1 2\n";
        let (m, _) = load_str(text).unwrap();
        assert_eq!(
            m.vertex_colors.unwrap(),
            vec![[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.2]]
        );
        let text = "STCNOFF\n3 1 0\n0 0 0 0 0 1 0.5 0.5 0.5 0.1 0.2\n1 0 0 0 0 1 1 1 1 0.3 0.4\n\
                    0 1 0 0 0 1 0 0 0 0.5 0.6\n3 0 1 2\n";
        let (m, _) = load_str(text).unwrap();
        assert_eq!(m.vertex_colors.unwrap()[0], [0.5, 0.5, 0.5]);
        assert_eq!(m.uvs.unwrap(), vec![[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]]);
        assert_eq!(m.positions[1], Vec3::X);
    }

    #[test]
    fn errors_name_the_line_or_element() {
        let cases = [
            ("OFF\n3 1 0\n0 0 0\n1 0 zero\n0 1 0\n3 0 1 2\n", "line 4"),
            ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", "line 6"),
            ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", "line 6"),
            ("OFF\nthree 1 0\n", "line 2"),
            ("PLY\n", "line 1"),
            ("OFF BINARY\n", "line 1"),
            ("OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "face 1"),
            ("OFF\n3 1 0\n0 0 0\n", "vertex 1"),
        ];
        for (text, want) in cases {
            match load_str(text) {
                Err(MeshError::Parse { location, .. }) => assert_eq!(location, want, "{text:?}"),
                other => panic!("{text:?}: expected Parse, got {other:?}"),
            }
        }
        assert!(matches!(load_str(""), Err(MeshError::Empty { .. })));
    }
}
