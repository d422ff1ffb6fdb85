//! Closest-hit ray casting against a mesh through a compressed wide BVH (obvhs CWBVH).

use glam::{DVec3, Vec3A};
use meshgaze_mesh::Mesh;
use obvhs::{
    cwbvh::{builder::build_cwbvh_from_tris, CwBvh},
    ray::{Ray as BvhRay, RayHit},
    triangle::Triangle,
    BvhBuildParams,
};

/// The closest intersection of a ray with the mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Face index, in the mesh's face order.
    pub face: u32,
    /// Distance along the (unit) ray direction, in mesh units.
    pub t: f32,
}

/// A mesh prepared for ray casting. Built once, shared by all threads.
pub struct Caster {
    bvh: CwBvh,
    /// Triangles in BVH primitive order, so traversal reads them sequentially.
    triangles: Vec<Triangle>,
    /// Mesh face index of each BVH primitive.
    faces: Vec<u32>,
}

impl Caster {
    /// Builds the BVH over the non-degenerate faces of `mesh` (degenerate faces cannot be hit).
    /// Coordinates are in the mesh's own frame.
    pub fn new(mesh: &Mesh) -> Caster {
        Self::with_build_params(mesh, BvhBuildParams::fast_build())
    }

    /// [`Caster::new`] with explicit BVH build settings (a quality/speed trade-off).
    pub fn with_build_params(mesh: &Mesh, build: BvhBuildParams) -> Caster {
        let degenerate = mesh.degenerate_faces();
        let mut skip = vec![false; mesh.faces.len()];
        for &f in &degenerate {
            skip[f as usize] = true;
        }
        let kept: Vec<u32> = (0..mesh.faces.len() as u32)
            .filter(|&f| !skip[f as usize])
            .collect();
        let tris: Vec<Triangle> = kept
            .iter()
            .map(|&f| {
                let [a, b, c] = mesh.triangle(f as usize);
                Triangle {
                    v0: a.into(),
                    v1: b.into(),
                    v2: c.into(),
                }
            })
            .collect();
        if tris.is_empty() {
            return Caster {
                bvh: CwBvh::default(),
                triangles: Vec::new(),
                faces: Vec::new(),
            };
        }
        let bvh = build_cwbvh_from_tris(
            &tris,
            build,
            &mut std::time::Duration::default(),
        );
        let triangles: Vec<Triangle> = bvh
            .primitive_indices
            .iter()
            .map(|&i| tris[i as usize])
            .collect();
        let faces = bvh
            .primitive_indices
            .iter()
            .map(|&i| kept[i as usize])
            .collect();
        Caster {
            bvh,
            triangles,
            faces,
        }
    }

    /// The closest hit of the ray `origin + t * direction`, `t > 0`, if any. `direction` need
    /// not be normalized; `t` is returned in units of its length.
    #[inline]
    pub fn closest_hit(&self, origin: DVec3, direction: DVec3) -> Option<Hit> {
        if self.triangles.is_empty() {
            return None;
        }
        let ray = BvhRay::new(
            Vec3A::from(origin.as_vec3()),
            Vec3A::from(direction.as_vec3()),
            0.0,
            f32::INFINITY,
        );
        let mut hit = RayHit::none();
        if self
            .bvh
            .ray_traverse(ray, &mut hit, |r, id| self.triangles[id].intersect(r))
        {
            Some(Hit {
                face: self.faces[hit.primitive_id as usize],
                t: hit.t,
            })
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_mesh::procedural;

    #[test]
    fn hits_the_analytic_face_of_a_plane() {
        // 10 x 10 quads over [-0.5, 0.5]^2 at z = 0; face order row-major, (a,b,c),(a,c,d).
        let m = procedural::grid_plane(1.0, 10);
        let c = Caster::new(&m);
        for &(x, y) in &[(0.03, 0.01), (-0.41, 0.27), (0.449, -0.449), (0.12, 0.33)] {
            let h = c
                .closest_hit(DVec3::new(x, y, 2.0), DVec3::new(0.0, 0.0, -1.0))
                .unwrap();
            let (i, j) = (
                ((x + 0.5) * 10.0).floor() as usize,
                ((y + 0.5) * 10.0).floor() as usize,
            );
            // In the cell, the diagonal from (i, j) to (i+1, j+1) splits (a,b,c) below from
            // (a,c,d) above.
            let (fx, fy) = ((x + 0.5) * 10.0 - i as f64, (y + 0.5) * 10.0 - j as f64);
            let expected = 2 * (j * 10 + i) + usize::from(fy > fx);
            assert_eq!(h.face as usize, expected, "({x}, {y})");
            assert!((h.t - 2.0).abs() < 1e-5);
        }
        assert!(c
            .closest_hit(DVec3::new(0.7, 0.0, 2.0), DVec3::new(0.0, 0.0, -1.0))
            .is_none());
        // Rays leave from the origin forwards only.
        assert!(c
            .closest_hit(DVec3::new(0.0, 0.0, 2.0), DVec3::new(0.0, 0.0, 1.0))
            .is_none());
    }

    #[test]
    fn closest_of_two_plates_and_degenerate_faces_are_skipped() {
        let mut m = procedural::parallel_plates(1.0, 4, 0.01);
        let n = m.faces.len() as u32;
        // A degenerate face across the ray path.
        m.positions.push(DVec3::new(0.0, 0.0, 1.0).as_vec3());
        let v = m.positions.len() as u32 - 1;
        m.faces.push([v, v, v]);
        let c = Caster::new(&m);
        let h = c
            .closest_hit(DVec3::new(0.1, 0.13, 1.0), DVec3::new(0.0, 0.0, -1.0))
            .unwrap();
        assert!(h.face < n / 2, "upper plate first");
        let h = c
            .closest_hit(DVec3::new(0.1, 0.13, -1.0), DVec3::new(0.0, 0.0, 1.0))
            .unwrap();
        assert!(h.face >= n / 2 && h.face < n, "lower plate from below");
    }
}
