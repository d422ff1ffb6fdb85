//! The one mesh type of meshgaze.

use std::path::{Path, PathBuf};

use glam::Vec3;
use serde::Serialize;

use crate::MeshError;

/// An indexed triangle mesh in the file's own units and frame (right-handed).
///
/// Faces keep the order of the file; a polygon with `n` corners `(c0, c1, ..., c(n-1))` becomes
/// the `n - 2` triangles `(c0, c(i), c(i+1))` for `i = 1..n-1`, in that order, so per-face
/// outputs can be mapped back to the file by [`LoadReport::source_face`].
#[derive(Debug, Clone, Default)]
pub struct Mesh {
    pub positions: Vec<Vec3>,
    pub faces: Vec<[u32; 3]>,
    /// Per-vertex RGB colours in [0, 1], if the file has them.
    pub vertex_colors: Option<Vec<[f32; 3]>>,
    /// Per-vertex texture coordinates, if the file has them (per-corner UVs are averaged).
    pub uvs: Option<Vec<[f32; 2]>>,
    /// Per-vertex scalar (`quality` in PLY), if the file has it.
    pub vertex_quality: Option<Vec<f32>>,
}

/// What loading did to the file's contents, for the user's report.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LoadReport {
    pub path: PathBuf,
    /// "obj", "ply", "off", "stl", "gltf".
    pub format: String,
    pub vertices: usize,
    pub faces: usize,
    /// Faces in the file before triangulation.
    pub source_faces: usize,
    /// Source polygons with more than 3 corners that were fan-triangulated.
    pub polygons_triangulated: usize,
    /// Polygons with fewer than 3 corners, skipped.
    pub polygons_skipped: usize,
    /// For each triangle, the index of the file's polygon it came from (only when triangulation
    /// changed the face count).
    #[serde(skip)]
    pub source_face: Option<Vec<u32>>,
    /// Vertices merged by welding (0 unless welding was asked for).
    pub vertices_welded: usize,
    /// Faces with (near) zero area or repeated vertices: kept, never hit by rays.
    pub degenerate_faces: usize,
}

impl Mesh {
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    pub fn face_count(&self) -> usize {
        self.faces.len()
    }

    /// The three corners of face `f`.
    #[inline]
    pub fn triangle(&self, f: usize) -> [Vec3; 3] {
        let [a, b, c] = self.faces[f];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// Twice the area vector of face `f` (cross product of two edges), in f64 for robustness.
    #[inline]
    fn area_vector(&self, f: usize) -> glam::DVec3 {
        let [a, b, c] = self.triangle(f);
        let (a, b, c) = (a.as_dvec3(), b.as_dvec3(), c.as_dvec3());
        (b - a).cross(c - a)
    }

    /// Unit normal of each face by the right-hand rule; zero for degenerate faces.
    pub fn face_normals(&self) -> Vec<Vec3> {
        (0..self.faces.len())
            .map(|f| self.area_vector(f).normalize_or_zero().as_vec3())
            .collect()
    }

    /// Area of each face.
    pub fn face_areas(&self) -> Vec<f64> {
        (0..self.faces.len())
            .map(|f| 0.5 * self.area_vector(f).length())
            .collect()
    }

    /// Centroid of each face.
    pub fn face_centroids(&self) -> Vec<Vec3> {
        (0..self.faces.len())
            .map(|f| {
                let [a, b, c] = self.triangle(f);
                (a + b + c) / 3.0
            })
            .collect()
    }

    /// Indices of faces with repeated vertices or an area below `1e-12` of the squared AABB
    /// diagonal. They are kept (face order is part of every output) but can never be hit.
    pub fn degenerate_faces(&self) -> Vec<u32> {
        let diag2 = {
            let (lo, hi) = self.aabb();
            (hi - lo).as_dvec3().length_squared()
        };
        let tol = 1e-12 * diag2.max(f64::MIN_POSITIVE);
        (0..self.faces.len())
            .filter(|&f| {
                let [a, b, c] = self.faces[f];
                a == b || b == c || a == c || self.area_vector(f).length() <= tol
            })
            .map(|f| f as u32)
            .collect()
    }

    /// Axis-aligned bounding box `(min, max)`; `(0, 0)` for an empty mesh.
    pub fn aabb(&self) -> (Vec3, Vec3) {
        if self.positions.is_empty() {
            return (Vec3::ZERO, Vec3::ZERO);
        }
        self.positions.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        )
    }

    /// Length of the AABB diagonal: the unit of every length in METHOD (sigma = 0.02 of it).
    pub fn aabb_diagonal(&self) -> f32 {
        let (lo, hi) = self.aabb();
        (hi - lo).length()
    }

    /// Checks what every stage relies on: at least one face, finite coordinates, indices in
    /// range. `path` only names the source in the error.
    pub fn validate(&self, path: &Path) -> Result<(), MeshError> {
        if self.positions.is_empty() || self.faces.is_empty() {
            return Err(MeshError::Empty {
                path: path.to_path_buf(),
                vertices: self.positions.len(),
                faces: self.faces.len(),
            });
        }
        if let Some((index, p)) = self
            .positions
            .iter()
            .enumerate()
            .find(|(_, p)| !p.is_finite())
        {
            return Err(MeshError::NonFinite {
                path: path.to_path_buf(),
                index,
                x: p.x,
                y: p.y,
                z: p.z,
            });
        }
        let n = self.positions.len();
        for (face, f) in self.faces.iter().enumerate() {
            if let Some(&index) = f.iter().find(|&&i| i as usize >= n) {
                return Err(MeshError::IndexOutOfRange {
                    path: path.to_path_buf(),
                    face,
                    index: index as u64,
                    vertices: n,
                });
            }
        }
        Ok(())
    }

    /// A stable 64-bit FNV-1a hash ([`meshgaze_core::hash`]) of positions and faces (little-endian
    /// bytes), recorded in outputs so that a
    /// per-face result can be matched to the mesh it was computed on.
    pub(crate) fn content_hash(&self) -> u64 {
        let mut h = meshgaze_core::hash::Fnv1a::new();
        for p in &self.positions {
            for c in p.to_array() {
                h.write(&c.to_le_bytes());
            }
        }
        for f in &self.faces {
            for i in f {
                h.write(&i.to_le_bytes());
            }
        }
        h.finish()
    }

    /// Reverses the winding of face `f` (its normal flips).
    pub fn flip_face(&mut self, f: usize) {
        self.faces[f].swap(1, 2);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri() -> Mesh {
        Mesh {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::X],
            faces: vec![[0, 1, 2], [0, 1, 3]],
            ..Default::default()
        }
    }

    #[test]
    fn normals_areas_and_degenerates() {
        let m = tri();
        let n = m.face_normals();
        assert_eq!(n[0], Vec3::Z);
        assert_eq!(n[1], Vec3::ZERO);
        assert!((m.face_areas()[0] - 0.5).abs() < 1e-12);
        assert_eq!(m.degenerate_faces(), vec![1]);
        assert!((m.aabb_diagonal() - 2f32.sqrt()).abs() < 1e-6);
    }

    #[test]
    fn validate_rejects_nan_empty_and_bad_index() {
        let p = Path::new("x.obj");
        let mut m = tri();
        assert!(m.validate(p).is_ok());
        m.positions[2].y = f32::NAN;
        assert!(matches!(
            m.validate(p),
            Err(MeshError::NonFinite { index: 2, .. })
        ));
        let mut m = tri();
        m.faces.push([0, 1, 9]);
        assert!(matches!(
            m.validate(p),
            Err(MeshError::IndexOutOfRange {
                face: 2,
                index: 9,
                ..
            })
        ));
        assert!(matches!(
            Mesh::default().validate(p),
            Err(MeshError::Empty { .. })
        ));
    }

    #[test]
    fn hash_changes_with_content() {
        let a = tri();
        let mut b = tri();
        assert_eq!(a.content_hash(), b.content_hash());
        b.flip_face(0);
        assert_ne!(a.content_hash(), b.content_hash());
    }

    /// The hash of procedural meshes as the hand-written FNV-1a it replaced gave it: outputs
    /// record it, so it must never change.
    #[test]
    fn hash_keeps_its_values() {
        let hash = |m: Mesh| format!("{:016x}", m.content_hash());
        assert_eq!(
            hash(crate::procedural::icosphere(1.0, 2)),
            "4808e66bdca31169"
        );
        assert_eq!(
            hash(crate::procedural::grid_plane(1.0, 4)),
            "4ef4d3adc12b3885"
        );
        assert_eq!(Mesh::default().content_hash(), 0xcbf2_9ce4_8422_2325);
    }
}
