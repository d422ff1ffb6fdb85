//! Implementations kept for comparison, not used by the pipeline: a caster tracing one
//! ray at a time through an obvhs compressed wide BVH with obvhs' Möller-Trumbore triangle
//! test (`obvhs::triangle::Triangle::intersect`), which is not watertight: a ray through an
//! edge shared by two faces can miss both. Benchmarks and tests compare [`crate::Caster`]
//! with it.

use glam::{DVec3, Vec3A};
use meshgaze_mesh::Mesh;
use obvhs::{
    cwbvh::{builder::build_cwbvh_from_tris, CwBvh},
    ray::{Ray as BvhRay, RayHit},
    triangle::Triangle,
    BvhBuildParams,
};

use crate::caster::{hittable_triangles, Hit};

/// One ray at a time through an obvhs compressed wide BVH (CWBVH): the baseline for
/// benchmarks and a cross-check of [`crate::Caster`] in tests.
pub struct CwbvhCaster {
    bvh: CwBvh,
    /// Triangles in BVH primitive order, so traversal reads them sequentially.
    triangles: Vec<Triangle>,
    /// Mesh face index of each BVH primitive.
    faces: Vec<u32>,
}

impl CwbvhCaster {
    /// Builds the CWBVH over the non-degenerate faces of `mesh` with obvhs' fast preset.
    pub fn new(mesh: &Mesh) -> CwbvhCaster {
        let (tris, kept) = hittable_triangles(mesh);
        if tris.is_empty() {
            return CwbvhCaster {
                bvh: CwBvh::default(),
                triangles: Vec::new(),
                faces: Vec::new(),
            };
        }
        let bvh = build_cwbvh_from_tris(
            &tris,
            BvhBuildParams::fast_build(),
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
        CwbvhCaster {
            bvh,
            triangles,
            faces,
        }
    }

    /// As [`crate::Caster::closest_hit`], with obvhs' Möller-Trumbore test.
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
