//! Closest-hit ray casting against a mesh: packet traversal of a binary BVH for ray bundles,
//! and the former single-ray obvhs CWBVH caster as a reference.

use glam::{DVec3, Vec3A};
use meshgaze_mesh::Mesh;

use crate::packet::{PacketBvh, MAX_PACKET};
use obvhs::{
    bvh2::builder::build_bvh2_from_tris,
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

/// Triangles of the non-degenerate faces of `mesh` (degenerate faces cannot be hit), with the
/// face index of each.
fn hittable_triangles(mesh: &Mesh) -> (Vec<Triangle>, Vec<u32>) {
    let degenerate = mesh.degenerate_faces();
    let mut skip = vec![false; mesh.faces.len()];
    for &f in &degenerate {
        skip[f as usize] = true;
    }
    let kept: Vec<u32> = (0..mesh.faces.len() as u32)
        .filter(|&f| !skip[f as usize])
        .collect();
    let tris = kept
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
    (tris, kept)
}

#[doc(hidden)]
pub static MODE: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);

/// A mesh prepared for ray casting. Built once, shared by all threads.
///
/// Bundles of rays from one origin ([`Caster::cast_bundle`]) are traced together as packets
/// through a binary BVH ([`crate::packet`]); single rays use the same structure.
pub struct Caster {
    bvh: PacketBvh,
    /// Mesh face index of each BVH primitive slot.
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
        let (tris, kept) = hittable_triangles(mesh);
        if tris.is_empty() {
            return Caster {
                bvh: PacketBvh::default(),
                faces: Vec::new(),
            };
        }
        let bvh2 = build_bvh2_from_tris(&tris, build, &mut std::time::Duration::default());
        let bvh = PacketBvh::from_bvh2(&bvh2, &tris);
        let faces = (0..bvh.slots() as u32)
            .map(|p| match bvh.input_index(p) {
                u32::MAX => u32::MAX,
                i => kept[i as usize],
            })
            .collect();
        Caster { bvh, faces }
    }

    /// Rays per node below which bundles split into single rays (tuning).
    #[doc(hidden)]
    pub fn set_packet_min(&mut self, n: u32) {
        self.bvh.set_packet_min(n);
    }

    /// Turns the run-time selected AVX node test off (tuning and tests).
    #[doc(hidden)]
    pub fn set_avx(&mut self, on: bool) {
        self.bvh.set_avx(on);
    }

    /// The closest hit of the ray `origin + t * direction`, `t > 0`, if any. `direction` need
    /// not be normalized; `t` is returned in units of its length.
    #[inline]
    pub fn closest_hit(&self, origin: DVec3, direction: DVec3) -> Option<Hit> {
        let mut out = [None];
        self.cast_bundle(origin, &[direction], &mut out);
        out[0]
    }

    /// The closest hit of each ray `origin + t * directions[i]` into `hits[i]`, as
    /// [`Caster::closest_hit`] would give it, but traced as packets: far faster for bundles
    /// of nearby directions. `hits` must be at least as long as `directions`.
    pub fn cast_bundle(&self, origin: DVec3, directions: &[DVec3], hits: &mut [Option<Hit>]) {
        assert!(
            hits.len() >= directions.len(),
            "hits shorter than directions"
        );
        let mut raw = [(u32::MAX, f32::INFINITY); MAX_PACKET];
        for (dirs, out) in directions
            .chunks(MAX_PACKET)
            .zip(hits.chunks_mut(MAX_PACKET))
        {
            match MODE.load(std::sync::atomic::Ordering::Relaxed) {
                0 => self.bvh.cast_packet(origin, dirs, &mut raw[..dirs.len()]),
                1 => self.bvh.cast_each(origin, dirs, &mut raw[..dirs.len()]),
                _ => self.bvh.cast_each(origin, dirs, &mut raw[..dirs.len()]),
            }
            for (h, &(prim, t)) in out.iter_mut().zip(&raw[..dirs.len()]) {
                *h = (prim != u32::MAX).then(|| Hit {
                    face: self.faces[prim as usize],
                    t,
                });
            }
        }
    }
}

/// The previous caster: one ray at a time through an obvhs compressed wide BVH (CWBVH). Kept as
/// the baseline for benchmarks and as an independent cross-check of [`Caster`] in tests.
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

    /// As [`Caster::closest_hit`].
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
