//! Building the packet BVH: an obvhs binary BVH (PLOC, built in parallel, one triangle per
//! leaf), its leaves collapsed by the surface area heuristic, and its flattening into 8-wide
//! nodes, the subtrees below the top levels in parallel.
//!
//! Hits do not depend on the tree (the closest-hit tie rule is a total order, see
//! [`super::ray_triangle`]), so the build may trade tree quality for speed freely; what it
//! costs in traversal is measured by `cast_bench` (docs/performance.md, "BVH").

use obvhs::bvh2::{reinsertion::ReinsertionOptimizer, Bvh2};
use obvhs::{ploc::PlocBuilder, triangle::Triangle, BvhBuildParams};
use rayon::prelude::*;

use super::layout::{
    leaf_ref, padded, write_run, Node, NodeRef, EMPTY, FLOATS, LEAF, PAD_ROOT, RUN, SLOT_BITS, W,
    WINDOW,
};
use super::PacketBvh;

/// Levels of 8-wide nodes built on one thread before the subtrees below are built in
/// parallel: up to `W^2` subtrees.
const TOP_LEVELS: usize = 2;

impl PacketBvh {
    /// Builds the BVH over `tris`, whose casts return `ids[i]` for a hit on `tris[i]`, with
    /// `params`' PLOC search, reinsertion and leaf settings (`max_prims_per_leaf`,
    /// `collapse_traversal_cost`).
    pub(crate) fn build(tris: &[Triangle], ids: &[u32], params: BvhBuildParams) -> PacketBvh {
        if tris.is_empty() {
            return PacketBvh::default();
        }
        // === Binary tree, one triangle per leaf
        let mut bvh2 = PlocBuilder::with_capacity(tris.len()).build(
            params.ploc_search_distance,
            tris,
            (0..tris.len() as u32).collect(),
            params.sort_precision,
            params.search_depth_threshold,
        );
        if params.reinsertion_batch_ratio > 0.0 {
            let mut reinsertion = ReinsertionOptimizer::default();
            reinsertion.run(&mut bvh2, params.reinsertion_batch_ratio, None);
        }
        PacketBvh::from_bvh2_with(&bvh2, tris, ids, params)
    }

    /// Flattens an obvhs [`Bvh2`] built over `tris` with its leaves as they are (no collapse).
    #[cfg(test)]
    pub(crate) fn from_bvh2(bvh: &Bvh2, tris: &[Triangle], ids: &[u32]) -> PacketBvh {
        let keep = BvhBuildParams {
            max_prims_per_leaf: 1,
            ..BvhBuildParams::fast_build()
        };
        PacketBvh::from_bvh2_with(bvh, tris, ids, keep)
    }

    /// Flattens `bvh` (leaf primitive ranges index `bvh.primitive_indices`) into a `W`-wide
    /// BVH: leaves collapsed by [`leaf_sizes`], each node merged with its largest descendants,
    /// the top levels first, then each subtree below them depth first.
    fn from_bvh2_with(
        bvh: &Bvh2,
        tris: &[Triangle],
        ids: &[u32],
        params: BvhBuildParams,
    ) -> PacketBvh {
        assert_eq!(tris.len(), ids.len());
        let mut out = PacketBvh::default();
        if tris.is_empty() || bvh.nodes.is_empty() {
            return out;
        }
        let tree = Tree {
            bvh,
            sizes: leaf_sizes(
                bvh,
                params.max_prims_per_leaf.clamp(1, 256),
                params.collapse_traversal_cost,
            ),
            pad: (bvh.nodes[0].aabb.max - bvh.nodes[0].aabb.min).length() * PAD_ROOT,
        };
        // === Top levels
        let mut top = Flat::default();
        let mut subtrees = Vec::new();
        let depth = if tree.is_leaf(0) {
            subtrees.push(0);
            0
        } else {
            tree.top(&mut top, &mut subtrees)
        };
        // === Subtrees, in parallel
        let flats: Vec<Flat> = subtrees
            .par_iter()
            .map(|&n2| {
                let mut f = Flat::default();
                if tree.is_leaf(n2) {
                    f.leaf(&tree, n2);
                } else {
                    tree.subtree(n2, &mut f);
                }
                f
            })
            .collect();
        // === Concatenate
        let (mut node_base, mut slot_base) = (top.nodes.len() as u64, 0u64);
        let mut bases = Vec::with_capacity(flats.len());
        for f in &flats {
            bases.push((node_base, slot_base));
            node_base += f.nodes.len() as u64;
            slot_base += f.slots as u64;
        }
        let refs: Vec<NodeRef> = flats
            .iter()
            .zip(&bases)
            .map(|(f, &(nb, sb))| f.root.map_or(nb, |leaf| leaf + sb))
            .collect();
        for node in &mut top.nodes {
            for c in &mut node.child {
                if *c != EMPTY && *c & SUBTREE != 0 {
                    *c = refs[(*c & !SUBTREE) as usize];
                }
            }
        }
        out.root = if top.nodes.is_empty() { refs[0] } else { 0 };
        let top_len = top.nodes.len();
        let mut nodes = top.nodes;
        nodes.resize(node_base as usize, Node::default());
        let (_, mut rest) = nodes.split_at_mut(top_len);
        let mut parts = Vec::with_capacity(flats.len());
        for f in &flats {
            let (part, r) = std::mem::take(&mut rest).split_at_mut(f.nodes.len());
            rest = r;
            parts.push(part);
        }
        parts
            .into_par_iter()
            .zip(&flats)
            .zip(&bases)
            .for_each(|((part, f), &(nb, sb))| {
                for (dst, src) in part.iter_mut().zip(&f.nodes) {
                    *dst = *src;
                    for c in dst.child.iter_mut().filter(|c| **c != EMPTY) {
                        *c += if *c & LEAF != 0 { sb } else { nb };
                    }
                }
            });
        let max_sub = flats.iter().map(|f| f.depth).max().unwrap_or(0);
        out.stack_len = (W - 1) * (depth + max_sub) + 1;
        let leaves: Vec<u32> = flats
            .iter()
            .flat_map(|f| f.leaves.iter().copied())
            .collect();
        out.triangles = slot_base as usize;
        out.tris = tree.fill_triangles(tris, ids, &leaves, out.triangles);
        out.nodes = nodes;
        out
    }
}

/// Marks a child of a top node that refers to subtree number `k` (the low bits) until the
/// subtrees are placed.
const SUBTREE: u64 = 1 << 62;

/// Per bvh2 node, the triangles of the leaf it becomes, or 0 where it stays an inner node:
/// bottom up, two sibling leaves merge into their parent when together they hold at most
/// `max_prims` and the SAH cost of the merged leaf, `A(parent) (n - traversal_cost)`, is no
/// more than that of the two, `A(left) n_left + A(right) n_right` (the leaf collapse of
/// obvhs and of madmann91's `bvh`). Subtrees are visited in parallel near the root.
fn leaf_sizes(bvh: &Bvh2, max_prims: u32, traversal_cost: f32) -> Vec<u32> {
    use std::sync::atomic::{AtomicU32, Ordering::Relaxed};
    let size: Vec<AtomicU32> = bvh
        .nodes
        .par_iter()
        .map(|b| AtomicU32::new(b.prim_count))
        .collect();
    if max_prims > 1 {
        // The size of node `i` once its subtree is collapsed.
        fn visit(bvh: &Bvh2, size: &[AtomicU32], i: usize, depth: u32, rule: (u32, f32)) -> u32 {
            let node = &bvh.nodes[i];
            if node.is_leaf() {
                return node.prim_count;
            }
            let (l, r) = (node.first_index as usize, node.first_index as usize + 1);
            let (nl, nr) = if depth < PARALLEL_DEPTH {
                rayon::join(
                    || visit(bvh, size, l, depth + 1, rule),
                    || visit(bvh, size, r, depth + 1, rule),
                )
            } else {
                (
                    visit(bvh, size, l, depth + 1, rule),
                    visit(bvh, size, r, depth + 1, rule),
                )
            };
            let (max_prims, traversal_cost) = rule;
            let total = nl + nr;
            if nl > 0 && nr > 0 && total <= max_prims {
                let merged = node.aabb.half_area() * (total as f32 - traversal_cost);
                let apart = bvh.nodes[l].aabb.half_area() * nl as f32
                    + bvh.nodes[r].aabb.half_area() * nr as f32;
                if merged <= apart {
                    size[i].store(total, Relaxed);
                    return total;
                }
            }
            0
        }
        visit(bvh, &size, 0, 0, (max_prims, traversal_cost));
    }
    size.into_iter().map(AtomicU32::into_inner).collect()
}

/// Levels of the binary tree below which [`leaf_sizes`] visits subtrees on one thread.
const PARALLEL_DEPTH: u32 = 8;

/// A bvh2 tree with its collapsed leaves.
struct Tree<'a> {
    bvh: &'a Bvh2,
    /// [`leaf_sizes`].
    sizes: Vec<u32>,
    /// Box padding from the root's size (see [`padded`]).
    pad: f32,
}

/// Part of the 8-wide tree: nodes with child references local to it, its leaves (bvh2 nodes)
/// in slot order, and its root when that is a leaf.
#[derive(Default)]
struct Flat {
    nodes: Vec<Node>,
    leaves: Vec<u32>,
    slots: usize,
    depth: usize,
    root: Option<NodeRef>,
}

impl Flat {
    /// The reference of bvh2 node `n2` as a leaf, given the next slots.
    fn leaf(&mut self, tree: &Tree, n2: u32) -> NodeRef {
        let first = self.slots;
        let count = tree.sizes[n2 as usize];
        self.slots += count as usize;
        self.leaves.push(n2);
        let r = leaf_ref(first, count);
        if self.nodes.is_empty() && self.root.is_none() {
            self.root = Some(r);
        }
        r
    }
}

impl Tree<'_> {
    fn is_leaf(&self, n2: u32) -> bool {
        self.sizes[n2 as usize] > 0
    }

    /// The bvh2 nodes that become the children of the node made from inner bvh2 node `n2`:
    /// its two children, then repeatedly the largest (by surface area) inner one replaced by
    /// its two children, until there are `W` or only leaves. Returns them and their number.
    fn children(&self, n2: u32) -> ([u32; W], usize) {
        let first = self.bvh.nodes[n2 as usize].first_index;
        let mut kids = [first; W];
        kids[1] = first + 1;
        let mut nk = 2;
        while nk < W {
            let mut best: Option<(usize, f32)> = None;
            for (i, &k) in kids[..nk].iter().enumerate() {
                let area = self.bvh.nodes[k as usize].aabb.half_area();
                if !self.is_leaf(k) && best.is_none_or(|(_, a)| area > a) {
                    best = Some((i, area));
                }
            }
            let Some((i, _)) = best else { break };
            let first = self.bvh.nodes[kids[i] as usize].first_index;
            kids[i] = first;
            kids[nk] = first + 1;
            nk += 1;
        }
        (kids, nk)
    }

    /// The node of inner bvh2 node `n2` with its children's boxes; `child` gives each child's
    /// reference.
    fn node(&self, n2: u32, mut child: impl FnMut(u32) -> NodeRef) -> (Node, [u32; W], usize) {
        let (kids, nk) = self.children(n2);
        let mut node = Node::default();
        for (i, &k) in kids[..nk].iter().enumerate() {
            let b = &self.bvh.nodes[k as usize];
            let (lo, hi) = padded(b.aabb.min.into(), b.aabb.max.into(), self.pad);
            for a in 0..3 {
                node.planes[a][i] = lo[a];
                node.planes[a + 3][i] = hi[a];
            }
            node.child[i] = child(k);
        }
        (node, kids, nk)
    }

    /// The top `TOP_LEVELS` levels of nodes from the (inner) root into `top`, each inner child
    /// below them a subtree (its number in `subtrees`, marked [`SUBTREE`]); returns the
    /// levels built.
    fn top(&self, top: &mut Flat, subtrees: &mut Vec<u32>) -> usize {
        let mut level = vec![(0u32, 0usize)];
        let mut depth = 0;
        top.nodes.push(Node::default());
        while !level.is_empty() {
            depth += 1;
            let mut next = Vec::new();
            for (n2, slot) in level {
                let last = depth == TOP_LEVELS;
                let (node, _, _) = self.node(n2, |k| {
                    if last || self.is_leaf(k) {
                        subtrees.push(k);
                        SUBTREE | (subtrees.len() as u64 - 1)
                    } else {
                        top.nodes.push(Node::default());
                        next.push((k, top.nodes.len() - 1));
                        top.nodes.len() as u64 - 1
                    }
                });
                top.nodes[slot] = node;
            }
            level = next;
        }
        depth
    }

    /// The subtree of inner bvh2 node `n2` into `f`, depth first (the first child's subtree
    /// follows its parent); sets `f.depth`.
    fn subtree(&self, n2: u32, f: &mut Flat) {
        f.nodes.push(Node::default());
        // (bvh2 node, node slot to fill, depth)
        let mut todo: Vec<(u32, usize, usize)> = vec![(n2, 0, 1)];
        while let Some((n2, slot, level)) = todo.pop() {
            f.depth = f.depth.max(level);
            let mut inner = [(0u32, 0usize); W];
            let mut ni = 0;
            let (node, _, _) = self.node(n2, |k| {
                if self.is_leaf(k) {
                    f.leaf(self, k)
                } else {
                    f.nodes.push(Node::default());
                    inner[ni] = (k, f.nodes.len() - 1);
                    ni += 1;
                    f.nodes.len() as u64 - 1
                }
            });
            f.nodes[slot] = node;
            todo.extend(inner[..ni].iter().rev().map(|&(k, s)| (k, s, level + 1)));
        }
    }

    /// The input triangles of the leaf made of bvh2 node `n2`, left to right, into `out`
    /// (`stack` is scratch).
    fn leaf_prims(&self, n2: u32, out: &mut Vec<u32>, stack: &mut Vec<u32>) {
        out.clear();
        stack.clear();
        stack.push(n2);
        while let Some(i) = stack.pop() {
            let b = &self.bvh.nodes[i as usize];
            if b.is_leaf() {
                let first = b.first_index as usize;
                out.extend_from_slice(
                    &self.bvh.primitive_indices[first..first + b.prim_count as usize],
                );
            } else {
                stack.push(b.first_index + 1);
                stack.push(b.first_index);
            }
        }
    }

    /// The triangle array (see [`FLOATS`]) of `leaves` (bvh2 nodes in slot order, `slots`
    /// triangles in all), filled in parallel.
    fn fill_triangles(
        &self,
        tris: &[Triangle],
        ids: &[u32],
        leaves: &[u32],
        slots: usize,
    ) -> Vec<f32> {
        let mut floats = vec![0.0f32; FLOATS * slots + WINDOW];
        let mut parts = Vec::with_capacity(leaves.len());
        let mut rest = &mut floats[..FLOATS * slots];
        for &n2 in leaves {
            let n = self.sizes[n2 as usize] as usize;
            let (f, r) = std::mem::take(&mut rest).split_at_mut(FLOATS * n);
            rest = r;
            parts.push((n2, f));
        }
        let scratch = || (Vec::new(), Vec::new());
        parts
            .into_par_iter()
            .for_each_init(scratch, |(prims, stack), (n2, f)| {
                let b = &self.bvh.nodes[n2 as usize];
                let prims: &[u32] = if b.is_leaf() {
                    let first = b.first_index as usize;
                    &self.bvh.primitive_indices[first..first + b.prim_count as usize]
                } else {
                    self.leaf_prims(n2, prims, stack);
                    prims
                };
                for (run, out) in prims.chunks(RUN).zip(f.chunks_mut(FLOATS * RUN)) {
                    write_run(tris, ids, run, out);
                }
            });
        floats
    }
}

const _: () = assert!(SUBTREE & SLOT_BITS == 0 && SUBTREE & LEAF == 0);
