//! Closest-hit traversal of a wide BVH for bundles of rays that share an origin.
//!
//! View Cone Sampling casts, per gaze sample, a hundred rays from one eye position within a few
//! degrees of each other. The BVH here is laid out for that ([`layout`]):
//!
//! - 8-wide nodes with the children's boxes side by side, so one ray tests all children at once
//!   (one AVX2 step where the CPU has AVX2, detected at run time, else two SSE2 steps);
//! - each leaf's triangles stored together, coordinate by coordinate, with the id the casts
//!   return (40 bytes a triangle, no padding lanes), tested eight at a time
//!   ([`ray_triangle`]); a hit needs no further lookup;
//! - a bundle ([`bundle`]) descends the upper tree as a packet ([`traverse`]): each node
//!   visited carries the mask of rays still in it, and child boxes are tested against eight
//!   rays at a time, after a cheaper test of all children against the range of those eight
//!   rays' directions; once fewer than `packet_min` rays share a node, each of them finishes
//!   alone with a conventional front-to-back stack traversal;
//! - rays of a bundle are put in a space-filling-curve order first, so that rays sharing a
//!   node share lane groups and consecutive single-ray traversals reuse cached nodes.
//!
//! The ray/triangle test is watertight ([`ray_triangle`]): a ray through an edge or a vertex
//! shared by faces hits one of them. Node boxes are padded so that rounding in the box tests
//! never culls a triangle hit.
//!
//! Between faces at exactly the same distance the tie rule of [`ray_triangle`] chooses (a front
//! face, then the smaller id), and nothing at or before a ray's closest hit is culled, so a
//! ray's hit does not depend on the tree, the visiting order or the kernels' lane width
//! ([`meshgaze_core::lanes`]).

mod build;
mod bundle;
mod layout;
mod ray_triangle;
mod traverse;

#[cfg(test)]
mod tests;

use glam::DVec3;
use meshgaze_core::lanes::{with_lanes, Avx2};

use bundle::Bundle;
use layout::{Node, NodeRef};

/// Most rays one packet holds; longer bundles are cast as several packets (a `u128` mask).
pub(crate) const MAX_PACKET: usize = 128;

/// Default of [`PacketBvh::packet_min`]: below 16 rays a node's rays finish one by one.
const PACKET_MIN: u32 = 16;

/// A BVH laid out for bundle traversal. Built once; casts take `&self` and may run on many
/// threads at once.
#[derive(Debug)]
pub(crate) struct PacketBvh {
    nodes: Vec<Node>,
    /// The root: node 0, or a leaf when the whole mesh fits in one.
    root: NodeRef,
    /// Leaf triangles (see [`layout::FLOATS`]).
    tris: Vec<f32>,
    /// Number of triangles.
    triangles: usize,
    /// Entries a single-ray traversal stack needs: `W - 1` per level of the deepest path.
    stack_len: usize,
    /// A node shared by fewer rays than this is finished ray by ray.
    packet_min: u32,
    /// AVX2, where detected, for the eight-lane kernels.
    avx: Option<Avx2>,
}

impl Default for PacketBvh {
    fn default() -> Self {
        PacketBvh {
            nodes: Vec::new(),
            root: 0,
            tris: Vec::new(),
            triangles: 0,
            stack_len: 1,
            packet_min: PACKET_MIN,
            avx: Avx2::detect(),
        }
    }
}

/// Per-thread buffers reused from cast to cast: the bundle, the packet stack, the single-ray
/// stack.
struct Scratch(Box<Bundle>, Vec<(NodeRef, u128)>, Vec<(NodeRef, f32)>);

impl Scratch {
    fn new() -> Scratch {
        Scratch(Box::new(Bundle::empty()), Vec::new(), Vec::new())
    }
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Option<Scratch>> = const { std::cell::RefCell::new(None) };
}

impl PacketBvh {
    /// [`PacketBvh::cast_packet_within`] with no limit.
    #[cfg(test)]
    pub(crate) fn cast_packet(&self, origin: DVec3, dirs: &[DVec3], out: &mut [(u32, f32)]) {
        self.cast_packet_within(origin, dirs, f32::INFINITY, out);
    }

    /// Closest hits with `t <= tmax` of the rays `origin + t * dirs[i]`, `t >= 0`, written to
    /// `out[i]` as `(id, t)` (`(u32::MAX, inf)` for a miss, or for a closest hit beyond
    /// `tmax`). `dirs.len() <= MAX_PACKET`; the result of each ray does not depend on the
    /// others.
    ///
    /// The bundle descends the tree as a packet while many of its rays share a node; below
    /// that, each ray finishes on its own.
    pub(crate) fn cast_packet_within(
        &self,
        origin: DVec3,
        dirs: &[DVec3],
        tmax: f32,
        out: &mut [(u32, f32)],
    ) {
        assert!(dirs.len() <= MAX_PACKET && out.len() >= dirs.len());
        if self.triangles == 0 {
            out.iter_mut().for_each(|o| *o = (u32::MAX, f32::INFINITY));
            return;
        }
        if dirs.len() < self.packet_min as usize {
            return self.cast_each_within(origin, dirs, tmax, out);
        }
        SCRATCH.with_borrow_mut(|scratch| {
            let Scratch(b, pstack, rstack) = scratch.get_or_insert_with(Scratch::new);
            rstack.resize(self.stack_len, (0, 0.0));
            pstack.clear();
            with_lanes!(self.avx, |l| {
                b.load(origin, dirs, tmax);
                self.descend(l, b, pstack, rstack);
            });
            b.write_back(out);
        });
    }

    /// As [`PacketBvh::cast_packet_within`] with no limit, tracing every ray on its own from the
    /// root: for single rays and small bundles, and the reference for the packet descent in
    /// tests.
    pub(crate) fn cast_each(&self, origin: DVec3, dirs: &[DVec3], out: &mut [(u32, f32)]) {
        self.cast_each_within(origin, dirs, f32::INFINITY, out);
    }

    fn cast_each_within(&self, origin: DVec3, dirs: &[DVec3], tmax: f32, out: &mut [(u32, f32)]) {
        assert!(out.len() >= dirs.len());
        if self.triangles == 0 {
            out.iter_mut().for_each(|o| *o = (u32::MAX, f32::INFINITY));
            return;
        }
        SCRATCH.with_borrow_mut(|scratch| {
            let Scratch(b, _, stack) = scratch.get_or_insert_with(Scratch::new);
            stack.resize(self.stack_len, (0, 0.0));
            for (dirs, out) in dirs.chunks(MAX_PACKET).zip(out.chunks_mut(MAX_PACKET)) {
                b.load(origin, dirs, tmax);
                self.trace_mask(b, self.root, b.full, stack);
                b.write_back(out);
            }
        });
    }

    /// The ids of the triangles in slot order: leaf by leaf, as the tree lays them out.
    pub(crate) fn ids_in_slot_order(&self) -> Vec<u32> {
        let mut leaves: Vec<NodeRef> = self
            .nodes
            .iter()
            .flat_map(|n| n.child)
            .chain(std::iter::once(self.root))
            .filter(|&r| r != layout::EMPTY && r & layout::LEAF != 0)
            .collect();
        leaves.sort_unstable_by_key(|&r| r & layout::SLOT_BITS);
        let mut ids = Vec::with_capacity(self.triangles);
        for r in leaves {
            for (slot, m) in layout::leaf_runs(r) {
                ids.extend((0..m).map(|i| layout::run_id(&self.tris, slot, m, i)));
            }
        }
        ids
    }

    /// Rays per node below which the packet splits into single rays.
    #[cfg(test)]
    fn set_packet_min(&mut self, n: u32) {
        self.packet_min = n;
    }

    /// Turns the AVX2 build of the kernels off (to test the plain one) or back on where the
    /// CPU has AVX2.
    #[cfg(test)]
    fn set_avx(&mut self, on: bool) {
        self.avx = if on { Avx2::detect() } else { None };
    }
}
