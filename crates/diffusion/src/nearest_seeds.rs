//! The nearest seed of every face: a multi-source Dijkstra over the face graph's lengths
//! (centroid -> edge midpoint -> centroid), the partition step of [`crate::geodesic`].
//!
//! The distances are searched in parallel, one search per group of seeds, and each face takes
//! the least. That is exact: a face's distance is the least float-summed length of a path from a
//! seed (rounding is monotone, so a shorter prefix never gives a longer path), whichever
//! search finds it. Labels are then read off the distances. A single search settles faces in
//! the order of (distance, face) and labels a face after the first settled neighbour whose
//! step gives exactly its distance. So each face's parent is that neighbour, the one with the
//! least (distance, face) among its tight neighbours. Following parents up to a seed gives the
//! labels of the single search, ties included, for any number of groups.

use rayon::prelude::*;

use crate::face_graph::{FaceGraph, SearchQueue};

/// No face, or no seed: beyond the limit of every seed.
const NONE: u32 = u32::MAX;

/// Each face's nearest seed within `limit` (its index in `seeds`) and that distance, by face:
/// `u32::MAX` and infinity beyond. A face listed twice in `seeds` keeps its last index.
pub(crate) fn nearest_seeds(graph: &FaceGraph, seeds: &[u32], limit: f64) -> (Vec<u32>, Vec<f64>) {
    nearest_seeds_in(graph, seeds, limit, rayon::current_num_threads())
}

/// [`nearest_seeds`] with the seeds in `groups` searches.
fn nearest_seeds_in(
    graph: &FaceGraph,
    seeds: &[u32],
    limit: f64,
    groups: usize,
) -> (Vec<u32>, Vec<f64>) {
    let n = graph.centroids.len();
    // === Distances: one search per group of seeds (contiguous in the search layout)
    let mut at: Vec<u32> = seeds.iter().map(|&s| graph.position[s as usize]).collect();
    at.sort_unstable();
    at.dedup();
    let per = at.len().div_ceil(groups.max(1)).max(1);
    let dist = at
        .par_chunks(per)
        .map(|group| distances(graph, group, limit))
        .reduce_with(|mut a, b| {
            a.iter_mut().zip(&b).for_each(|(x, &y)| *x = x.min(y));
            a
        })
        .unwrap_or_else(|| vec![f64::INFINITY; n]);
    // === Parents: the first settled tight neighbour
    let mut seed_of = vec![NONE; n];
    for (k, &s) in seeds.iter().enumerate() {
        seed_of[graph.position[s as usize] as usize] = k as u32;
    }
    let mut up: Vec<u32> = (0..n)
        .into_par_iter()
        .map(|j| {
            if seed_of[j] != NONE {
                j as u32
            } else if dist[j].is_finite() {
                parent(graph, &dist, j)
            } else {
                NONE
            }
        })
        .collect();
    // === Labels: parents followed up to the seeds, by pointer doubling
    loop {
        let next: Vec<u32> = up
            .par_iter()
            .map(|&p| if p == NONE { p } else { up[p as usize] })
            .collect();
        if next == up {
            break;
        }
        up = next;
    }
    // Back to face order.
    graph
        .position
        .par_iter()
        .map(|&i| {
            let i = i as usize;
            let root = up[i];
            let label = if root == NONE {
                NONE
            } else {
                seed_of[root as usize]
            };
            (label, dist[i])
        })
        .unzip()
}

/// Distances (by position) within `limit` from the seeds at positions `from`.
fn distances(graph: &FaceGraph, from: &[u32], limit: f64) -> Vec<f64> {
    let n = graph.centroids.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut done = vec![false; n];
    let mut queue = SearchQueue::default();
    for &i in from {
        dist[i as usize] = 0.0;
        queue.push(0.0, graph.order[i as usize], i);
    }
    while let Some((d, _, i)) = queue.pop() {
        let i = i as usize;
        if done[i] || d > dist[i] {
            continue;
        }
        done[i] = true;
        let d = dist[i];
        let (next, links) = graph.links_at(i);
        for (&j, link) in next.iter().zip(links) {
            let j = j as usize;
            let nd = step(d, link);
            if nd <= limit && nd < dist[j] {
                dist[j] = nd;
                queue.push(nd, graph.order[j], j as u32);
                graph.prefetch(j);
            }
        }
    }
    dist
}

/// The length of a path of length `d` continued across `link`, summed as the searches sum it.
#[inline]
fn step(d: f64, link: &crate::face_graph::Link) -> f64 {
    d + link.to_mid as f64 + link.from_mid as f64
}

/// The neighbour of the (reached, not seed) face at position `j` that a single search labels
/// it from: of the neighbours whose step gives exactly `dist[j]`, the one with the least
/// (distance, face). The face graph is symmetric, so the steps into `j` are found from `j`'s
/// own neighbours.
fn parent(graph: &FaceGraph, dist: &[f64], j: usize) -> u32 {
    let mut best = (f64::INFINITY, NONE, NONE);
    for &i in graph.links_at(j).0 {
        let d = dist[i as usize];
        let (next, links) = graph.links_at(i as usize);
        let tight = next
            .iter()
            .zip(links)
            .any(|(&k, link)| k as usize == j && step(d, link) == dist[j]);
        let key = (d, graph.order[i as usize], i);
        if tight && (key.0, key.1) < (best.0, best.1) {
            best = key;
        }
    }
    best.2
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_mesh::{procedural, Mesh, Topology};

    /// The single search the parallel one replaces: labels set as faces are settled.
    fn reference(graph: &FaceGraph, seeds: &[u32], limit: f64) -> (Vec<u32>, Vec<f64>) {
        let n = graph.centroids.len();
        let mut label = vec![NONE; n];
        let mut dist = vec![f64::INFINITY; n];
        let mut queue = SearchQueue::default();
        for (k, &s) in seeds.iter().enumerate() {
            let i = graph.position[s as usize] as usize;
            label[i] = k as u32;
            dist[i] = 0.0;
            queue.push(0.0, s, i as u32);
        }
        let mut done = vec![false; n];
        while let Some((d, _, i)) = queue.pop() {
            let i = i as usize;
            if done[i] || d > dist[i] {
                continue;
            }
            done[i] = true;
            let d = dist[i];
            let (next, links) = graph.links_at(i);
            for (&j, link) in next.iter().zip(links) {
                let j = j as usize;
                let nd = step(d, link);
                if nd <= limit && nd < dist[j] {
                    dist[j] = nd;
                    label[j] = label[i];
                    queue.push(nd, graph.order[j], j as u32);
                }
            }
        }
        graph
            .position
            .iter()
            .map(|&i| (label[i as usize], dist[i as usize]))
            .unzip()
    }

    fn check(mesh: &Mesh, seeds: &[u32], limit: f64) {
        let topo = Topology::build(mesh);
        let graph = FaceGraph::new(mesh, &topo);
        let (want_label, want_dist) = reference(&graph, seeds, limit);
        assert!(want_dist.iter().any(|d| d.is_finite()) || seeds.is_empty());
        for groups in [1, 2, 3, 7, seeds.len() + 5] {
            let (label, dist) = nearest_seeds_in(&graph, seeds, limit, groups);
            let differ = (0..label.len())
                .filter(|&f| {
                    label[f] != want_label[f] || dist[f].to_bits() != want_dist[f].to_bits()
                })
                .count();
            assert_eq!(differ, 0, "{groups} groups: faces unlike the single search");
        }
    }

    /// A regular grid, whose faces lie at equal distances from many seeds, and a sphere: the
    /// labels and distances of any number of groups are those of the single search, bit for
    /// bit.
    #[test]
    fn groups_give_the_single_search() {
        let grid = procedural::grid_plane(1.0, 40);
        let nf = grid.faces.len() as u32;
        let seeds: Vec<u32> = (0..nf).step_by(97).collect();
        check(&grid, &seeds, f64::INFINITY);
        check(&grid, &seeds, 0.1);
        // Seeds out of order and repeated: the last index of a face wins.
        let mut shuffled: Vec<u32> = seeds.iter().rev().copied().collect();
        shuffled.push(seeds[3]);
        check(&grid, &shuffled, 0.2);
        let sphere = procedural::icosphere(1.0, 4);
        let nf = sphere.faces.len() as u32;
        let seeds: Vec<u32> = (0..nf).step_by(131).collect();
        check(&sphere, &seeds, 0.5);
        check(&sphere, &[], 1.0);
    }

    /// A grid whose faces are all doubled (each face twice, with the same corners): every face
    /// is exactly as far from a seed as from the seed's copy, so every label is a tie, and each
    /// is still the single search's.
    #[test]
    fn ties_between_seeds_are_broken_as_the_single_search_does() {
        let mut grid = procedural::grid_plane(1.0, 12);
        let nf = grid.faces.len() as u32;
        let copy = grid.faces.clone();
        grid.faces.extend(copy);
        let topo = Topology::build(&grid);
        let graph = FaceGraph::new(&grid, &topo);
        let seeds = [5, 5 + nf, 200 + nf, 200];
        let one = |s: u32| reference(&graph, &[s], f64::INFINITY).1;
        let (a, b) = (one(seeds[0]), one(seeds[1]));
        let ties = a.iter().zip(&b).filter(|(x, y)| x == y).count();
        // All but the two seeds themselves.
        assert_eq!(ties, grid.faces.len() - 2);
        let (want_label, want_dist) = reference(&graph, &seeds, f64::INFINITY);
        for k in 0..seeds.len() as u32 {
            assert!(want_label.contains(&k), "seed {k} labels some face");
        }
        for groups in [1, 2, 4] {
            let (label, dist) = nearest_seeds_in(&graph, &seeds, f64::INFINITY, groups);
            let differ = (0..label.len())
                .filter(|&f| label[f] != want_label[f] || dist[f] != want_dist[f])
                .count();
            assert_eq!(differ, 0, "{groups} groups: faces unlike the single search");
        }
    }
}
