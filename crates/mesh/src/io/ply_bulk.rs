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

use super::ply_body::{color_scale, is_index_list, slot_of, truncated, Body, Slot};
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
