//! Mean curvature per vertex from the cotangent Laplacian (Meyer et al. 2003, "Discrete
//! differential-geometry operators"): the mean-curvature normal at vertex i is
//! K_i = (1 / 2A_i) sum_j (cot a_ij + cot b_ij)(x_j - x_i) = 2 H_i n_i, with A_i the mixed
//! Voronoi area of i (Meyer's A_mixed: the Voronoi cell in non-obtuse triangles, half or a
//! quarter of an obtuse one), so |H_i| = |K_i| / 2. On a boundary the operator is one-sided and
//! H is undefined: [`boundary_vertices`] marks those vertices.

use std::collections::HashMap;

use glam::DVec3;
use meshgaze_mesh::Mesh;

/// The vertices on an edge that only one face uses.
pub fn boundary_vertices(mesh: &Mesh) -> Vec<bool> {
    let mut uses: HashMap<(u32, u32), u32> = HashMap::with_capacity(3 * mesh.faces.len() / 2);
    for &[a, b, c] in &mesh.faces {
        for (i, j) in [(a, b), (b, c), (c, a)] {
            *uses.entry((i.min(j), i.max(j))).or_default() += 1;
        }
    }
    let mut out = vec![false; mesh.positions.len()];
    for ((i, j), n) in uses {
        if n == 1 {
            out[i as usize] = true;
            out[j as usize] = true;
        }
    }
    out
}

/// |H| per vertex, in inverse mesh units (1 / r on a sphere of radius r). Vertices without
/// area (isolated, or only on degenerate faces) get 0.
pub fn mean_curvature(mesh: &Mesh) -> Vec<f64> {
    let n = mesh.positions.len();
    let mut laplace = vec![DVec3::ZERO; n];
    let mut area = vec![0.0f64; n];
    let p = |v: u32| mesh.positions[v as usize].as_dvec3();
    for &[a, b, c] in &mesh.faces {
        let (xa, xb, xc) = (p(a), p(b), p(c));
        let double_area = (xb - xa).cross(xc - xa).length();
        if double_area.is_nan() || double_area <= 0.0 {
            continue;
        }
        let face_area = 0.5 * double_area;
        let obtuse_at = [(a, b, c), (b, c, a), (c, a, b)]
            .into_iter()
            .find(|&(k, i, j)| (p(i) - p(k)).dot(p(j) - p(k)) < 0.0)
            .map(|(k, _, _)| k);
        for (i, j, k) in [(a, b, c), (b, c, a), (c, a, b)] {
            // The angle at k faces the edge (i, j).
            let (u, v) = (p(i) - p(k), p(j) - p(k));
            let cot = u.dot(v) / u.cross(v).length();
            let e = p(j) - p(i);
            laplace[i as usize] += 0.5 * cot * e;
            laplace[j as usize] -= 0.5 * cot * e;
            if obtuse_at.is_none() {
                // The Voronoi share of the edge's two ends: |e|^2 cot / 8 each.
                area[i as usize] += e.length_squared() * cot / 8.0;
                area[j as usize] += e.length_squared() * cot / 8.0;
            }
        }
        if let Some(o) = obtuse_at {
            for v in [a, b, c] {
                area[v as usize] += if v == o {
                    face_area / 2.0
                } else {
                    face_area / 4.0
                };
            }
        }
    }
    laplace
        .iter()
        .zip(&area)
        .map(|(l, &a)| if a > 0.0 { l.length() / (2.0 * a) } else { 0.0 })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_mesh::procedural;

    /// 1 / r on a sphere of radius r, 0 inside a plane.
    #[test]
    fn a_sphere_has_the_inverse_radius_and_a_plane_none() {
        for r in [0.5f32, 2.0] {
            let h = mean_curvature(&procedural::icosphere(r, 4));
            let mean = h.iter().sum::<f64>() / h.len() as f64;
            assert!((mean * r as f64 - 1.0).abs() < 0.01, "r = {r}: {mean}");
            let worst = h
                .iter()
                .map(|&v| (v * r as f64 - 1.0).abs())
                .fold(0.0, f64::max);
            assert!(worst < 0.05, "r = {r}: worst {worst}");
        }
        let plane = procedural::grid_plane(1.0, 8);
        let h = mean_curvature(&plane);
        let (lo, hi) = plane.aabb();
        for (x, &v) in plane.positions.iter().zip(&h) {
            let inside = (x.x - lo.x)
                .min(hi.x - x.x)
                .min((x.y - lo.y).min(hi.y - x.y))
                > 1e-4;
            if inside {
                assert!(v < 1e-9, "{x}: {v}");
            }
        }
    }
}
