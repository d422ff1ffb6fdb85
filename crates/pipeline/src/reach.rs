//! Truth mass that no ray can reach, for `meshgaze eval`: on isolated vertices (no face uses
//! them, so no hit can ever land there) and outside the evaluation mask. A map built from
//! hits is zero there, so such mass lowers every score whatever the pipeline.

use meshgaze_mesh::Mesh;
use meshgaze_sampling::isolated_vertices;

use crate::records::TruthMassWarning;

/// The warnings for `truth` over vertices (`per_face` false) or faces, with `mask` if given.
pub fn unreachable_truth(
    mesh: &Mesh,
    per_face: bool,
    truth: &[f64],
    mask: Option<&[bool]>,
) -> Vec<TruthMassWarning> {
    let unit = if per_face { "faces" } else { "vertices" };
    let mass = |v: f64| if v.is_finite() && v > 0.0 { v } else { 0.0 };
    let total: f64 = truth.iter().map(|&v| mass(v)).sum();
    if total <= 0.0 {
        return Vec::new();
    }
    let summary = |pick: &dyn Fn(usize) -> bool| {
        let (mut count, mut sum, mut max) = (0, 0.0, 0.0f64);
        for (i, &v) in truth.iter().enumerate() {
            if pick(i) && mass(v) > 0.0 {
                count += 1;
                sum += v;
                max = max.max(v);
            }
        }
        (count > 0).then_some((count, sum / total, max))
    };
    let mut out = Vec::new();
    if !per_face {
        let isolated = isolated_vertices(mesh);
        if let Some((count, fraction, max)) = summary(&|i| isolated[i]) {
            let masked_out = mask.is_some_and(|m| (0..m.len()).all(|i| !isolated[i] || !m[i]));
            let advice = if masked_out {
                "; the mask leaves them out"
            } else {
                ": pass --mask visible_vertices.npy or clean the mesh"
            };
            out.push(TruthMassWarning {
                kind: "isolated",
                count,
                mass_fraction: fraction,
                max,
                message: format!(
                    "{count} vertices that no ray can reach (isolated) carry {:.1}% of the truth \
                     mass (max {max:.2}){advice}",
                    100.0 * fraction
                ),
            });
        }
    }
    if let Some(m) = mask {
        if let Some((count, fraction, max)) = summary(&|i| !m[i]) {
            out.push(TruthMassWarning {
                kind: "outside_mask",
                count,
                mass_fraction: fraction,
                max,
                message: format!(
                    "{count} {unit} outside the mask carry {:.1}% of the truth mass (max \
                     {max:.2}): the scores leave them out",
                    100.0 * fraction
                ),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use meshgaze_mesh::procedural;

    #[test]
    fn isolated_and_masked_out_truth_is_measured() {
        // A 2 x 2 grid (9 vertices) plus two isolated vertices.
        let mut m = procedural::grid_plane(1.0, 2);
        m.positions.push(Vec3::ZERO);
        m.positions.push(Vec3::ONE);
        let mut truth = vec![1.0; 11];
        truth[9] = 3.0;
        truth[10] = 0.0;
        let w = unreachable_truth(&m, false, &truth, None);
        assert_eq!(w.len(), 1);
        assert_eq!((w[0].kind, w[0].count, w[0].max), ("isolated", 1, 3.0));
        assert!((w[0].mass_fraction - 0.25).abs() < 1e-12);
        assert_eq!(
            w[0].message,
            "1 vertices that no ray can reach (isolated) carry 25.0% of the truth mass \
             (max 3.00): pass --mask visible_vertices.npy or clean the mesh"
        );
        // A mask leaving out the isolated vertices and vertex 0.
        let mut mask = vec![true; 11];
        for i in [0, 9, 10] {
            mask[i] = false;
        }
        let w = unreachable_truth(&m, false, &truth, Some(&mask));
        assert_eq!(w.len(), 2);
        assert!(
            w[0].message.ends_with("the mask leaves them out"),
            "{}",
            w[0].message
        );
        assert_eq!((w[1].kind, w[1].count), ("outside_mask", 2));
        assert!((w[1].mass_fraction - 4.0 / 12.0).abs() < 1e-12);
        // No warning without truth there, nor for faces without a mask.
        truth[9] = 0.0;
        assert!(unreachable_truth(&m, false, &truth, None).is_empty());
        assert!(unreachable_truth(&m, true, &[1.0; 8], None).is_empty());
        assert!(unreachable_truth(&m, false, &[0.0; 11], None).is_empty());
    }
}
