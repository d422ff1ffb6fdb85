//! Negatives for the shuffled AUC on meshes. Images share a pixel grid, so the MIT benchmark
//! takes the fixated pixels of other images as they are; meshes share no grid, so the fixated
//! locations of other meshes, in their normalized frames (unit AABB diagonal, centred, as
//! `meshgaze_mesh::Normalization`), are snapped to the nearest vertex (or face centroid) of
//! this mesh in its normalized frame.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use serde::{Deserialize, Serialize};

use crate::MetricsError;

/// Shuffled-AUC negatives: the locations of this mesh nearest to other meshes' fixations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShuffledNegatives {
    /// Sorted, without duplicates (as the MIT code's binary map of other fixations).
    pub indices: Vec<u32>,
    /// Points snapped.
    pub points: usize,
    /// Largest and mean distance from a point to its location, in normalized units (fractions
    /// of the AABB diagonal), to judge how well the meshes' frames agree.
    pub max_distance: f64,
    pub mean_distance: f64,
}

fn check_points<P: Copy + Into<[f32; 3]>>(
    what: &'static str,
    points: &[P],
) -> Result<Vec<[f32; 3]>, MetricsError> {
    if points.is_empty() {
        return Err(MetricsError::Empty { what });
    }
    points
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let p: [f32; 3] = p.into();
            match p.iter().find(|c| !c.is_finite()) {
                Some(&c) => Err(MetricsError::NonFinite {
                    what,
                    index: i,
                    value: c as f64,
                }),
                None => Ok(p),
            }
        })
        .collect()
}

/// For each of `points`, the index of the nearest of `sites` (Euclidean; a k-d tree) and the
/// distance to it. `sites` are this mesh's vertices (or face centroids) and `points` the
/// fixated locations of other meshes, both in normalized frames.
///
/// Errors: no sites, no points, or a non-finite coordinate.
pub fn snap_to_nearest<P: Copy + Into<[f32; 3]>, Q: Copy + Into<[f32; 3]>>(
    sites: &[P],
    points: &[Q],
) -> Result<Vec<(u32, f32)>, MetricsError> {
    let sites = check_points("sites", sites)?;
    let points = check_points("points", points)?;
    if sites.len() > u32::MAX as usize {
        return Err(MetricsError::InvalidParam {
            name: "sites",
            value: sites.len().to_string(),
            message: "more than 2^32 - 1 sites",
        });
    }
    let tree: ImmutableKdTree<f32, 3> = ImmutableKdTree::new_from_slice(&sites);
    Ok(points
        .iter()
        .map(|p| {
            let nn = tree.nearest_one::<SquaredEuclidean>(p);
            (nn.item as u32, nn.distance.max(0.0).sqrt())
        })
        .collect())
}

/// Shuffled-AUC negatives for this mesh: `other_fixations` (fixated locations of other
/// meshes, each in its mesh's normalized frame) snapped to the nearest of `sites` (this
/// mesh's vertices or face centroids, normalized) by [`snap_to_nearest`], as a sorted set.
///
/// Errors: as [`snap_to_nearest`].
pub fn shuffled_negatives<P: Copy + Into<[f32; 3]>, Q: Copy + Into<[f32; 3]>>(
    sites: &[P],
    other_fixations: &[Q],
) -> Result<ShuffledNegatives, MetricsError> {
    let snapped = snap_to_nearest(sites, other_fixations)?;
    let mut indices: Vec<u32> = snapped.iter().map(|&(i, _)| i).collect();
    indices.sort_unstable();
    indices.dedup();
    let max_distance = snapped.iter().map(|&(_, d)| d as f64).fold(0.0, f64::max);
    let mean_distance = snapped.iter().map(|&(_, d)| d as f64).sum::<f64>() / snapped.len() as f64;
    Ok(ShuffledNegatives {
        indices,
        points: snapped.len(),
        max_distance,
        mean_distance,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snaps_to_the_nearest_site() {
        let sites = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let points = [
            [0.9f32, 0.1, 0.0],
            [0.1, 0.2, 0.0],
            [0.0, 0.8, 0.0],
            [1.2, 0.0, 0.0],
        ];
        let s = snap_to_nearest(&sites, &points).unwrap();
        assert_eq!(s.iter().map(|x| x.0).collect::<Vec<_>>(), vec![1, 0, 2, 1]);
        assert!((s[3].1 - 0.2).abs() < 1e-6);
        let n = shuffled_negatives(&sites, &points).unwrap();
        assert_eq!(n.indices, vec![0, 1, 2]);
        assert_eq!(n.points, 4);
        assert!((n.max_distance - 0.2236).abs() < 1e-3, "{}", n.max_distance);
        // One site: everything snaps to it.
        let one = snap_to_nearest(&[[5.0f32, 5.0, 5.0]], &points).unwrap();
        assert!(one.iter().all(|x| x.0 == 0));
    }

    #[test]
    fn bad_points_are_errors() {
        let sites = [[0.0f32; 3]];
        let e = snap_to_nearest(&sites, &[[0.0f32, 0.0, 0.0], [0.0, f32::NAN, 0.0]]).unwrap_err();
        assert!(
            matches!(e, MetricsError::NonFinite { what: "points", index: 1, value } if value.is_nan()),
            "{e}"
        );
        let empty: [[f32; 3]; 0] = [];
        assert!(matches!(
            snap_to_nearest(&empty, &sites),
            Err(MetricsError::Empty { what: "sites" })
        ));
        assert!(matches!(
            shuffled_negatives(&sites, &empty),
            Err(MetricsError::Empty { what: "points" })
        ));
    }
}
