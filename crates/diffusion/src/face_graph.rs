//! The face graph of a mesh and the truncated, unfolding Dijkstra search over it: the one
//! geodesic distance of HCD `geodesic` mode (`geodesic.rs`), also under the previous search
//! kept in `reference.rs`.
//!
//! The search (`FaceDijkstra`) keeps what a step across each edge needs precomputed per
//! neighbour entry (`Link`: the unfolding as a plane motion between the two faces' frames, in
//! single precision), and each face is settled once. It walks the faces in a layout of their
//! own (along a Morton curve), so that a search's working set is compact in memory, and asks
//! for a face's links as soon as it is queued; faces still come out by their mesh index, in the
//! order of their mesh index among equal distances.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use glam::{DVec2, DVec3};
use meshgaze_core::morton::{self, morton3};
use meshgaze_mesh::{Mesh, Topology};
use rayon::prelude::*;

/// Per-face geometry the searches need, computed once per mesh.
///
/// The searches walk the faces in their own layout: faces renumbered along a Morton curve
/// through their centroids ([`FaceGraph::order`]), so that a search's faces, and their links,
/// lie close together in memory whatever the mesh file's face order. Searches still report
/// faces by their index in the mesh and break ties in distance by it.
pub(crate) struct FaceGraph<'a> {
    pub(crate) mesh: &'a Mesh,
    pub(crate) topology: &'a Topology,
    pub(crate) centroids: Vec<DVec3>,
    pub(crate) normals: Vec<DVec3>,
    /// The faces in search layout: `order[i]` is the face at position `i`.
    pub(crate) order: Vec<u32>,
    /// Each face's position in `order`.
    pub(crate) position: Vec<u32>,
    /// Per position, where its entries begin in `next` and `links` (and the next position's
    /// end them), in the order of `topology.face_neighbors`' row.
    offsets: Vec<u32>,
    /// Per entry, the neighbour's position.
    next: Vec<u32>,
    /// Per entry, how a search steps across that edge into the neighbour.
    pub(crate) links: Vec<Link>,
}

/// Positions whose links one task fills in [`FaceGraph::new`].
const LINK_BLOCK: usize = 4096;

/// How far past an edge's ends (as a fraction of its length) the unfolded straight line may
/// cross it and still count as through it.
const CROSSING_SLACK: f64 = 1e-6;

/// A step from a face `f` into its neighbour `g` across their shared edge, in `g`'s frame: an
/// orthonormal frame of `g`'s plane centred at its centroid (for a face without a normal,
/// along its longest edge). Single precision: the coordinates are within a few faces of the
/// origin.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Link {
    /// Whether both faces have a normal and the edge a length (else the step takes the graph
    /// length).
    pub(crate) planar: bool,
    /// Cosine and sine of the rotation taking `f`'s frame to `g`'s across the edge (the
    /// unfolding), and the shift after it: `x_g = R x_f + shift`.
    pub(crate) rot: [f32; 2],
    pub(crate) shift: [f32; 2],
    /// The edge's first end and its direction (to the second end) in `g`'s frame.
    pub(crate) start: [f32; 2],
    pub(crate) edge: [f32; 2],
    /// `|c_f - m|` and `|m - c_g|`, m the edge's midpoint.
    pub(crate) to_mid: f32,
    pub(crate) from_mid: f32,
    /// `|c_f - c_g|` in space.
    pub(crate) centroid_distance: f32,
}

impl<'a> FaceGraph<'a> {
    pub(crate) fn new(mesh: &'a Mesh, topology: &'a Topology) -> Self {
        let centroids: Vec<DVec3> = mesh.face_centroids().iter().map(|c| c.as_dvec3()).collect();
        let normals: Vec<DVec3> = mesh.face_normals().iter().map(|n| n.as_dvec3()).collect();
        let point = |i: u32| {
            mesh.positions
                .get(i as usize)
                .map_or(DVec3::ZERO, |p| p.as_dvec3())
        };
        let order = search_layout(&centroids);
        let corners: Vec<[DVec2; 3]> = (0..mesh.faces.len())
            .into_par_iter()
            .map(|f| {
                let p = mesh.faces[f].map(point);
                let c = centroids[f];
                let n = normals[f];
                let e1 = if n != DVec3::ZERO {
                    let v = p[1] - p[0];
                    let t = (v - n * v.dot(n)).normalize_or_zero();
                    if t != DVec3::ZERO {
                        t
                    } else {
                        n.any_orthonormal_vector()
                    }
                } else {
                    // Collinear or repeated corners: along the longest edge.
                    let edges = [p[1] - p[0], p[2] - p[1], p[0] - p[2]];
                    let longest = edges
                        .iter()
                        .copied()
                        .max_by(|a, b| a.length_squared().total_cmp(&b.length_squared()))
                        .unwrap_or(DVec3::X);
                    let t = longest.normalize_or_zero();
                    if t != DVec3::ZERO {
                        t
                    } else {
                        DVec3::X
                    }
                };
                let e2 = if n != DVec3::ZERO {
                    n.cross(e1)
                } else {
                    e1.any_orthonormal_vector()
                };
                p.map(|q| DVec2::new((q - c).dot(e1), (q - c).dot(e2)))
            })
            .collect();
        let nb = &topology.face_neighbors;
        let corner_of = |f: usize, v: u32| {
            mesh.faces
                .get(f)
                .and_then(|face| face.iter().position(|&w| w == v))
                .unwrap_or(0)
        };
        let mut position = vec![0u32; order.len()];
        for (i, &f) in order.iter().enumerate() {
            position[f as usize] = i as u32;
        }
        let row = |f: usize| if f < nb.rows() { nb.row(f) } else { &[] };
        let mut offsets = Vec::with_capacity(order.len() + 1);
        offsets.push(0u32);
        for &f in &order {
            let end = offsets[offsets.len() - 1] as usize + row(f as usize).len();
            offsets.push(end as u32);
        }
        let (cs, ns, corners, at) = (&centroids, &normals, &corners, &position);
        let corner_of = &corner_of;
        // Filled in place, a block of positions per task, each block's entries one slice.
        let total = offsets[order.len()] as usize;
        let mut next = vec![0u32; total];
        let mut links = vec![Link::default(); total];
        let mut blocks = Vec::with_capacity(order.len().div_ceil(LINK_BLOCK));
        let (mut next_rest, mut links_rest) = (&mut next[..], &mut links[..]);
        for start in (0..order.len()).step_by(LINK_BLOCK) {
            let end = (start + LINK_BLOCK).min(order.len());
            let len = (offsets[end] - offsets[start]) as usize;
            let (n, nr) = std::mem::take(&mut next_rest).split_at_mut(len);
            let (l, lr) = std::mem::take(&mut links_rest).split_at_mut(len);
            (next_rest, links_rest) = (nr, lr);
            blocks.push((&order[start..end], n, l));
        }
        blocks.into_par_iter().for_each(|(faces, next, links)| {
            let entries = faces.iter().flat_map(|&f| {
                let f = f as usize;
                row(f).iter().map(move |n| (f, n))
            });
            for ((f, n), (next, link)) in entries.zip(next.iter_mut().zip(links.iter_mut())) {
                let g = n.face as usize;
                *next = at[g];
                let af = corners[f][corner_of(f, n.edge[0])];
                let bf = corners[f][corner_of(f, n.edge[1])];
                let ag = corners[g][corner_of(g, n.edge[0])];
                let bg = corners[g][corner_of(g, n.edge[1])];
                let (ef, eg) = (bf - af, bg - ag);
                let scale = ef.length() * eg.length();
                let planar = scale > 0.0 && ns[f] != DVec3::ZERO && ns[g] != DVec3::ZERO;
                let (c, s) = if scale > 0.0 {
                    (ef.dot(eg) / scale, ef.perp_dot(eg) / scale)
                } else {
                    (1.0, 0.0)
                };
                let shift = ag - DVec2::new(c * af.x - s * af.y, s * af.x + c * af.y);
                let f32s = |v: DVec2| [v.x as f32, v.y as f32];
                *link = Link {
                    planar,
                    rot: [c as f32, s as f32],
                    shift: f32s(shift),
                    start: f32s(ag),
                    edge: f32s(eg),
                    to_mid: ((af + bf) * 0.5).length() as f32,
                    from_mid: ((ag + bg) * 0.5).length() as f32,
                    centroid_distance: (cs[g] - cs[f]).length() as f32,
                };
            }
        });
        FaceGraph {
            mesh,
            topology,
            centroids,
            normals,
            order,
            position,
            offsets,
            next,
            links,
        }
    }

    /// Asks the processor to start loading the links of the face at position `i`.
    #[inline]
    pub(crate) fn prefetch(&self, i: usize) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            let k = self.offsets[i] as usize;
            let link = self.links[k..].as_ptr().cast::<i8>();
            // SAFETY: a prefetch only hints the cache; it reads nothing and never faults.
            unsafe {
                _mm_prefetch::<_MM_HINT_T0>(self.next[k..].as_ptr().cast::<i8>());
                _mm_prefetch::<_MM_HINT_T0>(link);
                _mm_prefetch::<_MM_HINT_T0>(link.wrapping_add(64));
                _mm_prefetch::<_MM_HINT_T0>(link.wrapping_add(128));
            }
        }
    }

    /// The neighbours' positions of the face at position `i`, and the links to them.
    #[inline]
    pub(crate) fn links_at(&self, i: usize) -> (&[u32], &[Link]) {
        let r = self.offsets[i] as usize..self.offsets[i + 1] as usize;
        (&self.next[r.clone()], &self.links[r])
    }
}

/// An exact min-priority queue of search entries `(distance, face, position)`, ordered by
/// distance (its bits: distances are never negative), then face: a binary heap of the entries
/// packed into `u128` keys, which compare in one step.
#[derive(Default)]
pub(crate) struct SearchQueue {
    heap: BinaryHeap<Reverse<u128>>,
}

impl SearchQueue {
    #[inline]
    pub(crate) fn push(&mut self, dist: f64, face: u32, position: u32) {
        let key =
            (u128::from(dist.to_bits()) << 64) | (u128::from(face) << 32) | u128::from(position);
        self.heap.push(Reverse(key));
    }

    /// The smallest entry, removed.
    #[inline]
    pub(crate) fn pop(&mut self) -> Option<(f64, u32, u32)> {
        let Reverse(key) = self.heap.pop()?;
        Some((
            f64::from_bits((key >> 64) as u64),
            (key >> 32) as u32,
            key as u32,
        ))
    }

    /// Empties the queue, yielding its entries' positions.
    pub(crate) fn drain(&mut self) -> impl Iterator<Item = u32> + '_ {
        self.heap.drain().map(|Reverse(key)| key as u32)
    }
}

/// The faces along a Morton curve through their centroids (on a 2^21 grid over their bounding
/// box; ties, and faces without a finite centroid, in face order).
fn search_layout(centroids: &[DVec3]) -> Vec<u32> {
    let finite = || centroids.iter().filter(|c| c.is_finite());
    let lo = finite().fold(DVec3::splat(f64::INFINITY), |m, &c| m.min(c));
    let hi = finite().fold(DVec3::splat(f64::NEG_INFINITY), |m, &c| m.max(c));
    let cells = ((1u64 << morton::BITS) - 1) as f64;
    let scale = (hi - lo).max_element();
    let scale = if scale > 0.0 && scale.is_finite() {
        cells / scale
    } else {
        0.0
    };
    let key = |f: usize| {
        let c = centroids[f];
        if !c.is_finite() {
            return u64::MAX;
        }
        let q = ((c - lo) * scale).clamp(DVec3::ZERO, DVec3::splat(cells));
        morton3(q.x as u64, q.y as u64, q.z as u64)
    };
    let mut keyed: Vec<(u64, u32)> = (0..centroids.len())
        .into_par_iter()
        .map(|f| (key(f), f as u32))
        .collect();
    keyed.par_sort_unstable();
    keyed.into_par_iter().map(|(_, f)| f).collect()
}

/// A reusable truncated Dijkstra over the face graph that unfolds the surface as it goes.
///
/// Each settled face `f` keeps a virtual source `vs[f]` in its own plane's frame: the source's
/// position unfolded into `f`'s plane across the chain of shared edges, so `d(f) = |vs[f]|` (the
/// frame is centred at `f`'s centroid). Crossing edge `(a, b)` into `g` maps it by the plane
/// motion that takes `a` and `b` in `f`'s frame to `a` and `b` in `g`'s (the rotation about the
/// edge by the dihedral angle). If the straight line from the unfolded source to `c_g` does not
/// pass through the edge, the step falls back to the graph length `d(f) + |c_f - m| + |m - c_g|`
/// (m the edge midpoint, the METHOD's floor). Exact on planes and developable surfaces;
/// first-order accurate on curved ones (tested on a sphere). Faces without a normal are
/// crossed by graph lengths only.
pub(crate) struct FaceDijkstra<'g, 'a> {
    graph: &'g FaceGraph<'a>,
    /// Per position: the distance found so far, `-inf` once settled (so that one comparison
    /// tells both), and the virtual source.
    dist: Vec<f64>,
    vs: Vec<DVec2>,
    /// Faces settled by the last search, in order of distance.
    pub(crate) reached: Vec<u32>,
    /// Their positions and distances.
    reached_at: Vec<u32>,
    reached_dist: Vec<f64>,
    queue: SearchQueue,
}

impl<'g, 'a> FaceDijkstra<'g, 'a> {
    pub(crate) fn new(graph: &'g FaceGraph<'a>) -> Self {
        let n = graph.order.len();
        FaceDijkstra {
            graph,
            dist: vec![f64::INFINITY; n],
            vs: vec![DVec2::ZERO; n],
            reached: Vec::new(),
            reached_at: Vec::new(),
            reached_dist: Vec::new(),
            queue: SearchQueue::default(),
        }
    }

    /// The faces settled by the last search with their distances, in order of distance.
    pub(crate) fn reached_distances(&self) -> impl Iterator<Item = (u32, f64)> + '_ {
        self.reached
            .iter()
            .copied()
            .zip(self.reached_dist.iter().copied())
    }

    /// The candidate distance and virtual source of `link.face` reached from a settled face
    /// in state `from` across `link`'s edge.
    #[inline]
    fn step(df: f64, from: DVec2, link: &Link) -> (f64, DVec2) {
        let v = |a: [f32; 2]| DVec2::new(a[0] as f64, a[1] as f64);
        let (start, edge) = (v(link.start), v(link.edge));
        let fallback = || {
            // Along the line from c_g (the frame's origin) through the midpoint.
            let (to_mid, from_mid) = (link.to_mid as f64, link.from_mid as f64);
            let mid = start + edge * 0.5;
            let dir = if from_mid > 0.0 {
                mid / from_mid
            } else {
                DVec2::ZERO
            };
            (df + to_mid + from_mid, mid + dir * (df + to_mid))
        };
        if !link.planar {
            return fallback();
        }
        let (c, s) = (link.rot[0] as f64, link.rot[1] as f64);
        let p = from;
        let vs = v(link.shift) + DVec2::new(c * p.x - s * p.y, s * p.x + c * p.y);
        // In g's plane: does the segment vs -> c_g (the origin) cross the edge? (Along and
        // across it in units of its length.)
        let (p, q) = (vs - start, -start);
        let (py, qy) = (edge.perp_dot(p), edge.perp_dot(q));
        if py * qy < 0.0 {
            let t = py / (py - qy);
            let x = p.dot(edge) + t * (q.dot(edge) - p.dot(edge));
            // Through the edge, or within rounding of one of its ends (lines through vertices
            // are common on regular meshes; the step data are single precision).
            let len2 = edge.length_squared();
            let slack = CROSSING_SLACK * len2;
            if (-slack..=len2 + slack).contains(&x) {
                let d = vs.length();
                // Never report less than the triangle inequality allows.
                let lower = df - link.centroid_distance as f64;
                return (d.max(lower), vs);
            }
        }
        fallback()
    }

    /// Distances from `source` to every face within `radius`; results in [`Self::reached`].
    pub(crate) fn run(&mut self, source: u32, radius: f64) {
        self.clear();
        let graph = self.graph;
        let s = graph.position[source as usize];
        self.dist[s as usize] = 0.0;
        self.vs[s as usize] = DVec2::ZERO;
        self.queue.push(0.0, source, s);
        while let Some((d, f, i)) = self.queue.pop() {
            let i = i as usize;
            if d > self.dist[i] {
                continue; // settled, or a stale entry: f was reached at a smaller distance
            }
            // Settled once and for all: the unfolded metric is not exactly monotone along a
            // path, and rounding would otherwise let a loop around a vertex lower a distance
            // again and again.
            self.dist[i] = f64::NEG_INFINITY;
            self.reached.push(f);
            self.reached_at.push(i as u32);
            self.reached_dist.push(d);
            let from = self.vs[i];
            let (next, links) = graph.links_at(i);
            for (&j, link) in next.iter().zip(links) {
                let j = j as usize;
                let to = self.dist[j];
                if to <= d {
                    continue; // settled, or already as close
                }
                let (nd, vs) = Self::step(d, from, link);
                if nd <= radius && nd < to {
                    self.dist[j] = nd;
                    self.vs[j] = vs;
                    self.queue.push(nd, graph.order[j], j as u32);
                    // Its links are read when it is taken from the queue.
                    graph.prefetch(j);
                }
            }
        }
    }

    /// Forgets the last search.
    fn clear(&mut self) {
        for &i in &self.reached_at {
            self.dist[i as usize] = f64::INFINITY;
        }
        for i in self.queue.drain() {
            self.dist[i as usize] = f64::INFINITY;
        }
        self.reached.clear();
        self.reached_at.clear();
        self.reached_dist.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_mesh::procedural;

    #[test]
    fn dijkstra_on_a_plane_is_close_to_euclidean() {
        let m = procedural::grid_plane(1.0, 60);
        let t = Topology::build(&m);
        let g = FaceGraph::new(&m, &t);
        let mut s = FaceDijkstra::new(&g);
        let src = (30 * 60 + 30) * 2;
        s.run(src as u32, 0.3);
        let c = m.face_centroids();
        let mut worst: f64 = 0.0;
        for (f, d) in s.reached_distances() {
            let e = (c[f as usize] - c[src]).length() as f64;
            assert!(d >= e - 1e-6, "paths are never shorter than straight lines");
            if e > 0.1 {
                worst = worst.max(d / e - 1.0);
            }
        }
        // Unfolding makes distances on a plane Euclidean.
        assert!(worst < 1e-5, "{worst}");
        let mut sorted = s.reached.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), s.reached.len(), "each face settled once");
    }

    #[test]
    fn sphere_graph_distances_follow_great_circles() {
        let m = procedural::icosphere(1.0, 5);
        let t = Topology::build(&m);
        let g = FaceGraph::new(&m, &t);
        let mut s = FaceDijkstra::new(&g);
        s.run(0, 0.5);
        let c = m.face_centroids();
        let c0 = c[0].as_dvec3().normalize();
        let mut worst: f64 = 0.0;
        for (f, d) in s.reached_distances() {
            let g = c0
                .dot(c[f as usize].as_dvec3().normalize())
                .clamp(-1.0, 1.0)
                .acos();
            if g > 0.1 {
                worst = worst.max((d / g - 1.0).abs());
            }
        }
        // Stated tolerance: within 2% of the great-circle distance beyond a few faces.
        assert!(worst < 0.02, "{worst}");
    }
}
