//! A fill-reducing elimination order for a sparse symmetric matrix whose unknowns have
//! positions in space: geometric nested dissection (George 1973; Miller, Teng, Thurston and
//! Vavasis 1998). Each connected component of the matrix graph is ordered on its own (their
//! systems are independent, and a plane through two nearby sheets would cut both); within one,
//! the vertex set is split at the median of its longest bounding-box axis, the vertices of one
//! half (the one where they are fewer) with a neighbour in the other form the separator, which
//! is eliminated after both halves, recursively. On a surface a plane cuts a curve, O(sqrt n)
//! vertices, which keeps the factor's fill near O(n log n), and the separators become the
//! supernodes of the factor.

use std::sync::atomic::{AtomicU32, Ordering};

use rayon::prelude::*;

/// Vertex sets of at most this many are not split further.
const LEAF: usize = 8;

/// Below this many vertices the halves are ordered one after the other.
const PARALLEL_MIN: usize = 16_384;

/// The order (position -> vertex) for the graph `offsets`/`adjacency` (symmetric CSR, see
/// [`super::LowerCsc::graph`]) whose vertex `v` lies at `positions[v]`. Components come in the
/// order of their smallest vertex, each ordered from its vertices in increasing index.
pub(crate) fn nested_dissection(
    offsets: &[u32],
    adjacency: &[u32],
    positions: &[glam::Vec3],
) -> Vec<u32> {
    let nv = offsets.len().saturating_sub(1);
    let (starts, mut verts) = components(offsets, adjacency);
    let state = Dissection {
        positions,
        offsets,
        adj: adjacency,
        tag: (0..nv).map(|_| AtomicU32::new(u32::MAX)).collect(),
        next_id: AtomicU32::new(0),
    };
    let mut order = vec![0u32; nv];
    // The components' vertex ranges, as disjoint slices of `verts` and `order`.
    let mut parts = Vec::with_capacity(starts.len());
    let (mut vrest, mut orest) = (verts.as_mut_slice(), order.as_mut_slice());
    for w in starts.windows(2) {
        let len = w[1] - w[0];
        let (v, vr) = vrest.split_at_mut(len);
        let (o, or) = orest.split_at_mut(len);
        parts.push((v, o));
        (vrest, orest) = (vr, or);
    }
    parts
        .into_par_iter()
        .with_min_len(64)
        .for_each(|(v, o)| state.split(v, o));
    order
}

/// The connected components of a graph: the vertices grouped by component (components in
/// the order of their smallest vertex, vertices in increasing order within one) and where each
/// group starts (plus the total at the end).
fn components(offsets: &[u32], adjacency: &[u32]) -> (Vec<usize>, Vec<u32>) {
    let nv = offsets.len().saturating_sub(1);
    let mut component = vec![u32::MAX; nv];
    let mut count = 0u32;
    let mut stack = Vec::new();
    for root in 0..nv {
        if component[root] != u32::MAX {
            continue;
        }
        component[root] = count;
        stack.push(root as u32);
        while let Some(v) = stack.pop() {
            let r = offsets[v as usize] as usize..offsets[v as usize + 1] as usize;
            for &w in &adjacency[r] {
                if component[w as usize] == u32::MAX {
                    component[w as usize] = count;
                    stack.push(w);
                }
            }
        }
        count += 1;
    }
    // Counting sort by component, stable in the vertex index.
    let mut starts = vec![0usize; count as usize + 1];
    for &c in &component {
        starts[c as usize + 1] += 1;
    }
    for c in 0..count as usize {
        starts[c + 1] += starts[c];
    }
    let mut next = starts.clone();
    let mut verts = vec![0u32; nv];
    for (v, &c) in component.iter().enumerate() {
        verts[next[c as usize]] = v as u32;
        next[c as usize] += 1;
    }
    (starts, verts)
}

/// Shared state of the recursion over one graph. `tag[v]` is `2 id + half` for the split `id` that last
/// placed v (half 0 lower, 1 upper): a neighbour counts as across only when it carries the
/// current split's id, so that splits of disjoint ranges can run at the same time and the
/// result is the same as one after the other.
struct Dissection<'a> {
    positions: &'a [glam::Vec3],
    offsets: &'a [u32],
    adj: &'a [u32],
    tag: Vec<AtomicU32>,
    next_id: AtomicU32,
}
impl Dissection<'_> {
    fn pos(&self, v: u32) -> glam::Vec3 {
        self.positions.get(v as usize).copied().unwrap_or_default()
    }
    fn across(&self, v: u32, id: u32) -> bool {
        let own = self.tag[v as usize].load(Ordering::Relaxed);
        let r = self.offsets[v as usize] as usize..self.offsets[v as usize + 1] as usize;
        self.adj[r].iter().any(|&w| {
            let t = self.tag[w as usize].load(Ordering::Relaxed);
            t >> 1 == id && t != own
        })
    }
    /// Orders `verts` into `out` (same length): the first half's interior, the second
    /// half, then the separator, recursively.
    fn split(&self, verts: &mut [u32], out: &mut [u32]) {
        if verts.len() <= LEAF {
            out.copy_from_slice(verts);
            return;
        }
        let (mut lo, mut hi) = (
            glam::Vec3::splat(f32::INFINITY),
            glam::Vec3::splat(f32::NEG_INFINITY),
        );
        for &v in verts.iter() {
            lo = lo.min(self.pos(v));
            hi = hi.max(self.pos(v));
        }
        let ext = hi - lo;
        let axis = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        let mid = verts.len() / 2;
        verts.select_nth_unstable_by(mid, |&u, &v| {
            self.pos(u)[axis].total_cmp(&self.pos(v)[axis])
        });
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        for (i, &v) in verts.iter().enumerate() {
            let half = u32::from(i >= mid);
            self.tag[v as usize].store(2 * id + half, Ordering::Relaxed);
        }
        // The separator is the boundary (vertices with a neighbour across) of the half
        // where it is smaller; that half's interior, the other half, then the separator.
        let lower_sep = verts[..mid].iter().filter(|&&v| self.across(v, id)).count();
        let upper_sep = verts[mid..].iter().filter(|&&v| self.across(v, id)).count();
        let first_len = if upper_sep < lower_sep {
            // Put the upper half first so that the separator half is always the first.
            verts.rotate_left(mid);
            verts.len() - mid
        } else {
            mid
        };
        let (first, second) = verts.split_at_mut(first_len);
        let mut k = 0;
        for i in 0..first.len() {
            if !self.across(first[i], id) {
                first.swap(i, k);
                k += 1;
            }
        }
        let (interior, separator) = first.split_at_mut(k);
        let (out_interior, rest) = out.split_at_mut(k);
        let (out_second, out_separator) = rest.split_at_mut(second.len());
        out_separator.copy_from_slice(separator);
        if interior.len().min(second.len()) >= PARALLEL_MIN {
            rayon::join(
                || self.split(interior, out_interior),
                || self.split(second, out_second),
            );
        } else {
            self.split(interior, out_interior);
            self.split(second, out_second);
        }
    }
}
