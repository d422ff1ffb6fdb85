//! Eqs. 10-11 and normalization.

use meshgaze_mesh::Topology;
use rayon::prelude::*;

/// Eq. 10: each vertex gets the mean of its incident faces' values (0 for isolated vertices).
pub fn face_to_vertex(topology: &Topology, face_values: &[f64]) -> Vec<f64> {
    let vf = &topology.vertex_faces;
    (0..vf.rows())
        .into_par_iter()
        .map(|v| {
            let faces = vf.row(v);
            if faces.is_empty() {
                0.0
            } else {
                faces.iter().map(|&f| face_values[f as usize]).sum::<f64>() / faces.len() as f64
            }
        })
        .collect()
}

/// Eq. 11, `iterations` times: `S_k(v) = (1 - lambda) S_{k-1}(v) + lambda * mean of S_{k-1}`
/// over the 1-ring of `v` (vertices without neighbours keep their value).
pub fn laplacian_smooth(
    topology: &Topology,
    values: &[f64],
    lambda: f64,
    iterations: u32,
) -> Vec<f64> {
    let ring = &topology.vertex_neighbors;
    let mut cur = values.to_vec();
    let mut next = vec![0.0; values.len()];
    for _ in 0..iterations {
        next.par_iter_mut().enumerate().for_each(|(v, out)| {
            let nb = ring.row(v);
            *out = if nb.is_empty() {
                cur[v]
            } else {
                let mean = nb.iter().map(|&u| cur[u as usize]).sum::<f64>() / nb.len() as f64;
                (1.0 - lambda) * cur[v] + lambda * mean
            };
        });
        std::mem::swap(&mut cur, &mut next);
    }
    cur
}

/// Min-max normalization to [0, 1] as f32. A constant input (including all zeros) maps to all
/// zeros rather than NaN; non-finite values are treated as 0.
pub fn normalize_min_max(values: &[f64]) -> Vec<f32> {
    let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(finite(v)), hi.max(finite(v)))
        });
    let span = hi - lo;
    if span.is_nan() || span <= 0.0 {
        return vec![0.0; values.len()];
    }
    values
        .iter()
        .map(|&v| ((finite(v) - lo) / span) as f32)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use meshgaze_mesh::Mesh;

    /// Two triangles sharing the edge (1, 2): a unit square split along its diagonal.
    fn square() -> Topology {
        let m = Mesh {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0)],
            faces: vec![[0, 1, 2], [1, 3, 2]],
            ..Default::default()
        };
        Topology::build(&m)
    }

    #[test]
    fn face_to_vertex_by_hand() {
        let t = square();
        // Vertices 1 and 2 touch both faces, 0 only the first, 3 only the second.
        assert_eq!(face_to_vertex(&t, &[4.0, 2.0]), vec![4.0, 3.0, 3.0, 2.0]);
    }

    #[test]
    fn laplacian_smoothing_by_hand() {
        let t = square();
        // 1-rings: 0 -> {1, 2}; 1 -> {0, 2, 3}; 2 -> {0, 1, 3}; 3 -> {1, 2}.
        let s0 = [1.0, 0.0, 0.0, 0.0];
        let s1 = laplacian_smooth(&t, &s0, 0.5, 1);
        assert_eq!(s1, vec![0.5, 0.5 / 3.0, 0.5 / 3.0, 0.0]);
        let s2 = laplacian_smooth(&t, &s0, 0.5, 2);
        let expected = [
            0.5 * 0.5 + 0.5 * (1.0 / 6.0 + 1.0 / 6.0) / 2.0,
            0.5 / 6.0 + 0.5 * (0.5 + 1.0 / 6.0 + 0.0) / 3.0,
            0.5 / 6.0 + 0.5 * (0.5 + 1.0 / 6.0 + 0.0) / 3.0,
            0.5 * (1.0 / 6.0 + 1.0 / 6.0) / 2.0,
        ];
        for (a, b) in s2.iter().zip(expected) {
            assert!((a - b).abs() < 1e-15, "{a} vs {b}");
        }
        // lambda = 0 or no iterations: unchanged.
        assert_eq!(laplacian_smooth(&t, &s0, 0.0, 5), s0.to_vec());
        assert_eq!(laplacian_smooth(&t, &s0, 0.5, 0), s0.to_vec());
    }

    #[test]
    fn normalization_handles_constant_and_nan() {
        assert_eq!(normalize_min_max(&[2.0, 4.0, 3.0]), vec![0.0, 1.0, 0.5]);
        assert_eq!(normalize_min_max(&[0.0, 0.0]), vec![0.0, 0.0]);
        assert_eq!(normalize_min_max(&[5.0, 5.0]), vec![0.0, 0.0]);
        assert_eq!(normalize_min_max(&[f64::NAN, 2.0]), vec![0.0, 1.0]);
    }
}
