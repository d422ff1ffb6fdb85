//! The one topology builder: face adjacency across shared edges, vertex-face incidence,
//! connected components and edge statistics (boundary, non-manifold), built once per mesh and
//! reused by orientation, diffusion and smoothing.

use rayon::prelude::*;
use serde::Serialize;

use crate::Mesh;

/// Compressed sparse rows: the items of row `i` are `items[offsets[i]..offsets[i + 1]]`.
#[derive(Debug, Clone)]
pub struct Csr<T> {
    pub offsets: Vec<u32>,
    pub items: Vec<T>,
}

impl<T> Default for Csr<T> {
    fn default() -> Self {
        Csr {
            offsets: vec![0],
            items: Vec::new(),
        }
    }
}

impl<T> Csr<T> {
    #[inline]
    pub fn row(&self, i: usize) -> &[T] {
        &self.items[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    pub fn rows(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }
}

/// A neighbour of a face across an edge shared with it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaceNeighbor {
    pub face: u32,
    /// The shared edge's vertices (smaller index first).
    pub edge: [u32; 2],
}

/// Edge and component counts, for the load report.
#[derive(Debug, Clone, Default, Serialize, PartialEq, Eq)]
pub struct TopologyStats {
    pub components: usize,
    pub edges: usize,
    pub boundary_edges: usize,
    /// Closed loops (or chains) formed by boundary edges: holes and open rims.
    pub boundary_loops: usize,
    /// Edges shared by more than two faces.
    pub non_manifold_edges: usize,
    /// Vertices used by no face.
    pub isolated_vertices: usize,
}

/// Connectivity of a [`Mesh`].
#[derive(Debug, Clone, Default)]
pub struct Topology {
    /// Faces sharing an edge with each face. Across a non-manifold edge every other face of that
    /// edge is a neighbour: the surface is physically connected there.
    pub face_neighbors: Csr<FaceNeighbor>,
    /// Faces incident to each vertex.
    pub vertex_faces: Csr<u32>,
    /// The 1-ring of each vertex: vertices sharing an edge with it, ascending.
    pub vertex_neighbors: Csr<u32>,
    /// Connected component of each face (connection = shared edge), numbered from 0 in order of
    /// their first face.
    pub face_component: Vec<u32>,
    pub stats: TopologyStats,
}

/// Union-find with path halving, for components.
struct DisjointSets(Vec<u32>);

impl DisjointSets {
    fn new(n: usize) -> Self {
        DisjointSets((0..n as u32).collect())
    }
    fn find(&mut self, mut x: u32) -> u32 {
        while self.0[x as usize] != x {
            let p = self.0[self.0[x as usize] as usize];
            self.0[x as usize] = p;
            x = p;
        }
        x
    }
    fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.0[ra.max(rb) as usize] = ra.min(rb);
        }
    }
}

impl<T: Copy + Default> Csr<T> {
    /// Groups the `(row, item)` pairs that `pairs()` yields by row with a counting sort
    /// (stable: the items of a row keep the order of the pairs). `pairs` is called twice, to
    /// count and to place, so nothing but the result is stored. Linear in `rows` + pairs.
    fn grouped<I: Iterator<Item = (u32, T)>>(rows: usize, pairs: impl Fn() -> I) -> Csr<T> {
        let mut offsets = vec![0u32; rows + 1];
        for (r, _) in pairs() {
            offsets[r as usize + 1] += 1;
        }
        for i in 0..rows {
            offsets[i + 1] += offsets[i];
        }
        let mut cursor = offsets[..rows].to_vec();
        let mut items = vec![T::default(); offsets[rows] as usize];
        for (r, item) in pairs() {
            let slot = &mut cursor[r as usize];
            items[*slot as usize] = item;
            *slot += 1;
        }
        Csr { offsets, items }
    }
}

/// One occurrence of an undirected edge `lo < hi` in face `face`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct EdgeUse {
    hi: u32,
    face: u32,
}

/// Every edge occurrence of `faces`, grouped by its smaller vertex and, within a group, ordered
/// by `(hi, face)`: the order of sorting the `(lo, hi, face)` triples, found in linear time (a
/// counting sort by `lo`, then short sorts of each vertex's few edges). Edges with a repeated
/// vertex are left out.
fn edge_uses(nv: usize, faces: &[[u32; 3]]) -> Csr<EdgeUse> {
    let mut uses = Csr::grouped(nv, || {
        faces.iter().enumerate().flat_map(|(f, &[a, b, c])| {
            [(a, b), (b, c), (c, a)]
                .into_iter()
                .filter(|(u, v)| u != v)
                .map(move |(u, v)| {
                    let edge = EdgeUse {
                        hi: u.max(v),
                        face: f as u32,
                    };
                    (u.min(v), edge)
                })
        })
    });
    // Faces are already ascending within a row (stable counting sort), so a stable sort by `hi`
    // gives the `(hi, face)` order.
    let Csr { offsets, items } = &mut uses;
    split_rows(offsets, items)
        .into_par_iter()
        .with_min_len(ROWS_PER_TASK)
        .for_each(|row| row.sort_by_key(|e| e.hi));
    uses
}

/// The distinct edges `[lo, hi]` of the grouped edge occurrences `uses`, ascending, each with
/// its occurrences (faces ascending).
fn edges(uses: &Csr<EdgeUse>) -> impl Iterator<Item = ([u32; 2], &[EdgeUse])> {
    (0..uses.rows()).flat_map(move |lo| {
        uses.row(lo)
            .chunk_by(|a, b| a.hi == b.hi)
            .map(move |group| ([lo as u32, group[0].hi], group))
    })
}

/// `values` (one per item of a [`Csr`] with these `offsets`) cut into the rows, so that rows
/// can be processed in parallel.
pub(crate) fn split_rows<'a, T>(offsets: &[u32], values: &'a mut [T]) -> Vec<&'a mut [T]> {
    let mut rest = values;
    let mut rows = Vec::with_capacity(offsets.len().saturating_sub(1));
    for w in offsets.windows(2) {
        let (row, tail) = std::mem::take(&mut rest).split_at_mut((w[1] - w[0]) as usize);
        rows.push(row);
        rest = tail;
    }
    rows
}

/// Vertex rows handed to one rayon task when sorting each vertex's edges (a few edges each).
const ROWS_PER_TASK: usize = 4096;

/// The distinct vertices of each face, each with the face, in face order: the incidence pairs
/// of `Topology::vertex_faces`.
fn vertex_face_pairs(faces: &[[u32; 3]]) -> impl Iterator<Item = (u32, u32)> + '_ {
    faces.iter().enumerate().flat_map(|(f, tri)| {
        let mut t = *tri;
        t.sort_unstable();
        let uniq = if t[0] == t[1] && t[1] == t[2] {
            1
        } else if t[0] == t[1] || t[1] == t[2] {
            2
        } else {
            3
        };
        let mut out = [(t[0], f as u32); 3];
        let mut k = 1;
        for idx in 1..3 {
            if t[idx] != t[idx - 1] {
                out[k] = (t[idx], f as u32);
                k += 1;
            }
        }
        out.into_iter().take(uniq)
    })
}

/// Connected component of each face across `face_neighbors`, numbered in order of first face;
/// returns the labels and the number of components.
fn face_components(face_neighbors: &Csr<FaceNeighbor>) -> (Vec<u32>, usize) {
    let nf = face_neighbors.rows();
    let mut sets = DisjointSets::new(nf);
    for f in 0..nf {
        for n in face_neighbors.row(f) {
            sets.union(f as u32, n.face);
        }
    }
    let mut label = vec![u32::MAX; nf];
    let mut components = 0usize;
    let face_component = (0..nf as u32)
        .map(|f| {
            let r = sets.find(f) as usize;
            if label[r] == u32::MAX {
                label[r] = components as u32;
                components += 1;
            }
            label[r]
        })
        .collect();
    (face_component, components)
}

/// Edge counts and boundary loops of the grouped edge occurrences `uses`.
fn edge_stats(uses: &Csr<EdgeUse>) -> TopologyStats {
    let mut stats = TopologyStats::default();
    let mut boundary_sets = DisjointSets::new(uses.rows());
    let mut boundary_vertices: Vec<u32> = Vec::new();
    for (edge, group) in edges(uses) {
        stats.edges += 1;
        match group.len() {
            1 => {
                stats.boundary_edges += 1;
                boundary_sets.union(edge[0], edge[1]);
                boundary_vertices.extend(edge);
            }
            2 => {}
            _ => stats.non_manifold_edges += 1,
        }
    }
    boundary_vertices.sort_unstable();
    boundary_vertices.dedup();
    stats.boundary_loops = boundary_vertices
        .iter()
        .filter(|&&v| boundary_sets.find(v) == v)
        .count();
    stats
}

impl Topology {
    /// Builds the topology of `mesh`. Edges with a repeated vertex (from degenerate faces) are
    /// ignored. Linear in the mesh size; the independent parts run in parallel.
    pub fn build(mesh: &Mesh) -> Self {
        let nf = mesh.faces.len();
        let nv = mesh.positions.len();
        let (uses, vertex_faces) = rayon::join(
            || edge_uses(nv, &mesh.faces),
            || Csr::grouped(nv, || vertex_face_pairs(&mesh.faces)),
        );
        // Every other face of an edge is a neighbour, in the order of the edges.
        let neighbor_pairs = || {
            edges(&uses).flat_map(|(edge, group)| {
                group.iter().flat_map(move |a| {
                    group
                        .iter()
                        .filter(move |b| b.face != a.face)
                        .map(move |b| (a.face, FaceNeighbor { face: b.face, edge }))
                })
            })
        };
        // Edges in ascending order put each vertex's 1-ring in ascending order: first the
        // smaller neighbours (edges met at their own vertex), then the larger ones.
        let ring_pairs = || edges(&uses).flat_map(|([lo, hi], _)| [(lo, hi), (hi, lo)]);
        let ((face_neighbors, (face_component, components)), (vertex_neighbors, mut stats)) =
            rayon::join(
                || {
                    let face_neighbors = Csr::grouped(nf, neighbor_pairs);
                    let components = face_components(&face_neighbors);
                    (face_neighbors, components)
                },
                || rayon::join(|| Csr::grouped(nv, ring_pairs), || edge_stats(&uses)),
            );
        stats.components = components;
        stats.isolated_vertices = (0..nv).filter(|&v| vertex_faces.row(v).is_empty()).count();

        Topology {
            face_neighbors,
            vertex_faces,
            vertex_neighbors,
            face_component,
            stats,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural;

    #[test]
    fn grid_plane_counts() {
        // n x n quads -> 2 n^2 faces, 3 n^2 + 2 n edges, one boundary loop of 4 n edges.
        let n = 5;
        let m = procedural::grid_plane(1.0, n);
        let t = Topology::build(&m);
        assert_eq!(m.faces.len(), 2 * n * n);
        assert_eq!(t.stats.edges, 3 * n * n + 2 * n);
        assert_eq!(t.stats.boundary_edges, 4 * n);
        assert_eq!(t.stats.boundary_loops, 1);
        assert_eq!(t.stats.non_manifold_edges, 0);
        assert_eq!(t.stats.components, 1);
        // Each interior edge makes two neighbour entries.
        let entries: usize = (0..m.faces.len())
            .map(|f| t.face_neighbors.row(f).len())
            .sum();
        assert_eq!(entries, 2 * (t.stats.edges - t.stats.boundary_edges));
    }

    #[test]
    fn closed_sphere_and_two_parts() {
        let s = procedural::icosphere(1.0, 2);
        let t = Topology::build(&s);
        assert_eq!(t.stats.boundary_edges, 0);
        assert_eq!(t.stats.components, 1);
        // Euler characteristic of a sphere: V - E + F = 2.
        assert_eq!(
            s.positions.len() as i64 - t.stats.edges as i64 + s.faces.len() as i64,
            2
        );
        let plates = procedural::parallel_plates(1.0, 4, 0.01);
        let t = Topology::build(&plates);
        assert_eq!(t.stats.components, 2);
        assert_eq!(t.stats.boundary_loops, 2);
        for f in 0..plates.faces.len() {
            assert_eq!(t.face_component[f], (f >= plates.faces.len() / 2) as u32);
        }
    }

    #[test]
    fn non_manifold_edge_and_vertex_faces() {
        // Three triangles sharing the edge (0, 1): a "book" with three pages.
        let m = Mesh {
            positions: vec![
                glam::Vec3::ZERO,
                glam::Vec3::X,
                glam::Vec3::Y,
                glam::Vec3::Z,
                glam::Vec3::NEG_Y,
            ],
            faces: vec![[0, 1, 2], [1, 0, 3], [0, 1, 4]],
            ..Default::default()
        };
        let t = Topology::build(&m);
        assert_eq!(t.stats.non_manifold_edges, 1);
        assert_eq!(t.face_neighbors.row(0).len(), 2);
        assert_eq!(t.vertex_faces.row(0), &[0, 1, 2]);
        assert_eq!(t.vertex_faces.row(3), &[1]);
        assert_eq!(t.vertex_neighbors.row(0), &[1, 2, 3, 4]);
        assert_eq!(t.vertex_neighbors.row(3), &[0, 1]);
        assert_eq!(t.stats.components, 1);
    }
}
