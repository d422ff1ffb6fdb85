//! Closest-hit traversal of a wide BVH for bundles of rays that share an origin.
//!
//! View Cone Sampling casts, per gaze sample, a hundred rays from one eye position within a few
//! degrees of each other. The BVH here is laid out for that:
//!
//! - 8-wide nodes with the children's boxes side by side, so one ray tests all children at once
//!   (one AVX step where the CPU has AVX, detected at run time, else two SSE2 / portable 4-lane
//!   steps), and leaf triangles in blocks of four side by side (three cache lines), each
//!   block tested in one 4-lane step;
//! - a bundle descends the upper tree as a packet: each node visited carries the mask of rays
//!   still in it, and child boxes are tested against eight rays at a time; once fewer than
//!   `packet_min` rays share a node, each of them finishes alone with a conventional
//!   front-to-back stack traversal;
//! - rays of a bundle are put in a space-filling-curve order first, so that rays sharing a
//!   node share lane groups and consecutive single-ray traversals reuse cached nodes.
//!
//! The ray/triangle test is the Möller-Trumbore variant of obvhs' `Triangle::intersect`,
//! evaluated with the same floating-point operations in the same order (no fused multiply-add),
//! so each ray gets bit-identical triangle distances to the single-ray obvhs caster it
//! replaces; only the traversal order differs, which matters only for exact ties (a ray through
//! a shared edge or vertex, where either face is a correct answer). Node boxes are padded so
//! that rounding in the box tests never culls a triangle hit.

use glam::{DVec3, Vec3};
use obvhs::{bvh2::Bvh2, triangle::Triangle};

use rayon::prelude::*;

use crate::simd::F4;

/// Most rays one packet holds; longer bundles are cast as several packets.
pub(crate) const MAX_PACKET: usize = 128;

/// A node reference: an inner node index, or, with the `LEAF` bit, a leaf: its number of
/// [`Tri4`] blocks less one in bits 25..31 and its first block in bits 0..25 (see [`leaf_ref`]).
type NodeRef = u32;
const LEAF: u32 = 1 << 31;
const EMPTY: u32 = u32::MAX;
const BLOCK_BITS: u32 = 25;

/// The reference of a leaf of `count` blocks from `first` (obvhs caps leaves at 255
/// triangles, 64 blocks).
fn leaf_ref(first: usize, count: u32) -> NodeRef {
    assert!(
        first < 1 << BLOCK_BITS,
        "mesh too large for the BVH layout (over 134 million triangles)"
    );
    debug_assert!((1..=64).contains(&count));
    LEAF | ((count - 1) << BLOCK_BITS) | first as u32
}

/// The blocks of leaf `r`.
#[inline(always)]
fn leaf_blocks(r: NodeRef) -> std::ops::Range<usize> {
    let first = (r & ((1 << BLOCK_BITS) - 1)) as usize;
    let count = (((r & !LEAF) >> BLOCK_BITS) + 1) as usize;
    first..first + count
}

/// Children per node.
const W: usize = 8;

/// `W` children: `planes[k][i]` is child `i`'s min x, y, z (k = 0..3) and max x, y, z
/// (k = 3..6). Empty slots have an inverted box and `child = EMPTY`.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Node {
    planes: [[f32; W]; 6],
    child: [NodeRef; W],
}

impl Default for Node {
    fn default() -> Self {
        Node {
            planes: [
                [f32::INFINITY; W],
                [f32::INFINITY; W],
                [f32::INFINITY; W],
                [f32::NEG_INFINITY; W],
                [f32::NEG_INFINITY; W],
                [f32::NEG_INFINITY; W],
            ],
            child: [EMPTY; W],
        }
    }
}

/// Four triangles side by side, three cache lines: vertex `v0`, the Möller-Trumbore edges
/// `e1 = v0 - v1`, `e2 = v2 - v0` and `n = e1 x e2`, per axis. Unused lanes have zero edges,
/// so that their distance is NaN and never accepted.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
struct Tri4 {
    v0: [[f32; 4]; 3],
    e1: [[f32; 4]; 3],
    e2: [[f32; 4]; 3],
    n: [[f32; 4]; 3],
}

/// The input triangle indices of bvh2 leaf `n2`.
fn leaf_prims(bvh: &Bvh2, n2: u32) -> &[u32] {
    let leaf = &bvh.nodes[n2 as usize];
    &bvh.primitive_indices[leaf.first_index as usize..(leaf.first_index + leaf.prim_count) as usize]
}

impl Tri4 {
    /// Block `k` (triangles `4k..4k+4`) of bvh2 leaf `n2`.
    fn new(bvh: &Bvh2, tris: &[Triangle], n2: u32, k: u32) -> Tri4 {
        let prims = leaf_prims(bvh, n2);
        let chunk = &prims[4 * k as usize..prims.len().min(4 * k as usize + 4)];
        let mut b = Tri4::default();
        for (lane, &i) in chunk.iter().enumerate() {
            let t = &tris[i as usize];
            let (v0, v1, v2) = (t.v0.to_array(), t.v1.to_array(), t.v2.to_array());
            let e1 = [v0[0] - v1[0], v0[1] - v1[1], v0[2] - v1[2]];
            let e2 = [v2[0] - v0[0], v2[1] - v0[1], v2[2] - v0[2]];
            // As obvhs computes it (glam's `cross`, no fused multiply-add).
            let n = [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ];
            for a in 0..3 {
                b.v0[a][lane] = v0[a];
                b.e1[a][lane] = e1[a];
                b.e2[a][lane] = e2[a];
                b.n[a][lane] = n[a];
            }
        }
        b
    }
}

/// `1 / x`, kept finite for (near-)zero `x` so that slab distances never become NaN. The clamp
/// is only reached by rays within 1e-20 of axis-parallel, for which it is conservative.
#[inline(always)]
fn safe_inverse(x: f32) -> f32 {
    if x.abs() < 1e-20 {
        if x.is_sign_negative() {
            -1e20
        } else {
            1e20
        }
    } else {
        1.0 / x
    }
}

/// Widens a box a little so that slab tests, rounded in `f32`, never cull a ray that the
/// triangle test accepts near the box's boundary.
fn padded(min: Vec3, max: Vec3, abs_pad: f32) -> ([f32; 3], [f32; 3]) {
    let ext = (max - min).max_element();
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    for a in 0..3 {
        let mag = min[a].abs().max(max[a].abs());
        let pad = ext * (1.0 / 4096.0) + mag * (1.0 / 1_048_576.0) + abs_pad;
        lo[a] = min[a] - pad;
        hi[a] = max[a] + pad;
    }
    (lo, hi)
}

/// A BVH laid out for bundle traversal. Built once; casts take `&self` and may run on many
/// threads at once.
#[derive(Debug)]
pub(crate) struct PacketBvh {
    nodes: Vec<Node>,
    /// The root: node 0, or a leaf when the whole mesh fits in one.
    root: NodeRef,
    blocks: Vec<Tri4>,
    /// Input triangle index of each primitive slot (`4 * block + lane`), `u32::MAX` if unused.
    order: Vec<u32>,
    /// Entries a single-ray traversal stack needs: `W - 1` per level of the deepest path.
    stack_len: usize,
    /// A node shared by fewer rays than this is finished ray by ray.
    packet_min: u32,
    /// Run-time detected AVX support, for eight-lane node tests.
    avx: bool,
}

/// One ray prepared for traversal.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
struct Ray1 {
    o: [f32; 3],
    d: [f32; 3],
    inv: [f32; 3],
    /// Index into `Node::planes` of the entry and exit planes per axis.
    near: [usize; 3],
    far: [usize; 3],
}

impl Ray1 {
    fn new(o: [f32; 3], d: [f32; 3]) -> Ray1 {
        let inv = [safe_inverse(d[0]), safe_inverse(d[1]), safe_inverse(d[2])];
        let near = [
            if inv[0] >= 0.0 { 0 } else { 3 },
            if inv[1] >= 0.0 { 1 } else { 4 },
            if inv[2] >= 0.0 { 2 } else { 5 },
        ];
        let far = [(near[0] + 3) % 6, (near[1] + 3) % 6, (near[2] + 3) % 6];
        Ray1 {
            o,
            d,
            inv,
            near,
            far,
        }
    }
}

impl Default for PacketBvh {
    fn default() -> Self {
        PacketBvh {
            nodes: Vec::new(),
            root: 0,
            blocks: Vec::new(),
            order: Vec::new(),
            stack_len: 1,
            packet_min: 16,
            avx: detect_avx(),
        }
    }
}

impl PacketBvh {
    /// Flattens an obvhs [`Bvh2`] built over `tris` (leaf primitive ranges index
    /// `bvh.primitive_indices`) into a `W`-wide BVH, merging each node with its largest
    /// descendants. Nodes and leaves are laid out depth first.
    pub fn from_bvh2(bvh: &Bvh2, tris: &[Triangle]) -> PacketBvh {
        let mut out = PacketBvh::default();
        if tris.is_empty() || bvh.nodes.is_empty() {
            return out;
        }
        let root = &bvh.nodes[0];
        let abs_pad = (root.aabb.max - root.aabb.min).length() * 1e-6;
        // Leaf blocks as (bvh2 leaf, block within it), filled in parallel at the end.
        let mut blocks: Vec<(u32, u32)> = Vec::with_capacity(tris.len() / 2 + 1);
        let mut leaf = |n2: u32| -> NodeRef {
            let first = blocks.len();
            let count = bvh.nodes[n2 as usize].prim_count.div_ceil(4);
            blocks.extend((0..count).map(|k| (n2, k)));
            leaf_ref(first, count)
        };
        let mut depth = 0;
        if root.is_leaf() {
            out.root = leaf(0);
        } else {
            out.root = 0;
            out.nodes.push(Node::default());
            // (bvh2 node, node slot to fill, depth)
            let mut todo: Vec<(u32, u32, usize)> = vec![(0, 0, 1)];
            while let Some((n2, slot, level)) = todo.pop() {
                depth = depth.max(level);
                // Open the largest inner child until there are `W` children.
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
                let mut node = Node::default();
                let mut inner = [(0u32, 0u32); W];
                let mut ni = 0;
                for (i, &k) in kids[..nk].iter().enumerate() {
                    let b = &bvh.nodes[k as usize];
                    let (lo, hi) = padded(b.aabb.min.into(), b.aabb.max.into(), abs_pad);
                    for a in 0..3 {
                        node.planes[a][i] = lo[a];
                        node.planes[a + 3][i] = hi[a];
                    }
                    node.child[i] = if b.is_leaf() {
                        leaf(k)
                    } else {
                        let s = out.nodes.len() as u32;
                        out.nodes.push(Node::default());
                        inner[ni] = (k, s);
                        ni += 1;
                        s
                    };
                }
                out.nodes[slot as usize] = node;
                // Depth-first layout: the first child's subtree follows its parent.
                todo.extend(inner[..ni].iter().rev().map(|&(k, s)| (k, s, level + 1)));
            }
        }
        out.stack_len = (W - 1) * depth + 1;
        out.blocks = blocks
            .par_iter()
            .map(|&(n2, k)| Tri4::new(bvh, tris, n2, k))
            .collect();
        out.order = blocks
            .par_iter()
            .flat_map_iter(|&(n2, k)| {
                let prims = leaf_prims(bvh, n2);
                (0..4).map(move |lane| {
                    prims
                        .get(4 * k as usize + lane)
                        .copied()
                        .unwrap_or(u32::MAX)
                })
            })
            .collect();
        out
    }

    /// Input triangle index of primitive slot `prim` (as returned by the casts).
    #[inline]
    pub fn input_index(&self, prim: u32) -> u32 {
        self.order[prim as usize]
    }

    /// Number of primitive slots (`4 *` triangle blocks); unused slots map to `u32::MAX`.
    pub fn slots(&self) -> usize {
        self.order.len()
    }

    /// Closest hits of the rays `origin + t * dirs[i]`, `t >= 0`, written to `out[i]` as
    /// `(primitive slot, t)` (`(u32::MAX, inf)` for a miss). `dirs.len() <= MAX_PACKET`; the
    /// result of each ray does not depend on the others.
    ///
    /// The bundle descends the tree as a packet while many of its rays share a node; below
    /// that, each ray finishes on its own.
    pub fn cast_packet(&self, origin: DVec3, dirs: &[DVec3], out: &mut [(u32, f32)]) {
        assert!(dirs.len() <= MAX_PACKET && out.len() >= dirs.len());
        if self.blocks.is_empty() {
            out.iter_mut().for_each(|o| *o = (u32::MAX, f32::INFINITY));
            return;
        }
        if dirs.len() < self.packet_min as usize {
            return self.cast_each(origin, dirs, out);
        }
        SCRATCH.with_borrow_mut(|scratch| {
            let Scratch(b, pstack, rstack) = scratch.get_or_insert_with(Scratch::new);
            rstack.resize(self.stack_len, (0, 0.0));
            pstack.clear();
            b.reset(origin, dirs);
            #[cfg(target_arch = "x86_64")]
            if self.avx {
                // SAFETY: AVX support was detected at run time.
                unsafe { self.descend_avx(b, pstack, rstack) };
                b.write_back(out);
                return;
            }
            self.descend::<false>(b, pstack, rstack);
            b.write_back(out);
        });
    }

    /// [`PacketBvh::descend`] compiled for AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn descend_avx(
        &self,
        b: &mut Bundle,
        pstack: &mut Vec<(NodeRef, u128)>,
        rstack: &mut [(NodeRef, f32)],
    ) {
        self.descend::<true>(b, pstack, rstack)
    }

    /// The packet descent of [`PacketBvh::cast_packet`]; `AVX`: eight-lane node tests (only in
    /// code compiled with AVX enabled).
    #[inline(always)]
    fn descend<const AVX: bool>(
        &self,
        b: &mut Bundle,
        pstack: &mut Vec<(NodeRef, u128)>,
        rstack: &mut [(NodeRef, f32)],
    ) {
        pstack.push((self.root, b.full));
        while let Some((r, m)) = pstack.pop() {
            if r & LEAF != 0 || m.count_ones() < self.packet_min {
                let mut rest = m;
                while rest != 0 {
                    let k = rest.trailing_zeros() as usize;
                    rest &= rest - 1;
                    let (g, l) = (k / GL, k % GL);
                    let (mut t, mut prim) = (b.tmax[g][l], b.prim[k]);
                    self.trace_one::<AVX>(&b.rays[k], r, &mut t, &mut prim, rstack);
                    (b.tmax[g][l], b.prim[k]) = (t, prim);
                }
                continue;
            }
            let node = &self.nodes[r as usize];
            let cm = b.node_masks::<AVX>(node, m);
            // Children farthest first (box centre along the bundle axis), so the nearest is
            // popped next.
            let mut kids = [(0.0f32, 0usize); W];
            let mut nk = 0;
            for (c, &mc) in cm.iter().enumerate() {
                if mc != 0 {
                    let p = &node.planes;
                    let centre_dot = (p[0][c] + p[3][c]) * b.axis[0]
                        + (p[1][c] + p[4][c]) * b.axis[1]
                        + (p[2][c] + p[5][c]) * b.axis[2];
                    kids[nk] = (centre_dot, c);
                    nk += 1;
                }
            }
            let kids = &mut kids[..nk];
            kids.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
            for &(_, c) in kids.iter() {
                pstack.push((node.child[c], cm[c]));
            }
        }
    }

    /// As [`PacketBvh::cast_packet`], tracing every ray on its own from the root: for single
    /// rays and small bundles, and the reference for the packet descent in tests.
    pub fn cast_each(&self, origin: DVec3, dirs: &[DVec3], out: &mut [(u32, f32)]) {
        assert!(out.len() >= dirs.len());
        if self.blocks.is_empty() {
            out.iter_mut().for_each(|o| *o = (u32::MAX, f32::INFINITY));
            return;
        }
        SCRATCH.with_borrow_mut(|scratch| {
            let stack = &mut scratch.get_or_insert_with(Scratch::new).2;
            stack.resize(self.stack_len, (0, 0.0));
            let o = origin.as_vec3().to_array();
            for (d, out) in dirs.iter().zip(out.iter_mut()) {
                let ray = Ray1::new(o, d.as_vec3().to_array());
                let (mut prim, mut tmax) = (u32::MAX, f32::INFINITY);
                #[cfg(target_arch = "x86_64")]
                if self.avx {
                    // SAFETY: AVX support was detected at run time.
                    unsafe { self.trace_avx(&ray, self.root, &mut tmax, &mut prim, stack) };
                    *out = (prim, tmax);
                    continue;
                }
                self.trace_portable(&ray, self.root, &mut tmax, &mut prim, stack);
                *out = (prim, tmax);
            }
        });
    }

    /// Rays per node below which the packet splits into single rays.
    #[cfg(test)]
    fn set_packet_min(&mut self, n: u32) {
        self.packet_min = n;
    }

    /// Turns the AVX code path off (to test the portable one) or back on where available.
    #[cfg(test)]
    fn set_avx(&mut self, on: bool) {
        self.avx = on && detect_avx();
    }

    /// [`PacketBvh::trace`] as its own function (compiled for AVX when `AVX`), called once per
    /// ray and subtree: one copy of the loop, however many callers.
    #[inline(always)]
    fn trace_one<const AVX: bool>(
        &self,
        ray: &Ray1,
        start: NodeRef,
        tmax: &mut f32,
        prim: &mut u32,
        stack: &mut [(NodeRef, f32)],
    ) {
        #[cfg(target_arch = "x86_64")]
        if AVX {
            // SAFETY: `AVX` is only set in code running with AVX detected.
            unsafe { self.trace_avx(ray, start, tmax, prim, stack) };
            return;
        }
        self.trace_portable(ray, start, tmax, prim, stack);
    }

    /// [`PacketBvh::trace`] compiled for AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    #[inline(never)]
    unsafe fn trace_avx(
        &self,
        ray: &Ray1,
        start: NodeRef,
        tmax: &mut f32,
        prim: &mut u32,
        stack: &mut [(NodeRef, f32)],
    ) {
        self.trace::<true>(ray, start, tmax, prim, stack)
    }

    /// [`PacketBvh::trace`] with portable node tests.
    #[inline(never)]
    fn trace_portable(
        &self,
        ray: &Ray1,
        start: NodeRef,
        tmax: &mut f32,
        prim: &mut u32,
        stack: &mut [(NodeRef, f32)],
    ) {
        self.trace::<false>(ray, start, tmax, prim, stack)
    }

    /// Closest hit of one ray in the subtree `start`, improving on `(tmax, prim)`: front to
    /// back, nearest child first, skipping pending subtrees entered beyond the closest hit.
    /// `stack` must hold `stack_len` entries.
    #[inline(always)]
    fn trace<const AVX: bool>(
        &self,
        ray: &Ray1,
        start: NodeRef,
        tmax: &mut f32,
        prim: &mut u32,
        stack: &mut [(NodeRef, f32)],
    ) {
        let mut sp = 0usize;
        let mut cur = start;
        loop {
            if cur & LEAF == 0 {
                let node = &self.nodes[cur as usize];
                #[cfg(target_arch = "x86_64")]
                let (tn, hits) = if AVX {
                    // SAFETY: `AVX` is only set in code running with AVX detected.
                    unsafe { slab_avx(node, ray, *tmax) }
                } else {
                    slab(node, ray, *tmax)
                };
                #[cfg(not(target_arch = "x86_64"))]
                let (tn, hits) = slab(node, ray, *tmax);
                if hits != 0 {
                    let first = hits.trailing_zeros() as usize;
                    let rest = hits & (hits - 1);
                    if rest == 0 {
                        cur = node.child[first];
                        continue;
                    }
                    // Nearest child next; the others on the stack, farthest deepest.
                    let mut k = [first; W];
                    let mut n = 1;
                    let mut r = rest;
                    while r != 0 {
                        k[n] = r.trailing_zeros() as usize;
                        r &= r - 1;
                        n += 1;
                    }
                    // Insertion sort by entry distance, nearest last.
                    for i in 1..n {
                        let mut j = i;
                        while j > 0 && tn[k[j - 1]] < tn[k[j]] {
                            k.swap(j - 1, j);
                            j -= 1;
                        }
                    }
                    for &c in &k[..n - 1] {
                        stack[sp] = (node.child[c], tn[c]);
                        sp += 1;
                    }
                    cur = node.child[k[n - 1]];
                    continue;
                }
            } else {
                for b in leaf_blocks(cur) {
                    tri4(&self.blocks[b], ray, b as u32, tmax, prim);
                }
            }
            // Next pending subtree still in front of the closest hit.
            loop {
                if sp == 0 {
                    return;
                }
                sp -= 1;
                let (r, t) = stack[sp];
                if t <= *tmax {
                    cur = r;
                    break;
                }
            }
        }
    }
}

/// Rays per lane group in the packet's box tests.
const GL: usize = 8;
const GROUPS: usize = MAX_PACKET / GL;

/// A bundle's rays in Morton order (see [`morton_order`]), per ray and in groups of `GL`.
struct Bundle {
    n: usize,
    full: u128,
    /// Caller's index of each ray.
    src: [u8; MAX_PACKET],
    rays: [Ray1; MAX_PACKET],
    o: [f32; 3],
    /// Mean direction, to order children front to back.
    axis: [f32; 3],
    /// Per axis, whether every ray has a non-negative direction (`Some(true)`), every ray a
    /// negative one (`Some(false)`), or both occur: with one sign, each group test knows its
    /// entry and exit planes in advance.
    signs: Option<[bool; 3]>,
    inv: [[[f32; GL]; GROUPS]; 3],
    tmax: [[f32; GL]; GROUPS],
    prim: [u32; MAX_PACKET],
    /// Scratch for [`morton_order`].
    cells: [u8; MAX_PACKET],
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

impl Bundle {
    fn empty() -> Bundle {
        let idle = Ray1::new([0.0; 3], [1.0; 3]);
        Bundle {
            n: 0,
            full: 0,
            src: [0; MAX_PACKET],
            rays: [idle; MAX_PACKET],
            o: [0.0; 3],
            axis: [0.0; 3],
            signs: None,
            inv: [[[1.0; GL]; GROUPS]; 3],
            tmax: [[-1.0; GL]; GROUPS],
            prim: [u32::MAX; MAX_PACKET],
            cells: [0; MAX_PACKET],
        }
    }

    /// Loads a bundle (`dirs.len() <= MAX_PACKET`), overwriting only what it uses.
    fn reset(&mut self, origin: DVec3, dirs: &[DVec3]) {
        let n = dirs.len();
        let o = origin.as_vec3().to_array();
        self.n = n;
        self.full = if n == MAX_PACKET {
            !0
        } else {
            (1u128 << n) - 1
        };
        self.o = o;
        let axis = morton_order(dirs, &mut self.src[..n], &mut self.cells[..n]);
        self.axis = axis.as_vec3().to_array();
        let (mut pos, mut neg) = ([true; 3], [true; 3]);
        for k in 0..n {
            let ray = Ray1::new(o, dirs[self.src[k] as usize].as_vec3().to_array());
            let (g, l) = (k / GL, k % GL);
            for a in 0..3 {
                self.inv[a][g][l] = ray.inv[a];
                pos[a] &= ray.near[a] == a;
                neg[a] &= ray.near[a] != a;
            }
            self.tmax[g][l] = f32::INFINITY;
            self.prim[k] = u32::MAX;
            self.rays[k] = ray;
        }
        self.signs = (0..3)
            .all(|a| pos[a] || neg[a])
            .then_some([pos[0], pos[1], pos[2]]);
        // Lanes past the end of the last group can never hit.
        for k in n..n.div_ceil(GL) * GL {
            self.tmax[k / GL][k % GL] = -1.0;
        }
    }

    fn write_back(&self, out: &mut [(u32, f32)]) {
        for k in 0..self.n {
            out[self.src[k] as usize] = (self.prim[k], self.tmax[k / GL][k % GL]);
        }
    }

    /// For each child of `node`, the rays of `mask` that enter its box before their closest
    /// hit so far.
    #[inline(always)]
    fn node_masks<const AVX: bool>(&self, node: &Node, mask: u128) -> [u128; W] {
        let mut out = [0u128; W];
        let p = &node.planes;
        let bits = mask.to_le_bytes();
        // Groups with an active ray.
        let mut active = 0u32;
        for (g, &b) in bits.iter().enumerate() {
            active |= u32::from(b != 0) << g;
        }
        for (c, out) in out.iter_mut().enumerate() {
            if node.child[c] == EMPTY {
                continue;
            }
            let lo = [
                p[0][c] - self.o[0],
                p[1][c] - self.o[1],
                p[2][c] - self.o[2],
            ];
            let hi = [
                p[3][c] - self.o[0],
                p[4][c] - self.o[1],
                p[5][c] - self.o[2],
            ];
            let mut m = [0u8; MAX_PACKET / GL];
            let mut rest = active;
            match self.signs {
                Some(pos) => {
                    // Entry and exit planes per axis, the same for every ray.
                    let mut near = [0.0; 3];
                    let mut far = [0.0; 3];
                    for a in 0..3 {
                        (near[a], far[a]) = if pos[a] {
                            (lo[a], hi[a])
                        } else {
                            (hi[a], lo[a])
                        };
                    }
                    while rest != 0 {
                        let g = rest.trailing_zeros() as usize;
                        rest &= rest - 1;
                        m[g] = self.group_test::<AVX, true>(g, near, far) as u8 & bits[g];
                    }
                }
                None => {
                    while rest != 0 {
                        let g = rest.trailing_zeros() as usize;
                        rest &= rest - 1;
                        m[g] = self.group_test::<AVX, false>(g, lo, hi) as u8 & bits[g];
                    }
                }
            }
            *out = u128::from_le_bytes(m);
        }
        out
    }

    /// Slab test of a box against the rays of group `g`: with `ORDERED`, `a` and `b` are the
    /// entry and exit planes, else the box's min and max corners, relative to the origin.
    #[inline(always)]
    fn group_test<const AVX: bool, const ORDERED: bool>(
        &self,
        g: usize,
        a: [f32; 3],
        b: [f32; 3],
    ) -> u32 {
        #[cfg(target_arch = "x86_64")]
        if AVX {
            // SAFETY: `AVX` is only set in code running with AVX detected.
            return unsafe { self.group_avx::<ORDERED>(g, a, b) };
        }
        let zero = F4::splat(0.0);
        let mut m = 0;
        for h in 0..GL / 4 {
            let ld = |v: &[f32; GL]| F4::load_slice(&v[4 * h..]);
            let (ix, iy, iz) = (
                ld(&self.inv[0][g]),
                ld(&self.inv[1][g]),
                ld(&self.inv[2][g]),
            );
            let (x0, x1) = (F4::splat(a[0]) * ix, F4::splat(b[0]) * ix);
            let (y0, y1) = (F4::splat(a[1]) * iy, F4::splat(b[1]) * iy);
            let (z0, z1) = (F4::splat(a[2]) * iz, F4::splat(b[2]) * iz);
            let tmax = ld(&self.tmax[g]);
            let (tn, tf) = if ORDERED {
                (x0.max(y0).max(z0.max(zero)), x1.min(y1).min(z1.min(tmax)))
            } else {
                (
                    x0.min(x1).max(y0.min(y1)).max(z0.min(z1).max(zero)),
                    x0.max(x1).min(y0.max(y1)).min(z0.max(z1).min(tmax)),
                )
            };
            m |= tn.le(tf).bits() << (4 * h);
        }
        m
    }

    /// [`Bundle::group_test`] with eight-lane AVX arithmetic.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    #[inline]
    unsafe fn group_avx<const ORDERED: bool>(&self, g: usize, a: [f32; 3], b: [f32; 3]) -> u32 {
        use std::arch::x86_64::*;
        const { assert!(GL == 8) };
        // SAFETY: AVX is enabled for this function; each load reads one whole `[f32; 8]`.
        unsafe {
            let ld = |v: &[f32; GL]| _mm256_loadu_ps(v.as_ptr());
            let (ix, iy, iz) = (
                ld(&self.inv[0][g]),
                ld(&self.inv[1][g]),
                ld(&self.inv[2][g]),
            );
            let s = _mm256_set1_ps;
            let (x0, x1) = (_mm256_mul_ps(s(a[0]), ix), _mm256_mul_ps(s(b[0]), ix));
            let (y0, y1) = (_mm256_mul_ps(s(a[1]), iy), _mm256_mul_ps(s(b[1]), iy));
            let (z0, z1) = (_mm256_mul_ps(s(a[2]), iz), _mm256_mul_ps(s(b[2]), iz));
            let tmax = ld(&self.tmax[g]);
            let zero = _mm256_setzero_ps();
            let (tn, tf) = if ORDERED {
                (
                    _mm256_max_ps(_mm256_max_ps(x0, y0), _mm256_max_ps(z0, zero)),
                    _mm256_min_ps(_mm256_min_ps(x1, y1), _mm256_min_ps(z1, tmax)),
                )
            } else {
                (
                    _mm256_max_ps(
                        _mm256_max_ps(_mm256_min_ps(x0, x1), _mm256_min_ps(y0, y1)),
                        _mm256_max_ps(_mm256_min_ps(z0, z1), zero),
                    ),
                    _mm256_min_ps(
                        _mm256_min_ps(_mm256_max_ps(x0, x1), _mm256_max_ps(y0, y1)),
                        _mm256_min_ps(_mm256_max_ps(z0, z1), tmax),
                    ),
                )
            };
            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(tn, tf)) as u32
        }
    }
}

/// Slab test of one ray against the child boxes of `node`: entry distances and the mask of
/// children entered before `tmax`.
#[inline(always)]
fn slab(node: &Node, ray: &Ray1, tmax: f32) -> ([f32; W], u32) {
    let p = &node.planes;
    let o = [
        F4::splat(ray.o[0]),
        F4::splat(ray.o[1]),
        F4::splat(ray.o[2]),
    ];
    let inv = [
        F4::splat(ray.inv[0]),
        F4::splat(ray.inv[1]),
        F4::splat(ray.inv[2]),
    ];
    let zero = F4::splat(0.0);
    let tm = F4::splat(tmax);
    let mut tn = [0.0f32; W];
    let mut mask = 0;
    for q in 0..W / 4 {
        let plane = |k: usize, a: usize| (F4::load_slice(&p[k][4 * q..]) - o[a]) * inv[a];
        let tnx = plane(ray.near[0], 0);
        let tny = plane(ray.near[1], 1);
        let tnz = plane(ray.near[2], 2);
        let tfx = plane(ray.far[0], 0);
        let tfy = plane(ray.far[1], 1);
        let tfz = plane(ray.far[2], 2);
        let t0 = tnx.max(tny).max(tnz.max(zero));
        let t1 = tfx.min(tfy).min(tfz.min(tm));
        tn[4 * q..4 * q + 4].copy_from_slice(&t0.to_array());
        mask |= t0.le(t1).bits() << (4 * q);
    }
    (tn, mask)
}

/// [`slab`] with eight-lane AVX arithmetic.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn slab_avx(node: &Node, ray: &Ray1, tmax: f32) -> ([f32; W], u32) {
    use std::arch::x86_64::*;
    const { assert!(W == 8) };
    let p = &node.planes;
    // SAFETY: AVX is enabled for this function; each load reads one whole `[f32; 8]`.
    unsafe {
        let plane = |k: usize, a: usize| {
            _mm256_mul_ps(
                _mm256_sub_ps(_mm256_loadu_ps(p[k].as_ptr()), _mm256_set1_ps(ray.o[a])),
                _mm256_set1_ps(ray.inv[a]),
            )
        };
        let tnx = plane(ray.near[0], 0);
        let tny = plane(ray.near[1], 1);
        let tnz = plane(ray.near[2], 2);
        let tfx = plane(ray.far[0], 0);
        let tfy = plane(ray.far[1], 1);
        let tfz = plane(ray.far[2], 2);
        let t0 = _mm256_max_ps(
            _mm256_max_ps(tnx, tny),
            _mm256_max_ps(tnz, _mm256_setzero_ps()),
        );
        let t1 = _mm256_min_ps(
            _mm256_min_ps(tfx, tfy),
            _mm256_min_ps(tfz, _mm256_set1_ps(tmax)),
        );
        let mut tn = [0.0f32; W];
        _mm256_storeu_ps(tn.as_mut_ptr(), t0);
        let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(t0, t1)) as u32;
        (tn, mask)
    }
}

/// obvhs' Möller-Trumbore test (`Triangle::intersect`) of one ray against the four triangles
/// of `b`, keeping the closest hit below `tmax`.
#[inline(always)]
fn tri4(b: &Tri4, ray: &Ray1, block: u32, tmax: &mut f32, prim: &mut u32) {
    let ld = |a: &[[f32; 4]; 3]| [F4::load(&a[0]), F4::load(&a[1]), F4::load(&a[2])];
    let (v0, e1, e2, n) = (ld(&b.v0), ld(&b.e1), ld(&b.e2), ld(&b.n));
    let d = [
        F4::splat(ray.d[0]),
        F4::splat(ray.d[1]),
        F4::splat(ray.d[2]),
    ];
    let c = [
        v0[0] - F4::splat(ray.o[0]),
        v0[1] - F4::splat(ray.o[1]),
        v0[2] - F4::splat(ray.o[2]),
    ];
    let r = cross4(d, c);
    let inv_det = F4::splat(1.0) / dot4(n, d);
    let u = dot4(r, e2) * inv_det;
    let v = dot4(r, e1) * inv_det;
    let w = F4::splat(1.0) - u - v;
    let t = dot4(n, c) * inv_det;
    let ok = inv_det
        .ne(F4::splat(0.0))
        .and(t.ge(F4::splat(0.0)))
        .and(t.lt(F4::splat(*tmax)))
        .bits();
    let mut m = ok & !F4::any_sign(u, v, w);
    if m == 0 {
        return;
    }
    let t = t.to_array();
    while m != 0 {
        let i = m.trailing_zeros() as usize;
        m &= m - 1;
        // Strictly closer only: the first of equal distances in lane order wins.
        if t[i] < *tmax {
            *tmax = t[i];
            *prim = 4 * block + i as u32;
        }
    }
}

#[inline(always)]
fn cross4(a: [F4; 3], b: [F4; 3]) -> [F4; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `(x + y) + z`, the summation order of glam's `Vec3A::dot` (which obvhs uses).
#[inline(always)]
fn dot4(a: [F4; 3], b: [F4; 3]) -> F4 {
    (a[0] * b[0] + a[1] * b[1]) + a[2] * b[2]
}

/// Orders the indices of `dirs` (into `order`) by cell of a 16 x 16 grid, in Morton order, over
/// the plane across their mean direction, so that consecutive rays take similar paths through
/// the tree. `cells` is scratch. Returns the mean direction.
fn morton_order(dirs: &[DVec3], order: &mut [u8], cells: &mut [u8]) -> DVec3 {
    let n = dirs.len();
    debug_assert!(n <= MAX_PACKET && order.len() == n && cells.len() == n);
    let axis = dirs.iter().copied().sum::<DVec3>().normalize_or(dirs[0]);
    let (bx, by) = axis.any_orthonormal_pair();
    let (bx, by) = (bx.as_vec3(), by.as_vec3());
    let mut r2 = 0.0f32;
    for d in dirs {
        let d = d.as_vec3();
        let (x, y) = (d.dot(bx), d.dot(by));
        r2 = r2.max(x * x + y * y);
    }
    // Cells over the square that holds every ray's projection.
    let scale = 8.0 / r2.sqrt().max(f32::MIN_POSITIVE);
    let mut count = [0u8; 257];
    for (cell, d) in cells.iter_mut().zip(dirs) {
        let d = d.as_vec3();
        let q = |v: f32| ((v * scale + 8.0) as u32).min(15);
        *cell = morton2(q(d.dot(bx)), q(d.dot(by))) as u8;
        count[*cell as usize + 1] += 1;
    }
    for c in 1..257 {
        count[c] += count[c - 1];
    }
    for (i, &cell) in cells.iter().enumerate() {
        order[count[cell as usize] as usize] = i as u8;
        count[cell as usize] += 1;
    }
    axis
}

/// Interleaves the low 16 bits of `x` and `y`.
fn morton2(x: u32, y: u32) -> u32 {
    fn spread(mut v: u32) -> u32 {
        v &= 0xffff;
        v = (v | (v << 8)) & 0x00ff_00ff;
        v = (v | (v << 4)) & 0x0f0f_0f0f;
        v = (v | (v << 2)) & 0x3333_3333;
        v = (v | (v << 1)) & 0x5555_5555;
        v
    }
    spread(x) | (spread(y) << 1)
}

#[cfg(target_arch = "x86_64")]
fn detect_avx() -> bool {
    std::is_x86_feature_detected!("avx")
}

#[cfg(not(target_arch = "x86_64"))]
fn detect_avx() -> bool {
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DQuat, Vec3A};
    use meshgaze_mesh::{procedural, Mesh};
    use obvhs::{bvh2::builder::build_bvh2_from_tris, ray::Ray, BvhBuildParams};
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    fn triangles(mesh: &Mesh) -> Vec<Triangle> {
        (0..mesh.faces.len())
            .map(|f| {
                let [a, b, c] = mesh.triangle(f);
                Triangle {
                    v0: a.into(),
                    v1: b.into(),
                    v2: c.into(),
                }
            })
            .collect()
    }

    fn build(tris: &[Triangle], params: BvhBuildParams) -> PacketBvh {
        let bvh2 = build_bvh2_from_tris(tris, params, &mut std::time::Duration::default());
        PacketBvh::from_bvh2(&bvh2, tris)
    }

    /// Every triangle tested with obvhs' own `Triangle::intersect`: the closest `(index, t)`,
    /// first index on ties.
    fn brute_force(tris: &[Triangle], o: DVec3, d: DVec3) -> Option<(u32, f32)> {
        let ray = Ray::new(
            Vec3A::from(o.as_vec3()),
            Vec3A::from(d.as_vec3()),
            0.0,
            f32::INFINITY,
        );
        let mut best: Option<(u32, f32)> = None;
        for (i, t) in tris.iter().enumerate() {
            let h = t.intersect(&ray);
            if h < best.map_or(f32::INFINITY, |b| b.1) {
                best = Some((i as u32, h));
            }
        }
        best
    }

    /// The packet result for each ray matches brute force: the same distance, bit for bit,
    /// and the same triangle unless another triangle is hit at exactly that distance (a ray
    /// through a shared edge or vertex).
    fn check_bundle(bvh: &PacketBvh, tris: &[Triangle], o: DVec3, dirs: &[DVec3]) {
        let mut got = vec![(0, 0.0); dirs.len()];
        let mut each = vec![(0, 0.0); dirs.len()];
        bvh.cast_packet(o, dirs, &mut got);
        bvh.cast_each(o, dirs, &mut each);
        for (i, &d) in dirs.iter().enumerate() {
            let want = brute_force(tris, o, d);
            let (slot, t) = got[i];
            assert_eq!(
                got[i].1.to_bits(),
                each[i].1.to_bits(),
                "packet vs single, ray {i}"
            );
            match want {
                None => assert_eq!(slot, u32::MAX, "ray {i} {o} {d} should miss"),
                Some((face, wt)) => {
                    assert_ne!(slot, u32::MAX, "ray {i} {o} {d} should hit {face}");
                    assert_eq!(t.to_bits(), wt.to_bits(), "ray {i} {o} {d}: t");
                    let f = bvh.input_index(slot);
                    if f != face {
                        let ray = Ray::new_inf(Vec3A::from(o.as_vec3()), Vec3A::from(d.as_vec3()));
                        assert_eq!(
                            tris[f as usize].intersect(&ray).to_bits(),
                            wt.to_bits(),
                            "ray {i}: face {f} instead of {face} is not a tie"
                        );
                    }
                }
            }
        }
    }

    /// `n` directions within `half_angle` of `axis`.
    fn cone(rng: &mut Pcg64Mcg, axis: DVec3, half_angle: f64, n: usize) -> Vec<DVec3> {
        let align = DQuat::from_rotation_arc(DVec3::Z, axis.normalize());
        (0..n)
            .map(|_| {
                let e = rng.random::<f64>() * half_angle;
                let r = rng.random::<f64>() * std::f64::consts::TAU;
                align * DVec3::new(e.sin() * r.cos(), e.sin() * r.sin(), e.cos())
            })
            .collect()
    }

    fn random_unit(rng: &mut Pcg64Mcg) -> DVec3 {
        loop {
            let v = DVec3::new(
                rng.random::<f64>() * 2.0 - 1.0,
                rng.random::<f64>() * 2.0 - 1.0,
                rng.random::<f64>() * 2.0 - 1.0,
            );
            if (0.01..1.0).contains(&v.length_squared()) {
                return v.normalize();
            }
        }
    }

    #[test]
    fn bundles_match_brute_force_on_procedural_meshes() {
        let mut rng = Pcg64Mcg::seed_from_u64(11);
        let meshes = [
            procedural::icosphere(1.0, 3),
            procedural::demo_scene(),
            procedural::parallel_plates(1.0, 8, 0.01),
            procedural::grid_plane(1.0, 12),
        ];
        for mesh in &meshes {
            let tris = triangles(mesh);
            let bvh = build(&tris, BvhBuildParams::fast_build());
            for k in 0..60 {
                // Origins outside (looking at the mesh, across its silhouette, or away) and
                // inside it.
                let o = if k % 4 == 3 {
                    random_unit(&mut rng) * 0.2
                } else {
                    random_unit(&mut rng) * 1.5
                };
                let axis = match k % 3 {
                    0 => -o,
                    1 => -o + random_unit(&mut rng) * 0.8,
                    _ => random_unit(&mut rng),
                };
                let half = [0.5f64, 2.5, 10.0][k % 3].to_radians();
                let dirs = cone(&mut rng, axis, half, 100);
                check_bundle(&bvh, &tris, o, &dirs);
            }
        }
    }

    #[test]
    fn grid_rays_through_shared_edges_and_vertices_never_slip_through() {
        // Rays aimed exactly at grid vertices and edge midpoints of a plane: a hit must be
        // found (on either neighbouring face) every time.
        let mesh = procedural::grid_plane(1.0, 10);
        let tris = triangles(&mesh);
        let bvh = build(&tris, BvhBuildParams::fast_build());
        let o = DVec3::new(0.013, -0.021, 1.3);
        let dirs: Vec<DVec3> = (0..=20)
            .flat_map(|i| (0..=20).map(move |j| (i, j)))
            .map(|(i, j)| DVec3::new(i as f64 / 20.0 - 0.5, j as f64 / 20.0 - 0.5, 0.0))
            .filter(|p| p.x.abs() < 0.5 && p.y.abs() < 0.5)
            .map(|p| (p - o).normalize())
            .collect();
        for chunk in dirs.chunks(MAX_PACKET) {
            check_bundle(&bvh, &tris, o, chunk);
        }
    }

    #[test]
    fn single_leaf_meshes_and_misses() {
        let mesh = procedural::grid_plane(1.0, 1);
        let tris = triangles(&mesh);
        let bvh = build(&tris, BvhBuildParams::fast_build());
        let o = DVec3::new(0.1, 0.2, 1.0);
        let dirs = [
            DVec3::new(0.0, 0.0, -1.0),
            DVec3::new(0.0, 0.0, 1.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.6, 0.0, -0.8),
        ];
        check_bundle(&bvh, &tris, o, &dirs);
        let empty = PacketBvh::from_bvh2(&obvhs::bvh2::Bvh2::default(), &[]);
        let mut out = [(0, 0.0); 4];
        empty.cast_packet(o, &dirs, &mut out);
        assert!(out
            .iter()
            .all(|&(p, t)| p == u32::MAX && t == f32::INFINITY));
    }

    #[test]
    fn avx_and_portable_node_tests_agree() {
        let mesh = procedural::demo_scene();
        let tris = triangles(&mesh);
        let mut bvh = build(&tris, BvhBuildParams::fast_build());
        let mut rng = Pcg64Mcg::seed_from_u64(5);
        for _ in 0..200 {
            let o = random_unit(&mut rng) * 1.2;
            let dirs = cone(&mut rng, -o, 2.5f64.to_radians(), 100);
            let mut a = vec![(0, 0.0); 100];
            let mut b = vec![(0, 0.0); 100];
            bvh.set_avx(true);
            bvh.cast_packet(o, &dirs, &mut a);
            bvh.set_avx(false);
            bvh.cast_packet(o, &dirs, &mut b);
            assert_eq!(a, b);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        #[test]
        fn random_bundles_match_brute_force(
            seed in any::<u64>(),
            n in 1usize..=MAX_PACKET,
            half_deg in 0.0f64..15.0,
            dist in 0.3f64..3.0,
            aim in 0.0f64..1.0,
            packet_min in 1u32..40,
        ) {
            let mesh = procedural::icosphere(1.0, 2);
            let tris = triangles(&mesh);
            let mut bvh = build(&tris, BvhBuildParams::very_fast_build());
            bvh.set_packet_min(packet_min);
            let mut rng = Pcg64Mcg::seed_from_u64(seed);
            let o = random_unit(&mut rng) * dist;
            // From aimed at the centre (aim = 0) to tangent to the sphere and beyond.
            let axis = (-o.normalize() + random_unit(&mut rng) * aim * 1.5).normalize();
            let dirs = cone(&mut rng, axis, half_deg.to_radians(), n);
            check_bundle(&bvh, &tris, o, &dirs);
        }
    }
}
