//! The memory layout of the packet BVH: 8-wide nodes, leaf references, leaf triangles stored
//! coordinate by coordinate, and the flattening of an obvhs binary BVH into them.

use glam::Vec3;
use obvhs::{bvh2::Bvh2, triangle::Triangle};
use rayon::prelude::*;

use super::PacketBvh;

/// A node reference: an inner node index, or, with the `LEAF` bit, a leaf: its number of
/// triangles less one in bits 32..40 and its first triangle slot in bits 0..32 (see
/// [`leaf_ref`]).
pub(super) type NodeRef = u64;
pub(super) const LEAF: u64 = 1 << 63;
pub(super) const EMPTY: u64 = u64::MAX;
/// The low 32 bits of a leaf reference: its first slot.
const SLOT_BITS: u64 = 0xffff_ffff;

/// Triangles tested together: a leaf is tested in runs of up to `RUN` (see [`FLOATS`]), one
/// lane each.
pub(super) const RUN: usize = meshgaze_core::lanes::LANES;

/// Children per node, tested together, one lane each.
pub(super) const W: usize = meshgaze_core::lanes::LANES;

/// The reference of a leaf of `count` triangles from slot `first` (obvhs caps leaves at 255
/// triangles).
fn leaf_ref(first: usize, count: u32) -> NodeRef {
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

/// The input triangle indices of bvh2 leaf `n2`.
fn leaf_prims(bvh: &Bvh2, n2: u32) -> &[u32] {
    let leaf = &bvh.nodes[n2 as usize];
    &bvh.primitive_indices[leaf.first_index as usize..(leaf.first_index + leaf.prim_count) as usize]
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
fn write_run(tris: &[Triangle], ids: &[u32], prims: &[u32], out: &mut [f32]) {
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
const PAD_ROOT: f32 = 1e-6;

/// Widens a box a little so that slab tests, rounded in `f32`, never cull a ray that the
/// triangle test accepts near the box's boundary.
fn padded(min: Vec3, max: Vec3, abs_pad: f32) -> ([f32; 3], [f32; 3]) {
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

/// The bvh2 nodes that become the children of the node made from inner bvh2 node `n2`: its
/// two children, then repeatedly the largest (by surface area) inner one replaced by its two
/// children, until there are `W` or only leaves. Returns them and their number.
fn collapse(bvh: &Bvh2, n2: u32) -> ([u32; W], usize) {
    let first = bvh.nodes[n2 as usize].first_index;
    let mut kids = [first; W];
    kids[1] = first + 1;
    let mut nk = 2;
    while nk < W {
        let mut best: Option<(usize, f32)> = None;
        for (i, &k) in kids[..nk].iter().enumerate() {
            let node = &bvh.nodes[k as usize];
            let area = node.aabb.half_area();
            if !node.is_leaf() && best.is_none_or(|(_, a)| area > a) {
                best = Some((i, area));
            }
        }
        let Some((i, _)) = best else { break };
        let first = bvh.nodes[kids[i] as usize].first_index;
        kids[i] = first;
        kids[nk] = first + 1;
        nk += 1;
    }
    (kids, nk)
}

/// Assigns leaf triangle slots in the order leaves are met: bvh2 leaves in slot order, and
/// the number of slots so far.
struct Slots {
    leaves: Vec<u32>,
    count: usize,
}

impl Slots {
    /// The reference of bvh2 leaf `n2`, given the next slots.
    fn leaf(&mut self, bvh: &Bvh2, n2: u32) -> NodeRef {
        let first = self.count;
        let count = bvh.nodes[n2 as usize].prim_count;
        self.count += count as usize;
        self.leaves.push(n2);
        leaf_ref(first, count)
    }
}

impl PacketBvh {
    /// Flattens an obvhs [`Bvh2`] built over `tris` (leaf primitive ranges index
    /// `bvh.primitive_indices`) into a `W`-wide BVH, merging each node with its largest
    /// descendants. Nodes and leaves are laid out depth first. The casts return `ids[i]` for a
    /// hit on `tris[i]`; `u32::MAX` means a miss.
    pub(crate) fn from_bvh2(bvh: &Bvh2, tris: &[Triangle], ids: &[u32]) -> PacketBvh {
        assert_eq!(tris.len(), ids.len());
        let mut out = PacketBvh::default();
        if tris.is_empty() || bvh.nodes.is_empty() {
            return out;
        }
        let mut slots = Slots {
            leaves: Vec::with_capacity(tris.len() / 2 + 1),
            count: 0,
        };
        let depth = if bvh.nodes[0].is_leaf() {
            out.root = slots.leaf(bvh, 0);
            0
        } else {
            out.root = 0;
            out.flatten_nodes(bvh, &mut slots)
        };
        out.stack_len = (W - 1) * depth + 1;
        out.tris = fill_triangles(bvh, tris, ids, &slots);
        out.triangles = slots.count;
        out
    }

    /// Builds the inner nodes from the inner bvh2 root down, depth first; returns the depth.
    fn flatten_nodes(&mut self, bvh: &Bvh2, slots: &mut Slots) -> usize {
        let root = &bvh.nodes[0];
        let abs_pad = (root.aabb.max - root.aabb.min).length() * PAD_ROOT;
        self.nodes.push(Node::default());
        let mut depth = 0;
        // (bvh2 node, node slot to fill, depth)
        let mut todo: Vec<(u32, u64, usize)> = vec![(0, 0, 1)];
        while let Some((n2, slot, level)) = todo.pop() {
            depth = depth.max(level);
            let (kids, nk) = collapse(bvh, n2);
            let mut node = Node::default();
            let mut inner = [(0u32, 0u64); W];
            let mut ni = 0;
            for (i, &k) in kids[..nk].iter().enumerate() {
                let b = &bvh.nodes[k as usize];
                let (lo, hi) = padded(b.aabb.min.into(), b.aabb.max.into(), abs_pad);
                for a in 0..3 {
                    node.planes[a][i] = lo[a];
                    node.planes[a + 3][i] = hi[a];
                }
                node.child[i] = if b.is_leaf() {
                    slots.leaf(bvh, k)
                } else {
                    let s = self.nodes.len() as u64;
                    self.nodes.push(Node::default());
                    inner[ni] = (k, s);
                    ni += 1;
                    s
                };
            }
            self.nodes[slot as usize] = node;
            // Depth-first layout: the first child's subtree follows its parent.
            todo.extend(inner[..ni].iter().rev().map(|&(k, s)| (k, s, level + 1)));
        }
        depth
    }
}

/// The triangle array (see [`FLOATS`]) of the leaves in `slots`, filled in parallel.
fn fill_triangles(bvh: &Bvh2, tris: &[Triangle], ids: &[u32], slots: &Slots) -> Vec<f32> {
    let mut floats = vec![0.0f32; FLOATS * slots.count + WINDOW];
    let mut parts = Vec::with_capacity(slots.leaves.len());
    let mut f_rest = &mut floats[..FLOATS * slots.count];
    for &n2 in &slots.leaves {
        let n = bvh.nodes[n2 as usize].prim_count as usize;
        let (f, fr) = std::mem::take(&mut f_rest).split_at_mut(FLOATS * n);
        f_rest = fr;
        parts.push((n2, f));
    }
    parts.into_par_iter().for_each(|(n2, f)| {
        let prims = leaf_prims(bvh, n2);
        for (run, out) in prims.chunks(RUN).zip(f.chunks_mut(FLOATS * RUN)) {
            write_run(tris, ids, run, out);
        }
    });
    floats
}
