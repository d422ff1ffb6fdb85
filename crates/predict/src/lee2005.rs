//! Mesh saliency of Lee, Varshney and Jacobs (SIGGRAPH 2005). With C the mean curvature
//! ([`crate::curvature::mean_curvature`], absolute) and
//! G(C, v, s) = sum_{x in N(v, 2s)} C(x) exp(-|x - v|^2 / 2s^2) / sum_{x in N(v, 2s)} exp(...)
//! its Gaussian-weighted average over the vertices within 2s (Eq. 1), the saliency at scale s_i
//! is S_i(v) = |G(C, v, s_i) - G(C, v, 2 s_i)| (Eq. 2), at s_i = i * eps for i = 2..6 and eps =
//! 0.3% of the bounding-box diagonal. Each S_i is scaled to [0, 1] and multiplied by
//! (M_i - m_i)^2, with M_i its global maximum and m_i the mean of its other local maxima over
//! the 1-ring (Itti's non-linear normalization, Section 3), and the scales are summed. Boundary
//! vertices, where the mean curvature is undefined, take no part in the averages.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use meshgaze_mesh::{Mesh, Topology};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::curvature::{boundary_vertices, mean_curvature};

/// Lee 2005's scales: s_i = i * `epsilon` (fraction of the bounding-box diagonal) for i in
/// `scales`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Lee2005Params {
    /// eps, a fraction of the bounding-box diagonal (the paper's 0.3%).
    pub epsilon: f64,
    /// The multiples of eps (the paper's 2..6).
    pub scales: Vec<u32>,
}

impl Default for Lee2005Params {
    fn default() -> Self {
        Lee2005Params {
            epsilon: 0.003,
            scales: vec![2, 3, 4, 5, 6],
        }
    }
}

impl Lee2005Params {
    /// Checks the scales, naming the bad one: eps in (0, 1], at least one multiple, each >= 1.
    pub fn check(&self) -> Result<(), String> {
        if !(self.epsilon.is_finite() && self.epsilon > 0.0 && self.epsilon <= 1.0) {
            return Err(format!(
                "epsilon must be in (0, 1] of the diagonal, not {}",
                self.epsilon
            ));
        }
        if self.scales.is_empty() || self.scales.contains(&0) {
            return Err(format!(
                "scales must be multiples of epsilon >= 1, not {:?}",
                self.scales
            ));
        }
        Ok(())
    }
}

/// The Gaussian-weighted averages of `values` over the vertices within 2 `sigma` and within
/// 4 `sigma` of each vertex (G at sigma and at 2 sigma, Eq. 1), in one neighbour search each.
/// Vertices marked in `skip` (a boundary, where the curvature is undefined) take no part.
pub(crate) fn gaussian_averages(
    mesh: &Mesh,
    tree: &ImmutableKdTree<f32, 3>,
    values: &[f64],
    skip: &[bool],
    sigma: f64,
) -> (Vec<f64>, Vec<f64>) {
    let reach = (4.0 * sigma) as f32;
    mesh.positions
        .par_iter()
        .map(|p| {
            let near = tree.within_unsorted::<SquaredEuclidean>(&p.to_array(), reach * reach);
            let (mut a, mut wa, mut b, mut wb) = (0.0, 0.0, 0.0, 0.0);
            for n in near.iter().filter(|n| !skip[n.item as usize]) {
                let d2 = n.distance as f64;
                let c = values[n.item as usize];
                if d2 <= 4.0 * sigma * sigma {
                    let w = (-d2 / (2.0 * sigma * sigma)).exp();
                    a += w * c;
                    wa += w;
                }
                let w = (-d2 / (8.0 * sigma * sigma)).exp();
                b += w * c;
                wb += w;
            }
            let avg = |s: f64, w: f64| if w > 0.0 { s / w } else { 0.0 };
            (avg(a, wa), avg(b, wb))
        })
        .unzip()
}

/// Itti's non-linear normalization of one scale's map: scaled to [0, 1], then multiplied by
/// (global max - mean of the other local maxima over the 1-ring)^2, which favours a map with
/// few strong peaks over one with many similar ones.
fn normalize_scale(s: &[f64], topology: &Topology) -> Vec<f64> {
    let max = s.iter().copied().fold(0.0f64, f64::max);
    if max.is_nan() || max <= 0.0 {
        return vec![0.0; s.len()];
    }
    let unit: Vec<f64> = s.iter().map(|v| v / max).collect();
    let ring = &topology.vertex_neighbors;
    let peaks: Vec<f64> = (0..unit.len())
        .filter(|&v| {
            let r = ring.row(v);
            // A flat stretch of zeros (no curvature change) holds no peak.
            unit[v] > 0.0 && !r.is_empty() && r.iter().all(|&u| unit[u as usize] <= unit[v])
        })
        .map(|v| unit[v])
        .collect();
    // The global maximum (1) is left out of the mean of the local maxima.
    let others: Vec<f64> = peaks.iter().copied().filter(|&p| p < 1.0).collect();
    let mean = if others.is_empty() {
        0.0
    } else {
        others.iter().sum::<f64>() / others.len() as f64
    };
    let gain = (1.0 - mean).powi(2);
    unit.iter().map(|v| v * gain).collect()
}

/// Lee 2005 mesh saliency per vertex (not yet normalized; [`crate::predict`] scales it to
/// [0, 1]).
pub fn lee2005(mesh: &Mesh, topology: &Topology, params: &Lee2005Params) -> Vec<f64> {
    let n = mesh.positions.len();
    let mut total = vec![0.0; n];
    if n == 0 {
        return total;
    }
    let curvature = mean_curvature(mesh);
    let boundary = boundary_vertices(mesh);
    let points: Vec<[f32; 3]> = mesh.positions.iter().map(|p| p.to_array()).collect();
    let tree: ImmutableKdTree<f32, 3> = ImmutableKdTree::new_from_slice(&points);
    let eps = params.epsilon * mesh.aabb_diagonal() as f64;
    for &i in &params.scales {
        let sigma = i as f64 * eps;
        let (fine, coarse) = gaussian_averages(mesh, &tree, &curvature, &boundary, sigma);
        let s: Vec<f64> = fine
            .iter()
            .zip(&coarse)
            .map(|(a, b)| (a - b).abs())
            .collect();
        for (t, v) in total.iter_mut().zip(normalize_scale(&s, topology)) {
            *t += v;
        }
    }
    total
}
