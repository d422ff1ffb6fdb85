//! The Euclidean baseline: Eq. 9 with straight-line distances between face centroids, cut at
//! the same 3 sigma, through a k-d tree. It ignores the surface, so it leaks across gaps: that is
//! the point of the ablation.
//!
//! Hit faces are grouped by cells of a grid of side sigma / 2; one k-d tree query per cell (the
//! cutoff plus the cell's half diagonal) finds every face any member can reach, and the kernel
//! is then summed exactly per (face, member) pair. No approximation is involved.

use std::collections::BTreeMap;

use glam::DVec3;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use meshgaze_mesh::Mesh;

use crate::kernel::{add_parts, Sources};
use rayon::prelude::*;

/// `S_diff(f) = sum_c S_raw(c) exp(-|x_c - x_f|^2 / (2 sigma^2))` over `|x_c - x_f| <= cutoff`.
/// The result does not depend on the number of threads.
pub fn euclidean_diffuse(mesh: &Mesh, values: &[f64], sigma: f64, cutoff: f64) -> Vec<f64> {
    let nf = values.len();
    let centroids: Vec<DVec3> = mesh.face_centroids().iter().map(|c| c.as_dvec3()).collect();
    let h = 0.5 * sigma;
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
    let inv2s2 = 1.0 / (2.0 * sigma * sigma);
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
