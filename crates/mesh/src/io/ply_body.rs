//! The PLY body both readers fill and the header helpers they share (which vertex properties
//! are kept, which face list holds the indices, colour scales, the truncation error): below the
//! dispatcher ([`super::ply`]) and the bulk reader ([`super::ply_bulk`]), importing neither.

use std::path::Path;

use glam::Vec3;
use ply_rs_bw::ply::{ElementDef, ScalarType};

use super::{parse_error, FaceBuilder};
use crate::MeshError;

/// The vertex and face data of a PLY body, as read from the file.
#[derive(Default)]
pub(super) struct Body {
    pub(super) positions: Vec<Vec3>,
    /// Colours divided by their type's scale (not yet clamped), if the vertices have them.
    pub(super) colors: Option<Vec<[f32; 3]>>,
    pub(super) quality: Option<Vec<f32>>,
    pub(super) faces: FaceBuilder,
}

/// The error for a body that ends inside element `read` of `def`, in `property` where known.
pub(super) fn truncated(
    path: &Path,
    def: &ElementDef,
    read: usize,
    property: Option<&str>,
) -> MeshError {
    let within = property.map(|p| format!(" in `{p}`")).unwrap_or_default();
    parse_error(
        path,
        format!("{} {read}", def.name),
        format!(
            "file ends early (truncated?){within}: the header announces {} `{}` elements, {read} read",
            def.count, def.name
        ),
    )
}

/// Per-vertex values the reader keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Slot {
    X,
    Y,
    Z,
    Red,
    Green,
    Blue,
    Quality,
}

impl Slot {
    /// Number of slots.
    pub(super) const COUNT: usize = 7;
}

pub(super) fn slot_of(name: &str) -> Option<Slot> {
    Some(match name {
        "x" => Slot::X,
        "y" => Slot::Y,
        "z" => Slot::Z,
        "red" | "r" | "diffuse_red" => Slot::Red,
        "green" | "g" | "diffuse_green" => Slot::Green,
        "blue" | "b" | "diffuse_blue" => Slot::Blue,
        "quality" => Slot::Quality,
        _ => return None,
    })
}

pub(super) fn is_index_list(name: &str) -> bool {
    name == "vertex_indices" || name == "vertex_index"
}

/// What a colour component of type `t` is divided by to land in 0..1, in both readers: the type's maximum for 8 and 16 bit integers, 255 for 32 bit ones (files that store
/// 0..255 in an `int`), 1 for floats.
pub(super) fn color_scale(t: &ScalarType) -> f32 {
    match t {
        ScalarType::Char => f32::from(i8::MAX),
        ScalarType::UChar => f32::from(u8::MAX),
        ScalarType::Short => f32::from(i16::MAX),
        ScalarType::UShort => f32::from(u16::MAX),
        ScalarType::Int | ScalarType::UInt => f32::from(u8::MAX),
        ScalarType::Float | ScalarType::Double => 1.0,
    }
}
