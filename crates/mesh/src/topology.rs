//! The one topology builder: face adjacency across shared edges, vertex-face incidence,
//! connected components and edge statistics (boundary, non-manifold), built once per mesh and
//! reused by orientation, diffusion and smoothing.

use std::ops::{Deref, Range};
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};
use std::sync::{Arc, OnceLock};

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

/// Vertex-indexed rows of a [`Topology`] that only some stages read (the vertex-face
/// incidence, the 1-ring): built from the faces on first access, then kept. The 1-ring is read
/// off the incidence (the other corners of each vertex's faces), which both rows of one
/// topology share, so that a stage reading both builds the incidence once.
#[derive(Clone)]
pub struct LazyCsr {
    faces: Arc<[[u32; 3]]>,
    vertices: usize,
    rows: VertexRows,
    /// The vertex-face incidence, shared by the rows of one topology.
    incidence: Arc<OnceLock<Csr<u32>>>,
    /// The 1-ring, for [`VertexRows::Neighbors`].
    cell: OnceLock<Csr<u32>>,
}

/// Which rows a [`LazyCsr`] holds.
#[derive(Clone, Copy, Debug)]
enum VertexRows {
    Faces,
    Neighbors,
}

impl LazyCsr {
    fn new(
        faces: Arc<[[u32; 3]]>,
        vertices: usize,
        rows: VertexRows,
        incidence: Arc<OnceLock<Csr<u32>>>,
    ) -> Self {
        LazyCsr {
            faces,
            vertices,
            rows,
            incidence,
            cell: OnceLock::new(),
        }
    }

    fn incidence(&self) -> &Csr<u32> {
        self.incidence
            .get_or_init(|| vertex_faces(self.vertices, &self.faces))
    }
}

impl Default for LazyCsr {
    fn default() -> Self {
        LazyCsr::new(Arc::from([]), 0, VertexRows::Faces, Arc::default())
    }
}

impl Deref for LazyCsr {
    type Target = Csr<u32>;

    fn deref(&self) -> &Csr<u32> {
        match self.rows {
            VertexRows::Faces => self.incidence(),
            VertexRows::Neighbors => self
                .cell
                .get_or_init(|| vertex_neighbors(&self.faces, self.incidence())),
        }
    }
}

impl std::fmt::Debug for LazyCsr {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LazyCsr")
            .field("vertices", &self.vertices)
            .field("rows", &self.rows)
            .field("built", &self.cell.get().or(self.incidence.get()))
            .finish()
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
    /// Faces incident to each vertex, ascending (built on first access).
    pub vertex_faces: LazyCsr,
    /// The 1-ring of each vertex: vertices sharing an edge with it, ascending (built on first
    /// access).
    pub vertex_neighbors: LazyCsr,
    /// Connected component of each face (connection = shared edge), numbered from 0 in order of
    /// their first face.
    pub face_component: Vec<u32>,
    pub stats: TopologyStats,
}

/// Union-find with path halving whose roots are the smallest element of their set, over the
/// elements `start..start + parent.len()` of a larger set.
struct DisjointSets<'a> {
    parent: &'a mut [u32],
    start: u32,
}

impl<'a> DisjointSets<'a> {
    /// Singletons `start..start + parent.len()` (`parent` is overwritten).
    fn singletons(parent: &'a mut [u32], start: u32) -> Self {
        for (i, p) in parent.iter_mut().enumerate() {
            *p = start + i as u32;
        }
        DisjointSets { parent, start }
    }

    /// Continues on a forest whose parents all lie in `start..start + parent.len()`.
    fn forest(parent: &'a mut [u32], start: u32) -> Self {
        DisjointSets { parent, start }
    }

    fn parent(&mut self, x: u32) -> &mut u32 {
        &mut self.parent[(x - self.start) as usize]
    }

    fn find(&mut self, mut x: u32) -> u32 {
        loop {
            let p = *self.parent(x);
            if p == x {
                return x;
            }
            let g = *self.parent(p);
            *self.parent(x) = g;
            x = g;
        }
    }

    fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            *self.parent(ra.max(rb)) = ra.min(rb);
        }
    }
}

/// The root of `x` in a forest of parent indices, without changing it.
fn root(parent: &[u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        x = parent[x as usize];
    }
    x
}

/// `0..n` cut into at most one range per rayon thread, each at least `min_len` long (the last
/// takes the rest); the results built on them never depend on the number of ranges.
fn ranges(n: usize, min_len: usize) -> Vec<Range<usize>> {
    let parts = rayon::current_num_threads().min(n / min_len.max(1)).max(1);
    (0..parts)
        .map(|i| n * i / parts..n * (i + 1) / parts)
        .collect()
}

/// Fewest rows or faces worth a thread of their own in [`ranges`].
const MIN_RANGE: usize = 1 << 14;

impl<T: Copy + Default + Send + Sync> Csr<T> {
    /// Groups the `(row, item)` pairs that `pairs()` yields by row with a counting sort
    /// (stable: the items of a row keep the order of the pairs). `pairs` is called twice per
    /// thread, to count and to place, and each thread keeps only the pairs of its own range of
    /// rows, so that it writes one contiguous part of the result and nothing but the result is
    /// stored. `finish` is then applied to every row. Linear in `rows` + pairs.
    fn grouped<I: Iterator<Item = (u32, T)>>(
        rows: usize,
        pairs: impl Fn() -> I + Sync,
        finish: impl Fn(&mut [T]) + Sync,
    ) -> Csr<T> {
        let parts = ranges(rows, MIN_RANGE);
        let mut offsets = vec![0u32; rows + 1];
        let cuts = || parts.iter().map(|r| r.start).chain([rows]);
        let counts = cut(&mut offsets[1..], cuts());
        parts.par_iter().zip(counts).for_each(|(range, counts)| {
            for (r, _) in pairs() {
                let r = r as usize;
                if range.contains(&r) {
                    counts[r - range.start] += 1;
                }
            }
        });
        for i in 0..rows {
            offsets[i + 1] += offsets[i];
        }
        let mut items = vec![T::default(); offsets[rows] as usize];
        let item_slices = cut(&mut items, cuts().map(|r| offsets[r] as usize));
        let offsets_ref = &offsets;
        parts.par_iter().zip(item_slices).for_each(|(range, out)| {
            let base = offsets_ref[range.start];
            let mut cursor: Vec<u32> = offsets_ref[range.start..range.end]
                .iter()
                .map(|&o| o - base)
                .collect();
            for (r, item) in pairs() {
                let r = r as usize;
                if range.contains(&r) {
                    let slot = &mut cursor[r - range.start];
                    out[*slot as usize] = item;
                    *slot += 1;
                }
            }
            for w in offsets_ref[range.start..=range.end].windows(2) {
                finish(&mut out[(w[0] - base) as usize..(w[1] - base) as usize]);
            }
        });
        Csr { offsets, items }
    }
}

/// One occurrence of an undirected edge `lo < hi`: face `face` runs along it from its corner
/// `corner` to the next.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct EdgeUse {
    hi: u32,
    face: u32,
    corner: u8,
}

/// The edges `(lo, hi)` of a face (`lo < hi`) with the corner they start from, in the order of
/// its corners, a repeated vertex's edge left out.
fn face_edges([a, b, c]: [u32; 3]) -> impl Iterator<Item = (u32, u32, u8)> {
    [(a, b, 0), (b, c, 1), (c, a, 2)]
        .into_iter()
        .filter(|(u, v, _)| u != v)
        .map(|(u, v, k)| (u.min(v), u.max(v), k))
}

/// Every edge occurrence of `faces`, grouped by its smaller vertex and, within a group, ordered
/// by `(hi, face)`: the order of sorting the `(lo, hi, face)` triples, found in linear time (a
/// counting sort by `lo`, then short sorts of each vertex's few edges). Edges with a repeated
/// vertex are left out.
fn edge_uses(nv: usize, faces: &[[u32; 3]]) -> Csr<EdgeUse> {
    Csr::grouped(
        nv,
        || {
            faces.iter().enumerate().flat_map(|(f, &tri)| {
                face_edges(tri).map(move |(lo, hi, corner)| {
                    let face = f as u32;
                    (lo, EdgeUse { hi, face, corner })
                })
            })
        },
        // Faces are already ascending within a row (stable counting sort), so a stable sort
        // by `hi` gives the `(hi, face)` order.
        |row| row.sort_by_key(|e| e.hi),
    )
}

/// The occurrences of the edge `lo < hi` in `uses` (faces ascending).
fn edge_group(uses: &Csr<EdgeUse>, lo: u32, hi: u32) -> &[EdgeUse] {
    let row = uses.row(lo as usize);
    let start = row.partition_point(|e| e.hi < hi);
    let len = row[start..].partition_point(|e| e.hi == hi);
    &row[start..start + len]
}

/// The distinct edges `[lo, hi]` of the rows `rows` of the grouped edge occurrences `uses`,
/// ascending, each with its occurrences (faces ascending).
fn edges_of(
    uses: &Csr<EdgeUse>,
    rows: Range<usize>,
) -> impl Iterator<Item = ([u32; 2], &[EdgeUse])> {
    rows.flat_map(move |lo| {
        uses.row(lo)
            .chunk_by(|a, b| a.hi == b.hi)
            .map(move |group| ([lo as u32, group[0].hi], group))
    })
}

/// `values` cut at the ascending positions `cuts` (the first cut at 0), so that the parts can
/// be processed in parallel.
fn cut<T>(values: &mut [T], cuts: impl IntoIterator<Item = usize>) -> Vec<&mut [T]> {
    let mut cuts = cuts.into_iter();
    let mut last = cuts.next().unwrap_or(0);
    let mut rest = values;
    let mut parts = Vec::new();
    for c in cuts {
        let (part, tail) = std::mem::take(&mut rest).split_at_mut(c - last);
        parts.push(part);
        rest = tail;
        last = c;
    }
    parts
}

/// `values` (one per item of a [`Csr`] with these `offsets`) cut into the rows, so that rows
/// can be processed in parallel.
pub(crate) fn split_rows<'a, T>(offsets: &[u32], values: &'a mut [T]) -> Vec<&'a mut [T]> {
    cut(values, offsets.iter().map(|&o| o as usize))
}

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

/// [`Topology::vertex_faces`]: the faces of each vertex, ascending.
fn vertex_faces(nv: usize, faces: &[[u32; 3]]) -> Csr<u32> {
    Csr::grouped(nv, || vertex_face_pairs(faces), |_| {})
}

/// Vertices handed to one rayon task when reading the 1-rings.
const RING_CHUNK: usize = 4096;

/// [`Topology::vertex_neighbors`]: the 1-ring of each vertex, ascending: the other corners of
/// its faces (`incidence`, [`vertex_faces`]), each once. In a triangle every two distinct
/// corners share an edge, so these are the vertices sharing an edge with it (edges with a
/// repeated vertex left out). Rows are independent, read in parallel over chunks of vertices.
fn vertex_neighbors(faces: &[[u32; 3]], incidence: &Csr<u32>) -> Csr<u32> {
    let nv = incidence.rows();
    let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..nv.div_ceil(RING_CHUNK))
        .into_par_iter()
        .map(|c| {
            let range = c * RING_CHUNK..((c + 1) * RING_CHUNK).min(nv);
            let mut lens = Vec::with_capacity(range.len());
            let mut items = Vec::with_capacity(range.len() * 7);
            for v in range {
                let start = items.len();
                for &f in incidence.row(v) {
                    if let Some(face) = faces.get(f as usize) {
                        items.extend(face.iter().copied().filter(|&u| u as usize != v));
                    }
                }
                let row = &mut items[start..];
                row.sort_unstable();
                let mut k = 0;
                for i in 0..row.len() {
                    if i == 0 || row[i] != row[k - 1] {
                        row[k] = row[i];
                        k += 1;
                    }
                }
                items.truncate(start + k);
                lens.push(k as u32);
            }
            (lens, items)
        })
        .collect();
    let mut offsets = Vec::with_capacity(nv + 1);
    offsets.push(0u32);
    let mut total = 0u32;
    for (lens, _) in &chunks {
        for &l in lens {
            total += l;
            offsets.push(total);
        }
    }
    let mut items = Vec::with_capacity(total as usize);
    for (_, part) in &chunks {
        items.extend_from_slice(part);
    }
    Csr { offsets, items }
}

/// Calls `visit` with every neighbour of face `f` across its edges, in the order of the rows
/// of [`Topology::face_neighbors`]: its edges ascending, for each the other faces of the edge
/// ascending (repeated as often as either face uses the edge).
fn for_each_neighbor(
    uses: &Csr<EdgeUse>,
    f: usize,
    face: [u32; 3],
    mut visit: impl FnMut(FaceNeighbor),
) {
    let mut keys = [(u32::MAX, u32::MAX); 3];
    let mut k = 0;
    for (lo, hi, _) in face_edges(face) {
        keys[k] = (lo, hi);
        k += 1;
    }
    let keys = &mut keys[..k];
    keys.sort_unstable();
    for &(lo, hi) in keys.iter() {
        for e in edge_group(uses, lo, hi) {
            if e.face as usize != f {
                visit(FaceNeighbor {
                    face: e.face,
                    edge: [lo, hi],
                });
            }
        }
    }
}

/// The face opposite each edge of each face (slot `3 f + k` for the edge from corner `k` of
/// face `f`): the one other face of a manifold edge, or one of these markers.
type Opposite = AtomicU32;
/// No face across: a boundary edge, or a repeated vertex.
const NO_FACE: u32 = u32::MAX;
/// More than one other face, or a face that uses the edge twice: read the edge's occurrences.
const MANY_FACES: u32 = u32::MAX - 1;

/// Records in `opposite` what the edges of `group` (the occurrences of one edge) connect.
fn link(group: &[EdgeUse], opposite: &[Opposite]) {
    let slot = |e: &EdgeUse| &opposite[3 * e.face as usize + e.corner as usize];
    match group {
        [_] => {}
        [a, b] if a.face != b.face => {
            slot(a).store(b.face, Relaxed);
            slot(b).store(a.face, Relaxed);
        }
        _ => group
            .iter()
            .for_each(|e| slot(e).store(MANY_FACES, Relaxed)),
    }
}

/// The row of [`Topology::face_neighbors`] of face `f`, from what `across` recorded, or (for a
/// face with a non-manifold edge) from the edge occurrences.
fn neighbor_row(
    uses: &Csr<EdgeUse>,
    opposite: &[Opposite],
    f: usize,
    face: [u32; 3],
    mut visit: impl FnMut(FaceNeighbor),
) {
    let slots: [u32; 3] = std::array::from_fn(|k| opposite[3 * f + k].load(Relaxed));
    if slots.contains(&MANY_FACES) {
        return for_each_neighbor(uses, f, face, visit);
    }
    let mut row = [(u32::MAX, u32::MAX, NO_FACE); 3];
    let mut n = 0;
    for (k, &g) in slots.iter().enumerate() {
        if g != NO_FACE {
            let (u, v) = (face[k], face[(k + 1) % 3]);
            row[n] = (u.min(v), u.max(v), g);
            n += 1;
        }
    }
    let row = &mut row[..n];
    row.sort_unstable();
    for &(lo, hi, g) in row.iter() {
        visit(FaceNeighbor {
            face: g,
            edge: [lo, hi],
        });
    }
}

/// Faces handed to one rayon task when gathering neighbours.
const FACES_PER_TASK: usize = 4096;

/// [`Topology::face_neighbors`], gathered face by face in parallel (counted, then placed).
fn face_neighbors(
    uses: &Csr<EdgeUse>,
    opposite: &[Opposite],
    faces: &[[u32; 3]],
) -> Csr<FaceNeighbor> {
    let nf = faces.len();
    let mut offsets = vec![0u32; nf + 1];
    offsets[1..]
        .par_iter_mut()
        .zip(faces.par_iter())
        .enumerate()
        .with_min_len(FACES_PER_TASK)
        .for_each(|(f, (count, &face))| {
            neighbor_row(uses, opposite, f, face, |_| *count += 1);
        });
    for i in 0..nf {
        offsets[i + 1] += offsets[i];
    }
    let mut items = vec![FaceNeighbor::default(); offsets[nf] as usize];
    let blocks: Vec<usize> = (0..nf).step_by(FACES_PER_TASK).chain([nf]).collect();
    let chunks = cut(&mut items, blocks.iter().map(|&f| offsets[f] as usize));
    blocks.par_windows(2).zip(chunks).for_each(|(block, out)| {
        let mut slot = 0;
        for (f, &face) in faces.iter().enumerate().take(block[1]).skip(block[0]) {
            neighbor_row(uses, opposite, f, face, |n| {
                out[slot] = n;
                slot += 1;
            });
        }
    });
    Csr { offsets, items }
}

/// Connected component of each face across `face_neighbors`, numbered in order of first face;
/// returns the labels and the number of components. Each thread joins the faces of its own
/// range, then the edges between ranges are joined; the sets, and so the labels, do not depend
/// on the split.
fn face_components(face_neighbors: &Csr<FaceNeighbor>) -> (Vec<u32>, usize) {
    let nf = face_neighbors.rows();
    let parts = ranges(nf, MIN_RANGE);
    let mut parent = vec![0u32; nf];
    let slices = cut(&mut parent, parts.iter().map(|r| r.start).chain([nf]));
    let crossing: Vec<Vec<(u32, u32)>> = parts
        .par_iter()
        .zip(slices)
        .map(|(range, parent)| {
            let mut sets = DisjointSets::singletons(parent, range.start as u32);
            let mut crossing = Vec::new();
            for f in range.clone() {
                for n in face_neighbors.row(f) {
                    let g = n.face as usize;
                    if range.contains(&g) {
                        sets.union(f as u32, n.face);
                    } else if g > f {
                        crossing.push((f as u32, n.face));
                    }
                }
            }
            crossing
        })
        .collect();
    let mut sets = DisjointSets::forest(&mut parent, 0);
    for (f, g) in crossing.into_iter().flatten() {
        sets.union(f, g);
    }
    let roots: Vec<u32> = (0..nf as u32)
        .into_par_iter()
        .map(|f| root(&parent, f))
        .collect();
    // The root of a set is its first face: number the roots in face order.
    let mut label = vec![0u32; nf];
    let mut components = 0u32;
    for f in 0..nf {
        if roots[f] == f as u32 {
            label[f] = components;
            components += 1;
        }
    }
    let face_component = roots.par_iter().map(|&r| label[r as usize]).collect();
    (face_component, components as usize)
}

/// Edge counts and boundary loops of the grouped edge occurrences `uses`, with the face
/// opposite each edge recorded in `opposite`; each thread takes a range of rows.
fn edge_stats(uses: &Csr<EdgeUse>, opposite: &[Opposite]) -> TopologyStats {
    let parts: Vec<(TopologyStats, Vec<[u32; 2]>)> = ranges(uses.rows(), MIN_RANGE)
        .into_par_iter()
        .map(|rows| {
            let mut stats = TopologyStats::default();
            let mut boundary = Vec::new();
            for (edge, group) in edges_of(uses, rows) {
                stats.edges += 1;
                match group.len() {
                    1 => boundary.push(edge),
                    2 => {}
                    _ => stats.non_manifold_edges += 1,
                }
                link(group, opposite);
            }
            (stats, boundary)
        })
        .collect();
    let mut stats = TopologyStats::default();
    let mut parent = vec![0u32; uses.rows()];
    let mut boundary_sets = DisjointSets::singletons(&mut parent, 0);
    let mut boundary_vertices: Vec<u32> = Vec::new();
    for (part, boundary) in parts {
        stats.edges += part.edges;
        stats.non_manifold_edges += part.non_manifold_edges;
        stats.boundary_edges += boundary.len();
        for edge in boundary {
            boundary_sets.union(edge[0], edge[1]);
            boundary_vertices.extend(edge);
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

/// Vertices of `0..nv` used by no face.
fn isolated_vertices(nv: usize, faces: &[[u32; 3]]) -> usize {
    let mut used = vec![false; nv];
    for &v in faces.iter().flatten() {
        used[v as usize] = true;
    }
    used.iter().filter(|&&u| !u).count()
}

impl Topology {
    /// Builds the topology of `mesh`. Edges with a repeated vertex (from degenerate faces) are
    /// ignored. Linear in the mesh size; the independent parts run in parallel.
    pub fn build(mesh: &Mesh) -> Self {
        let nv = mesh.positions.len();
        let faces = &mesh.faces;
        let ((uses, isolated), (shared, opposite)) = rayon::join(
            || rayon::join(|| edge_uses(nv, faces), || isolated_vertices(nv, faces)),
            || {
                let opposite: Vec<Opposite> = (0..3 * faces.len())
                    .into_par_iter()
                    .map(|_| AtomicU32::new(NO_FACE))
                    .collect();
                (Arc::<[[u32; 3]]>::from(&faces[..]), opposite)
            },
        );
        let mut stats = edge_stats(&uses, &opposite);
        let face_neighbors = face_neighbors(&uses, &opposite, faces);
        drop((uses, opposite));
        let (face_component, components) = face_components(&face_neighbors);
        let incidence = Arc::new(OnceLock::new());
        stats.components = components;
        stats.isolated_vertices = isolated;
        Topology {
            face_neighbors,
            vertex_faces: LazyCsr::new(shared.clone(), nv, VertexRows::Faces, incidence.clone()),
            vertex_neighbors: LazyCsr::new(shared, nv, VertexRows::Neighbors, incidence),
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

    /// The face neighbours, vertex faces and 1-rings as rows, the components and the stats.
    type Rows = (
        Vec<Vec<FaceNeighbor>>,
        Vec<Vec<u32>>,
        Vec<Vec<u32>>,
        Vec<u32>,
        TopologyStats,
    );

    /// The topology by definition, from sorted `(lo, hi, face)` triples and a search per
    /// component: an independent reference for [`Topology::build`].
    fn reference(m: &Mesh) -> Rows {
        let (nv, nf) = (m.positions.len(), m.faces.len());
        let mut triples: Vec<(u32, u32, u32)> = Vec::new();
        for (f, &[a, b, c]) in m.faces.iter().enumerate() {
            for (u, v) in [(a, b), (b, c), (c, a)] {
                if u != v {
                    triples.push((u.min(v), u.max(v), f as u32));
                }
            }
        }
        triples.sort_unstable();
        let mut neighbors = vec![Vec::new(); nf];
        let mut ring = vec![Vec::new(); nv];
        let mut stats = TopologyStats::default();
        let mut boundary: Vec<[u32; 2]> = Vec::new();
        for group in triples.chunk_by(|x, y| (x.0, x.1) == (y.0, y.1)) {
            let edge = [group[0].0, group[0].1];
            stats.edges += 1;
            match group.len() {
                1 => boundary.push(edge),
                2 => {}
                _ => stats.non_manifold_edges += 1,
            }
            ring[edge[0] as usize].push(edge[1]);
            ring[edge[1] as usize].push(edge[0]);
            for a in group {
                for b in group.iter().filter(|b| b.2 != a.2) {
                    neighbors[a.2 as usize].push(FaceNeighbor { face: b.2, edge });
                }
            }
        }
        ring.iter_mut().for_each(|r| r.sort_unstable());
        stats.boundary_edges = boundary.len();
        // Boundary loops: components of the graph of boundary edges.
        let mut seen = vec![false; nv];
        for &[a, _] in &boundary {
            if !seen[a as usize] {
                stats.boundary_loops += 1;
                let mut stack = vec![a];
                seen[a as usize] = true;
                while let Some(v) = stack.pop() {
                    for e in boundary.iter().filter(|e| e.contains(&v)) {
                        let w = e[0] + e[1] - v;
                        if !seen[w as usize] {
                            seen[w as usize] = true;
                            stack.push(w);
                        }
                    }
                }
            }
        }
        let mut vertex_faces: Vec<Vec<u32>> = vec![Vec::new(); nv];
        for (f, face) in m.faces.iter().enumerate() {
            for (k, &v) in face.iter().enumerate() {
                if !face[..k].contains(&v) {
                    vertex_faces[v as usize].push(f as u32);
                }
            }
        }
        stats.isolated_vertices = vertex_faces.iter().filter(|r| r.is_empty()).count();
        let mut component = vec![u32::MAX; nf];
        for seed in 0..nf {
            if component[seed] == u32::MAX {
                let label = stats.components as u32;
                stats.components += 1;
                component[seed] = label;
                let mut stack = vec![seed];
                while let Some(f) = stack.pop() {
                    for n in &neighbors[f] {
                        if component[n.face as usize] == u32::MAX {
                            component[n.face as usize] = label;
                            stack.push(n.face as usize);
                        }
                    }
                }
            }
        }
        (neighbors, vertex_faces, ring, component, stats)
    }

    fn rows<T: Clone>(csr: &Csr<T>) -> Vec<Vec<T>> {
        (0..csr.rows()).map(|i| csr.row(i).to_vec()).collect()
    }

    fn all_rows(t: Topology) -> Rows {
        (
            rows(&t.face_neighbors),
            rows(&t.vertex_faces),
            rows(&t.vertex_neighbors),
            t.face_component,
            t.stats,
        )
    }

    fn assert_matches_reference(m: &Mesh) {
        assert_eq!(all_rows(Topology::build(m)), reference(m));
    }

    proptest::proptest! {
        /// Any faces over a few vertices: repeated corners, edges of one, two or many faces,
        /// faces used twice, unused vertices.
        #[test]
        fn random_faces_match_the_definition(
            nv in 1usize..12,
            faces in proptest::collection::vec(proptest::array::uniform3(0u32..12), 1..40),
        ) {
            let m = Mesh {
                positions: vec![glam::Vec3::ZERO; nv],
                faces: faces.into_iter().map(|f| f.map(|i| i % nv as u32)).collect(),
                ..Default::default()
            };
            assert_matches_reference(&m);
        }
    }

    /// A mesh large enough to be cut into several ranges of rows and faces, with its faces and
    /// vertices shuffled (so that components and edges cross the ranges), some faces repeated
    /// and a few collapsed: the same as the reference, whatever the number of threads.
    #[test]
    fn split_work_matches_the_definition_for_any_thread_count() {
        let mut m = procedural::icosphere(1.0, 6);
        m.append(&procedural::grid_plane(1.0, 60));
        let nv = m.positions.len() as u64;
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move |n: u64| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 33) % n
        };
        let perm: Vec<u32> = {
            let mut p: Vec<u32> = (0..nv as u32).collect();
            for i in (1..p.len()).rev() {
                p.swap(i, next(i as u64 + 1) as usize);
            }
            p
        };
        for f in &mut m.faces {
            *f = f.map(|v| perm[v as usize]);
        }
        for i in (1..m.faces.len()).rev() {
            let j = next(i as u64 + 1) as usize;
            m.faces.swap(i, j);
        }
        for k in 0..200 {
            let f = m.faces[next(m.faces.len() as u64) as usize];
            m.faces
                .push(if k % 4 == 0 { [f[0], f[0], f[1]] } else { f });
        }
        assert!(m.faces.len() > 2 * MIN_RANGE && m.positions.len() > 2 * MIN_RANGE);
        assert_matches_reference(&m);
        let build = |threads| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build();
            pool.expect("a thread pool")
                .install(|| all_rows(Topology::build(&m)))
        };
        let one = build(1);
        assert_eq!(build(3), one);
        assert_eq!(build(4), one);
    }
}
