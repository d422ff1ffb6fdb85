//! HCD `geodesic` mode: Eq. 9 with truncated geodesic distances from Dijkstra over the face
//! adjacency graph (centroid -> shared-edge midpoint -> centroid lengths, shortened by
//! unfolding where the straight line stays on the surface).
//!
//! Dense VCS hits make one search per hit face wasteful: neighbouring hit faces would repeat
//! almost the same search. The faces are therefore grouped into clusters around seeds, once per
//! mesh (the partition, [`GeodesicKernel::new`]); one search from a cluster's seed serves its
//! hit faces, and a member `c` at tangent-plane offset `delta_c` from the seed gets
//! `d(c, f) ~ |d(s, f) u_f - delta_c|`, with `u_f` the unit tangent direction from the seed to
//! `f`. This is exact on a plane (up to the graph metric) and first-order accurate on curved
//! surfaces; the tests `clustering_error_is_bounded_on_a_sphere` and
//! `clustering_error_is_bounded_on_real_meshes` measure it against one search per hit face
//! (`merge_radius_sigmas = 0`, exact graph distances). Searches only walk shared edges, so
//! nothing crosses a gap between parts. The partition and the searches do not depend on the
//! hits, so every map of a mesh reuses them: a dataset's maps cost the kernel sums only.
//!
//! Clusters (`clusters`): with `r = merge_radius_sigmas * sigma`, seeds are spread `1.2 r`
//! apart (greedily along a Morton curve through the faces, then one step of Lloyd's
//! relaxation) and every face joins its nearest seed if within `2 r` and on the seed's side
//! of any crease (normals within 37 degrees); the rest form clusters of radius `r` as they
//! come (fewer clusters than letting each seed claim the faces within `r` of it as they
//! come; the measurements are in `docs/performance.md`). A map's clusters are these, restricted
//! to its hit faces. Clusters with more than [`EXPANSION_MIN_MEMBERS`] hit faces sum their
//! kernel through a Taylor expansion in the seed's tangent plane
//! ([`crate::kernel::TangentExpansion`], evaluated several faces at a time with SIMD), of the
//! degree [`expansion_order`] gives for the cluster's radius: at most [`EXPANSION_TOLERANCE`]
//! (5.3e-6) of the cluster's mass off, and cut where the seed's distance passes the cut-off;
//! smaller clusters sum member by member, each member cut at its own distance.
//!
//! The search is [`crate::face_graph`]'s; a map reuses one search buffer per thread.

use std::borrow::Cow;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};

use glam::{DVec2, DVec3};
use meshgaze_core::morton::{self, morton3};
use meshgaze_mesh::{Mesh, Topology};
use rayon::prelude::*;

use crate::face_graph::{FaceDijkstra, FaceGraph};
use crate::kernel::{add_parts, Sources, REACH_SIGMAS};
use crate::nearest_seeds::nearest_seeds;

/// Largest remainder of the tangent-plane Taylor expansion used for clusters, as a fraction of
/// the cluster's mass (see [`expansion_order`]).
pub(crate) const EXPANSION_TOLERANCE: f64 = 5.3e-6;

/// The degree of the tangent-plane Taylor expansion of a cluster whose members lie within
/// `delta` sigma of its seed: the smallest whose remainder, evaluated within 3 sigma of the
/// seed, is at most [`EXPANSION_TOLERANCE`] of the cluster's mass. The remainder at `a` sigma is
/// at most `(a delta)^(p+1) / (p+1)! exp(a delta - a^2 / 2)` of the mass (see
/// [`crate::kernel::TangentExpansion`]); for `delta = 1/2` the bound's maximum over `a <= 3` is
/// 5.3e-6 at degree 8.
pub(crate) fn expansion_order(delta: f64) -> usize {
    (1..=MAX_EXPANSION_ORDER)
        .find(|&p| expansion_bound(p, delta) <= EXPANSION_TOLERANCE * (1.0 + 1e-9))
        .unwrap_or(MAX_EXPANSION_ORDER)
}

/// A hit face joins its nearest seed's cluster only if their normals make at most this angle's
/// cosine (37 degrees): across a sharp crease or around a thin part the seed's tangent plane
/// is a poor chart (on ogre, 11% of the peak off at one face without this, 3.9% with it).
const MIN_NORMAL_COSINE: f64 = 0.8;

/// Members of a relaxed cluster are at most this far from its seed, in sigma (degree 19).
const MAX_MEMBER_SIGMAS: f64 = 1.5;

/// The highest degree [`expansion_order`] gives.
const MAX_EXPANSION_ORDER: usize = 24;

/// The remainder bound of the degree-`p` expansion for offsets up to `delta` sigma.
fn expansion_bound(p: usize, delta: f64) -> f64 {
    let fact: f64 = (1..=p + 1).map(|k| k as f64).product();
    (0..=600)
        .map(|i| {
            let a = 3.0 * i as f64 / 600.0;
            (a * delta).powi(p as i32 + 1) / fact * (a * delta - a * a / 2.0).exp()
        })
        .fold(0.0, f64::max)
}

/// [`expansion_order`] for many offsets: per degree, the largest offset (to 1e-4 sigma, rounded
/// down) it serves.
struct ExpansionOrders(Vec<f64>);

impl ExpansionOrders {
    fn new() -> Self {
        ExpansionOrders(
            (1..=MAX_EXPANSION_ORDER)
                .map(|p| {
                    // The bound grows with delta: bisect.
                    let (mut lo, mut hi) = (0.0, 4.0);
                    for _ in 0..16 {
                        let mid = 0.5 * (lo + hi);
                        if expansion_bound(p, mid) <= EXPANSION_TOLERANCE {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    lo - 1e-4
                })
                .collect(),
        )
    }

    fn order(&self, delta: f64) -> usize {
        self.0
            .iter()
            .position(|&d| delta <= d)
            .map_or_else(|| expansion_order(delta), |i| i + 1)
    }
}

/// Clusters with more members than this use the expansion.
pub(crate) const EXPANSION_MIN_MEMBERS: usize = 16;

/// A cluster of hit faces sharing one search.
#[derive(Debug, Clone)]
struct Cluster {
    seed: u32,
    /// Members' faces, in the order of `members`.
    faces: Vec<u32>,
    /// The largest distance of a member from the seed along the face graph.
    reach: f64,
    /// Members' masses and tangent offsets from the seed.
    members: Sources,
}

/// The hit faces (positive, finite values) in the order seeds are tried: along a Morton curve
/// through cells of side `r` (ties in face order), or in face order when `r` is 0.
fn seed_order(graph: &FaceGraph, values: &[f64], r: f64) -> Vec<u32> {
    let hit = |f: usize| values[f].is_finite() && values[f] > 0.0;
    let mut order: Vec<u32> = (0..values.len())
        .filter(|&f| hit(f))
        .map(|f| f as u32)
        .collect();
    if r > 0.0 && !order.is_empty() {
        let c = &graph.centroids;
        let lo = order
            .iter()
            .fold(DVec3::splat(f64::INFINITY), |m, &f| m.min(c[f as usize]));
        let key = |f: u32| {
            let q = ((c[f as usize] - lo) / r).floor().max(DVec3::ZERO);
            let q = q.min(DVec3::splat(((1u64 << morton::BITS) - 1) as f64));
            morton3(q.x as u64, q.y as u64, q.z as u64)
        };
        order.par_sort_by_cached_key(|&f| (key(f), f));
    }
    order
}

/// Groups hit faces not yet `assigned` (all when empty) into clusters of geodesic radius `r`
/// greedily: seeds in [`seed_order`], each claiming the hit faces within `r` of it.
fn clusters_greedy(graph: &FaceGraph, values: &[f64], r: f64, assigned: &[bool]) -> Vec<Cluster> {
    let (centroids, normals) = (&graph.centroids, &graph.normals);
    let mut assigned = if assigned.is_empty() {
        vec![false; values.len()]
    } else {
        assigned.to_vec()
    };
    let mut search = FaceDijkstra::new(graph);
    let mut out = Vec::new();
    for s in seed_order(graph, values, r) {
        let s = s as usize;
        if assigned[s] {
            continue;
        }
        let n = normals[s];
        let cs = centroids[s];
        let mut members = Sources::default();
        let mut faces = Vec::new();
        let mut reach: f64 = 0.0;
        if r > 0.0 {
            search.run(s as u32, r);
            for (c, d) in search.reached_distances() {
                let c = c as usize;
                if !assigned[c] && values[c].is_finite() && values[c] > 0.0 {
                    assigned[c] = true;
                    let v = centroids[c] - cs;
                    members.push((v - n * v.dot(n)).to_array(), values[c]);
                    faces.push(c as u32);
                    reach = d.max(reach);
                }
            }
        } else {
            assigned[s] = true;
            members.push([0.0; 3], values[s]);
            faces.push(s as u32);
        }
        out.push(Cluster {
            seed: s as u32,
            faces,
            reach,
            members,
        });
    }
    out
}

/// Groups hit faces into clusters around seeds that tile the hit region about as tightly as
/// hexagons would: seeds are first spread greedily (along the Morton curve) `SPACING * r`
/// apart, then moved to the hit face nearest the middle of the hit faces nearest to them (one
/// step of Lloyd's relaxation); every hit face then joins its nearest seed, if within `2 r` (at
/// most [`MAX_MEMBER_SIGMAS`] sigma) and with a normal within 37 degrees of the seed's
/// ([`MIN_NORMAL_COSINE`]). Distances here are graph distances (centroid -> edge midpoint ->
/// centroid), never shorter than the straight line, so a member's offset in its seed's tangent
/// plane is at most its distance; each cluster's largest sets its expansion's degree. The hit
/// faces left over form clusters greedily as in [`clusters_greedy`].
fn clusters(graph: &FaceGraph, values: &[f64], r: f64, sigma: f64) -> Vec<Cluster> {
    /// Spacing of the seeds, in units of `r`: about 30% fewer clusters than the greedy tiling
    /// at a similar error (see `docs/performance.md`).
    const SPACING: f64 = 1.2;
    /// Relaxation steps.
    const STEPS: usize = 1;
    if r <= 0.0 {
        return clusters_greedy(graph, values, r, &[]);
    }
    let (centroids, normals) = (&graph.centroids, &graph.normals);
    let order = seed_order(graph, values, r);
    // Greedy seeds at least SPACING * r apart.
    let mut covered = vec![false; values.len()];
    let mut search = FaceDijkstra::new(graph);
    let mut seeds = Vec::new();
    for &s in &order {
        if covered[s as usize] {
            continue;
        }
        search.run(s, SPACING * r);
        for &c in &search.reached {
            covered[c as usize] = true;
        }
        seeds.push(s);
    }
    drop(covered);
    let reach = 2.0 * SPACING * r;
    for _ in 0..STEPS {
        let (label, _) = nearest_seeds(graph, &seeds, reach);
        let mut sum = vec![(DVec3::ZERO, 0usize); seeds.len()];
        for &f in &order {
            let l = label[f as usize];
            if l != u32::MAX {
                sum[l as usize].0 += centroids[f as usize];
                sum[l as usize].1 += 1;
            }
        }
        let mut best = vec![(f64::INFINITY, u32::MAX); seeds.len()];
        for &f in &order {
            let l = label[f as usize];
            if l != u32::MAX {
                let (m, k) = sum[l as usize];
                let d = centroids[f as usize].distance_squared(m / k as f64);
                let b = &mut best[l as usize];
                if d < b.0 || (d == b.0 && f < b.1) {
                    *b = (d, f);
                }
            }
        }
        for (s, b) in seeds.iter_mut().zip(&best) {
            if b.1 != u32::MAX {
                *s = b.1;
            }
        }
        seeds.sort_unstable();
        seeds.dedup();
    }
    let (label, dist) = nearest_seeds(graph, &seeds, (2.0 * r).min(MAX_MEMBER_SIGMAS * sigma));
    let mut out: Vec<Cluster> = seeds
        .iter()
        .map(|&seed| Cluster {
            seed,
            faces: Vec::new(),
            reach: 0.0,
            members: Sources::default(),
        })
        .collect();
    let mut assigned = vec![false; values.len()];
    for &f in &order {
        let (l, c) = (label[f as usize], f as usize);
        if l != u32::MAX {
            let s = seeds[l as usize] as usize;
            let n = normals[s];
            if normals[c].dot(n) < MIN_NORMAL_COSINE {
                continue;
            }
            let v = centroids[c] - centroids[s];
            let cluster = &mut out[l as usize];
            cluster
                .members
                .push((v - n * v.dot(n)).to_array(), values[c]);
            cluster.faces.push(f);
            cluster.reach = cluster.reach.max(dist[c]);
            assigned[c] = true;
        }
    }
    out.retain(|c| !c.members.is_empty());
    out.extend(clusters_greedy(graph, values, r, &assigned));
    out
}

/// Bytes of searches one [`GeodesicKernel`] keeps at most (12 per face a search reaches); the
/// searches that do not fit are made again by each map.
const SEARCH_CACHE_BYTES: usize = 1 << 30;

/// A cluster of the per-mesh partition: its seed, its faces with their offsets from the seed in
/// the seed's tangent frame `(e1, e2)` (as `[x, y, 0]`), and how far its search reaches: the
/// cut-off plus its farthest member's distance from the seed (members summed one by one are
/// each cut at their own distance).
struct Cell {
    seed: u32,
    radius: f64,
    faces: Vec<u32>,
    points: Vec<[f64; 3]>,
    frame: [DVec3; 2],
}

/// The faces within a cell's search radius of its seed, each with its offset `u` in the seed's
/// tangent frame, scaled to the geodesic distance (`|u| = d(seed, f)`).
#[derive(Clone)]
struct Reached {
    faces: Vec<u32>,
    offsets: Vec<[f32; 2]>,
}

/// What geodesic HCD needs that does not depend on the hits, built once per mesh and kernel:
/// the face graph with its unfolding steps, the partition of all faces into clusters (the
/// relaxed tiling of [`clusters`] with every face a source) and, filled by the maps after the
/// first as they need them, each cluster's search (up to [`SEARCH_CACHE_BYTES`]). A map's
/// clusters are the partition's, restricted to its hit faces, so every map of the mesh reuses
/// the same searches. `Sync`, so maps of one mesh may be built in parallel.
pub(crate) struct GeodesicKernel<'a> {
    graph: FaceGraph<'a>,
    orders: ExpansionOrders,
    sigma_length: f64,
    cutoff: f64,
    cells: Vec<Cell>,
    searches: Vec<OnceLock<Reached>>,
    cached_bytes: AtomicUsize,
    /// Maps begun.
    maps: AtomicUsize,
    /// Built for one map ([`GeodesicKernel::for_one_map`]): searches reach only what that map
    /// needs (plus `one_map_margin`, in mesh units) and none is kept.
    one_map: bool,
    one_map_margin: f64,
}

/// Relative margin on the radius of a search that reaches only what its map needs: the offsets
/// the sums read are single precision, so a face counts as within the cut-off up to a relative
/// 1e-7 beyond it.
const ONE_MAP_RADIUS_MARGIN: f64 = 1e-6;

/// The margin beyond that, in steps of the mesh's longest link (centroid to edge midpoint to
/// centroid): a step lowers the unfolded distance by at most its length, so a face that the
/// cell's longer search reaches within the cut-off only from beyond the margin needs a path
/// that comes back by more than that many such steps. Without the margin, 396 faces of
/// igea_loop1's VCS map differ from the longer searches' (by 1.1e-3 of the peak at most); with
/// it, none there nor on the 8 real 40k-face fields.
const ONE_MAP_MARGIN_STEPS: f64 = 2.0;

impl<'a> GeodesicKernel<'a> {
    /// The kernel of Eq. 9 with sigma = `sigma_length`, `cutoff` and the cluster scale
    /// `merge_radius`, all in mesh units.
    pub(crate) fn new(
        mesh: &'a Mesh,
        topology: &'a Topology,
        sigma_length: f64,
        cutoff: f64,
        merge_radius: f64,
    ) -> Self {
        let graph = FaceGraph::new(mesh, topology);
        let every_face = vec![1.0; mesh.faces.len()];
        let cells: Vec<Cell> = clusters(&graph, &every_face, merge_radius, sigma_length)
            .into_par_iter()
            .map(|cl| {
                let n = graph.normals[cl.seed as usize];
                let e1 = n.any_orthonormal_vector();
                let e2 = n.cross(e1);
                let points = cl
                    .members
                    .points()
                    .iter()
                    .map(|&p| {
                        let p = DVec3::from_array(p);
                        [p.dot(e1), p.dot(e2), 0.0]
                    })
                    .collect();
                Cell {
                    seed: cl.seed,
                    radius: cutoff + cl.reach,
                    faces: cl.faces,
                    points,
                    frame: [e1, e2],
                }
            })
            .collect();
        let searches = cells.iter().map(|_| OnceLock::new()).collect();
        GeodesicKernel {
            graph,
            orders: ExpansionOrders::new(),
            sigma_length,
            cutoff,
            cells,
            searches,
            cached_bytes: AtomicUsize::new(0),
            maps: AtomicUsize::new(0),
            one_map: false,
            one_map_margin: 0.0,
        }
    }

    /// This kernel for a single map (a lone `diffuse`): each cluster's search reaches only as
    /// far as that map's sums read, the cut-off for a cluster summed by its expansion and the
    /// cut-off plus its farthest hit member's tangent offset for one summed member by member,
    /// rather than the cut-off plus the farthest member of the whole cell, which serves every
    /// map of the mesh when searches are kept. Faces the shorter search settles get the same
    /// distances as in the longer one (a face's distance is final once settled, and faces are
    /// settled in the same order up to the shorter radius); what it misses is a face that the
    /// longer search reaches within the cut-off only through faces beyond it (the unfolded
    /// metric is not exactly monotone along a path).
    pub(crate) fn for_one_map(mut self) -> Self {
        let longest = self
            .graph
            .links
            .par_iter()
            .map(|l| f64::from(l.to_mid) + f64::from(l.from_mid))
            .filter(|d| d.is_finite())
            .reduce(|| 0.0, f64::max);
        self.one_map = true;
        self.one_map_margin = ONE_MAP_MARGIN_STEPS * longest;
        self
    }

    /// The search from cell `k`'s seed to `radius`, made with `search`; with `keep` (only with
    /// the cell's own radius), kept while the cache has room.
    fn search(
        &self,
        k: usize,
        search: &mut FaceDijkstra,
        radius: f64,
        keep: bool,
    ) -> Cow<'_, Reached> {
        let cell = &self.cells[k];
        let (centroids, [e1, e2]) = (&self.graph.centroids, cell.frame);
        let cs = centroids[cell.seed as usize];
        search.run(cell.seed, radius);
        let offsets = search
            .reached_distances()
            .map(|(f, d)| {
                let v = centroids[f as usize] - cs;
                let t = DVec2::new(v.dot(e1), v.dot(e2));
                let len = t.length();
                // Straight above or below the seed (the other side of a thin part): any
                // direction, at the right distance.
                let u = if len > 0.0 {
                    t * (d / len)
                } else {
                    DVec2::new(d, 0.0)
                };
                [u.x as f32, u.y as f32]
            })
            .collect();
        let reached = Reached {
            faces: search.reached.clone(),
            offsets,
        };
        let bytes = reached.faces.len() * 12;
        if !keep {
            return Cow::Owned(reached);
        }
        if self.cached_bytes.fetch_add(bytes, Ordering::Relaxed) + bytes > SEARCH_CACHE_BYTES {
            self.cached_bytes.fetch_sub(bytes, Ordering::Relaxed);
            return Cow::Owned(reached);
        }
        let mut ours = false;
        let kept = self.searches[k].get_or_init(|| {
            ours = true;
            reached
        });
        if !ours {
            // Another thread kept the same search meanwhile: count its bytes once.
            self.cached_bytes.fetch_sub(bytes, Ordering::Relaxed);
        }
        Cow::Borrowed(kept)
    }

    /// Eq. 9 along the surface: `S_diff(f) = sum_c S_raw(c) exp(-d_G(c, f)^2 / (2 sigma^2))`
    /// for `d_G <= cutoff`, over the partition's clusters restricted to the hit faces. Clusters
    /// with more than [`EXPANSION_MIN_MEMBERS`] hit faces use the expansion, cut where the
    /// seed's distance passes `cutoff`; smaller ones sum member by member, each member cut at
    /// its own distance. The result does not depend on the number of threads, nor on which
    /// searches were kept. `progress(summed, clusters)` is called after each batch of clusters.
    pub(crate) fn diffuse(&self, values: &[f64], progress: &dyn Fn(u64, u64)) -> Vec<f64> {
        let (sigma, cutoff) = (self.sigma_length, self.cutoff);
        let nf = values.len();
        // A single map gains nothing from kept searches: the first keeps none.
        let keep = self.maps.fetch_add(1, Ordering::Relaxed) > 0 && !self.one_map;
        let hit = |f: u32| {
            let v = values.get(f as usize).copied().unwrap_or(0.0);
            (v.is_finite() && v > 0.0).then_some(v)
        };
        // === The map's clusters: the partition's cells, restricted to the hit faces
        let clusters: Vec<(usize, Sources)> = self
            .cells
            .par_iter()
            .enumerate()
            .filter_map(|(k, cell)| {
                let mut members = Sources::default();
                for (&f, &p) in cell.faces.iter().zip(&cell.points) {
                    if let Some(v) = hit(f) {
                        members.push(p, v);
                    }
                }
                (!members.is_empty()).then_some((k, members))
            })
            .collect();
        let inv2s2 = 1.0 / (2.0 * sigma * sigma);
        let cut2 = cutoff * cutoff;
        // The degrees of [`expansion_order`] hold for targets within 3 sigma of the seed (the
        // paper's cut-off); with a longer cut-off every cluster is summed member by member.
        let may_expand = cutoff <= REACH_SIGMAS * sigma * (1.0 + 1e-9);
        let expands = |members: &Sources| may_expand && members.len() > EXPANSION_MIN_MEMBERS;
        // How far cell `k`'s search must reach for `members`: the cell's radius, or, for a
        // kernel built for one map, only as far as this map's sums read.
        let radius = |k: usize, members: &Sources| {
            let full = self.cells[k].radius;
            if !self.one_map {
                return full;
            }
            let reach = if expands(members) {
                0.0
            } else {
                members.radius()
            };
            ((cutoff + reach) * (1.0 + ONE_MAP_RADIUS_MARGIN) + self.one_map_margin).min(full)
        };
        let evaluate = |members: &Sources, reached: &Reached| -> Vec<(u32, f64)> {
            let within = reached.faces.iter().zip(&reached.offsets);
            let mut part = Vec::with_capacity(reached.faces.len());
            if expands(members) {
                // One Taylor expansion instead of a sum over members, evaluated where the seed's
                // distance is within the cut-off.
                let order = self.orders.order(members.radius() / sigma);
                let expansion =
                    members.tangent_expansion([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], sigma, order);
                let (faces, offsets): (Vec<u32>, Vec<DVec2>) = within
                    .map(|(&f, u)| (f, DVec2::new(u[0] as f64, u[1] as f64)))
                    .filter(|(_, u)| u.length_squared() <= cut2)
                    .unzip();
                let mut sums = vec![0.0; faces.len()];
                expansion.eval_many(&offsets, &mut sums);
                part.extend(faces.into_iter().zip(sums).filter(|&(_, acc)| acc > 0.0));
            } else {
                for (&f, u) in within {
                    let acc = members.kernel_sum([u[0] as f64, u[1] as f64, 0.0], inv2s2, cut2);
                    if acc > 0.0 {
                        part.push((f, acc));
                    }
                }
            }
            part
        };
        // === Sums, in chunks of clusters in parallel; their sparse results are added in
        // cluster order, so the sum is the same for any number of threads.
        let mut out = vec![0.0f64; nf];
        // One search buffer per worker thread, made when a search is not kept.
        let searchers: Vec<Mutex<Option<FaceDijkstra>>> = (0..rayon::current_num_threads().max(1))
            .map(|_| Mutex::new(None))
            .collect();
        let mut summed = 0u64;
        for chunk in clusters.chunks(256) {
            let parts: Vec<Vec<(u32, f64)>> = chunk
                .par_iter()
                .map(|(k, members)| {
                    let reached = match self.searches[*k].get() {
                        Some(kept) => Cow::Borrowed(kept),
                        None => {
                            let slot = rayon::current_thread_index().unwrap_or(0) % searchers.len();
                            let mut guard = searchers[slot]
                                .lock()
                                .unwrap_or_else(|poisoned| poisoned.into_inner());
                            let search =
                                guard.get_or_insert_with(|| FaceDijkstra::new(&self.graph));
                            self.search(*k, search, radius(*k, members), keep)
                        }
                    };
                    evaluate(members, &reached)
                })
                .collect();
            add_parts(&mut out, parts);
            summed += chunk.len() as u64;
            progress(summed, clusters.len() as u64);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_mesh::procedural;

    #[test]
    fn expansion_order_meets_its_tolerance() {
        assert_eq!(expansion_order(0.5), 8);
        let table = ExpansionOrders::new();
        assert!(expansion_order(MAX_MEMBER_SIGMAS) < MAX_EXPANSION_ORDER);
        for i in 0..=150 {
            let delta = i as f64 / 100.0;
            let p = table.order(delta);
            assert!(
                expansion_bound(p, delta) <= EXPANSION_TOLERANCE,
                "{delta}: {p}"
            );
            assert!(p <= expansion_order(delta) + 1, "{delta}: {p}");
        }
        assert!(expansion_order(0.75) <= 11 && expansion_order(0.25) <= 6);
        assert!(expansion_order(1.0) > expansion_order(0.75));
    }

    /// Every hit face is in exactly one cluster, within `2 r` (and [`MAX_MEMBER_SIGMAS`]) of
    /// its seed in the seed's tangent plane, on the seed's side of creases; the relaxed
    /// tiling needs fewer clusters than the greedy one.
    #[test]
    fn clusters_cover_every_hit_once() {
        let mut mesh = procedural::demo_scene();
        mesh.append(&procedural::icosphere(0.4, 5));
        let topo = Topology::build(&mesh);
        let graph = FaceGraph::new(&mesh, &topo);
        let nf = mesh.faces.len();
        let values: Vec<f64> = (0..nf).map(|f| (f % 4) as f64).collect();
        let sigma = 0.02 * mesh.aabb_diagonal() as f64;
        let r = 0.5 * sigma;
        let relaxed = clusters(&graph, &values, r, sigma);
        let greedy = clusters_greedy(&graph, &values, r, &[]);
        let count = |cl: &[Cluster]| cl.iter().map(|c| c.members.len()).sum::<usize>();
        let hits = values.iter().filter(|&&v| v > 0.0).count();
        assert_eq!(count(&relaxed), hits);
        assert_eq!(count(&greedy), hits);
        for c in &relaxed {
            assert!(c.members.radius() <= (2.0 * r).min(MAX_MEMBER_SIGMAS * sigma) * (1.0 + 1e-9));
        }
        println!(
            "{} relaxed clusters, {} greedy",
            relaxed.len(),
            greedy.len()
        );
        assert!(relaxed.len() < greedy.len());
    }

    /// The demo scene with hits of 0 to 4 on its faces, and sigma 0.02 of its diagonal.
    fn demo_with_hits() -> (Mesh, Topology, Vec<f64>, f64) {
        let mesh = procedural::demo_scene();
        let topo = Topology::build(&mesh);
        let values: Vec<f64> = (0..mesh.faces.len())
            .map(|f| ((f * 7) % 5) as f64)
            .collect();
        let sigma = 0.02 * mesh.aabb_diagonal() as f64;
        (mesh, topo, values, sigma)
    }

    #[test]
    fn geodesic_does_not_depend_on_the_thread_count() {
        let (mesh, topo, values, sigma) = demo_with_hits();
        let run = |threads: usize| {
            let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(threads).build() else {
                panic!("no thread pool");
            };
            pool.install(|| {
                GeodesicKernel::new(&mesh, &topo, sigma, 3.0 * sigma, 0.5 * sigma)
                    .diffuse(&values, &|_, _| {})
            })
        };
        let one = run(1);
        assert!(one.iter().any(|&v| v > 0.0));
        assert_eq!(one, run(2));
        assert_eq!(one, run(3));
    }

    /// The first map keeps no search, the next keep them, and all three give the same map.
    #[test]
    fn kept_searches_give_the_same_maps() {
        let (mesh, topo, values, sigma) = demo_with_hits();
        let kernel = GeodesicKernel::new(&mesh, &topo, sigma, 3.0 * sigma, 0.5 * sigma);
        let kept = || kernel.cached_bytes.load(Ordering::Relaxed);
        let first = kernel.diffuse(&values, &|_, _| {});
        assert_eq!(kept(), 0);
        let second = kernel.diffuse(&values, &|_, _| {});
        let after_second = kept();
        assert!(after_second > 0);
        let third = kernel.diffuse(&values, &|_, _| {});
        assert_eq!(kept(), after_second, "the third map searches nothing new");
        assert!(first.iter().any(|&v| v > 0.0));
        assert_eq!(first, second);
        assert_eq!(first, third);
    }

    #[test]
    fn clustering_error_is_bounded_on_a_sphere() {
        // Dense hits (every face of a cap) on a sphere of diameter 2 (sigma = 0.02 * diag ~ 0.07,
        // so the curvature is strong at the kernel's scale): clusters of 0.5 sigma vs one search per
        // hit face.
        let m = procedural::icosphere(1.0, 5);
        let t = Topology::build(&m);
        let c = m.face_centroids();
        let hits: Vec<f64> = c
            .iter()
            .enumerate()
            .map(|(f, p)| if p.z > 0.8 { 1.0 + (f % 3) as f64 } else { 0.0 })
            .collect();
        let sigma = 0.02 * m.aabb_diagonal() as f64;
        let diffuse = |merge: f64| {
            GeodesicKernel::new(&m, &t, sigma, 3.0 * sigma, merge * sigma)
                .diffuse(&hits, &|_, _| {})
        };
        let (exact, fast) = (diffuse(0.0), diffuse(0.5));
        let peak = exact.iter().cloned().fold(0.0, f64::max);
        let worst = exact
            .iter()
            .zip(&fast)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
            / peak;
        assert!(worst < 0.03, "max error {worst} of the peak");
        assert!(meshgaze_metrics::cc(&exact, &fast).unwrap_or(f64::NAN) > 0.999);
    }
}
