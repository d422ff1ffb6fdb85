//! PLY reader (ASCII, binary little and big endian).
//!
//! The header is parsed by `ply-rs-bw`. Binary bodies of the usual layouts are decoded in bulk
//! by [`ply_bulk`]; ASCII files and the binary layouts it leaves out are read one element at a
//! time into small fixed-layout structs (not `ply-rs-bw`'s `HashMap`-based default element).
//! Either way an error names the element (`vertex 12`, `face 3041`, or `line N` for ASCII files).
//!
//! * Vertex properties: `x y z` (any numeric type), optional `red green blue` (or
//!   `diffuse_red ...`, `r g b`; integer types are divided by their maximum, floats kept) and
//!   optional `quality`. Other properties are ignored.
//! * Face property `vertex_indices` (or `vertex_index`): a list of any integer type; polygons are
//!   fan-triangulated in file order.
//! * Other elements (`edge`, `material`, ...) are read and discarded.

use std::io::{BufRead, ErrorKind};
use std::path::Path;

use glam::Vec3;
use ply_rs_bw::parser::{ParseError, Parser, Reader};
use ply_rs_bw::ply::{
    BeginList, ElementDef, Encoding, Header, Property, PropertyAccess, PropertyAccessResult,
    PropertyType, ScalarType,
};

use super::ply_body::{color_scale, is_index_list, slot_of, truncated, Body, Slot};
use super::{io_error, parse_error, ply_bulk, report_for, FaceBuilder};
use crate::{LoadReport, Mesh, MeshError};

/// Reads a PLY file as stored (not validated; see [`super::load`]).
pub(crate) fn read(path: &Path) -> Result<(Mesh, LoadReport), MeshError> {
    read_with(path, Reading::Bulk)
}

/// How to read a binary body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Reading {
    /// [`ply_bulk`] where it applies, else element by element.
    Bulk,
    /// Always element by element (the reference for the bulk reader's tests).
    #[cfg_attr(not(test), allow(dead_code))]
    Elementwise,
}

pub(super) fn read_with(path: &Path, reading: Reading) -> Result<(Mesh, LoadReport), MeshError> {
    let data = std::fs::read(path).map_err(|e| io_error(path, e))?;
    let file_len = data.len();
    let mut reader = Reader::new(&data[..]);
    let header = Parser::<Skip>::new()
        .read_header(&mut reader)
        .map_err(|e| parse_error(path, "header", e.to_string()))?;

    let vertex_def = header
        .elements
        .get("vertex")
        .ok_or_else(|| parse_error(path, "header", "no `vertex` element"))?;
    for p in ["x", "y", "z"] {
        match vertex_def.properties.get(p).map(|d| &d.data_type) {
            Some(PropertyType::Scalar(_)) => {}
            Some(PropertyType::List(..)) => {
                return Err(parse_error(
                    path,
                    "header",
                    format!("vertex `{p}` is a list"),
                ))
            }
            None => {
                return Err(parse_error(
                    path,
                    "header",
                    format!("vertex element has no `{p}` property"),
                ))
            }
        }
    }
    let has_scalar = |def: &ElementDef, slot: Slot| {
        def.properties.values().any(|p| {
            slot_of(&p.name) == Some(slot) && matches!(p.data_type, PropertyType::Scalar(_))
        })
    };
    let has_colors = [Slot::Red, Slot::Green, Slot::Blue]
        .into_iter()
        .all(|s| has_scalar(vertex_def, s));
    let has_quality = has_scalar(vertex_def, Slot::Quality);
    if let Some(face_def) = header.elements.get("face") {
        let list = face_def
            .properties
            .values()
            .find(|p| is_index_list(&p.name))
            .map(|p| &p.data_type);
        match list {
            Some(PropertyType::List(..)) => {}
            Some(PropertyType::Scalar(_)) => {
                return Err(parse_error(
                    path,
                    "header",
                    "face `vertex_indices` is not a list",
                ))
            }
            None => {
                return Err(parse_error(
                    path,
                    "header",
                    "face element has no `vertex_indices` (or `vertex_index`) list",
                ))
            }
        }
    }

    let big = match header.encoding {
        Encoding::BinaryLittleEndian => Some(false),
        Encoding::BinaryBigEndian => Some(true),
        Encoding::Ascii => None,
    };
    let body = match big {
        Some(big) if reading == Reading::Bulk && ply_bulk::supports(&header) => {
            let rest: &[u8] = reader.get_ref();
            ply_bulk::read(path, &header, rest, big, file_len)?
        }
        _ => read_elements(
            path,
            &header,
            &mut reader,
            has_colors,
            has_quality,
            file_len,
        )?,
    };
    let mut report = report_for(path, "ply");
    let faces = body.faces.finish(&mut report);
    let mesh = Mesh {
        positions: body.positions,
        faces,
        vertex_colors: body.colors.filter(|_| has_colors).map(|mut colors| {
            for c in colors.iter_mut().flatten() {
                *c = if c.is_finite() {
                    c.clamp(0.0, 1.0)
                } else {
                    0.0
                };
            }
            colors
        }),
        uvs: None,
        vertex_quality: body.quality.filter(|_| has_quality),
    };
    Ok((mesh, report))
}

/// The element-wise reader (ASCII and the binary layouts [`ply_bulk`] leaves out), one
/// `ply-rs-bw` element at a time.
fn read_elements<R: BufRead>(
    path: &Path,
    header: &Header,
    reader: &mut Reader<R>,
    has_colors: bool,
    has_quality: bool,
    file_len: usize,
) -> Result<Body, MeshError> {
    let mut positions: Vec<Vec3> = Vec::new();
    let mut colors: Vec<[f32; 3]> = Vec::new();
    let mut quality: Vec<f32> = Vec::new();
    let mut faces = FaceBuilder::default();
    let mut corners: Vec<u32> = Vec::with_capacity(8);
    let mut payload = Payload {
        path,
        encoding: header.encoding,
        // `line()` is the number of the line about to be read; count from the last header line.
        line: reader.line().saturating_sub(1),
    };
    // A bogus count in the header must not reserve more than the file could hold.
    let cap = |n: usize| n.min(file_len);
    for (name, def) in &header.elements {
        match name.as_str() {
            "vertex" => {
                positions.reserve(cap(def.count));
                if has_colors {
                    colors.reserve(cap(def.count));
                }
                if has_quality {
                    quality.reserve(cap(def.count));
                }
                payload.read_elements(reader, def, |_, v: PlyVertex| {
                    let a = v.values;
                    positions.push(Vec3::new(a[0], a[1], a[2]));
                    if has_colors {
                        colors.push([a[3], a[4], a[5]]);
                    }
                    if has_quality {
                        quality.push(a[6]);
                    }
                    Ok(())
                })?;
            }
            "face" => {
                faces = FaceBuilder::with_capacity(cap(def.count));
                payload.read_elements(reader, def, |i, f: PlyFace| {
                    if let Some(message) = f.bad {
                        return Err(parse_error(path, format!("face {i}"), message));
                    }
                    corners.clear();
                    for &k in &f.int {
                        let k = u32::try_from(k).map_err(|_| {
                            parse_error(
                                path,
                                format!("face {i}"),
                                format!("negative vertex index {k}"),
                            )
                        })?;
                        corners.push(k);
                    }
                    corners.extend_from_slice(&f.uint);
                    faces.push_polygon(&corners);
                    Ok(())
                })?;
            }
            _ => payload.read_elements(reader, def, |_, _: Skip| Ok(()))?,
        }
    }
    Ok(Body {
        positions,
        colors: has_colors.then_some(colors),
        quality: has_quality.then_some(quality),
        faces,
    })
}

/// Reading state shared by all elements of one file.
struct Payload<'a> {
    path: &'a Path,
    encoding: Encoding,
    /// Current line (ASCII files only).
    line: usize,
}

impl Payload<'_> {
    /// Reads the `def.count` elements of `def` in order and hands each to `each` with its index.
    fn read_elements<E: PropertyAccess, R: BufRead>(
        &mut self,
        reader: &mut Reader<R>,
        def: &ElementDef,
        mut each: impl FnMut(usize, E) -> Result<(), MeshError>,
    ) -> Result<(), MeshError> {
        let parser = Parser::<E>::new();
        let mut text = String::new();
        for i in 0..def.count {
            let element = match self.encoding {
                Encoding::BinaryLittleEndian => parser
                    .read_little_endian_element(reader.get_mut(), def)
                    .map_err(|e| self.binary_error(def, i, &e))?,
                Encoding::BinaryBigEndian => parser
                    .read_big_endian_element(reader.get_mut(), def)
                    .map_err(|e| self.binary_error(def, i, &e))?,
                Encoding::Ascii => {
                    // Blank lines between elements are tolerated.
                    loop {
                        text.clear();
                        self.line += 1;
                        let n = reader.get_mut().read_line(&mut text).map_err(|e| {
                            parse_error(
                                self.path,
                                format!("line {}", self.line),
                                format!("{} {i}: cannot read the line: {e}", def.name),
                            )
                        })?;
                        if n == 0 {
                            return Err(truncated(self.path, def, i, None));
                        }
                        if !text.trim().is_empty() {
                            break;
                        }
                    }
                    parser.read_ascii_element(text.trim(), def).map_err(|e| {
                        parse_error(
                            self.path,
                            format!("line {}", self.line),
                            format!("{} {i}: {e}", def.name),
                        )
                    })?
                }
            };
            each(i, element)?;
        }
        Ok(())
    }

    fn binary_error(&self, def: &ElementDef, i: usize, e: &ParseError) -> MeshError {
        if e.kind() == ErrorKind::UnexpectedEof {
            truncated(self.path, def, i, None)
        } else {
            parse_error(self.path, format!("{} {i}", def.name), e.to_string())
        }
    }
}

/// One vertex: x, y, z, r, g, b, quality (colours already in 0..1).
#[derive(Debug, Default)]
struct PlyVertex {
    values: [f32; Slot::COUNT],
}

impl PlyVertex {
    /// Stores `value`; `max` is the largest value of the integer type it came from (colours are
    /// divided by it), or 1 for floats.
    #[inline]
    fn set(&mut self, name: &str, value: f32, max: f32) -> PropertyAccessResult {
        let Some(slot) = slot_of(name) else {
            return PropertyAccessResult::Ignored;
        };
        let value = match slot {
            Slot::Red | Slot::Green | Slot::Blue => value / max,
            _ => value,
        };
        self.values[slot as usize] = value;
        PropertyAccessResult::Set
    }
}

impl PropertyAccess for PlyVertex {
    fn new() -> Self {
        Self::default()
    }

    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        let (value, ty) = match property {
            Property::Char(v) => (f32::from(v), ScalarType::Char),
            Property::UChar(v) => (f32::from(v), ScalarType::UChar),
            Property::Short(v) => (f32::from(v), ScalarType::Short),
            Property::UShort(v) => (f32::from(v), ScalarType::UShort),
            Property::Int(v) => (v as f32, ScalarType::Int),
            Property::UInt(v) => (v as f32, ScalarType::UInt),
            Property::Float(v) => (v, ScalarType::Float),
            Property::Double(v) => (v as f32, ScalarType::Double),
            _ => return PropertyAccessResult::Ignored,
        };
        self.set(name, value, color_scale(&ty))
    }

    fn set_float(&mut self, name: &str, value: f32) -> PropertyAccessResult {
        self.set(name, value, 1.0)
    }

    fn set_double(&mut self, name: &str, value: f64) -> PropertyAccessResult {
        self.set(name, value as f32, 1.0)
    }

    fn set_uchar(&mut self, name: &str, value: u8) -> PropertyAccessResult {
        self.set(name, f32::from(value), color_scale(&ScalarType::UChar))
    }
}

/// One face: its corner indices land in `int` or `uint` depending on the list type.
#[derive(Debug, Default)]
struct PlyFace {
    int: Vec<i32>,
    uint: Vec<u32>,
    bad: Option<String>,
}

impl PlyFace {
    fn push_signed(&mut self, values: impl IntoIterator<Item = i64>) {
        for v in values {
            match u32::try_from(v) {
                Ok(v) => self.uint.push(v),
                Err(_) => {
                    self.bad = Some(format!("vertex index {v} is out of range"));
                    return;
                }
            }
        }
    }
}

impl PropertyAccess for PlyFace {
    fn new() -> Self {
        Self::default()
    }

    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        if !is_index_list(name) {
            return PropertyAccessResult::Ignored;
        }
        match property {
            Property::ListChar(v) => self.push_signed(v.into_iter().map(i64::from)),
            Property::ListUChar(v) => self.uint.extend(v.into_iter().map(u32::from)),
            Property::ListShort(v) => self.push_signed(v.into_iter().map(i64::from)),
            Property::ListUShort(v) => self.uint.extend(v.into_iter().map(u32::from)),
            Property::ListInt(v) => self.push_signed(v.into_iter().map(i64::from)),
            Property::ListUInt(v) => self.uint.extend(v),
            _ => self.bad = Some(format!("`{name}` must be a list of integers")),
        }
        PropertyAccessResult::Set
    }

    fn begin_list_int(&mut self, name: &str, _len: usize) -> BeginList<'_, i32> {
        if is_index_list(name) {
            BeginList::Fill(&mut self.int)
        } else {
            BeginList::UseSetter
        }
    }

    fn begin_list_uint(&mut self, name: &str, _len: usize) -> BeginList<'_, u32> {
        if is_index_list(name) {
            BeginList::Fill(&mut self.uint)
        } else {
            BeginList::UseSetter
        }
    }
}

/// An element the reader does not use: every property is ignored.
#[derive(Debug)]
struct Skip;

impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

#[cfg(test)]
mod bulk_tests;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_util::write;
    use crate::io::{load, LoadOptions};

    /// A quad and a pentagon over 9 vertices with colours and quality.
    const POS: [[f32; 3]; 9] = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [2.0, 0.0, 0.0],
        [3.0, 0.0, 0.0],
        [3.0, 1.0, 0.0],
        [2.5, 2.0, 0.0],
        [2.0, 1.0, 0.0],
    ];
    const POLYS: [&[i32]; 2] = [&[0, 1, 2, 3], &[4, 5, 6, 7, 8]];

    fn header(format: &str) -> String {
        format!(
            "ply\nformat {format} 1.0\ncomment test\nelement vertex 9\nproperty float x\n\
             property float y\nproperty float z\nproperty uchar red\nproperty uchar green\n\
             property uchar blue\nproperty float quality\nelement face 2\n\
             property list uchar int vertex_indices\nelement edge 1\nproperty int vertex1\n\
             property int vertex2\nend_header\n"
        )
    }

    fn ascii() -> Vec<u8> {
        let mut s = header("ascii");
        for (i, p) in POS.iter().enumerate() {
            s.push_str(&format!(
                "{} {} {} {} 0 255 {}\n",
                p[0],
                p[1],
                p[2],
                i * 10,
                i as f32 * 0.5
            ));
        }
        for f in POLYS {
            s.push_str(&f.len().to_string());
            for i in f {
                s.push_str(&format!(" {i}"));
            }
            s.push('\n');
        }
        s.push_str("0 1\n");
        s.into_bytes()
    }

    fn binary(big: bool) -> Vec<u8> {
        let fmt = if big {
            "binary_big_endian"
        } else {
            "binary_little_endian"
        };
        let mut b = header(fmt).into_bytes();
        let f32b = |x: f32| {
            if big {
                x.to_be_bytes()
            } else {
                x.to_le_bytes()
            }
        };
        let i32b = |x: i32| {
            if big {
                x.to_be_bytes()
            } else {
                x.to_le_bytes()
            }
        };
        for (i, p) in POS.iter().enumerate() {
            for &c in p {
                b.extend(f32b(c));
            }
            b.extend([(i * 10) as u8, 0, 255]);
            b.extend(f32b(i as f32 * 0.5));
        }
        for f in POLYS {
            b.push(f.len() as u8);
            for &i in f {
                b.extend(i32b(i));
            }
        }
        b.extend(i32b(0));
        b.extend(i32b(1));
        b
    }

    fn check(m: &Mesh, r: &LoadReport) {
        assert_eq!(m.vertex_count(), 9);
        assert_eq!(m.positions[7], Vec3::new(2.5, 2.0, 0.0));
        assert_eq!(
            m.faces,
            vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7], [4, 7, 8]]
        );
        assert_eq!(r.source_faces, 2);
        assert_eq!(r.polygons_triangulated, 2);
        assert_eq!(r.source_face, Some(vec![0, 0, 1, 1, 1]));
        let c = m.vertex_colors.as_ref().expect("colours");
        assert_eq!(c[0], [0.0, 0.0, 1.0]);
        assert_eq!(c[5], [50.0 / 255.0, 0.0, 1.0]);
        let q = m.vertex_quality.as_ref().expect("quality");
        assert_eq!(q[3], 1.5);
        assert_eq!(q.len(), 9);
        assert_eq!(r.format, "ply");
    }

    #[test]
    fn ascii_binary_le_and_be_agree() {
        let dir = tempfile::tempdir().unwrap();
        for (name, bytes) in [
            ("a.ply", ascii()),
            ("le.ply", binary(false)),
            ("be.ply", binary(true)),
        ] {
            let p = write(&dir, name, &bytes);
            let (m, r) =
                load(&p, &LoadOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
            check(&m, &r);
        }
    }

    #[test]
    fn double_coordinates_and_uint_lists_without_colors() {
        let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty double x\n\
                      property double y\nproperty double z\nelement face 1\n\
                      property list uchar uint vertex_index\nend_header\n"
            .to_vec();
        for p in [[0.0f64, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.25]] {
            for c in p {
                b.extend(c.to_le_bytes());
            }
        }
        b.push(3);
        for i in [0u32, 1, 2] {
            b.extend(i.to_le_bytes());
        }
        let dir = tempfile::tempdir().unwrap();
        let p = write(&dir, "d.ply", &b);
        let (m, r) = load(&p, &LoadOptions::default()).unwrap();
        assert_eq!(m.positions[2], Vec3::new(0.0, 1.0, 0.25));
        assert_eq!(m.faces, vec![[0, 1, 2]]);
        assert!(m.vertex_colors.is_none() && m.vertex_quality.is_none());
        assert_eq!(r.source_face, None);
    }

    #[test]
    fn truncated_binary_names_the_element() {
        let dir = tempfile::tempdir().unwrap();
        let full = binary(false);
        // Cut inside the second face (the pentagon), and inside vertex 4.
        let header_len = header("binary_little_endian").len();
        let face1 = header_len + 9 * 19 + 17 + 3;
        let vertex4 = header_len + 4 * 19 + 5;
        for (cut, want) in [(face1, "face 1"), (vertex4, "vertex 4")] {
            let p = write(&dir, "t.ply", &full[..cut]);
            match load(&p, &LoadOptions::default()) {
                Err(MeshError::Parse {
                    location, message, ..
                }) => {
                    assert_eq!(location, want);
                    assert!(message.contains("truncated"), "{message}");
                }
                other => panic!("expected Parse, got {other:?}"),
            }
        }
    }

    #[test]
    fn ascii_errors_name_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let text = String::from_utf8(ascii()).unwrap();
        // Header is 17 lines; vertex 2 is on line 20.
        let bad = text.replacen("1 1 0 20", "1 oops 0 20", 1);
        let p = write(&dir, "bad.ply", bad.as_bytes());
        match load(&p, &LoadOptions::default()) {
            Err(MeshError::Parse { location, .. }) => assert_eq!(location, "line 20"),
            other => panic!("expected Parse, got {other:?}"),
        }
        let cut = &text[..text.len() - 16];
        let p = write(&dir, "cut.ply", cut.as_bytes());
        match load(&p, &LoadOptions::default()) {
            Err(MeshError::Parse { location, .. }) => assert_eq!(location, "face 1"),
            other => panic!("expected Parse, got {other:?}"),
        }
    }

    #[test]
    fn bad_headers() {
        let dir = tempfile::tempdir().unwrap();
        for text in [
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n",
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
             property float z\nelement face 1\nproperty int foo\nend_header\n0 0 0\n1\n",
            "not a ply\n",
        ] {
            let p = write(&dir, "h.ply", text.as_bytes());
            match load(&p, &LoadOptions::default()) {
                Err(MeshError::Parse { location, .. }) => assert_eq!(location, "header"),
                other => panic!("expected Parse, got {other:?}"),
            }
        }
    }

    #[test]
    fn negative_index_is_an_error() {
        let text = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
                    property float z\nelement face 1\nproperty list uchar int vertex_indices\n\
                    end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n";
        let dir = tempfile::tempdir().unwrap();
        let p = write(&dir, "n.ply", text.as_bytes());
        match load(&p, &LoadOptions::default()) {
            Err(MeshError::Parse { location, .. }) => assert_eq!(location, "face 0"),
            other => panic!("expected Parse, got {other:?}"),
        }
    }
}
