//! HCD `geodesic` mode: Eq. 9 with truncated geodesic distances from Dijkstra over the face
//! adjacency graph (centroid -> shared-edge midpoint -> centroid lengths).
//!
//! Dense VCS hits make one search per hit face wasteful: neighbouring hit faces would repeat
//! almost the same search. Hit faces are therefore grouped into clusters of geodesic radius
//! `r = merge_radius_sigmas * sigma` around a seed; one search from the seed (to `3 sigma + r`)
//! serves the whole cluster, and a member `c` at tangent-plane offset `delta_c` from the seed gets
//! `d(c, f) ~ |d(s, f) u_f - delta_c|`, with `u_f` the unit tangent direction from the seed to
//! `f`. This is exact on a plane (up to the graph metric) and first-order accurate on curved
//! surfaces; the test `clustering_error_is_bounded_on_a_sphere` measures it against one search
//! per hit face. With `merge_radius_sigmas = 0` every hit face is its own seed (exact graph
//! distances). Searches only walk shared edges, so nothing crosses a gap between parts.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use glam::DVec3;
use meshgaze_mesh::{Mesh, Topology};
use rayon::prelude::*;

use crate::kernel::{add_parts, Sources};

/// Per-face geometry the searches need, computed once per mesh.
pub struct FaceGraph<'a> {
    pub mesh: &'a Mesh,
    pub topology: &'a Topology,
    pub centroids: Vec<DVec3>,
    pub normals: Vec<DVec3>,
}

impl<'a> FaceGraph<'a> {
    pub fn new(mesh: &'a Mesh, topology: &'a Topology) -> Self {
        FaceGraph {
            mesh,
            topology,
            centroids: mesh.face_centroids().iter().map(|c| c.as_dvec3()).collect(),
            normals: mesh.face_normals().iter().map(|n| n.as_dvec3()).collect(),
        }
    }
}

/// Rotates `p` about the axis through `a` with unit direction `e` by the angle whose cosine and
/// sine are `c` and `s` (Rodrigues).
#[inline]
fn rotate_about(p: DVec3, a: DVec3, e: DVec3, c: f64, s: f64) -> DVec3 {
    let v = p - a;
    a + v * c + e.cross(v) * s + e * (e.dot(v) * (1.0 - c))
}

/// A reusable truncated Dijkstra over the face graph that unfolds the surface as it goes.
///
/// Each settled face `f` keeps a virtual source `vs[f]`: the source's position unfolded into
/// `f`'s plane across the chain of shared edges, so `d(f) = |c_f - vs[f]|`. Crossing edge
/// `(a, b)` into `g` rotates it about that edge by the dihedral angle. If the straight line from
/// the unfolded source to `c_g` does not pass through the edge, the step falls back to the graph
/// length `d(f) + |c_f - m| + |m - c_g|` (m the edge midpoint, the METHOD's floor). Exact on
/// planes and developable surfaces; first-order accurate on curved ones (tested on a sphere).
pub struct FaceDijkstra<'g, 'a> {
    graph: &'g FaceGraph<'a>,
    dist: Vec<f64>,
    virtual_source: Vec<DVec3>,
    /// Faces settled by the last search, in order of distance.
    pub reached: Vec<u32>,
    heap: BinaryHeap<Reverse<(u64, u32)>>,
}

impl<'g, 'a> FaceDijkstra<'g, 'a> {
    pub fn new(graph: &'g FaceGraph<'a>) -> Self {
        let n = graph.centroids.len();
        FaceDijkstra {
            graph,
            dist: vec![f64::INFINITY; n],
            virtual_source: vec![DVec3::ZERO; n],
            reached: Vec::new(),
            heap: BinaryHeap::new(),
        }
    }

    /// Distance of `f` in the last search (infinite if not reached).
    #[inline]
    pub fn distance(&self, f: u32) -> f64 {
        self.dist[f as usize]
    }

    /// The candidate distance and virtual source of `g` reached from settled `f` across `edge`.
    #[inline]
    fn step(&self, f: usize, g: usize, edge: [u32; 2]) -> (f64, DVec3) {
        let gr = self.graph;
        let a = gr.mesh.positions[edge[0] as usize].as_dvec3();
        let b = gr.mesh.positions[edge[1] as usize].as_dvec3();
        let (cf, cg) = (gr.centroids[f], gr.centroids[g]);
        let m = (a + b) * 0.5;
        let graph_len = self.dist[f] + (cf - m).length() + (m - cg).length();
        let fallback = || {
            let dir = (m - cg).normalize_or_zero();
            (graph_len, m + dir * (self.dist[f] + (cf - m).length()))
        };
        let ab = b - a;
        let len = ab.length();
        let (nf, ng) = (gr.normals[f], gr.normals[g]);
        if len <= 0.0 || nf == DVec3::ZERO || ng == DVec3::ZERO {
            return fallback();
        }
        let e = ab / len;
        let (c, s) = (nf.dot(ng), nf.cross(ng).dot(e));
        let norm = c.hypot(s);
        if norm <= 0.0 {
            return fallback();
        }
        let vs = rotate_about(self.virtual_source[f], a, e, c / norm, s / norm);
        // In g's plane: does the segment vs -> c_g cross the edge between a and b?
        let e2 = ng.cross(e);
        let (p, q) = (vs - a, cg - a);
        let (py, qy) = (p.dot(e2), q.dot(e2));
        if py * qy < 0.0 {
            let t = py / (py - qy);
            let x = p.dot(e) + t * (q.dot(e) - p.dot(e));
            if (0.0..=len).contains(&x) {
                let d = (cg - vs).length();
                // Never report less than the triangle inequality allows.
                let lower = self.dist[f] - (cg - cf).length();
                return (d.max(lower), vs);
            }
        }
        fallback()
    }

    /// Distances from `source` to every face within `radius`; results in [`Self::reached`].
    pub fn run(&mut self, source: u32, radius: f64) {
        for &f in &self.reached {
            self.dist[f as usize] = f64::INFINITY;
        }
        for Reverse((_, f)) in self.heap.drain() {
            self.dist[f as usize] = f64::INFINITY;
        }
        self.reached.clear();
        let s = source as usize;
        self.dist[s] = 0.0;
        self.virtual_source[s] = self.graph.centroids[s];
        self.heap.push(Reverse((0f64.to_bits(), source)));
        let nb = &self.graph.topology.face_neighbors;
        while let Some(Reverse((bits, f))) = self.heap.pop() {
            let d = f64::from_bits(bits);
            if d > self.dist[f as usize] {
                continue; // a stale entry: f was settled at a smaller distance
            }
            self.reached.push(f);
            for n in nb.row(f as usize) {
                let g = n.face as usize;
                if self.dist[g] <= d {
                    continue;
                }
                let (nd, vs) = self.step(f as usize, g, n.edge);
                if nd <= radius && nd < self.dist[g] {
                    self.dist[g] = nd;
                    self.virtual_source[g] = vs;
                    self.heap.push(Reverse((nd.to_bits(), n.face)));
                }
            }
        }
    }
}

/// Degree of the tangent-plane Taylor expansion used for clusters (error bound in
/// [`crate::kernel::TangentExpansion`]).
const EXPANSION_ORDER: usize = 10;
/// Its number of coefficients: clusters with more members use the expansion.
const EXPANSION_TERMS: usize = (EXPANSION_ORDER + 1) * (EXPANSION_ORDER + 2) / 2;

/// A cluster of hit faces sharing one search.
#[derive(Debug, Clone)]
struct Cluster {
    seed: u32,
    /// Members' masses and tangent offsets from the seed.
    members: Sources,
}

/// Groups hit faces (in face order, deterministic) into clusters of geodesic radius `r`.
fn clusters(graph: &FaceGraph, values: &[f64], r: f64) -> Vec<Cluster> {
    let (centroids, normals) = (&graph.centroids, &graph.normals);
    let mut assigned = vec![false; values.len()];
    let mut search = FaceDijkstra::new(graph);
    let mut out = Vec::new();
    for s in 0..values.len() {
        if assigned[s] || values[s].is_nan() || values[s] <= 0.0 {
            continue;
        }
        let n = normals[s];
        let cs = centroids[s];
        let mut members = Sources::default();
        if r > 0.0 {
            search.run(s as u32, r);
            for &c in &search.reached {
                let c = c as usize;
                if !assigned[c] && values[c] > 0.0 {
                    assigned[c] = true;
                    let v = centroids[c] - cs;
                    members.push((v - n * v.dot(n)).to_array(), values[c]);
                }
            }
        } else {
            assigned[s] = true;
            members.push([0.0; 3], values[s]);
        }
        out.push(Cluster {
            seed: s as u32,
            members,
        });
    }
    out
}

/// Eq. 9 along the surface: `S_diff(f) = sum_c S_raw(c) exp(-d_G(c, f)^2 / (2 sigma^2))` for
/// `d_G <= cutoff`, with `sigma` and `cutoff` in mesh units and clusters of radius `merge_radius`.
pub fn geodesic_diffuse(
    mesh: &Mesh,
    topology: &Topology,
    values: &[f64],
    sigma: f64,
    cutoff: f64,
    merge_radius: f64,
) -> Vec<f64> {
    let nf = values.len();
    let graph = FaceGraph::new(mesh, topology);
    let clusters = clusters(&graph, values, merge_radius);
    let (centroids, normals) = (&graph.centroids, &graph.normals);
    let inv2s2 = 1.0 / (2.0 * sigma * sigma);
    let cut2 = cutoff * cutoff;
    let mut out = vec![0.0f64; nf];
    // Chunks of clusters are searched in parallel; their sparse results are added in cluster
    // order, so the sum is the same for any number of threads.
    for chunk in clusters.chunks(256) {
        let parts: Vec<Vec<(u32, f64)>> = chunk
            .par_iter()
            .map_init(
                || FaceDijkstra::new(&graph),
                |search, cl| {
                    search.run(cl.seed, cutoff + merge_radius);
                    let cs = centroids[cl.seed as usize];
                    let n = normals[cl.seed as usize];
                    // Large clusters: one Taylor expansion instead of a sum over members.
                    let expansion = (cl.members.len() > EXPANSION_TERMS).then(|| {
                        let e1 = n.any_orthonormal_vector();
                        let e2 = n.cross(e1);
                        cl.members.tangent_expansion(
                            e1.to_array(),
                            e2.to_array(),
                            sigma,
                            EXPANSION_ORDER,
                        )
                    });
                    let mut part = Vec::with_capacity(search.reached.len());
                    for &f in &search.reached {
                        let d = search.distance(f);
                        let v = centroids[f as usize] - cs;
                        let t = v - n * v.dot(n);
                        let len = t.length();
                        let u = if len > 0.0 {
                            t * (d / len)
                        } else {
                            DVec3::ZERO
                        };
                        let acc = match &expansion {
                            Some(e) if u.length_squared() <= cut2 => e.eval(u.to_array()),
                            Some(_) => 0.0,
                            None => cl.members.kernel_sum(u.to_array(), inv2s2, cut2),
                        };
                        if acc > 0.0 {
                            part.push((f, acc));
                        }
                    }
                    part
                },
            )
            .collect();
        add_parts(&mut out, parts);
    }
    out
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
        for &f in &s.reached {
            let e = (c[f as usize] - c[src]).length() as f64;
            let d = s.distance(f);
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
}
