//! Closest-hit traversal: the packet descent of a bundle through the upper tree, and the
//! front-to-back single-ray traversal each ray finishes with.

use meshgaze_core::lanes::{with_lanes, Lanes};

use super::bundle::{Bundle, GL};
use super::layout::{leaf_runs, Node, NodeRef, LEAF, W};
use super::ray_triangle::{tri_run, LaneRay};
use super::PacketBvh;

impl PacketBvh {
    /// The packet descent of [`PacketBvh::cast_packet_within`]: each node visited carries the mask of
    /// the bundle's rays still in it; leaves, and nodes shared by fewer than `packet_min` rays,
    /// are finished ray by ray.
    #[inline(always)]
    pub(super) fn descend<L: Lanes>(
        &self,
        l: L,
        b: &mut Bundle,
        pstack: &mut Vec<(NodeRef, u128)>,
        rstack: &mut [(NodeRef, f32)],
    ) {
        pstack.push((self.root, b.full));
        while let Some((r, m)) = pstack.pop() {
            if r & LEAF != 0 || m.count_ones() < self.packet_min {
                self.trace_mask(b, r, m, rstack);
                continue;
            }
            let node = &self.nodes[r as usize];
            let cm = b.node_masks(l, node, m);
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

    /// [`PacketBvh::trace`] of each ray of `m` in turn from `start`, into the bundle's closest
    /// hits: one call for all of them.
    #[inline(never)]
    pub(super) fn trace_mask(
        &self,
        b: &mut Bundle,
        start: NodeRef,
        m: u128,
        stack: &mut [(NodeRef, f32)],
    ) {
        with_lanes!(self.avx, |l| {
            let mut rest = m;
            while rest != 0 {
                let k = rest.trailing_zeros() as usize;
                rest &= rest - 1;
                let (g, i) = (k / GL, k % GL);
                let (mut t, mut prim) = (b.tmax[g][i], b.prim[k]);
                self.trace(l, &b.ray(l, k), start, &mut t, &mut prim, stack);
                (b.tmax[g][i], b.prim[k]) = (t, prim);
            }
        })
    }

    /// Closest hit of one ray in the subtree `start`, improving on `(tmax, prim)`: front to
    /// back, nearest child first, skipping pending subtrees entered beyond the closest hit.
    /// `stack` must hold `stack_len` entries.
    #[inline(always)]
    fn trace<L: Lanes>(
        &self,
        l: L,
        ray: &LaneRay<L>,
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
                let (tn, hits) = slab(l, node, ray, *tmax);
                if hits != 0 {
                    let first = hits.trailing_zeros() as usize;
                    if hits & (hits - 1) == 0 {
                        cur = node.child[first];
                        continue;
                    }
                    cur = visit_children(node, hits, &l.to_array(tn), stack, &mut sp);
                    continue;
                }
            } else {
                for (slot, m) in leaf_runs(cur) {
                    tri_run(l, &self.tris, slot, m, ray, tmax, prim);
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
/// children entered before `tmax`. Each axis' entry and exit are the min and max of its two
/// plane distances, which needs no per-ray plane order. Operands are ordered so that a NaN
/// plane (an empty slot) reaches both `t0` and `t1` (`min` and `max` return their second
/// operand on NaN), and the comparison rejects it.
#[inline(always)]
fn slab<L: Lanes>(l: L, node: &Node, ray: &LaneRay<L>, tmax: f32) -> (L::F, u32) {
    let p = &node.planes;
    let mut t0 = l.splat(0.0);
    let mut t1 = l.splat(tmax);
    for a in 0..3 {
        let lo = (l.load(&p[a]) - ray.o[a]) * ray.inv[a];
        let hi = (l.load(&p[a + 3]) - ray.o[a]) * ray.inv[a];
        t0 = l.max(t0, l.min(hi, lo));
        t1 = l.min(t1, l.max(hi, lo));
    }
    (t0, l.le(t0, t1))
}
