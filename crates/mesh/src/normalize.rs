//! METHOD step 1: isotropic scaling to a unit AABB diagonal, with the transform kept.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::Mesh;

/// `normalized = (p - center) * scale`, with `center` the AABB centre and `scale` the inverse
/// AABB diagonal, so that every length parameter of METHOD (sigma = 0.02, ...) is a fraction of
/// the diagonal. Kept so that results can be reported in the file's own units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Normalization {
    pub center: Vec3,
    pub scale: f32,
}

impl Normalization {
    /// The normalization of `mesh`; identity scale for a zero-size mesh.
    pub fn of(mesh: &Mesh) -> Self {
        let (lo, hi) = mesh.aabb();
        let d = (hi - lo).length();
        Normalization {
            center: (lo + hi) * 0.5,
            scale: if d > 0.0 && d.is_finite() {
                1.0 / d
            } else {
                1.0
            },
        }
    }

    pub fn apply(&self, p: Vec3) -> Vec3 {
        (p - self.center) * self.scale
    }

    pub fn invert(&self, q: Vec3) -> Vec3 {
        q / self.scale + self.center
    }

    /// A length in normalized units expressed in the file's units.
    pub fn length_to_file_units(&self, l: f32) -> f32 {
        l / self.scale
    }

    /// Returns a normalized copy of `mesh`.
    pub fn normalized(&self, mesh: &Mesh) -> Mesh {
        let mut m = mesh.clone();
        for p in &mut m.positions {
            *p = self.apply(*p);
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_diagonal_and_round_trip() {
        let m = Mesh {
            positions: vec![
                Vec3::new(10.0, 0.0, 0.0),
                Vec3::new(13.0, 4.0, 0.0),
                Vec3::new(10.0, 4.0, 12.0),
            ],
            faces: vec![[0, 1, 2]],
            ..Default::default()
        };
        let n = Normalization::of(&m);
        let nm = n.normalized(&m);
        assert!((nm.aabb_diagonal() - 1.0).abs() < 1e-6);
        let (lo, hi) = nm.aabb();
        assert!(((lo + hi) * 0.5).length() < 1e-6);
        for (p, q) in m.positions.iter().zip(&nm.positions) {
            assert!((n.invert(*q) - *p).length() < 1e-5);
        }
        assert!((n.length_to_file_units(1.0) - 13.0).abs() < 1e-4);
    }
}
