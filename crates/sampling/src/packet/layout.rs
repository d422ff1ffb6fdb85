//! The memory layout of the packet BVH: 8-wide nodes, leaf references and leaf triangles stored
//! coordinate by coordinate ([`super::build`] fills them).

use glam::Vec3;
use obvhs::triangle::Triangle;

/// A node reference: an inner node index, or, with the `LEAF` bit, a leaf: its number of
/// triangles less one in bits 32..40 and its first triangle slot in bits 0..32 (see
/// [`leaf_ref`]).
pub(super) type NodeRef = u64;
pub(super) const LEAF: u64 = 1 << 63;
pub(super) const EMPTY: u64 = u64::MAX;
/// The low 32 bits of a leaf reference: its first slot.
pub(super) const SLOT_BITS: u64 = 0xffff_ffff;

/// Triangles tested together: a leaf is tested in runs of up to `RUN` (see [`FLOATS`]), one
/// lane each.
pub(super) const RUN: usize = meshgaze_core::lanes::LANES;

/// Children per node, tested together, one lane each.
pub(super) const W: usize = meshgaze_core::lanes::LANES;

/// The reference of a leaf of `count` triangles from slot `first` (obvhs caps leaves at 255
/// triangles).
pub(super) fn leaf_ref(first: usize, count: u32) -> NodeRef {
    assert!(
        first + (count as usize) <= ID_TAG as usize,
        "mesh too large for the BVH layout (over 1,073,741,824 triangles)"
    );
    debug_assert!((1..=256).contains(&count));
    LEAF | (u64::from(count - 1) << 32) | first as u64
}

/// The runs of leaf `r`: (first slot, triangles), at most [`RUN`] triangles each.
#[inline(always)]
pub(super) fn leaf_runs(r: NodeRef) -> impl Iterator<Item = (usize, usize)> {
    let first = (r & SLOT_BITS) as usize;
    let count = (((r & !LEAF) >> 32) + 1) as usize;
    (0..count.div_ceil(RUN)).map(move |k| (first + RUN * k, (count - RUN * k).min(RUN)))
}

/// `W` children: `planes[k][i]` is child `i`'s min x, y, z (k = 0..3) and max x, y, z
/// (k = 3..6). Empty slots have NaN planes, which every slab test rejects, and
/// `child = EMPTY`.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(super) struct Node {
    pub(super) planes: [[f32; W]; 6],
    pub(super) child: [NodeRef; W],
}

impl Default for Node {
    fn default() -> Self {
        Node {
            planes: [[f32::NAN; W]; 6],
            child: [EMPTY; W],
        }
    }
}

/// Leaf triangles, ten values each (40 bytes), in runs of up to [`RUN`]: a run of `m`
/// triangles from slot `s` holds, from `FLOATS * s`, the vertices `v0`, `v1`, `v2` as the mesh
/// gives them, coordinate by coordinate: `m` values of `v0.x`, then `m` of `v0.y`, ..., `m` of
/// `v2.z`, then the `m` triangle ids, which the casts return. The vertices are stored, not
/// edges, so that faces sharing an edge see the same two points, which the watertight test
/// needs. A run is read with eight-lane loads, whose lanes past `m` hold other data and are
/// ignored; the buffer has `WINDOW - FLOATS` values to spare at the end, so that a whole
/// [`WINDOW`] can be read from any run's start, whatever its length. Such lanes must
/// not hold subnormal numbers, which would slow the arithmetic down many times: ids are stored
/// as the bits `ID_TAG | id`, an `f32` of exponent 128 or more.
pub(super) const FLOATS: usize = 10;
/// The values a run's test may read from its start: the blocks of a full run and one load
/// past them.
pub(super) const WINDOW: usize = FLOATS * RUN + RUN;
/// Index of the id block among a run's `FLOATS` blocks.
const ID_BLOCK: usize = 9;
const ID_TAG: u32 = 1 << 30;

/// Writes run `prims` (input triangle indices) into `out`, `FLOATS * prims.len()` values.
pub(super) fn write_run(tris: &[Triangle], ids: &[u32], prims: &[u32], out: &mut [f32]) {
    let m = prims.len();
    debug_assert!(m <= RUN && out.len() == FLOATS * m);
    for (lane, &i) in prims.iter().enumerate() {
        let t = &tris[i as usize];
        for (v, p) in [t.v0, t.v1, t.v2].iter().enumerate() {
            for a in 0..3 {
                out[(3 * v + a) * m + lane] = p[a];
            }
        }
        let id = ids[i as usize];
        assert!(id < ID_TAG, "triangle id too large");
        out[ID_BLOCK * m + lane] = f32::from_bits(ID_TAG | id);
    }
}

/// The id of lane `i` of the run of `m` triangles from `slot`.
#[inline(always)]
pub(super) fn run_id(tris: &[f32], slot: usize, m: usize, i: usize) -> u32 {
    tris[FLOATS * slot + ID_BLOCK * m + i].to_bits() & !ID_TAG
}

/// Box padding, relative to the box's largest extent: covers the rounding of the slab tests.
const PAD_EXTENT: f32 = 1.0 / 4096.0;
/// Box padding, relative to the largest coordinate magnitude (2^-20, a few `f32` ulps).
const PAD_MAGNITUDE: f32 = 1.0 / 1_048_576.0;
/// Box padding, relative to the root box's diagonal.
pub(super) const PAD_ROOT: f32 = 1e-6;

/// Widens a box a little so that slab tests, rounded in `f32`, never cull a ray that the
/// triangle test accepts near the box's boundary.
pub(super) fn padded(min: Vec3, max: Vec3, abs_pad: f32) -> ([f32; 3], [f32; 3]) {
    let ext = (max - min).max_element();
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    for a in 0..3 {
        let mag = min[a].abs().max(max[a].abs());
        let pad = ext * PAD_EXTENT + mag * PAD_MAGNITUDE + abs_pad;
        lo[a] = min[a] - pad;
        hi[a] = max[a] + pad;
    }
    (lo, hi)
}
