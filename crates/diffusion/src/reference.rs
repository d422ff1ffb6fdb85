//! Previous implementations of Eq. 9, kept callable as references: the tests compare the
//! current code with them on the same input, and `examples/time_diffusion.rs` times both in the
//! same run. Not part of the supported interface.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};

use glam::DVec3;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use meshgaze_mesh::{Mesh, Topology};
use rayon::prelude::*;

use rustc_hash::FxHashMap;

use crate::face_graph::FaceGraph;
use crate::heat::{cell_adjacency, diffuse_with_options, kernel_mass_of_sum, HeatOptions, Hits};
use crate::kernel::{add_parts, Sources, REACH_SIGMAS};

/// Rotates `p` about the axis through `a` with unit direction `e` by the angle whose cosine and
/// sine are `c` and `s` (Rodrigues).
#[inline]
fn rotate_about(p: DVec3, a: DVec3, e: DVec3, c: f64, s: f64) -> DVec3 {
    let v = p - a;
    a + v * c + e.cross(v) * s + e * (e.dot(v) * (1.0 - c))
}

/// The previous search (`FaceDijkstra` before single-precision step data and settling each
/// face once), kept because the reference geodesic mode's results are its distances: a
/// reusable truncated Dijkstra over the face graph that unfolds the surface as it goes, in
/// double precision from the mesh.
///
/// Each settled face `f` keeps a virtual source `vs[f]`: the source's position unfolded into
/// `f`'s plane across the chain of shared edges, so `d(f) = |c_f - vs[f]|`. Crossing edge
/// `(a, b)` into `g` rotates it about that edge by the dihedral angle. If the straight line from
/// the unfolded source to `c_g` does not pass through the edge, the step falls back to the graph
/// length `d(f) + |c_f - m| + |m - c_g|` (m the edge midpoint, the METHOD's floor). Exact on
/// planes and developable surfaces; first-order accurate on curved ones (tested on a sphere).
struct PreviousSearch<'g, 'a> {
    graph: &'g FaceGraph<'a>,
    dist: Vec<f64>,
    virtual_source: Vec<DVec3>,
    /// Faces settled by the last search, in order of distance.
    reached: Vec<u32>,
    heap: BinaryHeap<Reverse<(u64, u32)>>,
}

impl<'g, 'a> PreviousSearch<'g, 'a> {
    fn new(graph: &'g FaceGraph<'a>) -> Self {
        let n = graph.centroids.len();
        PreviousSearch {
            graph,
            dist: vec![f64::INFINITY; n],
            virtual_source: vec![DVec3::ZERO; n],
            reached: Vec::new(),
            heap: BinaryHeap::new(),
        }
    }

    /// Distance of `f` in the last search (infinite if not reached).
    #[inline]
    fn distance(&self, f: u32) -> f64 {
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
    fn run(&mut self, source: u32, radius: f64) {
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
/// `TangentExpansion`).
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
    let mut search = PreviousSearch::new(graph);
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

/// The previous `geodesic::geodesic_diffuse`. Eq. 9 along the surface: `S_diff(f) = sum_c
/// S_raw(c) exp(-d_G(c, f)^2 / (2 sigma^2))` for `d_G <= cutoff`, with sigma = `sigma_length`
/// and `cutoff` in mesh units and clusters of radius `merge_radius`.
pub fn geodesic_diffuse_reference(
    mesh: &Mesh,
    topology: &Topology,
    values: &[f64],
    sigma_length: f64,
    cutoff: f64,
    merge_radius: f64,
) -> Vec<f64> {
    let nf = values.len();
    let graph = FaceGraph::new(mesh, topology);
    let clusters = clusters(&graph, values, merge_radius);
    let (centroids, normals) = (&graph.centroids, &graph.normals);
    let inv2s2 = 1.0 / (2.0 * sigma_length * sigma_length);
    let cut2 = cutoff * cutoff;
    let mut out = vec![0.0f64; nf];
    // Chunks of clusters are searched in parallel; their sparse results are added in cluster
    // order, so the sum is the same for any number of threads.
    for chunk in clusters.chunks(256) {
        let parts: Vec<Vec<(u32, f64)>> = chunk
            .par_iter()
            .map_init(
                || PreviousSearch::new(&graph),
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
                            sigma_length,
                            EXPANSION_ORDER,
                        )
                    });
                    let mut part = Vec::with_capacity(search.reached.len());
                    for &f in &search.reached {
                        let u = tangent_offset(centroids[f as usize], cs, n, search.distance(f));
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

/// The previous `euclidean::euclidean_diffuse`, exact in f64 (a k-d tree query per
/// cell of hits of side sigma / 2, then the kernel per (face, hit) pair): the exact path the
/// tests compare the current one with.
/// `S_diff(f) = sum_c S_raw(c) exp(-|x_c - x_f|^2 / (2 sigma^2))` over `|x_c - x_f| <= cutoff`,
/// with sigma = `sigma_length` and `cutoff` in mesh units. The result does not depend on the
/// number of threads.
pub fn euclidean_diffuse_reference(
    mesh: &Mesh,
    values: &[f64],
    sigma_length: f64,
    cutoff: f64,
) -> Vec<f64> {
    let nf = values.len();
    let centroids: Vec<DVec3> = mesh.face_centroids().iter().map(|c| c.as_dvec3()).collect();
    let h = 0.5 * sigma_length;
    let mut cells: BTreeMap<(i64, i64, i64), Vec<u32>> = BTreeMap::new();
    for f in (0..nf).filter(|&f| values[f] > 0.0) {
        let c = centroids[f] / h;
        cells
            .entry((c.x.floor() as i64, c.y.floor() as i64, c.z.floor() as i64))
            .or_default()
            .push(f as u32);
    }
    let mut out = vec![0.0; nf];
    if cells.is_empty() {
        return out;
    }
    let points: Vec<[f32; 3]> = centroids.iter().map(|c| c.as_vec3().to_array()).collect();
    let tree: ImmutableKdTree<f32, 3> = ImmutableKdTree::new_from_slice(&points);
    let inv2s2 = 1.0 / (2.0 * sigma_length * sigma_length);
    let cut2 = cutoff * cutoff;
    let reach = cutoff + h * 3f64.sqrt() * 0.5 + 1e-6 * cutoff;
    let groups: Vec<((i64, i64, i64), Vec<u32>)> = cells.into_iter().collect();
    for chunk in groups.chunks(512) {
        let parts: Vec<Vec<(u32, f64)>> = chunk
            .par_iter()
            .map(|((i, j, k), members)| {
                let center = DVec3::new(*i as f64 + 0.5, *j as f64 + 0.5, *k as f64 + 0.5) * h;
                let near = tree.within_unsorted::<SquaredEuclidean>(
                    &center.as_vec3().to_array(),
                    (reach * reach) as f32,
                );
                // Offsets from the cell centre keep f32 precise.
                let mut src = Sources::default();
                for &c in members {
                    src.push(
                        (centroids[c as usize] - center).to_array(),
                        values[c as usize],
                    );
                }
                let mut part = Vec::with_capacity(near.len());
                for n in near {
                    let x = centroids[n.item as usize] - center;
                    let acc = src.kernel_sum(x.to_array(), inv2s2, cut2);
                    if acc > 0.0 {
                        part.push((n.item as u32, acc));
                    }
                }
                part.sort_unstable_by_key(|p| p.0);
                part
            })
            .collect();
        add_parts(&mut out, parts);
    }
    out
}

/// The heat mode ([`crate::diffuse`] with `HcdMode::Heat`) with the previous kernel mass
/// (`kernel_mass_fine`: cells of side sigma / 4, 16 times the work with dense hits): the
/// reference for benchmarks and tests.
pub fn heat_diffuse_reference(
    mesh: &Mesh,
    topology: &Topology,
    face_values: &[f64],
    sigma_length: f64,
    steps: u32,
) -> Vec<f64> {
    let options = HeatOptions {
        mass: kernel_mass_fine,
        ..HeatOptions::fitted(steps)
    };
    diffuse_with_options(
        mesh,
        topology,
        face_values,
        sigma_length,
        options,
        None,
        &|_, _| {},
    )
}

/// Side of the cells that `kernel_mass_fine` lumps faces into, in sigma.
const KERNEL_FINE_CELL_SIGMAS: f64 = 0.25;

/// The previous kernel mass of the heat mode: faces lumped into cells of side sigma / 4 per
/// component (area, area-weighted centroid), the hits of one cell sharing its Z, each cell
/// counted by its area at its centroid. Kept as the reference for the current one in the tests and for
/// [`heat_diffuse_reference`].
pub(crate) fn kernel_mass_fine(hits: &Hits) -> Vec<f64> {
    let (mesh, topology, values) = (hits.mesh, hits.topology, hits.values);
    let sigma = hits.sigma;
    let nf = mesh.faces.len();
    let flat = std::f64::consts::TAU * sigma * sigma;
    let mut z = vec![0.0; nf];
    let centroids: Vec<DVec3> = mesh.face_centroids().iter().map(|c| c.as_dvec3()).collect();
    let areas = mesh.face_areas();
    // Cells: id per face, area and area-weighted centroid per cell.
    let side = KERNEL_FINE_CELL_SIGMAS * sigma;
    let mut ids: FxHashMap<(u32, i64, i64, i64), u32> = FxHashMap::default();
    let mut cell_of = Vec::with_capacity(nf);
    let mut cell_area: Vec<f64> = Vec::new();
    let mut cell_moment: Vec<DVec3> = Vec::new();
    for f in 0..nf {
        let q = (centroids[f] / side).floor();
        let key = (
            topology.face_component[f],
            q.x as i64,
            q.y as i64,
            q.z as i64,
        );
        let id = *ids.entry(key).or_insert_with(|| {
            cell_area.push(0.0);
            cell_moment.push(DVec3::ZERO);
            cell_area.len() as u32 - 1
        });
        cell_of.push(id);
        let a = if areas[f].is_finite() { areas[f] } else { 0.0 };
        cell_area[id as usize] += a;
        cell_moment[id as usize] += centroids[f] * a;
    }
    drop(ids);
    let nc = cell_area.len();
    let cell_centre: Vec<DVec3> = (0..nc)
        .map(|c| {
            if cell_area[c] > 0.0 {
                cell_moment[c] / cell_area[c]
            } else {
                DVec3::ZERO
            }
        })
        .collect();
    drop(cell_moment);
    let (offsets, adjacency) = cell_adjacency(topology, &cell_of, nc);
    let adjacent = |c: u32| {
        adjacency[offsets[c as usize] as usize..offsets[c as usize + 1] as usize]
            .iter()
            .copied()
    };
    // Hit groups: the hits of one cell, at their weighted mean centroid.
    let mut groups: FxHashMap<u32, (f64, DVec3)> = FxHashMap::default();
    for (f, &v) in values.iter().enumerate() {
        if v != 0.0 {
            let e = groups.entry(cell_of[f]).or_insert((0.0, DVec3::ZERO));
            e.0 += v.abs();
            e.1 += centroids[f] * v.abs();
        }
    }
    let groups: Vec<(u32, DVec3)> = groups
        .into_iter()
        .map(|(c, (w, m))| {
            (
                c,
                if w > 0.0 {
                    m / w
                } else {
                    cell_centre[c as usize]
                },
            )
        })
        .collect();
    let reach2 = (REACH_SIGMAS * sigma).powi(2);
    let inv2s2 = 1.0 / (2.0 * sigma * sigma);
    let per_cell: Vec<(u32, f64)> = groups
        .par_iter()
        .map_init(
            || (vec![u32::MAX; nc], Vec::new()),
            |(stamp, queue), &(start, p)| {
                queue.clear();
                stamp[start as usize] = start;
                queue.push(start);
                let mut sum = 0.0;
                let mut head = 0;
                while let Some(&c) = queue.get(head) {
                    head += 1;
                    let d2 = cell_centre[c as usize].distance_squared(p);
                    sum += cell_area[c as usize] * (-d2 * inv2s2).exp();
                    for g in adjacent(c) {
                        if stamp[g as usize] != start
                            && cell_centre[g as usize].distance_squared(p) <= reach2
                        {
                            stamp[g as usize] = start;
                            queue.push(g);
                        }
                    }
                }
                (start, kernel_mass_of_sum(sum, flat))
            },
        )
        .collect();
    let mut z_of_cell = vec![0.0; nc];
    for (c, zc) in per_cell {
        z_of_cell[c as usize] = zc;
    }
    for ((zf, &v), &c) in z.iter_mut().zip(values).zip(&cell_of) {
        if v != 0.0 {
            *zf = z_of_cell.get(c as usize).copied().unwrap_or(flat);
        }
    }
    z
}

/// Face centroid `c` seen from a seed at `cs` with normal `n`: its offset projected into the
/// seed's tangent plane and scaled to the geodesic distance `d` (0 at the seed
/// itself, as the previous geodesic mode had it).
fn tangent_offset(c: DVec3, cs: DVec3, n: DVec3, d: f64) -> DVec3 {
    let v = c - cs;
    let t = v - n * v.dot(n);
    let len = t.length();
    if len > 0.0 {
        t * (d / len)
    } else {
        DVec3::ZERO
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_mesh::procedural;

    /// The current search (single-precision step data, a crossing counted within 1e-6 of an
    /// edge's ends, each face settled once) against the previous one, which unfolds in double
    /// precision from the mesh. Where two paths tie to rounding the two may take different ones
    /// (the unfolded distance depends on the path, by up to about 1e-3 sigma on the sphere), so:
    /// within 2e-3 sigma everywhere and 1e-5 sigma on average on a plane and a sphere. On the
    /// demo scene's towers, thinner than sigma, paths wind around and the two searches settle
    /// on different ones (the current one's mostly shorter, by up to 0.9 sigma, and still longer
    /// than the straight line): there they agree on average to 1% of sigma.
    #[test]
    fn the_current_search_matches_the_previous_one() {
        for (name, mesh, tight) in [
            ("plane", procedural::grid_plane(1.0, 80), true),
            ("sphere", procedural::icosphere(1.0, 5), true),
            ("scene", procedural::demo_scene(), false),
        ] {
            let topo = Topology::build(&mesh);
            let sigma = 0.02 * mesh.aabb_diagonal() as f64;
            let graph = FaceGraph::new(&mesh, &topo);
            let mut old = PreviousSearch::new(&graph);
            let mut new = crate::face_graph::FaceDijkstra::new(&graph);
            let (mut worst, mut sum, mut n): (f64, f64, usize) = (0.0, 0.0, 0);
            for source in (0..mesh.faces.len() as u32).step_by(97) {
                old.run(source, 3.0 * sigma);
                new.run(source, 3.0 * sigma);
                let found: FxHashMap<u32, f64> = new.reached_distances().collect();
                for &f in &old.reached {
                    let a = old.distance(f);
                    let b = found.get(&f).copied().unwrap_or(f64::INFINITY);
                    if b.is_finite() {
                        worst = worst.max((a - b).abs());
                        sum += (a - b).abs();
                        n += 1;
                    } else {
                        // Just past the radius in the current search only.
                        assert!(a > 3.0 * sigma * (1.0 - 1e-3), "{name}: {f} lost at {a}");
                    }
                }
            }
            let mean = sum / n.max(1) as f64;
            println!(
                "{name}: difference largest {:.2e}, mean {:.2e} sigma",
                worst / sigma,
                mean / sigma
            );
            if tight {
                assert!(
                    worst < 2e-3 * sigma && mean < 1e-5 * sigma,
                    "{name}: {worst}, {mean}"
                );
            } else {
                assert!(mean < 1e-2 * sigma, "{name}: {mean}");
            }
        }
    }
}
