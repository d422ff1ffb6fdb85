//! What a point-based network sees of a mesh: `n` points sampled on the surface by area, each
//! with its face, barycentric coordinates, features (xyz in the unit-diagonal frame and the
//! face normal, as PointNet's and DGCNN's part-segmentation inputs) and interpolated target,
//! and the way back from per-point values to every vertex.

use std::num::NonZero;

use glam::Vec3;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use meshgaze_mesh::Mesh;
use rand::Rng;

/// Channels per point: x, y, z (unit-diagonal frame), then the face normal.
pub const FEATURES: usize = 6;

/// A mesh ready to be sampled: cumulative face areas, face normals and its frame.
#[derive(Debug, Clone)]
pub struct Surface<'a> {
    mesh: &'a Mesh,
    cumulative: Vec<f64>,
    normals: Vec<Vec3>,
    center: Vec3,
    diagonal: f32,
}

/// Points sampled on a [`Surface`]: per point its face, barycentric weights of the face's
/// corners, position (the mesh's frame) and features.
#[derive(Debug, Clone, Default)]
pub struct PointSample {
    pub face: Vec<u32>,
    pub bary: Vec<[f32; 3]>,
    pub position: Vec<Vec3>,
    pub features: Vec<[f32; FEATURES]>,
}

impl<'a> Surface<'a> {
    /// Checks that `mesh` can be sampled (faces, indices in range, finite positions, positive
    /// area); the error says what is wrong.
    pub fn new(mesh: &'a Mesh) -> Result<Self, String> {
        let nv = mesh.positions.len();
        if mesh.faces.is_empty() {
            return Err(format!("the mesh has no faces ({nv} vertices)"));
        }
        if let Some((f, face)) = mesh
            .faces
            .iter()
            .enumerate()
            .find(|(_, face)| face.iter().any(|&i| i as usize >= nv))
        {
            return Err(format!("face {f} {face:?} indexes past the {nv} vertices"));
        }
        if let Some(v) = mesh.positions.iter().position(|p| !p.is_finite()) {
            return Err(format!("vertex {v} has a non-finite position"));
        }
        let mut total = 0.0;
        let cumulative: Vec<f64> = mesh
            .face_areas()
            .into_iter()
            .map(|a| {
                total += a;
                total
            })
            .collect();
        let diagonal = mesh.aabb_diagonal();
        if !(total > 0.0 && total.is_finite() && diagonal > 0.0 && diagonal.is_finite()) {
            return Err(format!("the mesh has no area (total {total})"));
        }
        let (lo, hi) = mesh.aabb();
        Ok(Self {
            mesh,
            cumulative,
            normals: mesh.face_normals(),
            center: 0.5 * (lo + hi),
            diagonal,
        })
    }

    pub fn mesh(&self) -> &'a Mesh {
        self.mesh
    }

    /// `n` points, faces drawn with probability proportional to area and uniform barycentric
    /// coordinates within the face (`sqrt` warping of two uniforms, Osada et al. 2002).
    pub fn sample(&self, n: usize, rng: &mut impl Rng) -> PointSample {
        let total = self.cumulative[self.cumulative.len() - 1];
        let last = self.cumulative.len() - 1;
        let mut s = PointSample::default();
        for _ in 0..n {
            let u = rng.random::<f64>() * total;
            let f = self.cumulative.partition_point(|&c| c <= u).min(last);
            let (r1, r2) = (rng.random::<f32>().sqrt(), rng.random::<f32>());
            let bary = [1.0 - r1, r1 * (1.0 - r2), r1 * r2];
            let [a, b, c] = self.mesh.triangle(f);
            let p = bary[0] * a + bary[1] * b + bary[2] * c;
            let x = (p - self.center) / self.diagonal;
            let nrm = self.normals[f];
            s.face.push(f as u32);
            s.bary.push(bary);
            s.position.push(p);
            s.features.push([x.x, x.y, x.z, nrm.x, nrm.y, nrm.z]);
        }
        s
    }
}

impl PointSample {
    pub fn len(&self) -> usize {
        self.face.len()
    }

    pub fn is_empty(&self) -> bool {
        self.face.is_empty()
    }

    /// The per-vertex map `per_vertex` of `mesh` at each point, interpolated barycentrically.
    pub fn interpolate(&self, mesh: &Mesh, per_vertex: &[f32]) -> Vec<f32> {
        self.face
            .iter()
            .zip(&self.bary)
            .map(|(&f, w)| {
                let c = mesh.faces[f as usize];
                (0..3).map(|i| w[i] * per_vertex[c[i] as usize]).sum()
            })
            .collect()
    }

    /// The features flattened row-major (`len x 6`), rotated about +y by `angle` (xyz and
    /// normal) and with Gaussian noise of `jitter` (unit-diagonal frame) added to xyz.
    pub fn augmented(&self, angle: f32, jitter: f32, rng: &mut impl Rng) -> Vec<f32> {
        let (sin, cos) = angle.sin_cos();
        let turn = |x: f32, z: f32| (cos * x + sin * z, -sin * x + cos * z);
        let mut out = Vec::with_capacity(self.len() * FEATURES);
        for f in &self.features {
            let (x, z) = turn(f[0], f[2]);
            let (nx, nz) = turn(f[3], f[5]);
            let mut xyz = [x, f[1], z];
            if jitter > 0.0 {
                for v in &mut xyz {
                    *v += jitter * gaussian(rng);
                }
            }
            out.extend_from_slice(&xyz);
            out.extend_from_slice(&[nx, f[4], nz]);
        }
        out
    }

    /// Per-point `values` brought back to every vertex of `mesh`: inverse-distance weighting
    /// (`1 / (d + 1e-6 diag)`) of the 3 nearest sampled points, so a vertex on a point takes
    /// its value and the map stays as smooth as the points are dense.
    pub fn to_vertices(&self, mesh: &Mesh, values: &[f32]) -> Vec<f32> {
        if self.is_empty() {
            return vec![0.0; mesh.positions.len()];
        }
        let pts: Vec<[f32; 3]> = self.position.iter().map(|p| p.to_array()).collect();
        let tree: ImmutableKdTree<f32, 3> = ImmutableKdTree::new_from_slice(&pts);
        let eps = 1e-6 * mesh.aabb_diagonal().max(f32::MIN_POSITIVE);
        let qty = NonZero::new(3.min(pts.len())).unwrap_or(NonZero::<usize>::MIN);
        mesh.positions
            .iter()
            .map(|q| {
                let (mut num, mut den) = (0.0f64, 0.0f64);
                for nb in tree.nearest_n::<SquaredEuclidean>(&q.to_array(), qty) {
                    let w = 1.0 / (nb.distance.sqrt() + eps) as f64;
                    num += w * values[nb.item as usize] as f64;
                    den += w;
                }
                (num / den) as f32
            })
            .collect()
    }
}

/// A standard normal draw (Box-Muller).
fn gaussian(rng: &mut impl Rng) -> f32 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_core::seed::stream;
    use meshgaze_mesh::procedural;

    #[test]
    fn sampled_points_lie_on_their_faces_with_their_features() {
        let mesh = procedural::icosphere(2.0, 2).transformed(1.0, Default::default(), Vec3::X);
        let surf = Surface::new(&mesh).unwrap();
        let s = surf.sample(500, &mut stream(&[1]));
        let normals = mesh.face_normals();
        let diag = mesh.aabb_diagonal();
        for i in 0..s.len() {
            let (f, w) = (s.face[i] as usize, s.bary[i]);
            assert!(w.iter().all(|&v| (0.0..=1.0).contains(&v)));
            assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-6);
            let [a, b, c] = mesh.triangle(f);
            let p = s.position[i];
            assert!((w[0] * a + w[1] * b + w[2] * c - p).length() < 1e-6);
            let n = (b - a).cross(c - a).normalize();
            assert!((p - a).dot(n).abs() < 1e-5, "off the face plane");
            let x = Vec3::from_slice(&s.features[i][..3]);
            assert!((x * diag + Vec3::X - p).length() < 1e-5);
            assert_eq!(&s.features[i][3..], &normals[f].to_array());
        }
    }

    #[test]
    fn the_target_at_a_vertex_coincident_point_is_the_vertex_value() {
        let mesh = procedural::grid_plane(1.0, 4);
        let target: Vec<f32> = (0..mesh.positions.len()).map(|i| i as f32 * 0.1).collect();
        let mut s = PointSample::default();
        for (f, face) in mesh.faces.iter().enumerate() {
            for corner in 0..3 {
                let mut w = [0.0; 3];
                w[corner] = 1.0;
                s.face.push(f as u32);
                s.bary.push(w);
                s.position.push(mesh.positions[face[corner] as usize]);
                s.features.push([0.0; FEATURES]);
            }
        }
        let at = s.interpolate(&mesh, &target);
        for (i, &f) in s.face.iter().enumerate() {
            let v = mesh.faces[f as usize][i % 3] as usize;
            assert_eq!(at[i], target[v]);
        }
        let back = s.to_vertices(&mesh, &at);
        for (b, t) in back.iter().zip(&target) {
            assert!((b - t).abs() < 1e-4, "{b} vs {t}");
        }
    }

    #[test]
    fn faces_are_drawn_in_proportion_to_area() {
        let mesh = Mesh {
            positions: vec![
                Vec3::ZERO,
                Vec3::X,
                Vec3::Y,
                Vec3::new(5.0, 0.0, 0.0),
                Vec3::new(8.0, 0.0, 0.0),
                Vec3::new(5.0, 2.0, 0.0),
            ],
            // Areas 0.5, 0 (degenerate, never drawn) and 3.
            faces: vec![[0, 1, 2], [0, 1, 1], [3, 4, 5]],
            ..Default::default()
        };
        let s = Surface::new(&mesh)
            .unwrap()
            .sample(40_000, &mut stream(&[2]));
        let count = |f| s.face.iter().filter(|&&x| x == f).count() as f64 / 40_000.0;
        assert!((count(0) - 0.5 / 3.5).abs() < 0.01, "{}", count(0));
        assert_eq!(count(1), 0.0);
        assert!((count(2) - 3.0 / 3.5).abs() < 0.01);
    }

    #[test]
    fn meshes_that_cannot_be_sampled_are_refused_by_reason() {
        assert!(Surface::new(&Mesh::default())
            .unwrap_err()
            .contains("no faces"));
        let mut flat = procedural::grid_plane(1.0, 2);
        for p in &mut flat.positions {
            p.x = 0.0;
        }
        assert!(Surface::new(&flat).unwrap_err().contains("no area"));
        let mut bad = procedural::grid_plane(1.0, 2);
        bad.faces[3][1] = 99;
        assert!(Surface::new(&bad).unwrap_err().contains("face 3"));
    }

    #[test]
    fn augmentation_turns_about_up_and_keeps_unit_normals() {
        let mesh = procedural::icosphere(1.0, 1);
        let s = Surface::new(&mesh).unwrap().sample(50, &mut stream(&[3]));
        let a = s.augmented(0.7, 0.0, &mut stream(&[4]));
        for (i, f) in s.features.iter().enumerate() {
            let r = &a[i * 6..i * 6 + 6];
            assert_eq!(r[1], f[1]);
            assert!((Vec3::from_slice(&r[3..]).length() - 1.0).abs() < 1e-5);
            let l0 = Vec3::from_slice(&f[..3]).length();
            assert!((Vec3::from_slice(&r[..3]).length() - l0).abs() < 1e-6);
        }
        assert_eq!(s.augmented(0.0, 0.0, &mut stream(&[4]))[..6], s.features[0]);
    }
}
