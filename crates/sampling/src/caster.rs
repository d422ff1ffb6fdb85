//! Closest-hit ray casting against a mesh: [`Caster`] traces bundles of rays from one origin
//! together through a wide BVH built for that, with a watertight ray/triangle test. A
//! one-ray-at-a-time obvhs caster is in [`crate::reference`] for comparison.

use glam::DVec3;
use meshgaze_mesh::Mesh;
use obvhs::{triangle::Triangle, BvhBuildParams};
use rayon::prelude::*;

use crate::packet::{PacketBvh, MAX_PACKET};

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
pub(crate) fn hittable_triangles(mesh: &Mesh) -> (Vec<Triangle>, Vec<u32>) {
    let degenerate = mesh.degenerate_faces();
    let mut skip = vec![false; mesh.faces.len()];
    for &f in &degenerate {
        skip[f as usize] = true;
    }
    let kept: Vec<u32> = (0..mesh.faces.len() as u32)
        .filter(|&f| !skip[f as usize])
        .collect();
    let tris = kept
        .par_iter()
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

/// A mesh prepared for ray casting. Built once, shared by all threads.
///
/// An obvhs binary BVH (PLOC, fast preset) is flattened into 8-wide nodes with each leaf's
/// triangles stored together with their face indices; bundles of rays from one origin
/// ([`Caster::cast_bundle`]) descend it as packets and single rays ([`Caster::closest_hit`])
/// one by one, both with the same watertight triangle test (Woop, Benthin and Wald 2013), so
/// a ray through an edge or vertex shared by faces hits one of them. Hit distances are those
/// of [`crate::reference::CwbvhCaster`] (the same plane-distance arithmetic).
pub struct Caster {
    /// Its casts return mesh face indices.
    bvh: PacketBvh,
}

impl Caster {
    /// Builds the BVH over the non-degenerate faces of `mesh` (degenerate faces cannot be hit)
    /// with [`Caster::BUILD`]. Coordinates are in the mesh's own frame.
    pub fn new(mesh: &Mesh) -> Caster {
        Self::with_build_params(mesh, Self::BUILD)
    }

    /// The BVH build of [`Caster::new`]: PLOC with the shortest search and no reinsertion,
    /// leaves of up to 8 triangles collapsed by the SAH. Against obvhs' `fast_build` preset it
    /// builds in about three quarters of the time for about the same casting speed
    /// (docs/performance.md, "BVH"); hits do not depend on the build.
    pub const BUILD: BvhBuildParams = BvhBuildParams {
        ploc_search_distance: obvhs::ploc::PlocSearchDistance::Minimum,
        search_depth_threshold: 0,
        reinsertion_batch_ratio: 0.0,
        ..BvhBuildParams::fast_build()
    };

    /// [`Caster::new`] with explicit BVH build settings (a quality/speed trade-off): PLOC's
    /// search, depth threshold, sort precision and reinsertion, and the leaf collapse's
    /// `max_prims_per_leaf` (at most 256) and `collapse_traversal_cost`.
    pub fn with_build_params(mesh: &Mesh, build: BvhBuildParams) -> Caster {
        let (tris, kept) = hittable_triangles(mesh);
        if tris.is_empty() {
            return Caster {
                bvh: PacketBvh::default(),
            };
        }
        let bvh = PacketBvh::build(&tris, &kept, build);
        Caster { bvh }
    }

    /// The closest hit of the ray `origin + t * direction`, `t > 0`, if any. `direction` need
    /// not be normalized; `t` is returned in units of its length.
    #[inline]
    pub fn closest_hit(&self, origin: DVec3, direction: DVec3) -> Option<Hit> {
        let mut raw = [(u32::MAX, f32::INFINITY)];
        self.bvh.cast_each(origin, &[direction], &mut raw);
        self.hit(raw[0])
    }

    /// The faces in the order of the BVH's leaves (spatially coherent), each hittable face once.
    pub fn face_order(&self) -> Vec<u32> {
        self.bvh.ids_in_slot_order()
    }

    #[inline]
    fn hit(&self, (face, t): (u32, f32)) -> Option<Hit> {
        (face != u32::MAX).then_some(Hit { face, t })
    }

    /// The closest hit of each ray `origin + t * directions[i]` into `hits[i]`, as
    /// [`Caster::closest_hit`] would give it, but traced as packets of up to 128 rays, which
    /// suits bundles of nearby directions such as a view cone (see docs/performance.md).
    /// `hits` must be at least as long as `directions`. Each ray's hit depends on that ray
    /// alone.
    pub fn cast_bundle(&self, origin: DVec3, directions: &[DVec3], hits: &mut [Option<Hit>]) {
        self.cast_bundle_within(origin, directions, f32::INFINITY, hits);
    }

    /// [`Caster::cast_bundle`] for hits within `t <= tmax` (in units of each direction's
    /// length): the closest hit where it lies within `tmax`, else `None`. Culling what lies
    /// beyond makes short rays (e.g. to a point) cheaper.
    pub fn cast_bundle_within(
        &self,
        origin: DVec3,
        directions: &[DVec3],
        tmax: f32,
        hits: &mut [Option<Hit>],
    ) {
        assert!(
            hits.len() >= directions.len(),
            "hits shorter than directions"
        );
        let mut raw = [(u32::MAX, f32::INFINITY); MAX_PACKET];
        for (dirs, out) in directions
            .chunks(MAX_PACKET)
            .zip(hits.chunks_mut(MAX_PACKET))
        {
            self.bvh
                .cast_packet_within(origin, dirs, tmax, &mut raw[..dirs.len()]);
            for (h, &r) in out.iter_mut().zip(&raw[..dirs.len()]) {
                *h = self.hit(r);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{reference::CwbvhCaster, test_support};
    use meshgaze_mesh::procedural;
    use rand::SeedableRng;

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

    /// `n` directions within `half_angle` of `axis`, from a small deterministic generator.
    fn cone(seed: u64, axis: DVec3, half_angle: f64, n: usize) -> Vec<DVec3> {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        test_support::cone(&mut rng, axis, half_angle, n)
    }

    #[test]
    fn bundles_single_rays_and_the_previous_caster_agree() {
        let mut mesh = procedural::demo_scene();
        // A degenerate face, which neither caster may return.
        mesh.faces.push([0, 0, 1]);
        let new = Caster::new(&mesh);
        let old = CwbvhCaster::new(&mesh);
        let (mut ties, mut edge_rays) = (0, 0);
        for k in 0..80u64 {
            let a = k as f64 * 0.61;
            let o = DVec3::new(1.4 * a.cos(), 1.4 * a.sin(), 0.2 + 0.5 * (k % 3) as f64);
            let target = DVec3::new(0.3 * (a * 1.7).sin(), 0.3 * (a * 2.3).cos(), 0.3);
            // 300 rays: more than one packet.
            let dirs = cone(
                k,
                target - o,
                [1.0f64, 2.5, 8.0][k as usize % 3].to_radians(),
                300,
            );
            let mut hits = vec![None; dirs.len()];
            new.cast_bundle(o, &dirs, &mut hits);
            for (&d, &h) in dirs.iter().zip(&hits) {
                assert_eq!(h, new.closest_hit(o, d), "bundle vs single ray");
                let prev = old.closest_hit(o, d);
                if h.map(|h| h.t) != prev.map(|h| h.t) {
                    // The watertight and the previous test decide differently only for rays
                    // through an edge or vertex (within rounding): the face there on the
                    // other side, at the same distance up to rounding.
                    let (h, p) = (h.unwrap(), prev.unwrap());
                    let share = mesh.faces[h.face as usize]
                        .iter()
                        .any(|v| mesh.faces[p.face as usize].contains(v));
                    assert!(share, "faces {} and {} share no vertex", h.face, p.face);
                    let rel = ((h.t - p.t) / p.t).abs();
                    assert!(rel < 1e-6, "distance, {o} {d}: {} vs {}", h.t, p.t);
                    edge_rays += 1;
                } else if h.map(|h| h.face) != prev.map(|h| h.face) {
                    ties += 1;
                }
                assert!(h.is_none_or(|h| (h.face as usize) < mesh.faces.len() - 1));
            }
        }
        // Only rays through shared edges or vertices may pick the other face.
        assert!(
            ties + edge_rays <= 5,
            "{ties} ties, {edge_rays} rays at edges"
        );
    }

    #[test]
    fn a_mesh_of_degenerate_faces_is_never_hit() {
        let mut mesh = procedural::grid_plane(1.0, 1);
        for f in &mut mesh.faces {
            f[2] = f[1];
        }
        let c = Caster::new(&mesh);
        let dirs = cone(1, DVec3::new(0.0, 0.0, -1.0), 0.1, 50);
        let mut hits = vec![Some(Hit { face: 0, t: 0.0 }); 50];
        c.cast_bundle(DVec3::new(0.0, 0.0, 1.0), &dirs, &mut hits);
        assert!(hits.iter().all(Option::is_none));
        assert!(c
            .closest_hit(DVec3::new(0.0, 0.0, 1.0), DVec3::new(0.0, 0.0, -1.0))
            .is_none());
    }
}
