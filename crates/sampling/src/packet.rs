//! Closest-hit traversal of a wide BVH for bundles of rays that share an origin.
//!
//! View Cone Sampling casts, per gaze sample, a hundred rays from one eye position within a few
//! degrees of each other. The BVH here is laid out for that:
//!
//! - 8-wide nodes with the children's boxes side by side, so one ray tests all children at once
//!   (one AVX2 step where the CPU has AVX2, detected at run time, else two SSE2 / portable
//!   4-lane steps);
//! - each leaf's triangles stored together, coordinate by coordinate, with the id the casts
//!   return (40 bytes a triangle, no padding lanes), tested eight at a time; a hit needs no
//!   further lookup;
//! - a bundle descends the upper tree as a packet: each node visited carries the mask of rays
//!   still in it, and child boxes are tested against eight rays at a time, after a cheaper
//!   test of all children against the range of those eight rays' directions; once fewer than
//!   `packet_min` rays share a node, each of them finishes alone with a conventional
//!   front-to-back stack traversal;
//! - rays of a bundle are put in a space-filling-curve order first, so that rays sharing a
//!   node share lane groups and consecutive single-ray traversals reuse cached nodes.
//!
//! The ray/triangle test is the Möller-Trumbore variant of obvhs' `Triangle::intersect`,
//! evaluated with the same floating-point operations in the same order (no fused multiply-add;
//! the edges are stored, rounded as obvhs rounds them, and the normal is recomputed from them),
//! so each ray gets bit-identical triangle distances to the single-ray obvhs caster it
//! replaces; only the traversal order differs, which matters only for exact ties (a ray through
//! a shared edge or vertex, where either face is a correct answer). Node boxes are padded so
//! that rounding in the box tests never culls a triangle hit.
//!
//! The visiting order, and so the choice between faces at exactly the same distance, is a
//! function of the tree and the bundle alone: the AVX2 and portable paths, and every
//! optimisation here, visit the same nodes in the same order and return the same hits.

use glam::{DVec3, Vec3};
use obvhs::{bvh2::Bvh2, triangle::Triangle};

use rayon::prelude::*;

use crate::simd::F4;

/// Most rays one packet holds; longer bundles are cast as several packets.
pub(crate) const MAX_PACKET: usize = 128;

/// A node reference: an inner node index, or, with the `LEAF` bit, a leaf: its number of
/// triangles less one in bits 32..40 and its first triangle slot in bits 0..32 (see
/// [`leaf_ref`]).
type NodeRef = u64;
const LEAF: u64 = 1 << 63;
const EMPTY: u64 = u64::MAX;

/// Triangles tested together: a leaf is tested in runs of up to `RUN` (see [`FLOATS`]).
const RUN: usize = 8;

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
fn leaf_runs(r: NodeRef) -> impl Iterator<Item = (usize, usize)> {
    let first = (r & 0xffff_ffff) as usize;
    let count = (((r & !LEAF) >> 32) + 1) as usize;
    (0..count.div_ceil(RUN)).map(move |k| (first + RUN * k, (count - RUN * k).min(RUN)))
}

/// Children per node.
const W: usize = 8;

/// `W` children: `planes[k][i]` is child `i`'s min x, y, z (k = 0..3) and max x, y, z
/// (k = 3..6). Empty slots have NaN planes, which every slab test below rejects, and
/// `child = EMPTY`.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Node {
    planes: [[f32; W]; 6],
    child: [NodeRef; W],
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
/// triangles from slot `s` holds, from `FLOATS * s`, the vertex `v0` and the Möller-Trumbore
/// edges `e1 = v0 - v1` and `e2 = v2 - v0` (rounded as obvhs rounds them), coordinate by
/// coordinate: `m` values of `v0.x`, then `m` of `v0.y`, ..., `m` of `e2.z`, then the `m`
/// triangle ids, which the casts return. A run is read with eight-lane loads, whose lanes past
/// `m` hold other data and are ignored; the buffer has `RUN` values to spare at the end for
/// the last one. Such lanes must not hold subnormal numbers, which would slow the arithmetic
/// down many times: ids are stored as the bits `ID_TAG | id`, an `f32` of exponent 128 or more.
const FLOATS: usize = 10;
const ID_TAG: u32 = 1 << 30;

/// Writes run `prims` (input triangle indices) into `out`, `FLOATS * prims.len()` values.
fn write_run(tris: &[Triangle], ids: &[u32], prims: &[u32], out: &mut [f32]) {
    let m = prims.len();
    debug_assert!(m <= RUN && out.len() == FLOATS * m);
    for (lane, &i) in prims.iter().enumerate() {
        let t = &tris[i as usize];
        let (v0, v1, v2) = (t.v0.to_array(), t.v1.to_array(), t.v2.to_array());
        for a in 0..3 {
            out[a * m + lane] = v0[a];
            out[(3 + a) * m + lane] = v0[a] - v1[a];
            out[(6 + a) * m + lane] = v2[a] - v0[a];
        }
        let id = ids[i as usize];
        assert!(id < ID_TAG, "triangle id too large");
        out[9 * m + lane] = f32::from_bits(ID_TAG | id);
    }
}

/// The id of lane `i` of the run of `m` triangles from `slot`.
#[inline(always)]
fn run_id(tris: &[f32], slot: usize, m: usize, i: usize) -> u32 {
    tris[FLOATS * slot + 9 * m + i].to_bits() & !ID_TAG
}

/// `1 / x`, kept finite for (near-)zero `x` so that slab distances never become NaN. The clamp
/// is only reached by rays within 1e-20 of axis-parallel, for which it is conservative.
/// Written without branches, so that loops over it vectorise.
#[inline(always)]
fn safe_inverse(x: f32) -> f32 {
    let inv = 1.0 / x;
    if x.abs() < 1e-20 {
        1e20f32.copysign(x)
    } else {
        inv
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
    /// Leaf triangles (see [`FLOATS`]).
    tris: Vec<f32>,
    /// Number of triangles.
    triangles: usize,
    /// Entries a single-ray traversal stack needs: `W - 1` per level of the deepest path.
    stack_len: usize,
    /// A node shared by fewer rays than this is finished ray by ray.
    packet_min: u32,
    /// Run-time detected AVX2 support, for the eight-lane kernels.
    avx: bool,
}

/// One ray prepared for the portable single-ray traversal.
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
    /// A ray from `o` along `d`, `inv` being `safe_inverse` of `d`.
    #[inline(always)]
    fn with_inverse(o: [f32; 3], d: [f32; 3], inv: [f32; 3]) -> Ray1 {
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
            tris: Vec::new(),
            triangles: 0,
            stack_len: 1,
            packet_min: 16,
            avx: detect_avx(),
        }
    }
}

impl PacketBvh {
    /// Flattens an obvhs [`Bvh2`] built over `tris` (leaf primitive ranges index
    /// `bvh.primitive_indices`) into a `W`-wide BVH, merging each node with its largest
    /// descendants. Nodes and leaves are laid out depth first. The casts return `ids[i]` for a
    /// hit on `tris[i]`; `u32::MAX` means a miss.
    pub fn from_bvh2(bvh: &Bvh2, tris: &[Triangle], ids: &[u32]) -> PacketBvh {
        assert_eq!(tris.len(), ids.len());
        let mut out = PacketBvh::default();
        if tris.is_empty() || bvh.nodes.is_empty() {
            return out;
        }
        let root = &bvh.nodes[0];
        let abs_pad = (root.aabb.max - root.aabb.min).length() * 1e-6;
        // Bvh2 leaves in slot order, filled in parallel at the end.
        let mut leaves: Vec<u32> = Vec::with_capacity(tris.len() / 2 + 1);
        let mut slots = 0;
        let mut leaf = |n2: u32| -> NodeRef {
            let first = slots;
            let count = bvh.nodes[n2 as usize].prim_count;
            slots += count as usize;
            leaves.push(n2);
            leaf_ref(first, count)
        };
        let mut depth = 0;
        if root.is_leaf() {
            out.root = leaf(0);
        } else {
            out.root = 0;
            out.nodes.push(Node::default());
            // (bvh2 node, node slot to fill, depth)
            let mut todo: Vec<(u32, u64, usize)> = vec![(0, 0, 1)];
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
                        leaf(k)
                    } else {
                        let s = out.nodes.len() as u64;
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
        // Each leaf's share of the triangle array, then all of them filled in parallel.
        let mut floats = vec![0.0f32; FLOATS * slots + RUN];
        let mut parts = Vec::with_capacity(leaves.len());
        let mut f_rest = &mut floats[..FLOATS * slots];
        for &n2 in &leaves {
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
        out.tris = floats;
        out.triangles = slots;
        out
    }

    /// Closest hits of the rays `origin + t * dirs[i]`, `t >= 0`, written to `out[i]` as
    /// `(id, t)` (`(u32::MAX, inf)` for a miss). `dirs.len() <= MAX_PACKET`; the result of each
    /// ray does not depend on the others.
    ///
    /// The bundle descends the tree as a packet while many of its rays share a node; below
    /// that, each ray finishes on its own.
    pub fn cast_packet(&self, origin: DVec3, dirs: &[DVec3], out: &mut [(u32, f32)]) {
        assert!(dirs.len() <= MAX_PACKET && out.len() >= dirs.len());
        if self.triangles == 0 {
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
            b.reset(origin, dirs, self.avx);
            #[cfg(target_arch = "x86_64")]
            if self.avx {
                // SAFETY: AVX2 support was detected at run time.
                unsafe { self.descend_avx(b, pstack, rstack) };
                b.write_back(out);
                return;
            }
            self.descend::<false>(b, pstack, rstack);
            b.write_back(out);
        });
    }

    /// [`PacketBvh::descend`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn descend_avx(
        &self,
        b: &mut Bundle,
        pstack: &mut Vec<(NodeRef, u128)>,
        rstack: &mut [(NodeRef, f32)],
    ) {
        self.descend::<true>(b, pstack, rstack)
    }

    /// The packet descent of [`PacketBvh::cast_packet`]; `AVX`: eight-lane node tests (only in
    /// code compiled with AVX2 enabled).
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
                #[cfg(target_arch = "x86_64")]
                if AVX {
                    // SAFETY: `AVX` is only set in code running with AVX2 detected.
                    unsafe { self.trace_mask_avx(b, r, m, rstack) };
                    continue;
                }
                self.trace_mask_portable(b, r, m, rstack);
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
        if self.triangles == 0 {
            out.iter_mut().for_each(|o| *o = (u32::MAX, f32::INFINITY));
            return;
        }
        SCRATCH.with_borrow_mut(|scratch| {
            let Scratch(b, _, stack) = scratch.get_or_insert_with(Scratch::new);
            stack.resize(self.stack_len, (0, 0.0));
            for (dirs, out) in dirs.chunks(MAX_PACKET).zip(out.chunks_mut(MAX_PACKET)) {
                b.reset(origin, dirs, self.avx);
                #[cfg(target_arch = "x86_64")]
                if self.avx {
                    // SAFETY: AVX2 support was detected at run time.
                    unsafe { self.trace_mask_avx(b, self.root, b.full, stack) };
                    b.write_back(out);
                    continue;
                }
                self.trace_mask_portable(b, self.root, b.full, stack);
                b.write_back(out);
            }
        });
    }

    /// Rays per node below which the packet splits into single rays.
    #[cfg(test)]
    fn set_packet_min(&mut self, n: u32) {
        self.packet_min = n;
    }

    /// Turns the AVX2 code path off (to test the portable one) or back on where available.
    #[cfg(test)]
    fn set_avx(&mut self, on: bool) {
        self.avx = on && detect_avx();
    }

    /// [`PacketBvh::trace`] of each ray of `m` in turn from `start`, with eight-lane AVX2
    /// arithmetic and the same visits in the same order: one call for all the rays, each ray's
    /// broadcasts kept out of its loop. The slab test takes each axis' entry and exit as the
    /// min and max of its two plane distances, which for a box (min <= max) are the distances
    /// to the planes [`slab`] picks by the direction's sign, bit for bit (up to the sign of a
    /// zero, which no comparison sees), and needs no per-ray plane indices.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline(never)]
    unsafe fn trace_mask_avx(
        &self,
        b: &mut Bundle,
        start: NodeRef,
        m: u128,
        stack: &mut [(NodeRef, f32)],
    ) {
        use std::arch::x86_64::*;
        const { assert!(W == 8) };
        let (sub, mul, min, max) = (_mm256_sub_ps, _mm256_mul_ps, _mm256_min_ps, _mm256_max_ps);
        let o = [
            _mm256_set1_ps(b.o[0]),
            _mm256_set1_ps(b.o[1]),
            _mm256_set1_ps(b.o[2]),
        ];
        let mut rest = m;
        while rest != 0 {
            let k = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            let (g, l) = (k / GL, k % GL);
            let (mut tmax, mut prim) = (b.tmax[g][l], b.prim[k]);
            let inv = [
                _mm256_set1_ps(b.inv[0][g][l]),
                _mm256_set1_ps(b.inv[1][g][l]),
                _mm256_set1_ps(b.inv[2][g][l]),
            ];
            let mut sp = 0usize;
            let mut cur = start;
            'ray: loop {
                if cur & LEAF == 0 {
                    let node = &self.nodes[cur as usize];
                    let p = &node.planes;
                    // SAFETY: AVX2 is enabled for this function; each load reads one whole
                    // `[f32; 8]`. Operands are ordered so that a NaN (an empty slot) reaches
                    // both `t0` and `t1` (`min`/`max` return their second operand on NaN).
                    let (t0, hits) = unsafe {
                        let ld = |k: usize| _mm256_loadu_ps(p[k].as_ptr());
                        let mut t0 = _mm256_setzero_ps();
                        let mut t1 = _mm256_set1_ps(tmax);
                        for a in 0..3 {
                            let lo = mul(sub(ld(a), o[a]), inv[a]);
                            let hi = mul(sub(ld(a + 3), o[a]), inv[a]);
                            t0 = max(t0, min(hi, lo));
                            t1 = min(t1, max(hi, lo));
                        }
                        (
                            t0,
                            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(t0, t1)) as u32,
                        )
                    };
                    if hits != 0 {
                        let first = hits.trailing_zeros() as usize;
                        let rest = hits & (hits - 1);
                        if rest == 0 {
                            cur = node.child[first];
                            continue;
                        }
                        let mut tn = [0.0f32; W];
                        // SAFETY: as above; the store writes one whole `[f32; 8]`.
                        unsafe { _mm256_storeu_ps(tn.as_mut_ptr(), t0) };
                        cur = visit_children(node, hits, &tn, stack, &mut sp);
                        continue;
                    }
                } else {
                    let d = [
                        _mm256_set1_ps(b.d[0][k]),
                        _mm256_set1_ps(b.d[1][k]),
                        _mm256_set1_ps(b.d[2][k]),
                    ];
                    for (slot, m) in leaf_runs(cur) {
                        // SAFETY: AVX2 is enabled for this function.
                        unsafe { tri_run_avx(&self.tris, slot, m, o, d, &mut tmax, &mut prim) };
                    }
                }
                // Next pending subtree still in front of the closest hit.
                loop {
                    if sp == 0 {
                        break 'ray;
                    }
                    sp -= 1;
                    let (r, t) = stack[sp];
                    if t <= tmax {
                        cur = r;
                        break;
                    }
                }
            }
            (b.tmax[g][l], b.prim[k]) = (tmax, prim);
        }
    }

    /// [`PacketBvh::trace`] of each ray of `m` in turn from `start`: one call for all of them.
    #[inline(never)]
    fn trace_mask_portable(
        &self,
        b: &mut Bundle,
        start: NodeRef,
        m: u128,
        stack: &mut [(NodeRef, f32)],
    ) {
        let mut rest = m;
        while rest != 0 {
            let k = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            let (g, l) = (k / GL, k % GL);
            let (mut t, mut prim) = (b.tmax[g][l], b.prim[k]);
            self.trace(&b.ray(k), start, &mut t, &mut prim, stack);
            (b.tmax[g][l], b.prim[k]) = (t, prim);
        }
    }

    /// Closest hit of one ray in the subtree `start`, improving on `(tmax, prim)`: front to
    /// back, nearest child first, skipping pending subtrees entered beyond the closest hit.
    /// `stack` must hold `stack_len` entries.
    #[inline(always)]
    fn trace(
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
                let (tn, hits) = slab(node, ray, *tmax);
                if hits != 0 {
                    let first = hits.trailing_zeros() as usize;
                    let rest = hits & (hits - 1);
                    if rest == 0 {
                        cur = node.child[first];
                        continue;
                    }
                    cur = visit_children(node, hits, &tn, stack, &mut sp);
                    continue;
                }
            } else {
                for (slot, m) in leaf_runs(cur) {
                    tri_run(&self.tris, slot, m, ray, tmax, prim);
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

/// A bundle's rays in Morton order (see [`morton_order`]), coordinate by coordinate and in
/// groups of `GL`.
struct Bundle {
    n: usize,
    full: u128,
    /// Caller's index of each ray.
    src: [u8; MAX_PACKET],
    o: [f32; 3],
    /// Directions per axis.
    d: [[f32; MAX_PACKET]; 3],
    /// Mean direction, to order children front to back.
    axis: [f32; 3],
    /// Per axis, whether every ray has a non-negative direction (`Some(true)`), every ray a
    /// negative one (`Some(false)`), or both occur: with one sign, each group test knows its
    /// entry and exit planes in advance.
    signs: Option<[bool; 3]>,
    /// Per group, the least and greatest `inv` of its rays per axis.
    ranges: [[[f32; 3]; 2]; GROUPS],
    inv: [[[f32; GL]; GROUPS]; 3],
    tmax: [[f32; GL]; GROUPS],
    prim: [u32; MAX_PACKET],
    /// Scratch for [`morton_order`]: cells and the directions in the caller's order.
    cells: [u8; MAX_PACKET],
    dirs: [[f32; MAX_PACKET]; 3],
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
        Bundle {
            n: 0,
            full: 0,
            src: [0; MAX_PACKET],
            o: [0.0; 3],
            d: [[1.0; MAX_PACKET]; 3],
            axis: [0.0; 3],
            signs: None,
            ranges: [[[1.0; 3]; 2]; GROUPS],
            inv: [[[1.0; GL]; GROUPS]; 3],
            tmax: [[-1.0; GL]; GROUPS],
            prim: [u32::MAX; MAX_PACKET],
            cells: [0; MAX_PACKET],
            dirs: [[1.0; MAX_PACKET]; 3],
        }
    }

    /// Loads a bundle (`dirs.len() <= MAX_PACKET`), overwriting only what it uses; `avx`: AVX2
    /// is available (for wider loops, with the same results).
    fn reset(&mut self, origin: DVec3, dirs: &[DVec3], avx: bool) {
        #[cfg(target_arch = "x86_64")]
        if avx {
            // SAFETY: the caller has detected AVX2.
            return unsafe { self.reset_avx(origin, dirs) };
        }
        let _ = avx;
        self.load(origin, dirs);
    }

    /// [`Bundle::load`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn reset_avx(&mut self, origin: DVec3, dirs: &[DVec3]) {
        self.load(origin, dirs)
    }

    /// The body of [`Bundle::reset`].
    #[inline(always)]
    fn load(&mut self, origin: DVec3, dirs: &[DVec3]) {
        let n = dirs.len();
        debug_assert!((1..=MAX_PACKET).contains(&n));
        let o = origin.as_vec3().to_array();
        self.n = n;
        self.full = if n == MAX_PACKET {
            !0
        } else {
            (1u128 << n) - 1
        };
        self.o = o;
        for (i, d) in dirs.iter().enumerate() {
            let d = d.as_vec3();
            (self.dirs[0][i], self.dirs[1][i], self.dirs[2][i]) = (d.x, d.y, d.z);
        }
        let axis = morton_order(dirs, &self.dirs, &mut self.src[..n], &mut self.cells[..n]);
        self.axis = axis.as_vec3().to_array();
        let groups = n.div_ceil(GL);
        for a in 0..3 {
            for (k, &i) in self.src[..n].iter().enumerate() {
                self.d[a][k] = self.dirs[a][i as usize];
            }
            // Lanes past the end repeat the last ray, so that group ranges and signs stay
            // those of real rays.
            let last = self.d[a][n - 1];
            self.d[a][n..groups * GL].fill(last);
            for (inv, &d) in self.inv[a][..groups]
                .iter_mut()
                .flatten()
                .zip(&self.d[a][..groups * GL])
            {
                *inv = safe_inverse(d);
            }
        }
        let (mut pos, mut neg) = ([true; 3], [true; 3]);
        for g in 0..groups {
            for a in 0..3 {
                let v = &self.inv[a][g];
                let (lo, hi) = v
                    .iter()
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &x| {
                        (l.min(x), h.max(x))
                    });
                self.ranges[g][0][a] = lo;
                self.ranges[g][1][a] = hi;
                pos[a] &= lo >= 0.0;
                neg[a] &= hi < 0.0;
            }
        }
        self.signs = (0..3)
            .all(|a| pos[a] || neg[a])
            .then_some([pos[0], pos[1], pos[2]]);
        for (k, t) in self.tmax[..groups].iter_mut().flatten().enumerate() {
            // Lanes past the end of the last group can never hit.
            *t = if k < n { f32::INFINITY } else { -1.0 };
        }
        self.prim[..n].fill(u32::MAX);
    }

    /// Ray `k` for the portable single-ray traversal.
    #[inline(always)]
    fn ray(&self, k: usize) -> Ray1 {
        Ray1::with_inverse(
            self.o,
            [self.d[0][k], self.d[1][k], self.d[2][k]],
            [
                self.inv[0][k / GL][k % GL],
                self.inv[1][k / GL][k % GL],
                self.inv[2][k / GL][k % GL],
            ],
        )
    }

    fn write_back(&self, out: &mut [(u32, f32)]) {
        for k in 0..self.n {
            out[self.src[k] as usize] = (self.prim[k], self.tmax[k / GL][k % GL]);
        }
    }

    /// For each child of `node`, the rays of `mask` that enter its box before their closest
    /// hit so far. Each group of rays is first tested against all children at once through its
    /// range of inverse directions ([`range_test`]), which rules out most (child, group) pairs
    /// without changing any mask; the others get the exact test, ray by ray.
    #[inline(always)]
    fn node_masks<const AVX: bool>(&self, node: &Node, mask: u128) -> [u128; W] {
        let p = &node.planes;
        let bits = mask.to_le_bytes();
        // The planes relative to the origin, as the exact test computes them.
        let mut rel = [[0.0f32; W]; 6];
        for (k, rel) in rel.iter_mut().enumerate() {
            for (x, &v) in rel.iter_mut().zip(&p[k]) {
                *x = v - self.o[k % 3];
            }
        }
        let mut children = 0u32;
        for (c, &r) in node.child.iter().enumerate() {
            children |= u32::from(r != EMPTY) << c;
        }
        let mut m = [[0u8; GROUPS]; W];
        for (g, &b) in bits.iter().enumerate() {
            if b == 0 {
                continue;
            }
            let mut cand = children & self.range_test::<AVX>(&rel, g);
            while cand != 0 {
                let c = cand.trailing_zeros() as usize;
                cand &= cand - 1;
                let lo = [rel[0][c], rel[1][c], rel[2][c]];
                let hi = [rel[3][c], rel[4][c], rel[5][c]];
                m[c][g] = b & match self.signs {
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
                        self.group_test::<AVX, true>(g, near, far) as u8
                    }
                    None => self.group_test::<AVX, false>(g, lo, hi) as u8,
                };
            }
        }
        let mut out = [0u128; W];
        for (o, m) in out.iter_mut().zip(&m) {
            *o = u128::from_le_bytes(*m);
        }
        out
    }

    /// The children (planes `rel`, relative to the origin) that some ray of group `g` may enter
    /// before its closest hit: a slab test of each box against the group's range of inverse
    /// directions and its largest `tmax`. A ray's distances to a plane lie between those of the
    /// ends of the range (products round monotonically), so no child it rejects has a ray of
    /// the group entering it.
    #[inline(always)]
    fn range_test<const AVX: bool>(&self, rel: &[[f32; W]; 6], g: usize) -> u32 {
        let [ilo, ihi] = self.ranges[g];
        let tm = self.tmax[g]
            .iter()
            .fold(f32::NEG_INFINITY, |a, &b| if b > a { b } else { a });
        #[cfg(target_arch = "x86_64")]
        if AVX {
            // SAFETY: `AVX` is only set in code running with AVX2 detected.
            return unsafe { range_test_avx(rel, self.signs, ilo, ihi, tm) };
        }
        let mut mask = 0;
        for q in 0..W / 4 {
            let ld = |k: usize| F4::load_slice(&rel[k][4 * q..]);
            let mut t0 = F4::splat(0.0);
            let mut t1 = F4::splat(tm);
            for a in 0..3 {
                let (lo, hi) = (F4::splat(ilo[a]), F4::splat(ihi[a]));
                let (l, h) = (ld(a), ld(a + 3));
                let (near, far) = match self.signs {
                    Some(pos) => {
                        let (n, f) = if pos[a] { (l, h) } else { (h, l) };
                        ((n * lo).min(n * hi), (f * lo).max(f * hi))
                    }
                    None => (
                        (l * lo).min(l * hi).min((h * lo).min(h * hi)),
                        (l * lo).max(l * hi).max((h * lo).max(h * hi)),
                    ),
                };
                t0 = t0.max(near);
                t1 = t1.min(far);
            }
            mask |= t0.le(t1).bits() << (4 * q);
        }
        mask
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
            // SAFETY: `AVX` is only set in code running with AVX2 detected.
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

    /// [`Bundle::group_test`] with eight-lane AVX2 arithmetic.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn group_avx<const ORDERED: bool>(&self, g: usize, a: [f32; 3], b: [f32; 3]) -> u32 {
        use std::arch::x86_64::*;
        const { assert!(GL == 8) };
        // SAFETY: AVX2 is enabled for this function; each load reads one whole `[f32; 8]`.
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

/// [`Bundle::range_test`] with eight-lane AVX2 arithmetic.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn range_test_avx(
    rel: &[[f32; W]; 6],
    signs: Option<[bool; 3]>,
    ilo: [f32; 3],
    ihi: [f32; 3],
    tmax: f32,
) -> u32 {
    use std::arch::x86_64::*;
    const { assert!(W == 8) };
    // SAFETY: AVX2 is enabled for this function; each load reads one whole `[f32; 8]`.
    unsafe {
        let (mul, min, max) = (_mm256_mul_ps, _mm256_min_ps, _mm256_max_ps);
        let mut t0 = _mm256_setzero_ps();
        let mut t1 = _mm256_set1_ps(tmax);
        for a in 0..3 {
            let (lo, hi) = (_mm256_set1_ps(ilo[a]), _mm256_set1_ps(ihi[a]));
            let l = _mm256_loadu_ps(rel[a].as_ptr());
            let h = _mm256_loadu_ps(rel[a + 3].as_ptr());
            let (near, far) = match signs {
                Some(pos) => {
                    let (n, f) = if pos[a] { (l, h) } else { (h, l) };
                    (min(mul(n, lo), mul(n, hi)), max(mul(f, lo), mul(f, hi)))
                }
                None => {
                    let (a0, a1, b0, b1) = (mul(l, lo), mul(l, hi), mul(h, lo), mul(h, hi));
                    (min(min(a0, a1), min(b0, b1)), max(max(a0, a1), max(b0, b1)))
                }
            };
            t0 = max(t0, near);
            t1 = min(t1, far);
        }
        _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(t0, t1)) as u32
    }
}

/// The children of `node` that a ray enters (`hits`, at least two; `tn` their entry
/// distances): pushes all but the nearest onto `stack`, farthest deepest, and returns the
/// nearest, to visit next.
#[inline(always)]
fn visit_children(
    node: &Node,
    hits: u32,
    tn: &[f32; W],
    stack: &mut [(NodeRef, f32)],
    sp: &mut usize,
) -> NodeRef {
    let mut k = [hits.trailing_zeros() as usize; W];
    let mut n = 1;
    let mut r = hits & (hits - 1);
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
        stack[*sp] = (node.child[c], tn[c]);
        *sp += 1;
    }
    node.child[k[n - 1]]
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
        // A NaN plane (an empty slot) must reach both: `max`/`min` return their argument on NaN.
        let t0 = zero.max(tnx).max(tny).max(tnz);
        let t1 = tm.min(tfx).min(tfy).min(tfz);
        tn[4 * q..4 * q + 4].copy_from_slice(&t0.to_array());
        mask |= t0.le(t1).bits() << (4 * q);
    }
    (tn, mask)
}

/// obvhs' Möller-Trumbore test (`Triangle::intersect`) of one ray against the run of `m`
/// triangles from `slot`, keeping the closest hit below `tmax`: strictly closer only, so the
/// first of equal distances in slot order wins.
#[inline(always)]
fn tri_run(tris: &[f32], slot: usize, m: usize, ray: &Ray1, tmax: &mut f32, prim: &mut u32) {
    debug_assert!((1..=RUN).contains(&m));
    let run = &tris[FLOATS * slot..FLOATS * (slot + m) + RUN];
    let d = [
        F4::splat(ray.d[0]),
        F4::splat(ray.d[1]),
        F4::splat(ray.d[2]),
    ];
    let o = [
        F4::splat(ray.o[0]),
        F4::splat(ray.o[1]),
        F4::splat(ray.o[2]),
    ];
    let mut ok = 0;
    let mut ts = [0.0f32; RUN];
    for h in 0..m.div_ceil(4) {
        let ld = |k: usize| F4::load_slice(&run[k * m + 4 * h..]);
        let v0 = [ld(0), ld(1), ld(2)];
        let e1 = [ld(3), ld(4), ld(5)];
        let e2 = [ld(6), ld(7), ld(8)];
        // As obvhs computes it (glam's `cross`, no fused multiply-add).
        let n = cross4(e1, e2);
        let c = [v0[0] - o[0], v0[1] - o[1], v0[2] - o[2]];
        let r = cross4(d, c);
        let inv_det = F4::splat(1.0) / dot4(n, d);
        let u = dot4(r, e2) * inv_det;
        let v = dot4(r, e1) * inv_det;
        let w = F4::splat(1.0) - u - v;
        let t = dot4(n, c) * inv_det;
        let valid = inv_det
            .ne(F4::splat(0.0))
            .and(t.ge(F4::splat(0.0)))
            .and(t.lt(F4::splat(*tmax)))
            .bits();
        ok |= (valid & !F4::any_sign(u, v, w)) << (4 * h);
        ts[4 * h..4 * h + 4].copy_from_slice(&t.to_array());
    }
    closest_lane(ok & ((1 << m) - 1), &ts, tris, slot, m, tmax, prim);
}

/// [`tri_run`] with eight-lane AVX2 arithmetic; `o` and `d` are the ray's origin and direction,
/// broadcast.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn tri_run_avx(
    tris: &[f32],
    slot: usize,
    m: usize,
    o: [std::arch::x86_64::__m256; 3],
    d: [std::arch::x86_64::__m256; 3],
    tmax: &mut f32,
    prim: &mut u32,
) {
    use std::arch::x86_64::*;
    const { assert!(RUN == 8) };
    debug_assert!((1..=RUN).contains(&m));
    let run = &tris[FLOATS * slot..FLOATS * (slot + m) + RUN];
    // SAFETY: AVX2 is enabled for this function; the largest load reads `run[8 * m..8 * m + 8]`,
    // inside `run`.
    unsafe {
        let p = run.as_ptr();
        let ld = |k: usize| _mm256_loadu_ps(p.add(k * m));
        let (mul, sub, add) = (_mm256_mul_ps, _mm256_sub_ps, _mm256_add_ps);
        let cross = |a: [__m256; 3], b: [__m256; 3]| {
            [
                sub(mul(a[1], b[2]), mul(a[2], b[1])),
                sub(mul(a[2], b[0]), mul(a[0], b[2])),
                sub(mul(a[0], b[1]), mul(a[1], b[0])),
            ]
        };
        let dot = |a: [__m256; 3], b: [__m256; 3]| {
            add(add(mul(a[0], b[0]), mul(a[1], b[1])), mul(a[2], b[2]))
        };
        let s = _mm256_set1_ps;
        let v0 = [ld(0), ld(1), ld(2)];
        let e1 = [ld(3), ld(4), ld(5)];
        let e2 = [ld(6), ld(7), ld(8)];
        let n = cross(e1, e2);
        let c = [sub(v0[0], o[0]), sub(v0[1], o[1]), sub(v0[2], o[2])];
        let r = cross(d, c);
        let inv_det = _mm256_div_ps(s(1.0), dot(n, d));
        let u = mul(dot(r, e2), inv_det);
        let v = mul(dot(r, e1), inv_det);
        let w = sub(sub(s(1.0), u), v);
        let t = mul(dot(n, c), inv_det);
        let valid = _mm256_and_ps(
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_NEQ_UQ>(inv_det, _mm256_setzero_ps()),
                _mm256_cmp_ps::<_CMP_GE_OQ>(t, _mm256_setzero_ps()),
            ),
            _mm256_cmp_ps::<_CMP_LT_OQ>(t, s(*tmax)),
        );
        let outside = _mm256_or_ps(_mm256_or_ps(u, v), w);
        let ok = (_mm256_movemask_ps(valid) & !_mm256_movemask_ps(outside)) as u32;
        let ok = ok & ((1 << m) - 1);
        if ok == 0 {
            return;
        }
        let mut ts = [0.0f32; RUN];
        _mm256_storeu_ps(ts.as_mut_ptr(), t);
        closest_lane(ok, &ts, tris, slot, m, tmax, prim);
    }
}

/// Takes the closest of the lanes of `ok` (distances `ts`) of the run of `m` from `slot` if
/// closer than `tmax`, the first of equal ones.
#[inline(always)]
fn closest_lane(
    mut ok: u32,
    ts: &[f32; RUN],
    tris: &[f32],
    slot: usize,
    m: usize,
    tmax: &mut f32,
    prim: &mut u32,
) {
    while ok != 0 {
        let i = ok.trailing_zeros() as usize;
        ok &= ok - 1;
        if ts[i] < *tmax {
            *tmax = ts[i];
            *prim = run_id(tris, slot, m, i);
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
fn morton_order(
    dirs: &[DVec3],
    f32_dirs: &[[f32; MAX_PACKET]; 3],
    order: &mut [u8],
    cells: &mut [u8],
) -> DVec3 {
    let n = dirs.len();
    debug_assert!(n <= MAX_PACKET && order.len() == n && cells.len() == n);
    let axis = dirs.iter().copied().sum::<DVec3>().normalize_or(dirs[0]);
    let (bx, by) = axis.any_orthonormal_pair();
    let (bx, by) = (bx.as_vec3(), by.as_vec3());
    let [dx, dy, dz] = f32_dirs;
    let mut xs = [0.0f32; MAX_PACKET];
    let mut ys = [0.0f32; MAX_PACKET];
    let mut r2 = 0.0f32;
    for i in 0..n {
        let (x, y) = (
            dx[i] * bx.x + dy[i] * bx.y + dz[i] * bx.z,
            dx[i] * by.x + dy[i] * by.y + dz[i] * by.z,
        );
        (xs[i], ys[i]) = (x, y);
        r2 = r2.max(x * x + y * y);
    }
    // Cells over the square that holds every ray's projection.
    let scale = 8.0 / r2.sqrt().max(f32::MIN_POSITIVE);
    let mut count = [0u8; 257];
    for (cell, (&x, &y)) in cells.iter_mut().zip(xs.iter().zip(&ys)) {
        let q = |v: f32| ((v * scale + 8.0) as u32).min(15);
        *cell = morton2(q(x), q(y)) as u8;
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
    std::is_x86_feature_detected!("avx2")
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

    /// The casts return input triangle indices.
    fn build(tris: &[Triangle], params: BvhBuildParams) -> PacketBvh {
        let bvh2 = build_bvh2_from_tris(tris, params, &mut std::time::Duration::default());
        let ids: Vec<u32> = (0..tris.len() as u32).collect();
        PacketBvh::from_bvh2(&bvh2, tris, &ids)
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
            let (f, t) = got[i];
            assert_eq!(
                got[i].1.to_bits(),
                each[i].1.to_bits(),
                "packet vs single, ray {i}"
            );
            match want {
                None => assert_eq!(f, u32::MAX, "ray {i} {o} {d} should miss"),
                Some((face, wt)) => {
                    assert_ne!(f, u32::MAX, "ray {i} {o} {d} should hit {face}");
                    assert_eq!(t.to_bits(), wt.to_bits(), "ray {i} {o} {d}: t");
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
        let empty = PacketBvh::from_bvh2(&obvhs::bvh2::Bvh2::default(), &[], &[]);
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

    #[test]
    fn leaves_of_several_runs_and_ids() {
        // Leaves of up to 40 triangles: several runs of eight, and a partial one.
        let mesh = procedural::icosphere(1.0, 3);
        let tris = triangles(&mesh);
        let params = BvhBuildParams {
            max_prims_per_leaf: 40,
            collapse_traversal_cost: 40.0,
            ..BvhBuildParams::fast_build()
        };
        let mut bvh = build(&tris, params);
        let bvh2 = build_bvh2_from_tris(&tris, params, &mut std::time::Duration::default());
        let longest = bvh2
            .nodes
            .iter()
            .filter(|n| n.is_leaf())
            .map(|n| n.prim_count)
            .max()
            .unwrap();
        assert!(
            longest > RUN as u32,
            "leaves of at most {longest} triangles"
        );
        let mut rng = Pcg64Mcg::seed_from_u64(3);
        for avx in [true, false] {
            bvh.set_avx(avx);
            for _ in 0..20 {
                let o = random_unit(&mut rng) * 1.5;
                let dirs = cone(&mut rng, -o, 4f64.to_radians(), 100);
                check_bundle(&bvh, &tris, o, &dirs);
            }
        }
        // Ids are returned as given.
        let ids: Vec<u32> = (0..tris.len() as u32).map(|i| 3 * i + 7).collect();
        let shifted = PacketBvh::from_bvh2(&bvh2, &tris, &ids);
        let o = DVec3::new(0.1, 0.2, 2.0);
        let dirs = cone(&mut rng, -o, 2f64.to_radians(), 100);
        let (mut a, mut b) = (vec![(0, 0.0); 100], vec![(0, 0.0); 100]);
        bvh.set_avx(true);
        bvh.cast_packet(o, &dirs, &mut a);
        shifted.cast_packet(o, &dirs, &mut b);
        for (a, b) in a.iter().zip(&b) {
            assert_eq!(b.1.to_bits(), a.1.to_bits());
            assert_eq!(
                b.0,
                if a.0 == u32::MAX {
                    u32::MAX
                } else {
                    3 * a.0 + 7
                }
            );
        }
    }

    /// Every node mask of the packet descent, with and without the range pre-test.
    #[test]
    fn the_range_test_never_changes_a_mask() {
        let mesh = procedural::demo_scene();
        let tris = triangles(&mesh);
        let bvh = build(&tris, BvhBuildParams::fast_build());
        let mut rng = Pcg64Mcg::seed_from_u64(8);
        let mut b = Bundle::empty();
        let mut compared = 0;
        for k in 0..60 {
            let o = random_unit(&mut rng) * 1.3;
            let axis = if k % 2 == 0 {
                -o
            } else {
                random_unit(&mut rng)
            };
            let dirs = cone(&mut rng, axis, [1.0f64, 5.0, 30.0][k % 3].to_radians(), 128);
            b.reset(o, &dirs, detect_avx());
            // Some rays with a closest hit already, to exercise the `tmax` bound.
            for (i, t) in b.tmax.iter_mut().flatten().enumerate().take(128) {
                if i % 3 == 0 {
                    *t = 0.5 + (i % 7) as f32 * 0.3;
                }
            }
            for node in &bvh.nodes {
                for mask in [b.full, b.full & 0x5555_5555_5555_5555_5555_5555_5555_5555] {
                    let exact = exact_masks(&b, node, mask);
                    assert_eq!(b.node_masks::<false>(node, mask), exact);
                    #[cfg(target_arch = "x86_64")]
                    if detect_avx() {
                        // SAFETY: AVX2 support was just detected.
                        assert_eq!(unsafe { node_masks_avx(&b, node, mask) }, exact);
                    }
                    compared += 1;
                }
            }
        }
        assert!(compared > 1000);
    }

    /// [`Bundle::node_masks`] without the range pre-test: every child against every group.
    fn exact_masks(b: &Bundle, node: &Node, mask: u128) -> [u128; W] {
        let bits = mask.to_le_bytes();
        let mut out = [0u128; W];
        for (c, out) in out.iter_mut().enumerate() {
            if node.child[c] == EMPTY {
                continue;
            }
            let p = &node.planes;
            let lo = [p[0][c] - b.o[0], p[1][c] - b.o[1], p[2][c] - b.o[2]];
            let hi = [p[3][c] - b.o[0], p[4][c] - b.o[1], p[5][c] - b.o[2]];
            let mut m = [0u8; GROUPS];
            for (g, &bg) in bits.iter().enumerate() {
                m[g] = bg & b.group_test::<false, false>(g, lo, hi) as u8;
            }
            *out = u128::from_le_bytes(m);
        }
        out
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn node_masks_avx(b: &Bundle, node: &Node, mask: u128) -> [u128; W] {
        b.node_masks::<true>(node, mask)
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
