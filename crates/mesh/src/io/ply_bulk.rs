//! Bulk reader for the body of binary PLY files: decodes the vertex element straight from the
//! bytes (in parallel, as every vertex has the same size) and walks the faces once, with no
//! per-element allocation or property lookup by name.
//!
//! Covered: both endiannesses, any scalar type for every vertex property, any integer type for
//! list counts and `vertex_indices`, extra scalar or list properties skipped by size. Headers
//! outside that (a vertex element with lists, a non-integer list count or index type, two index
//! lists) are left to the `ply-rs-bw` reader ([`supports`] says which).

use glam::Vec3;
use ply_rs_bw::ply::{ElementDef, Header, PropertyDef, PropertyType, ScalarType};
use rayon::prelude::*;

use super::ply::{color_scale, is_index_list, slot_of, truncated, Body, Slot};
use super::{parse_error, FaceBuilder};
use crate::MeshError;
use std::path::Path;

/// Size in bytes of a PLY scalar.
fn size_of(t: &ScalarType) -> usize {
    match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}

fn is_integer(t: &ScalarType) -> bool {
    !matches!(t, ScalarType::Float | ScalarType::Double)
}

/// The scalar of type `t` at the start of `b` (at least [`size_of`] bytes), as `f64`, which
/// holds every PLY scalar exactly.
#[inline]
fn decode(b: &[u8], t: &ScalarType, big: bool) -> f64 {
    macro_rules! num {
        ($ty:ty, $n:literal) => {{
            let mut raw = [0u8; $n];
            raw.copy_from_slice(&b[..$n]);
            f64::from(if big {
                <$ty>::from_be_bytes(raw)
            } else {
                <$ty>::from_le_bytes(raw)
            })
        }};
    }
    match t {
        ScalarType::Char => num!(i8, 1),
        ScalarType::UChar => num!(u8, 1),
        ScalarType::Short => num!(i16, 2),
        ScalarType::UShort => num!(u16, 2),
        ScalarType::Int => num!(i32, 4),
        ScalarType::UInt => num!(u32, 4),
        ScalarType::Float => num!(f32, 4),
        ScalarType::Double => num!(f64, 8),
    }
}

/// `true` if the bulk reader handles every element of `header`'s binary body.
pub(super) fn supports(header: &Header) -> bool {
    header.elements.values().all(|def| {
        let index_lists = def
            .properties
            .values()
            .filter(|p| is_index_list(&p.name))
            .count();
        def.properties.values().all(|p| match &p.data_type {
            PropertyType::Scalar(_) => true,
            PropertyType::List(count, item) => {
                def.name != "vertex"
                    && is_integer(count)
                    && (def.name != "face" || !is_index_list(&p.name) || is_integer(item))
            }
        }) && (def.name != "face" || index_lists == 1)
    })
}

/// Reads every element of the binary `body` (the bytes after the header) in header order.
/// `file_len` bounds what a header's counts may reserve.
pub(super) fn read<'a>(
    path: &'a Path,
    header: &'a Header,
    mut body: &'a [u8],
    big: bool,
    file_len: usize,
) -> Result<Body, MeshError> {
    let mut out = Body::default();
    for def in header.elements.values() {
        let element = Element {
            path,
            def,
            body,
            big,
        };
        body = match def.name.as_str() {
            "vertex" => read_vertices(element, &mut out)?,
            "face" => {
                out.faces = FaceBuilder::with_capacity(def.count.min(file_len));
                walk(element, &mut out.faces)?
            }
            _ => walk(element, &mut FaceBuilder::default())?,
        };
    }
    Ok(out)
}

/// One element's definition and the body from its first byte on.
#[derive(Clone, Copy)]
struct Element<'a> {
    path: &'a Path,
    def: &'a ElementDef,
    body: &'a [u8],
    big: bool,
}

/// A vertex property the mesh keeps: its byte offset in the vertex and its type.
#[derive(Clone)]
struct Field {
    offset: usize,
    ty: ScalarType,
}

/// Decodes the all-scalar vertex element; returns the rest of the body.
fn read_vertices<'a>(element: Element<'a>, out: &mut Body) -> Result<&'a [u8], MeshError> {
    let (path, def, body, big) = (element.path, element.def, element.body, element.big);
    let mut fields: [Option<Field>; Slot::COUNT] = std::array::from_fn(|_| None);
    let mut stride = 0usize;
    for p in def.properties.values() {
        let PropertyType::Scalar(ty) = &p.data_type else {
            return Err(parse_error(
                path,
                "header",
                "vertex lists are not supported here",
            ));
        };
        // As in the element-wise reader, a later property of the same meaning wins.
        if let Some(slot) = slot_of(&p.name) {
            fields[slot as usize] = Some(Field {
                offset: stride,
                ty: ty.clone(),
            });
        }
        stride += size_of(ty);
    }
    let field = |slot: Slot| fields[slot as usize].as_ref();
    // The header check guarantees x, y and z, so the stride is positive.
    let (Some(x), Some(y), Some(z)) = (field(Slot::X), field(Slot::Y), field(Slot::Z)) else {
        return Err(parse_error(path, "header", "vertex element has no x, y, z"));
    };
    let available = body.len() / stride;
    if available < def.count {
        // The property the body ends in.
        let left = body.len() - available * stride;
        let mut start = 0;
        let property = def.properties.values().find(|p| {
            start += match &p.data_type {
                PropertyType::Scalar(ty) => size_of(ty),
                PropertyType::List(..) => 0,
            };
            start > left
        });
        return Err(truncated(
            path,
            def,
            available,
            property.map(|p| p.name.as_str()),
        ));
    }
    let (records, rest) = body.split_at(def.count * stride);
    let value = |rec: &[u8], f: &Field| decode(&rec[f.offset..], &f.ty, big) as f32;
    let chunks = || records.par_chunks_exact(stride);
    out.positions = chunks()
        .map(|r| Vec3::new(value(r, x), value(r, y), value(r, z)))
        .collect();
    if let (Some(r), Some(g), Some(b)) = (field(Slot::Red), field(Slot::Green), field(Slot::Blue)) {
        let scaled = |rec: &[u8], f: &Field| value(rec, f) / color_scale(&f.ty);
        out.colors = Some(
            chunks()
                .map(|rec| [scaled(rec, r), scaled(rec, g), scaled(rec, b)])
                .collect(),
        );
    }
    if let Some(q) = field(Slot::Quality) {
        out.quality = Some(chunks().map(|rec| value(rec, q)).collect());
    }
    Ok(rest)
}

/// Walks the `def.count` elements of `def` (scalars and lists with integer counts), handing
/// each `vertex_indices` list to `faces` as a polygon; returns the rest of the body.
fn walk<'a>(element: Element<'a>, faces: &mut FaceBuilder) -> Result<&'a [u8], MeshError> {
    let (path, def, body, big) = (element.path, element.def, element.body, element.big);
    let properties: Vec<&PropertyDef> = def.properties.values().collect();
    if properties.is_empty() {
        // Elements without properties take no bytes, whatever their count.
        return Ok(body);
    }
    let keep_indices = def.name == "face";
    let mut corners: Vec<u32> = Vec::new();
    let mut pos = 0usize;
    for i in 0..def.count {
        for p in &properties {
            match &p.data_type {
                PropertyType::Scalar(ty) => pos += size_of(ty),
                PropertyType::List(count_ty, item_ty) => {
                    let count_end = pos + size_of(count_ty);
                    let Some(count) = body.get(pos..count_end) else {
                        return Err(truncated(path, def, i, Some(&p.name)));
                    };
                    let count = decode(count, count_ty, big);
                    if count < 0.0 {
                        return Err(parse_error(
                            path,
                            format!("{} {i}", def.name),
                            format!("`{}` has a negative length {count}", p.name),
                        ));
                    }
                    let item = size_of(item_ty);
                    let end = count_end + count as usize * item;
                    let Some(items) = body.get(count_end..end) else {
                        return Err(truncated(path, def, i, Some(&p.name)));
                    };
                    if keep_indices && is_index_list(&p.name) {
                        corners.clear();
                        for b in items.chunks_exact(item) {
                            let k = decode(b, item_ty, big);
                            if k < 0.0 {
                                return Err(parse_error(
                                    path,
                                    format!("face {i}"),
                                    format!("negative vertex index {k} in `{}`", p.name),
                                ));
                            }
                            // An integer below 2^32: exact.
                            corners.push(k as u32);
                        }
                        faces.push_polygon(&corners);
                    }
                    pos = end;
                }
            }
        }
        if pos > body.len() {
            return Err(truncated(path, def, i, None));
        }
    }
    Ok(&body[pos..])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::ply::{read_with, Reading};
    use crate::io::test_util::write;
    use crate::io::{load, LoadOptions};
    use crate::{LoadReport, Mesh};
    use proptest::prelude::*;

    /// A binary PLY layout: byte order, coordinate type, list count and index types, and
    /// whether properties and elements the reader skips are present.
    #[derive(Debug, Clone, Copy)]
    struct Layout {
        big: bool,
        double: bool,
        int_count: bool,
        uint_index: bool,
        extras: bool,
    }

    fn layouts() -> impl Iterator<Item = Layout> {
        (0..32u32).map(|bits| Layout {
            big: bits & 1 != 0,
            double: bits & 2 != 0,
            int_count: bits & 4 != 0,
            uint_index: bits & 8 != 0,
            extras: bits & 16 != 0,
        })
    }

    /// Appends values in the layout's byte order.
    struct Out {
        big: bool,
        bytes: Vec<u8>,
    }

    impl Out {
        fn put<const N: usize>(&mut self, le: [u8; N], be: [u8; N]) {
            self.bytes.extend(if self.big { be } else { le });
        }
        fn f32(&mut self, v: f32) {
            self.put(v.to_le_bytes(), v.to_be_bytes());
        }
        fn f64(&mut self, v: f64) {
            self.put(v.to_le_bytes(), v.to_be_bytes());
        }
        fn i32(&mut self, v: i32) {
            self.put(v.to_le_bytes(), v.to_be_bytes());
        }
    }

    /// Length of the header of [`file`] for `l` and `nv` vertices, `nf` faces.
    fn header(l: Layout, nv: usize, nf: usize) -> String {
        let order = if l.big { "big" } else { "little" };
        let coord = if l.double { "double" } else { "float" };
        let count = if l.int_count { "int" } else { "uchar" };
        let index = if l.uint_index { "uint" } else { "int" };
        let mut h = format!("ply\nformat binary_{order}_endian 1.0\nelement vertex {nv}\n");
        if l.extras {
            h.push_str("property uchar flags\n");
        }
        for c in ["x", "y", "z"] {
            h.push_str(&format!("property {coord} {c}\n"));
        }
        if l.extras {
            h.push_str(
                "property float nx\nproperty ushort red\nproperty ushort green\n\
                 property ushort blue\nproperty double quality\n",
            );
        }
        h.push_str(&format!("element face {nf}\n"));
        if l.extras {
            h.push_str("property int material\n");
        }
        h.push_str(&format!("property list {count} {index} vertex_indices\n"));
        if l.extras {
            h.push_str(
                "property list uchar float texcoord\nelement edge 1\nproperty int vertex1\n\
                 property list short uchar tags\n",
            );
        }
        h.push_str("end_header\n");
        h
    }

    /// A binary PLY of `positions` and `polygons` in layout `l` (extras: vertex `i` has flags
    /// `i`, colour `(i, 2i, 65535)`, quality `i / 4`).
    fn file(l: Layout, positions: &[[f32; 3]], polygons: &[Vec<u32>]) -> Vec<u8> {
        let mut out = Out {
            big: l.big,
            bytes: header(l, positions.len(), polygons.len()).into_bytes(),
        };
        for (i, p) in positions.iter().enumerate() {
            if l.extras {
                out.bytes.push(i as u8);
            }
            for &c in p {
                if l.double {
                    out.f64(f64::from(c));
                } else {
                    out.f32(c);
                }
            }
            if l.extras {
                out.f32(0.5);
                for c in [i as u16, (2 * i) as u16, u16::MAX] {
                    out.put(c.to_le_bytes(), c.to_be_bytes());
                }
                out.f64(i as f64 / 4.0);
            }
        }
        for (f, poly) in polygons.iter().enumerate() {
            if l.extras {
                out.i32(f as i32);
            }
            if l.int_count {
                out.i32(poly.len() as i32);
            } else {
                out.bytes.push(poly.len() as u8);
            }
            for &k in poly {
                out.i32(k as i32);
            }
            if l.extras {
                out.bytes.push(2);
                out.f32(0.25);
                out.f32(0.75);
            }
        }
        if l.extras {
            out.i32(7);
            out.put(3i16.to_le_bytes(), 3i16.to_be_bytes());
            out.bytes.extend([1, 2, 3]);
        }
        out.bytes
    }

    fn read_both(bytes: &[u8]) -> [Result<(Mesh, LoadReport), MeshError>; 2] {
        let dir = tempfile::tempdir().unwrap();
        let p = write(&dir, "m.ply", bytes);
        [
            read_with(&p, Reading::Bulk),
            read_with(&p, Reading::Elementwise),
        ]
    }

    /// Bit-identical meshes and reports.
    fn same(a: &(Mesh, LoadReport), b: &(Mesh, LoadReport)) -> bool {
        let bits = |m: &Mesh| -> Vec<u32> {
            m.positions
                .iter()
                .flat_map(|p| p.to_array())
                .map(f32::to_bits)
                .collect()
        };
        bits(&a.0) == bits(&b.0)
            && a.0.faces == b.0.faces
            && format!("{:?} {:?} {:?}", a.0.vertex_colors, a.0.vertex_quality, a.1)
                == format!("{:?} {:?} {:?}", b.0.vertex_colors, b.0.vertex_quality, b.1)
    }

    const POSITIONS: [[f32; 3]; 5] = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.1],
        [0.0, 1.0, -2.5],
        [0.5, 3.0e-8, 1.0e7],
    ];

    fn polygons() -> Vec<Vec<u32>> {
        vec![vec![0, 1, 2], vec![0, 2, 3, 4], vec![4, 3]]
    }

    #[test]
    fn every_layout_reads_as_written_and_as_element_by_element() {
        for l in layouts() {
            let [bulk, reference] = read_both(&file(l, &POSITIONS, &polygons()));
            let (bulk, reference) = (bulk.unwrap(), reference.unwrap());
            assert!(same(&bulk, &reference), "{l:?}");
            let (m, r) = bulk;
            assert_eq!(
                m.positions,
                POSITIONS.map(Vec3::from_array).to_vec(),
                "{l:?}"
            );
            assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 3], [0, 3, 4]], "{l:?}");
            assert_eq!((r.source_faces, r.polygons_skipped), (3, 1), "{l:?}");
            if l.extras {
                let c = m.vertex_colors.expect("colours");
                assert_eq!(c[3], [3.0 / 65535.0, 6.0 / 65535.0, 1.0], "{l:?}");
                assert_eq!(m.vertex_quality.expect("quality")[2], 0.5, "{l:?}");
            } else {
                assert!(m.vertex_colors.is_none() && m.vertex_quality.is_none());
            }
        }
    }

    #[test]
    fn truncated_anywhere_names_the_same_element_as_element_by_element() {
        for l in layouts() {
            let bytes = file(l, &POSITIONS, &polygons());
            let start = header(l, POSITIONS.len(), 3).len();
            for cut in start..bytes.len() {
                let [bulk, reference] = read_both(&bytes[..cut]);
                let location = |r: &Result<(Mesh, LoadReport), MeshError>| match r {
                    Err(MeshError::Parse {
                        location, message, ..
                    }) => {
                        assert!(message.contains("truncated"), "{l:?} {cut}: {message}");
                        location.clone()
                    }
                    other => panic!("{l:?} cut at {cut}: expected Parse, got {other:?}"),
                };
                assert_eq!(location(&bulk), location(&reference), "{l:?} cut at {cut}");
            }
        }
    }

    /// Loads `bytes` as `name` and returns the error and its message.
    fn load_error(name: &str, bytes: &[u8]) -> (MeshError, String) {
        let dir = tempfile::tempdir().unwrap();
        let p = write(&dir, name, bytes);
        let e = load(&p, &LoadOptions::default()).expect_err("bad input must fail");
        let message = e.to_string();
        assert!(message.contains(name), "{message}");
        (e, message)
    }

    #[test]
    fn errors_name_file_element_and_field() {
        // Little endian, float coordinates, uchar counts, int indices, with the extras.
        let l = layouts().nth(16).unwrap();
        let ok = file(l, &POSITIONS, &polygons());
        // flags, x y z, nx, red green blue, quality.
        const VERTEX: usize = 1 + 3 * 4 + 4 + 3 * 2 + 8;

        // Truncated inside vertex 2's y coordinate.
        let at = header(l, 5, 3).len() + 2 * VERTEX + 1 + 4 + 1;
        let (e, message) = load_error("cut.ply", &ok[..at]);
        assert!(matches!(&e, MeshError::Parse { location, .. } if location == "vertex 2"));
        assert!(message.contains("in `y`"), "{message}");

        // A wrong count: the header announces a fourth face.
        let more = [header(l, 5, 4).as_bytes(), &ok[header(l, 5, 3).len()..]].concat();
        let (e, message) = load_error("count.ply", &more);
        assert!(matches!(&e, MeshError::Parse { location, .. } if location == "face 3"));
        assert!(message.contains("`face`"), "{message}");

        // A wrong list count: face 0 claims 200 corners.
        let mut long = ok.clone();
        long[header(l, 5, 3).len() + 5 * VERTEX + 4] = 200;
        let (e, message) = load_error("list.ply", &long);
        assert!(matches!(&e, MeshError::Parse { .. }), "{e:?}");
        assert!(message.contains("`vertex_indices`"), "{message}");

        // A NaN y coordinate in vertex 3.
        let mut nan = POSITIONS;
        nan[3][1] = f32::NAN;
        let (e, message) = load_error("nan.ply", &file(l, &nan, &polygons()));
        assert!(matches!(e, MeshError::NonFinite { index: 3, .. }), "{e:?}");
        assert!(message.contains("vertex 3") && message.contains("y coordinate"));

        // An index out of range in face 1 (file polygon 1, first triangle).
        let mut far = polygons();
        far[1][2] = 9;
        let (e, message) = load_error("far.ply", &file(l, &POSITIONS, &far));
        assert!(
            matches!(
                e,
                MeshError::IndexOutOfRange {
                    face: 1,
                    index: 9,
                    vertices: 5,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(message.contains("face 1"), "{message}");

        // A negative index.
        let mut negative = file(l, &POSITIONS, &polygons());
        let first = header(l, 5, 3).len() + 5 * VERTEX + 5;
        negative[first..first + 4].copy_from_slice(&(-1i32).to_le_bytes());
        let (e, message) = load_error("neg.ply", &negative);
        assert!(matches!(&e, MeshError::Parse { location, .. } if location == "face 0"));
        assert!(message.contains("`vertex_indices`"), "{message}");
    }

    #[test]
    fn elements_without_properties_take_no_bytes() {
        let l = layouts().next().unwrap();
        let bytes = file(l, &POSITIONS, &polygons());
        let cut = bytes
            .windows(11)
            .position(|w| w == b"end_header\n")
            .unwrap();
        let mut with_empty = bytes[..cut].to_vec();
        with_empty.extend_from_slice(b"element nothing 1000000000000000000\n");
        with_empty.extend_from_slice(&bytes[cut..]);
        // Only the bulk reader: element by element, `ply-rs-bw` would visit every element.
        let dir = tempfile::tempdir().unwrap();
        let p = write(&dir, "empty.ply", &with_empty);
        let empty = read_with(&p, Reading::Bulk).unwrap();
        let [bulk, _] = read_both(&bytes);
        let bulk = bulk.unwrap();
        assert_eq!(empty.0.positions, bulk.0.positions);
        assert_eq!(empty.0.faces, bulk.0.faces);
        assert_eq!(empty.0.faces.len(), 3);
    }

    proptest! {
        #[test]
        fn random_meshes_read_as_element_by_element(
            bits in 0u32..32,
            positions in prop::collection::vec(prop::array::uniform3(any::<f32>()), 1..40),
            raw in prop::collection::vec(prop::collection::vec(any::<u32>(), 0..7), 0..40),
        ) {
            let l = layouts().nth(bits as usize).unwrap();
            let n = positions.len() as u32;
            let polygons: Vec<Vec<u32>> =
                raw.into_iter().map(|p| p.into_iter().map(|k| k % n).collect()).collect();
            let [bulk, reference] = read_both(&file(l, &positions, &polygons));
            let (bulk, reference) = (bulk.unwrap(), reference.unwrap());
            prop_assert!(same(&bulk, &reference));
            let bits = |v: &[[f32; 3]]| -> Vec<u32> { v.iter().flatten().map(|c| c.to_bits()).collect() };
            let read: Vec<[f32; 3]> = bulk.0.positions.iter().map(|p| p.to_array()).collect();
            prop_assert_eq!(bits(&read), bits(&positions));
        }
    }
}
