//! The support of the solve: the faces near enough to a hit for heat to reach them.

use glam::DVec3;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use meshgaze_mesh::Mesh;
use rayon::prelude::*;
use rustc_hash::FxHashSet;

/// Heat is only solved for on faces within this many sigma of a hit in space (see
/// [`support`]). The Gaussian there is 1.5e-8 of its peak; cutting there changed no value by
/// more than 1e-6 of the peak in the tests (the fitted kernel's tail decays exponentially, not
/// like a Gaussian, so a much tighter cut would show).
pub(crate) const SUPPORT_SIGMAS: f64 = 6.0;

/// The hits are grouped by cells of side `radius / SUPPORT_FINE_CELLS`: the support is exact
/// to half such a cell's diagonal.
const SUPPORT_FINE_CELLS: f64 = 8.0;

/// A support larger than this fraction of the faces is not worth finding: solve everywhere.
const SUPPORT_MAX_FRACTION: f64 = 0.5;

/// The faces whose centroid lies within `radius` in space of a hit face's centroid (give or
/// take an eighth of `radius`), or `None` when they are more than [`SUPPORT_MAX_FRACTION`] of the
/// faces. Straight-line distance never exceeds the geodesic one, so this holds the whole
/// geodesic ball of that radius around every hit, with the surface paths inside it. Parts of
/// the surface that are near in space only may be inside too; without a hit on a path to them
/// within the region they stay at exactly 0. Outside the result is 0; at the cut the solve has
/// a natural (no-flux) boundary, which keeps the kernel's far tail inside.
pub(crate) fn support(mesh: &Mesh, values: &[f64], radius: f64) -> Option<Vec<bool>> {
    let nf = mesh.faces.len();
    let limit = (SUPPORT_MAX_FRACTION * nf as f64) as usize;
    // The support holds every hit face: dense hits rule it out at once.
    if values.iter().filter(|&&v| v != 0.0).count() > limit {
        return None;
    }
    let centroids: Vec<DVec3> = mesh.face_centroids().iter().map(|c| c.as_dvec3()).collect();
    let cell = |p: DVec3, side: f64| {
        let q = (p / side).floor();
        (q.x as i64, q.y as i64, q.z as i64)
    };
    // Cheap bound first: faces within `radius` of a hit lie in the 27 cells of side `radius`
    // around the hit's cell. Too many faces there: give up at once.
    let mut occupied: FxHashSet<(i64, i64, i64)> = FxHashSet::default();
    let fine_side = radius / SUPPORT_FINE_CELLS;
    let mut fine: FxHashSet<(i64, i64, i64)> = FxHashSet::default();
    for (c, &v) in centroids.iter().zip(values) {
        if v != 0.0 {
            occupied.insert(cell(*c, radius));
            fine.insert(cell(*c, fine_side));
        }
    }
    let mut near: FxHashSet<(i64, i64, i64)> = FxHashSet::default();
    for &(x, y, z) in &occupied {
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    near.insert((x + dx, y + dy, z + dz));
                }
            }
        }
    }
    let candidates = centroids
        .iter()
        .filter(|c| near.contains(&cell(**c, radius)))
        .count();
    if candidates > limit {
        return None;
    }
    // Then the hits, grouped by cells of side radius / 8: a face is inside when its centroid is
    // within `radius` plus half a cell diagonal of an occupied cell's centre.
    let centres: Vec<[f64; 3]> = fine
        .iter()
        .map(|&(x, y, z)| ((DVec3::new(x as f64, y as f64, z as f64) + 0.5) * fine_side).to_array())
        .collect();
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&centres);
    let reach = radius + 0.5 * 3f64.sqrt() * fine_side;
    let inside: Vec<bool> = centroids
        .par_iter()
        .map(|c| {
            near.contains(&cell(*c, radius))
                && tree.nearest_one::<SquaredEuclidean>(&c.to_array()).distance <= reach * reach
        })
        .collect();
    (inside.iter().filter(|&&i| i).count() <= limit).then_some(inside)
}
