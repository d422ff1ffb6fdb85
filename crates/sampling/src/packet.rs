//! Bundle traversal of a 4-wide BVH for rays that share an origin.
//!
//! View Cone Sampling casts, per gaze sample, up to a hundred rays from one eye position within a
//! few degrees of each other. The BVH here is laid out for that: 4-wide nodes with their
//! children's boxes side by side and leaves of up to four triangles stored side by side, so one
//! ray tests four boxes or four triangles per step with 4-lane arithmetic written as plain
//! loops over `[f32; 4]` that the compiler vectorizes. Rays of a bundle are traced in a
//! space-filling-curve order so that consecutive rays reuse the nodes already in cache.
//!
//! The ray/triangle test is the Möller-Trumbore variant of obvhs' `Triangle::intersect`,
//! evaluated with the same floating-point operations in the same order, so each ray gets
//! bit-identical triangle distances to the single-ray obvhs caster it replaces; only the
//! traversal order differs, which matters only for exact ties (a ray through a shared edge or
//! vertex).

use glam::{DVec3, Vec3};
use obvhs::{bvh2::Bvh2, triangle::Triangle};

use crate::simd::F4;

/// Most rays one bundle call orders together; longer bundles are cast in several calls.
pub(crate) const MAX_PACKET: usize = 128;

/// A node reference: an inner node index, or, with the `LEAF` bit, the first [`Tri4`] block of
/// a leaf (the leaf's last block has `LAST` in its `valid` bits).
type NodeRef = u32;
const LEAF: u32 = 1 << 31;
const EMPTY: u32 = u32::MAX;
const LAST: u32 = 1 << 4;

/// Four children: `planes[k][i]` is child `i`'s min x, y, z (k = 0..3) and max x, y, z
/// (k = 3..6). Empty slots have an inverted box and `child = EMPTY`.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Node4 {
    planes: [[f32; 4]; 6],
    child: [NodeRef; 4],
}

impl Default for Node4 {
    fn default() -> Self {
        Node4 {
            planes: [
                [f32::INFINITY; 4],
                [f32::INFINITY; 4],
                [f32::INFINITY; 4],
                [f32::NEG_INFINITY; 4],
                [f32::NEG_INFINITY; 4],
                [f32::NEG_INFINITY; 4],
            ],
            child: [EMPTY; 4],
        }
    }
}

/// Four triangles side by side: vertex `v0` and the Möller-Trumbore edges `e1 = v0 - v1`,
/// `e2 = v2 - v0`, per axis. Unused lanes repeat a used one and are masked by `valid`.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(16))]
struct Tri4 {
    v0: [[f32; 4]; 3],
    e1: [[f32; 4]; 3],
    e2: [[f32; 4]; 3],
    /// Bit `i`: lane `i` holds a triangle; bit 4 (`LAST`): the leaf's last block.
    valid: u32,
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

/// A BVH laid out for bundle traversal.
#[derive(Debug)]
pub struct PacketBvh {
    nodes: Vec<Node4>,
    /// The root: node 0, or a leaf when the whole mesh fits in one.
    root: NodeRef,
    blocks: Vec<Tri4>,
    /// Input triangle index of each primitive slot (`4 * block + lane`), `u32::MAX` if unused.
    order: Vec<u32>,
    /// Deepest root-to-leaf path in nodes, to size traversal stacks.
    depth: usize,
    /// A node shared by fewer rays than this is finished ray by ray.
    packet_min: u32,
}

/// One ray prepared for traversal.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
struct Ray1 {
    o: [f32; 3],
    d: [f32; 3],
    inv: [f32; 3],
    /// Index into `Node4::planes` of the entry and exit planes per axis.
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
            depth: 0,
            packet_min: 16,
        }
    }
}

impl PacketBvh {
    /// Flattens an obvhs [`Bvh2`] built over `tris` (leaf primitive ranges index
    /// `bvh.primitive_indices`) into a 4-wide BVH, merging each node with its largest
    /// descendants.
    pub fn from_bvh2(bvh: &Bvh2, tris: &[Triangle]) -> PacketBvh {
        let mut out = PacketBvh::default();
        if tris.is_empty() || bvh.nodes.is_empty() {
            return out;
        }
        let root = &bvh.nodes[0];
        let abs_pad = (root.aabb.max - root.aabb.min).length() * 1e-6;
        if root.is_leaf() {
            out.root = out.push_leaf(bvh, tris, 0);
            out.depth = 1;
            return out;
        }
        out.root = 0;
        out.nodes.push(Node4::default());
        // (bvh2 node, node4 slot to fill, depth)
        let mut todo: Vec<(u32, u32, usize)> = vec![(0, 0, 1)];
        while let Some((n2, slot, depth)) = todo.pop() {
            out.depth = out.depth.max(depth);
            // Open the largest inner child until there are four children.
            let mut kids: Vec<u32> = vec![bvh.nodes[n2 as usize].first_index];
            kids.push(kids[0] + 1);
            while kids.len() < 4 {
                let best = kids
                    .iter()
                    .enumerate()
                    .filter(|(_, &k)| !bvh.nodes[k as usize].is_leaf())
                    .max_by(|a, b| {
                        let (ha, hb) = (
                            bvh.nodes[*a.1 as usize].aabb.half_area(),
                            bvh.nodes[*b.1 as usize].aabb.half_area(),
                        );
                        ha.total_cmp(&hb)
                    })
                    .map(|(i, _)| i);
                let Some(i) = best else { break };
                let k = kids.swap_remove(i);
                let first = bvh.nodes[k as usize].first_index;
                kids.push(first);
                kids.push(first + 1);
            }
            let mut node = Node4::default();
            let mut inner = Vec::new();
            for (i, &k) in kids.iter().enumerate() {
                let b = &bvh.nodes[k as usize];
                let (lo, hi) = padded(b.aabb.min.into(), b.aabb.max.into(), abs_pad);
                for a in 0..3 {
                    node.planes[a][i] = lo[a];
                    node.planes[a + 3][i] = hi[a];
                }
                node.child[i] = if b.is_leaf() {
                    out.push_leaf(bvh, tris, k)
                } else {
                    let s = out.nodes.len() as u32;
                    out.nodes.push(Node4::default());
                    inner.push((k, s, depth + 1));
                    s
                };
            }
            out.nodes[slot as usize] = node;
            // Depth-first layout: the first child's subtree follows its parent.
            todo.extend(inner.into_iter().rev());
        }
        out
    }

    /// Stores the triangles of bvh2 leaf `n2` as [`Tri4`] blocks.
    fn push_leaf(&mut self, bvh: &Bvh2, tris: &[Triangle], n2: u32) -> NodeRef {
        let leaf = &bvh.nodes[n2 as usize];
        let prims = &bvh.primitive_indices
            [leaf.first_index as usize..(leaf.first_index + leaf.prim_count) as usize];
        let first = self.blocks.len() as u32;
        for chunk in prims.chunks(4) {
            let mut b = Tri4::default();
            for lane in 0..4 {
                let (i, used) = match chunk.get(lane) {
                    Some(&i) => (i, true),
                    None => (chunk[0], false),
                };
                let t = &tris[i as usize];
                let (v0, v1, v2) = (t.v0.to_array(), t.v1.to_array(), t.v2.to_array());
                for a in 0..3 {
                    b.v0[a][lane] = v0[a];
                    b.e1[a][lane] = v0[a] - v1[a];
                    b.e2[a][lane] = v2[a] - v0[a];
                }
                if used {
                    b.valid |= 1 << lane;
                }
                self.order.push(if used { i } else { u32::MAX });
            }
            self.blocks.push(b);
        }
        if let Some(b) = self.blocks.last_mut() {
            b.valid |= LAST;
        }
        assert!(first < LEAF, "too many triangles for the BVH layout");
        LEAF | first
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

    /// Whether there is nothing to hit.
    pub fn is_empty(&self) -> bool {
        self.blocks.is_empty()
    }

    /// Closest hits of the rays `origin + t * dirs[i]`, `t >= 0`, written to `out[i]` as
    /// `(primitive slot, t)` (`(u32::MAX, inf)` for a miss). `dirs.len() <= MAX_PACKET`; the
    /// result of each ray does not depend on the others.
    ///
    /// The bundle descends the tree as a packet while many of its rays share a node; below
    /// that, each ray finishes on its own.
    pub fn cast_packet(&self, origin: DVec3, dirs: &[DVec3], out: &mut [(u32, f32)]) {
        assert!(dirs.len() <= MAX_PACKET && out.len() >= dirs.len());
        if dirs.is_empty() {
            return;
        }
        if self.blocks.is_empty() {
            out.iter_mut().for_each(|o| *o = (u32::MAX, f32::INFINITY));
            return;
        }
        SCRATCH.with_borrow_mut(|scratch| {
            let (b, pstack, rstack) =
                scratch.get_or_insert_with(|| (Box::new(Bundle::empty()), Vec::new(), Vec::new()));
            rstack.resize(3 * self.depth + 1, (0, 0.0));
            pstack.clear();
            b.reset(origin, dirs);
            self.descend(b, pstack, rstack);
            b.write_back(out);
        });
    }

    /// The packet descent of [`PacketBvh::cast_packet`].
    fn descend(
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
                    let (g, l) = (k / 4, k % 4);
                    self.trace(&b.rays[k], r, &mut b.tmax[g][l], &mut b.prim[k], rstack);
                }
                continue;
            }
            let node = &self.nodes[r as usize];
            let cm = b.node_masks(node, m);
            // Children farthest first (box centre along the bundle axis), so the nearest is
            // popped next.
            let mut kids = [(0.0f32, 0usize); 4];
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

    /// As [`PacketBvh::cast_packet`], tracing every ray on its own from the root (the reference
    /// for tests and benchmarks of the packet descent).
    pub fn cast_each(&self, origin: DVec3, dirs: &[DVec3], out: &mut [(u32, f32)]) {
        assert!(out.len() >= dirs.len());
        if self.blocks.is_empty() {
            out.iter_mut().for_each(|o| *o = (u32::MAX, f32::INFINITY));
            return;
        }
        let o = origin.as_vec3().to_array();
        let mut stack = vec![(0, 0.0); 3 * self.depth + 1];
        for (d, out) in dirs.iter().zip(out.iter_mut()) {
            let ray = Ray1::new(o, d.as_vec3().to_array());
            let (mut prim, mut tmax) = (u32::MAX, f32::INFINITY);
            self.trace(&ray, self.root, &mut tmax, &mut prim, &mut stack);
            *out = (prim, tmax);
        }
    }

    /// As [`PacketBvh::cast_each`], but `LANES_K` rays are traced at once, interleaved step
    /// by step, so that the processor overlaps their memory and dependency latencies.
    pub fn cast_interleaved(&self, origin: DVec3, dirs: &[DVec3], out: &mut [(u32, f32)]) {
        assert!(dirs.len() <= MAX_PACKET && out.len() >= dirs.len());
        if dirs.is_empty() {
            return;
        }
        if self.blocks.is_empty() {
            out.iter_mut().for_each(|o| *o = (u32::MAX, f32::INFINITY));
            return;
        }
        SCRATCH.with_borrow_mut(|scratch| {
            let (b, _, rstack) = scratch.get_or_insert_with(|| {
                (Box::new(Bundle::empty()), Vec::new(), Vec::new())
            });
            let stride = 3 * self.depth + 1;
            rstack.resize(LANES_K * stride, (0, 0.0));
            b.reset(origin, dirs);
            let mut jobs = [(0u8, 0u32); MAX_PACKET];
            for (k, j) in jobs[..b.n].iter_mut().enumerate() {
                *j = (k as u8, self.root);
            }
            self.run_jobs(b, &jobs[..b.n], rstack, stride);
            b.write_back(out);
        });
    }

    /// Traces each job `(ray, start node)` of `jobs` to completion, `LANES_K` at a time.
    #[inline(always)]
    fn run_jobs(
        &self,
        b: &mut Bundle,
        jobs: &[(u8, NodeRef)],
        stacks: &mut [(NodeRef, f32)],
        stride: usize,
    ) {
        #[derive(Clone, Copy)]
        struct Slot {
            k: usize,
            cur: NodeRef,
            sp: usize,
            live: bool,
        }
        let mut slots = [Slot {
            k: 0,
            cur: 0,
            sp: 0,
            live: false,
        }; LANES_K];
        let mut next = 0;
        for s in slots.iter_mut() {
            if next < jobs.len() {
                *s = Slot {
                    k: jobs[next].0 as usize,
                    cur: jobs[next].1,
                    sp: 0,
                    live: true,
                };
                next += 1;
            }
        }
        let mut live = slots.iter().filter(|s| s.live).count();
        while live > 0 {
            for (j, s) in slots.iter_mut().enumerate() {
                if !s.live {
                    continue;
                }
                let stack = &mut stacks[j * stride..(j + 1) * stride];
                let k = s.k;
                let (g, l) = (k / 4, k % 4);
                let ray = &b.rays[k];
                let mut tmax = b.tmax[g][l];
                let cur = s.cur;
                let mut go = None;
                if cur & LEAF == 0 {
                    let node = &self.nodes[cur as usize];
                    let (tn, hits) = slab4(node, ray, tmax);
                    if hits != 0 {
                        let first = hits.trailing_zeros() as usize;
                        let rest = hits & (hits - 1);
                        if rest == 0 {
                            go = Some(node.child[first]);
                        } else {
                            let mut kk = [first, 0, 0, 0];
                            let mut n = 1;
                            let mut r = rest;
                            while r != 0 {
                                kk[n] = r.trailing_zeros() as usize;
                                r &= r - 1;
                                n += 1;
                            }
                            for i in 1..n {
                                let mut q = i;
                                while q > 0 && tn[kk[q - 1]] < tn[kk[q]] {
                                    kk.swap(q - 1, q);
                                    q -= 1;
                                }
                            }
                            for &c in &kk[..n - 1] {
                                stack[s.sp] = (node.child[c], tn[c]);
                                s.sp += 1;
                            }
                            go = Some(node.child[kk[n - 1]]);
                        }
                    }
                } else {
                    let mut bi = (cur & !LEAF) as usize;
                    loop {
                        let block = &self.blocks[bi];
                        tri4(block, ray, bi as u32, &mut tmax, &mut b.prim[k]);
                        if block.valid & LAST != 0 {
                            break;
                        }
                        bi += 1;
                    }
                    b.tmax[g][l] = tmax;
                }
                if go.is_none() {
                    while s.sp > 0 {
                        s.sp -= 1;
                        let (r, t) = stack[s.sp];
                        if t <= tmax {
                            go = Some(r);
                            break;
                        }
                    }
                }
                match go {
                    Some(r) => s.cur = r,
                    None => {
                        if next < jobs.len() {
                            *s = Slot {
                                k: jobs[next].0 as usize,
                                cur: jobs[next].1,
                                sp: 0,
                                live: true,
                            };
                            next += 1;
                        } else {
                            s.live = false;
                            live -= 1;
                        }
                    }
                }
            }
        }
    }

    /// Rays per node below which the packet splits into single rays (tuning).
    #[doc(hidden)]
    pub fn set_packet_min(&mut self, n: u32) {
        self.packet_min = n;
    }

    /// Closest hit of one ray in the subtree `start`, improving on `(tmax, prim)`. `stack`
    /// must hold `3 * depth + 1` entries.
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
                let (tn, hits) = slab4(node, ray, *tmax);
                if hits != 0 {
                    let first = hits.trailing_zeros() as usize;
                    let rest = hits & (hits - 1);
                    if rest == 0 {
                        cur = node.child[first];
                        continue;
                    }
                    // Nearest child next; the others on the stack, farthest deepest.
                    let mut k = [first, 0, 0, 0];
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
                let mut b = (cur & !LEAF) as usize;
                loop {
                    let block = &self.blocks[b];
                    tri4(block, ray, b as u32, tmax, prim);
                    if block.valid & LAST != 0 {
                        break;
                    }
                    b += 1;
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

const GROUPS: usize = MAX_PACKET / 4;
/// Rays traced at once by [`PacketBvh::cast_interleaved`].
const LANES_K: usize = 4;

/// A bundle's rays in Morton order (see [`morton_order`]), per ray and in groups of four.
struct Bundle {
    n: usize,
    full: u128,
    /// Caller's index of each ray.
    src: [u8; MAX_PACKET],
    rays: [Ray1; MAX_PACKET],
    o: [f32; 3],
    /// Mean direction, to order children front to back.
    axis: [f32; 3],
    inv: [[[f32; 4]; GROUPS]; 3],
    tmax: [[f32; 4]; GROUPS],
    prim: [u32; MAX_PACKET],
    /// Scratch for [`morton_order`].
    keys: [(u32, u8); MAX_PACKET],
}

type Scratch = Option<(Box<Bundle>, Vec<(NodeRef, u128)>, Vec<(NodeRef, f32)>)>;

thread_local! {
    /// Per-thread bundle buffers, reused from cast to cast.
    static SCRATCH: std::cell::RefCell<Scratch> = const { std::cell::RefCell::new(None) };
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
            inv: [[[1.0; 4]; GROUPS]; 3],
            tmax: [[-1.0; 4]; GROUPS],
            prim: [u32::MAX; MAX_PACKET],
            keys: [(0, 0); MAX_PACKET],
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
        let axis = morton_order(dirs, &mut self.keys[..n]);
        self.axis = axis.as_vec3().to_array();
        for k in 0..n {
            let src = self.keys[k].1;
            self.src[k] = src;
            let ray = Ray1::new(o, dirs[src as usize].as_vec3().to_array());
            let (g, l) = (k / 4, k % 4);
            for a in 0..3 {
                self.inv[a][g][l] = ray.inv[a];
            }
            self.tmax[g][l] = f32::INFINITY;
            self.prim[k] = u32::MAX;
            self.rays[k] = ray;
        }
        // Lanes past the end of the last group can never hit.
        for k in n..n.div_ceil(4) * 4 {
            self.tmax[k / 4][k % 4] = -1.0;
        }
    }

    fn write_back(&self, out: &mut [(u32, f32)]) {
        for k in 0..self.n {
            out[self.src[k] as usize] = (self.prim[k], self.tmax[k / 4][k % 4]);
        }
    }

    /// For each child of `node`, the rays of `mask` that enter its box before their closest
    /// hit so far.
    #[inline(always)]
    fn node_masks(&self, node: &Node4, mask: u128) -> [u128; 4] {
        let mut out = [0u128; 4];
        let p = &node.planes;
        let zero = F4::splat(0.0);
        for (c, out) in out.iter_mut().enumerate() {
            if node.child[c] == EMPTY {
                continue;
            }
            let lo = [
                F4::splat(p[0][c] - self.o[0]),
                F4::splat(p[1][c] - self.o[1]),
                F4::splat(p[2][c] - self.o[2]),
            ];
            let hi = [
                F4::splat(p[3][c] - self.o[0]),
                F4::splat(p[4][c] - self.o[1]),
                F4::splat(p[5][c] - self.o[2]),
            ];
            let mut m = 0u128;
            let mut gm = mask;
            while gm != 0 {
                let g = (gm.trailing_zeros() / 4) as usize;
                gm &= !(0xfu128 << (4 * g));
                let (ix, iy, iz) = (
                    F4::load(&self.inv[0][g]),
                    F4::load(&self.inv[1][g]),
                    F4::load(&self.inv[2][g]),
                );
                let (x0, x1) = (lo[0] * ix, hi[0] * ix);
                let (y0, y1) = (lo[1] * iy, hi[1] * iy);
                let (z0, z1) = (lo[2] * iz, hi[2] * iz);
                let tn = x0.min(x1).max(y0.min(y1)).max(z0.min(z1).max(zero));
                let tf = x0
                    .max(x1)
                    .min(y0.max(y1))
                    .min(z0.max(z1).min(F4::load(&self.tmax[g])));
                m |= u128::from(tn.le(tf).bits()) << (4 * g);
            }
            *out = m & mask;
        }
        out
    }
}

/// Slab test of one ray against the four child boxes of `node`: entry distances and the mask
/// of children entered before `tmax`.
#[inline(always)]
fn slab4(node: &Node4, ray: &Ray1, tmax: f32) -> ([f32; 4], u32) {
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
    let plane = |k: usize, a: usize| (F4::load(&p[k]) - o[a]) * inv[a];
    let tnx = plane(ray.near[0], 0);
    let tny = plane(ray.near[1], 1);
    let tnz = plane(ray.near[2], 2);
    let tfx = plane(ray.far[0], 0);
    let tfy = plane(ray.far[1], 1);
    let tfz = plane(ray.far[2], 2);
    let t0 = tnx.max(tny).max(tnz.max(F4::splat(0.0)));
    let t1 = tfx.min(tfy).min(tfz.min(F4::splat(tmax)));
    (t0.to_array(), t0.le(t1).bits())
}

/// obvhs' Möller-Trumbore test (`Triangle::intersect`) of one ray against the four triangles
/// of `b`, keeping the closest hit below `tmax`.
#[inline(always)]
fn tri4(b: &Tri4, ray: &Ray1, block: u32, tmax: &mut f32, prim: &mut u32) {
    let ld = |a: &[[f32; 4]; 3]| [F4::load(&a[0]), F4::load(&a[1]), F4::load(&a[2])];
    let (v0, e1, e2) = (ld(&b.v0), ld(&b.e1), ld(&b.e2));
    let d = [
        F4::splat(ray.d[0]),
        F4::splat(ray.d[1]),
        F4::splat(ray.d[2]),
    ];
    let n = cross4(e1, e2);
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
    let mut m = ok & !F4::any_sign(u, v, w) & b.valid & 0xf;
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

/// Sorts the indices of `dirs` along a Morton curve in the plane across their mean direction,
/// into `keys[i].1`, so that consecutive rays take similar paths through the tree. Returns the
/// mean direction.
fn morton_order(dirs: &[DVec3], keys: &mut [(u32, u8)]) -> DVec3 {
    let n = dirs.len();
    debug_assert!(n <= MAX_PACKET && keys.len() == n);
    let axis = dirs.iter().copied().sum::<DVec3>().normalize_or(dirs[0]);
    let (bx, by) = axis.any_orthonormal_pair();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for d in dirs {
        let z = d.dot(axis).max(1e-9);
        let (x, y) = (d.dot(bx) / z, d.dot(by) / z);
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let scale = 65535.0 / (x1 - x0).max(y1 - y0).max(1e-300);
    for (i, (k, d)) in keys.iter_mut().zip(dirs).enumerate() {
        let z = d.dot(axis).max(1e-9);
        let (x, y) = (d.dot(bx) / z, d.dot(by) / z);
        let qx = ((x - x0) * scale) as u32;
        let qy = ((y - y0) * scale) as u32;
        *k = (morton2(qx, qy), i as u8);
    }
    keys.sort_unstable();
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
