//! Tests of the bulk reader ([`crate::io::ply_bulk`]) against the element-wise one, on every
//! binary layout: they sit under the dispatcher, which owns both readers, so the bulk reader
//! itself imports nothing from it.

use glam::Vec3;
use proptest::prelude::*;

use super::{read_with, Reading};
use crate::io::test_util::write;
use crate::io::{load, LoadOptions};
use crate::{LoadReport, Mesh, MeshError};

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
