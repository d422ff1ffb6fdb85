//! Saliency predictors for meshes, the baselines every mesh saliency paper reports: Lee et al.
//! 2005 ([`lee2005`]), smoothed absolute mean curvature, and a uniform map as the floor. A
//! prediction is a per-vertex map in [0, 1], like a ground truth's `vertex_saliency.npy`, so it
//! is scored, rendered and viewed like one. The learned point-based regressors (PointNet, DGCNN)
//! are in [`learned`].

pub mod curvature;
pub mod learned;
pub mod lee2005;

use kiddo::ImmutableKdTree;
use meshgaze_mesh::PreparedMesh;
use serde::{Deserialize, Serialize};

pub use lee2005::Lee2005Params;

/// Which classic predictor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Lee, Varshney and Jacobs 2005: center-surround of mean curvature over five scales.
    Lee2005,
    /// |H| averaged with a Gaussian of the middle scale of Lee 2005 (3 eps).
    Curvature,
    /// The same value everywhere: what any predictor must beat.
    Uniform,
}

impl std::str::FromStr for Method {
    type Err = String;

    /// `lee2005`, `curvature` or `uniform`, as the CLI, Python and the studies name them.
    fn from_str(name: &str) -> Result<Method, String> {
        match name {
            "lee2005" => Ok(Method::Lee2005),
            "curvature" => Ok(Method::Curvature),
            "uniform" => Ok(Method::Uniform),
            other => Err(format!(
                "method {other:?}: one of lee2005, curvature, uniform"
            )),
        }
    }
}

/// The per-vertex prediction of `method` on `prepared`, min-max normalized to [0, 1] (the
/// uniform map is 1 everywhere).
pub fn predict(prepared: &PreparedMesh, method: Method, params: &Lee2005Params) -> Vec<f32> {
    let mesh = &prepared.mesh;
    let raw = match method {
        Method::Uniform => return vec![1.0; mesh.positions.len()],
        Method::Lee2005 => lee2005::lee2005(mesh, &prepared.topology, params),
        Method::Curvature => {
            let points: Vec<[f32; 3]> = mesh.positions.iter().map(|p| p.to_array()).collect();
            let tree: ImmutableKdTree<f32, 3> = ImmutableKdTree::new_from_slice(&points);
            let sigma = 3.0 * params.epsilon * mesh.aabb_diagonal() as f64;
            let h = curvature::mean_curvature(mesh);
            let boundary = curvature::boundary_vertices(mesh);
            lee2005::gaussian_averages(mesh, &tree, &h, &boundary, sigma).0
        }
    };
    let (lo, hi) = raw
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    if hi.is_nan() || lo.is_nan() || hi <= lo {
        return vec![0.0; raw.len()];
    }
    raw.iter().map(|&v| ((v - lo) / (hi - lo)) as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Quat, Vec3};
    use meshgaze_mesh::procedural;
    use proptest::prelude::*;

    /// A plane with a Gaussian bump of height `h` at (0.2, 0.1).
    fn bumped_plane(h: f32) -> PreparedMesh {
        let mut m = procedural::grid_plane(1.0, 60);
        for p in &mut m.positions {
            let d2 = (p.x - 0.2).powi(2) + (p.y - 0.1).powi(2);
            p.z = h * (-d2 / (2.0 * 0.03f32.powi(2))).exp();
        }
        PreparedMesh::procedural(m)
    }

    /// The salient region is the bump: the mean prediction near it is far above the mean far
    /// from it, for Lee 2005 and for smoothed curvature.
    #[test]
    fn a_bump_on_a_plane_is_salient() {
        let p = bumped_plane(0.05);
        for method in [Method::Lee2005, Method::Curvature] {
            let s = predict(&p, method, &Lee2005Params::default());
            assert_eq!(s.len(), p.mesh.positions.len());
            assert!(s.iter().all(|v| (0.0..=1.0).contains(v)), "{method:?}");
            let (mut near, mut far) = (Vec::new(), Vec::new());
            for (x, &v) in p.mesh.positions.iter().zip(&s) {
                let d = ((x.x - 0.2).powi(2) + (x.y - 0.1).powi(2)).sqrt();
                if d < 0.1 {
                    near.push(v);
                } else if d > 0.25 && x.x.abs() < 0.45 && x.y.abs() < 0.45 {
                    far.push(v);
                }
            }
            let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
            assert!(
                mean(&near) > 5.0 * mean(&far) + 0.05,
                "{method:?}: {} vs {}",
                mean(&near),
                mean(&far)
            );
        }
        let u = predict(&p, Method::Uniform, &Lee2005Params::default());
        assert!(u.iter().all(|&v| v == 1.0));
    }

    #[test]
    fn scales_out_of_range_are_refused_by_name() {
        assert!(Lee2005Params::default().check().is_ok());
        let bad = |epsilon: f64, scales: Vec<u32>| Lee2005Params { epsilon, scales }.check();
        assert!(bad(0.0, vec![2]).unwrap_err().contains("epsilon"));
        assert!(bad(f64::NAN, vec![2]).unwrap_err().contains("epsilon"));
        assert!(bad(0.003, vec![]).unwrap_err().contains("scales"));
        assert!(bad(0.003, vec![2, 0]).unwrap_err().contains("scales"));
    }

    /// An empty mesh predicts nothing, without panicking.
    #[test]
    fn an_empty_mesh_gives_an_empty_map() {
        let p = PreparedMesh::procedural(meshgaze_mesh::Mesh::default());
        for method in [Method::Lee2005, Method::Curvature, Method::Uniform] {
            assert!(predict(&p, method, &Lee2005Params::default()).is_empty());
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(6))]
        /// The scales follow the mesh: moving and resizing it leaves the map as it was (up to
        /// rounding). A turn would change the bounding box, whose diagonal sets eps, except a
        /// quarter turn about z here.
        #[test]
        fn the_map_does_not_depend_on_position_or_size(
            scale in 0.1f32..20.0,
            quarter in 0u32..4,
            shift in -5.0f32..5.0,
        ) {
            let base = bumped_plane(0.05);
            let turn = Quat::from_rotation_z(quarter as f32 * std::f32::consts::FRAC_PI_2);
            let moved = PreparedMesh::procedural(base.mesh.clone().transformed(
                scale,
                turn,
                Vec3::new(shift, -shift, 0.5 * shift),
            ));
            let a = predict(&base, Method::Lee2005, &Lee2005Params::default());
            let b = predict(&moved, Method::Lee2005, &Lee2005Params::default());
            let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
            prop_assert!(worst < 0.02, "worst {}", worst);
        }
    }
}
