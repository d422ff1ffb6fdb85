//! The face graph of a mesh and the truncated, unfolding Dijkstra search over it: the one
//! geodesic distance of HCD `geodesic` mode (`geodesic.rs`), also under the previous search
//! kept in `reference.rs`.
//!
//! The search (`FaceDijkstra`) keeps what a step across each edge needs precomputed per
//! neighbour entry (`Link`: the unfolding as a plane motion between the two faces' frames, in
//! single precision), and each face is settled once.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use glam::{DVec2, DVec3};
use meshgaze_mesh::{Mesh, Topology};
use rayon::prelude::*;

/// Per-face geometry the searches need, computed once per mesh.
pub(crate) struct FaceGraph<'a> {
    pub(crate) mesh: &'a Mesh,
    pub(crate) topology: &'a Topology,
    pub(crate) centroids: Vec<DVec3>,
    pub(crate) normals: Vec<DVec3>,
    /// Per entry of `topology.face_neighbors.items`: how a search steps across that edge.
    pub(crate) links: Vec<Link>,
}

/// How far past an edge's ends (as a fraction of its length) the unfolded straight line may
/// cross it and still count as through it.
const CROSSING_SLACK: f64 = 1e-6;

/// A step from a face `f` into its neighbour `g` across their shared edge, in `g`'s frame: an
/// orthonormal frame of `g`'s plane centred at its centroid (for a face without a normal,
/// along its longest edge). Single precision: the coordinates are within a few faces of the
/// origin.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Link {
    /// The neighbour `g`.
    pub(crate) face: u32,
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
        let (cs, ns, corners) = (&centroids, &normals, &corners);
        let corner_of = &corner_of;
        let links: Vec<Link> = (0..nb.rows())
            .into_par_iter()
            .flat_map_iter(|f| {
                nb.row(f).iter().map(move |n| {
                    let g = n.face as usize;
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
                    Link {
                        face: n.face,
                        planar,
                        rot: [c as f32, s as f32],
                        shift: f32s(shift),
                        start: f32s(ag),
                        edge: f32s(eg),
                        to_mid: ((af + bf) * 0.5).length() as f32,
                        from_mid: ((ag + bg) * 0.5).length() as f32,
                        centroid_distance: (cs[g] - cs[f]).length() as f32,
                    }
                })
            })
            .collect();
        FaceGraph {
            mesh,
            topology,
            centroids,
            normals,
            links,
        }
    }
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
    /// Per face: distance and virtual source.
    node: Vec<Node>,
    /// Faces settled by the last search, in order of distance.
    pub(crate) reached: Vec<u32>,
    heap: BinaryHeap<Reverse<(u64, u32)>>,
}

impl<'g, 'a> FaceDijkstra<'g, 'a> {
    pub(crate) fn new(graph: &'g FaceGraph<'a>) -> Self {
        let n = graph.centroids.len();
        FaceDijkstra {
            graph,
            node: vec![Node::UNREACHED; n],
            reached: Vec::new(),
            heap: BinaryHeap::new(),
        }
    }

    /// Distance of `f` in the last search (infinite if not reached).
    #[inline]
    pub(crate) fn distance(&self, f: u32) -> f64 {
        self.node[f as usize].dist
    }

    /// The candidate distance and virtual source of `link.face` reached from a settled face
    /// in state `from` across `link`'s edge.
    #[inline]
    fn step(from: Node, link: &Link) -> (f64, DVec2) {
        let v = |a: [f32; 2]| DVec2::new(a[0] as f64, a[1] as f64);
        let (start, edge) = (v(link.start), v(link.edge));
        let df = from.dist;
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
        let p = from.vs;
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
        for &f in &self.reached {
            self.node[f as usize] = Node::UNREACHED;
        }
        for Reverse((_, f)) in self.heap.drain() {
            self.node[f as usize] = Node::UNREACHED;
        }
        self.reached.clear();
        let s = source as usize;
        self.node[s] = Node {
            dist: 0.0,
            vs: DVec2::ZERO,
            settled: false,
        };
        self.heap.push(Reverse((0f64.to_bits(), source)));
        let offsets = &self.graph.topology.face_neighbors.offsets;
        let links = &self.graph.links;
        while let Some(Reverse((bits, f))) = self.heap.pop() {
            let d = f64::from_bits(bits);
            let from = self.node[f as usize];
            if from.settled || d > from.dist {
                continue; // a stale entry: f was settled at a smaller distance
            }
            // Settled once and for all: the unfolded metric is not exactly monotone along a
            // path, and rounding would otherwise let a loop around a vertex lower a distance
            // again and again.
            self.node[f as usize].settled = true;
            self.reached.push(f);
            let r = offsets[f as usize] as usize..offsets[f as usize + 1] as usize;
            for link in &links[r] {
                let g = link.face as usize;
                let to = self.node[g];
                if to.settled || to.dist <= d {
                    continue;
                }
                let (nd, vs) = Self::step(from, link);
                if nd <= radius && nd < to.dist {
                    self.node[g] = Node {
                        dist: nd,
                        vs,
                        settled: false,
                    };
                    self.heap.push(Reverse((nd.to_bits(), link.face)));
                }
            }
        }
    }
}

/// Search state of one face.
#[derive(Debug, Clone, Copy)]
struct Node {
    dist: f64,
    vs: DVec2,
    settled: bool,
}

impl Node {
    const UNREACHED: Node = Node {
        dist: f64::INFINITY,
        vs: DVec2::ZERO,
        settled: false,
    };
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
        for &f in &s.reached {
            let g = c0
                .dot(c[f as usize].as_dvec3().normalize())
                .clamp(-1.0, 1.0)
                .acos();
            if g > 0.1 {
                worst = worst.max((s.distance(f) / g - 1.0).abs());
            }
        }
        // Stated tolerance: within 2% of the great-circle distance beyond a few faces.
        assert!(worst < 0.02, "{worst}");
    }
}
