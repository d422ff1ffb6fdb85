//! The Euclidean baseline: Eq. 9 with straight-line distances between face centroids, cut at
//! the same 3 sigma, through a k-d tree. It ignores the surface, so it leaks across gaps: that is
//! the point of the ablation.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use meshgaze_mesh::Mesh;
use rayon::prelude::*;

/// `S_diff(f) = sum_c S_raw(c) exp(-|x_c - x_f|^2 / (2 sigma^2))` over `|x_c - x_f| <= cutoff`.
/// Evaluated per target face over the hit faces near it, so the result is independent of the
/// thread count.
pub fn euclidean_diffuse(mesh: &Mesh, values: &[f64], sigma: f64, cutoff: f64) -> Vec<f64> {
    let centroids = mesh.face_centroids();
    let sources: Vec<usize> = (0..values.len()).filter(|&f| values[f] > 0.0).collect();
    if sources.is_empty() {
        return vec![0.0; values.len()];
    }
    let points: Vec<[f32; 3]> = sources.iter().map(|&f| centroids[f].to_array()).collect();
    let tree: ImmutableKdTree<f32, 3> = ImmutableKdTree::new_from_slice(&points);
    let inv2s2 = 1.0 / (2.0 * sigma * sigma);
    let cut2 = (cutoff * cutoff) as f32;
    (0..values.len())
        .into_par_iter()
        .map(|f| {
            let x = centroids[f].to_array();
            let mut near: Vec<_> = tree.within_unsorted::<SquaredEuclidean>(&x, cut2);
            // Sum in a fixed order for reproducibility.
            near.sort_unstable_by_key(|n| n.item);
            near.iter()
                .filter(|n| n.distance <= cut2)
                .map(|n| values[sources[n.item as usize]] * (-(n.distance as f64) * inv2s2).exp())
                .sum()
        })
        .collect()
}
