//! Midpoint subdivision: each triangle into four through its edge midpoints (the 1-to-4 split of
//! Loop subdivision without its smoothing), so the surface is unchanged and only the
//! tessellation becomes finer. Per-vertex fields are carried to the new vertices by linear
//! interpolation along their edge, which keeps every piecewise-linear field (and its integral)
//! exactly as it was.

use rustc_hash::FxHashMap;

use crate::Mesh;

/// A refined mesh and, for each vertex it added, the two vertices of the coarse edge it halves.
#[derive(Debug, Clone)]
pub struct Subdivision {
    /// Vertices `0..coarse_vertices` are the coarse mesh's, in order; vertex
    /// `coarse_vertices + i` is the midpoint of `midpoints[i]`. Face `f` of the coarse mesh
    /// becomes faces `4 f .. 4 f + 4`: its three corners, then the middle triangle.
    pub mesh: Mesh,
    pub coarse_vertices: usize,
    pub midpoints: Vec<[u32; 2]>,
}

impl Subdivision {
    /// A per-vertex field of the coarse mesh on the refined one: unchanged on the old vertices,
    /// the mean of the edge's two ends on each midpoint (linear interpolation). `None` when
    /// `values` does not have one value per coarse vertex.
    pub fn carry<T: Copy + Into<f64>>(&self, values: &[T]) -> Option<Vec<f64>> {
        if values.len() != self.coarse_vertices {
            return None;
        }
        let coarse: Vec<f64> = values.iter().map(|&v| v.into()).collect();
        Some(extend(&coarse, &self.midpoints, |p, q| 0.5 * (p + q)))
    }

    /// The coarse face that refined face `f` lies in.
    pub fn parent_face(f: usize) -> usize {
        f / 4
    }
}

/// Splits every face of `mesh` into four by its edge midpoints. A midpoint shared by two faces is
/// one vertex; midpoints are numbered in the order their edges are first met going through the
/// faces and their corners (`ab`, `bc`, `ca`), so the result is deterministic. Colours, UVs and
/// quality are interpolated like positions.
pub fn subdivide_midpoint(mesh: &Mesh) -> Subdivision {
    let n = mesh.positions.len();
    let mut index: FxHashMap<(u32, u32), u32> = FxHashMap::default();
    index.reserve(mesh.faces.len() * 3 / 2);
    let mut midpoints: Vec<[u32; 2]> = Vec::with_capacity(mesh.faces.len() * 3 / 2);
    let mut faces = Vec::with_capacity(mesh.faces.len() * 4);
    for &[a, b, c] in &mesh.faces {
        let mut mid = |u: u32, v: u32| {
            let key = (u.min(v), u.max(v));
            *index.entry(key).or_insert_with(|| {
                midpoints.push([key.0, key.1]);
                (n + midpoints.len() - 1) as u32
            })
        };
        let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
        faces.extend_from_slice(&[[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
    }
    let positions = extend(&mesh.positions, &midpoints, |p, q| (p + q) * 0.5);
    let vertex_colors = mesh
        .vertex_colors
        .as_ref()
        .map(|c| extend(c, &midpoints, |p, q| [0, 1, 2].map(|k| 0.5 * (p[k] + q[k]))));
    let uvs = mesh.uvs.as_ref().map(|u| {
        extend(u, &midpoints, |p, q| {
            [0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1])]
        })
    });
    let vertex_quality = mesh
        .vertex_quality
        .as_ref()
        .map(|v| extend(v, &midpoints, |p, q| 0.5 * (p + q)));
    Subdivision {
        mesh: Mesh {
            positions,
            faces,
            vertex_colors,
            uvs,
            vertex_quality,
        },
        coarse_vertices: n,
        midpoints,
    }
}

/// `values` followed by `mid(values[a], values[b])` for each midpoint edge `[a, b]`.
fn extend<T: Copy>(values: &[T], midpoints: &[[u32; 2]], mid: impl Fn(T, T) -> T) -> Vec<T> {
    let mut out = Vec::with_capacity(values.len() + midpoints.len());
    out.extend_from_slice(values);
    out.extend(
        midpoints
            .iter()
            .map(|&[a, b]| mid(values[a as usize], values[b as usize])),
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{procedural, Topology};
    use glam::Vec3;
    use proptest::prelude::*;

    fn area(m: &Mesh) -> f64 {
        m.face_areas().iter().sum()
    }

    /// The area-weighted integral of a piecewise-linear per-vertex field: the exact integral,
    /// `sum_f A_f (T_a + T_b + T_c) / 3`.
    fn integral(m: &Mesh, t: &[f64]) -> f64 {
        m.faces
            .iter()
            .zip(m.face_areas())
            .map(|(f, a)| a * f.iter().map(|&v| t[v as usize]).sum::<f64>() / 3.0)
            .sum()
    }

    /// A smooth field with some structure: what an attention field might look like.
    fn field(m: &Mesh) -> Vec<f64> {
        m.positions
            .iter()
            .map(|p| (3.0 * p.x as f64).sin().abs() + (p.y as f64 * 2.0).cos().powi(2) + 0.1)
            .collect()
    }

    /// Checks counts at each level, and area and field integral after `levels` levels against
    /// the coarse mesh's to `tolerance` (relative).
    fn check(m: &Mesh, levels: u32, tolerance: f64) {
        let (mut cur, mut t) = (m.clone(), field(m));
        let (a0, i0) = (area(m), integral(m, &t));
        let edges = |m: &Mesh| Topology::build(m).stats.edges;
        for _ in 0..levels {
            let s = subdivide_midpoint(&cur);
            let e = edges(&cur);
            assert_eq!(s.mesh.faces.len(), 4 * cur.faces.len());
            assert_eq!(s.mesh.positions.len(), cur.positions.len() + e);
            assert_eq!(s.midpoints.len(), e);
            assert_eq!(&s.mesh.positions[..cur.positions.len()], &cur.positions[..]);
            t = s.carry(&t).expect("one value per vertex");
            cur = s.mesh;
        }
        let (a, i) = (area(&cur), integral(&cur, &t));
        assert!((a - a0).abs() <= tolerance * a0, "area {a0} -> {a}");
        assert!(
            (i - i0).abs() <= tolerance * i0.abs(),
            "integral {i0} -> {i}"
        );
    }

    #[test]
    fn a_plane_keeps_its_area_and_field_integral() {
        // 20 x 20 cells: 800 faces -> 3200 -> 12800, vertices (n + 1)^2 at n = 20, 40, 80.
        let m = procedural::grid_plane(2.0, 20);
        let s = subdivide_midpoint(&m);
        assert_eq!(s.mesh.positions.len(), 41 * 41);
        let s2 = subdivide_midpoint(&s.mesh);
        assert_eq!(
            (s2.mesh.positions.len(), s2.mesh.faces.len()),
            (81 * 81, 12800)
        );
        check(&m, 2, 1e-9);
    }

    #[test]
    fn a_sphere_keeps_its_area_and_field_integral() {
        // Closed: V - E + F = 2 at every level, E = 3 F / 2.
        let m = procedural::icosphere(1.3, 3);
        let s = subdivide_midpoint(&m);
        let (v, f) = (s.mesh.positions.len(), s.mesh.faces.len());
        assert_eq!(v + f, 2 + 3 * f / 2);
        // Vertices on a grid of 2^-12 halve exactly in f32 for many levels: the refined surface
        // is the coarse one and the must-hold 1e-9 is met by a wide margin.
        let mut snapped = m.clone();
        for p in &mut snapped.positions {
            *p = (*p * 4096.0).round() / 4096.0;
        }
        check(&snapped, 2, 1e-9);
        // Arbitrary f32 vertices: each midpoint is rounded to half an ulp (6e-8 relative), which
        // moves area between neighbouring faces and the integral by a few 1e-9.
        check(&m, 2, 1e-8);
    }

    #[test]
    fn numbering_is_deterministic_and_attributes_follow() {
        let m = Mesh {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0)],
            faces: vec![[0, 1, 2], [1, 3, 2]],
            uvs: Some(vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]),
            vertex_quality: Some(vec![0.0, 2.0, 4.0, 6.0]),
            vertex_colors: Some(vec![[1.0, 0.0, 0.0]; 4]),
        };
        let s = subdivide_midpoint(&m);
        // ab = (0,1), bc = (1,2), ca = (0,2); then face 2's (1,3), (3,2); (2,1) is shared.
        assert_eq!(s.midpoints, vec![[0, 1], [1, 2], [0, 2], [1, 3], [2, 3]]);
        assert_eq!(s.mesh.faces[3], [4, 5, 6]);
        assert_eq!(s.mesh.faces[4..8][3], [7, 8, 5]);
        assert_eq!(s.mesh.positions[5], Vec3::new(0.5, 0.5, 0.0));
        assert_eq!(s.mesh.uvs.as_ref().map(|u| u[8]), Some([0.5, 1.0]));
        assert_eq!(
            s.mesh.vertex_quality.as_ref().map(|q| q[7]),
            Some(4.0) // (2 + 6) / 2
        );
        assert_eq!(s.mesh.vertex_colors.as_ref().map(|c| c.len()), Some(9));
        assert_eq!(Subdivision::parent_face(7), 1);
        assert!(s.carry(&[1.0f32; 3]).is_none());
        let again = subdivide_midpoint(&m);
        assert_eq!(again.mesh.faces, s.mesh.faces);
        // Refined faces keep the coarse face's orientation.
        let coarse = m.face_normals();
        for (f, n) in s.mesh.face_normals().iter().enumerate() {
            assert!(n.dot(coarse[Subdivision::parent_face(f)]) > 0.999);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]

        /// Random triangle soups sharing vertices: area, integral and counts are kept.
        #[test]
        fn random_meshes_keep_area_and_integral(
            points in prop::collection::vec((-4.0f32..4.0, -4.0f32..4.0, -4.0f32..4.0), 4..20),
            picks in prop::collection::vec((0usize..1000, 0usize..1000, 0usize..1000), 1..30),
        ) {
            let n = points.len();
            let positions: Vec<Vec3> = points.iter().map(|&(x, y, z)| Vec3::new(x, y, z)).collect();
            let faces: Vec<[u32; 3]> = picks
                .iter()
                .map(|&(a, b, c)| [a % n, b % n, c % n])
                .filter(|f| f[0] != f[1] && f[1] != f[2] && f[0] != f[2])
                .map(|f| f.map(|i| i as u32))
                .collect();
            prop_assume!(!faces.is_empty());
            let m = Mesh { positions, faces, ..Default::default() };
            let t = field(&m);
            let s = subdivide_midpoint(&m);
            let carried = s.carry(&t).expect("one value per vertex");
            let (a0, a1) = (area(&m), area(&s.mesh));
            let (i0, i1) = (integral(&m, &t), integral(&s.mesh, &carried));
            prop_assert!((a1 - a0).abs() <= 1e-6 * a0.max(1e-3), "{} {}", a0, a1);
            prop_assert!((i1 - i0).abs() <= 1e-6 * i0.abs().max(1e-3), "{} {}", i0, i1);
            prop_assert_eq!(s.mesh.faces.len(), 4 * m.faces.len());
            let mut keys: Vec<[u32; 2]> = s.midpoints.clone();
            keys.sort();
            keys.dedup();
            prop_assert_eq!(keys.len(), s.midpoints.len());
        }
    }
}
