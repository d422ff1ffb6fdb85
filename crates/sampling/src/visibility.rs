//! Visibility masks: the faces and vertices that some gaze ray of a recording could have
//! reached. A face is visible when it has a kept hit, or when from at least one of the
//! recording's eye positions its centroid is front-facing within the grazing threshold
//! (Eq. 5) and unoccluded. The vertices of visible faces are visible; a vertex that no face
//! uses never is.

use glam::DVec3;
use meshgaze_gaze::{Recording, Scene};
use meshgaze_mesh::Mesh;
use rayon::prelude::*;
use serde::Serialize;

use crate::{grazing::keep_hit, Caster, SampleRay, SamplingParams};

/// At most this many eye positions are tested ([`eye_positions`]).
pub const MAX_EYES: usize = 32;
/// Eye positions closer than this fraction of the mesh's AABB diagonal count as one.
pub const EYE_CELL: f64 = 0.01;
/// A centroid counts as reached when the closest hit along the ray to it is its own face or
/// lies within this fraction of the distance in front of it (coplanar or duplicate faces).
const REACH_TOLERANCE: f32 = 1e-4;
/// Casts to a centroid look for hits up to this distance (the centroid is at 1) first: the
/// closest hit, when it lies there, is the one a whole cast finds.
const REACH_LIMIT: f32 = 1.0 + 1e-3;
/// Rays per packet cast from one eye.
const PACKET: usize = 128;

/// Which faces and vertices some ray could reach.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Visibility {
    pub faces: Vec<bool>,
    pub vertices: Vec<bool>,
}

/// Counts of a visibility mask, for `summary.json`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VisibilityCounts {
    /// Eye positions tested.
    pub eye_positions: usize,
    pub faces_visible: usize,
    pub vertices_visible: usize,
    /// Vertices that no face uses (never visible).
    pub vertices_isolated: usize,
}

impl Visibility {
    /// The mask of `faces`, with the vertices of the visible faces.
    pub fn from_faces(mesh: &Mesh, faces: Vec<bool>) -> Visibility {
        let mut vertices = vec![false; mesh.positions.len()];
        for (f, _) in mesh.faces.iter().zip(&faces).filter(|(_, &v)| v) {
            for &v in f {
                vertices[v as usize] = true;
            }
        }
        Visibility { faces, vertices }
    }

    /// This mask with every face where `hit(face)` holds added.
    pub fn with_hits(&self, mesh: &Mesh, hit: impl Fn(usize) -> bool) -> Visibility {
        let faces = (0..self.faces.len())
            .map(|f| self.faces[f] || hit(f))
            .collect();
        Visibility::from_faces(mesh, faces)
    }

    /// Counts for a mask computed from `eyes` eye positions.
    pub fn counts(&self, mesh: &Mesh, eyes: usize) -> VisibilityCounts {
        VisibilityCounts {
            eye_positions: eyes,
            faces_visible: self.faces.iter().filter(|&&v| v).count(),
            vertices_visible: self.vertices.iter().filter(|&&v| v).count(),
            vertices_isolated: isolated_vertices(mesh).iter().filter(|&&v| v).count(),
        }
    }
}

/// Per vertex: true when no face uses it.
pub fn isolated_vertices(mesh: &Mesh) -> Vec<bool> {
    let mut isolated = vec![true; mesh.positions.len()];
    for f in &mesh.faces {
        for &v in f {
            isolated[v as usize] = false;
        }
    }
    isolated
}

/// Up to `max` eye positions (ray origins, mesh frame) that cover the recording: origins are
/// first merged on a grid of `cell` (mesh units), keeping each cell's first in ray order, then
/// thinned by farthest-point sampling from the first (ties to the earliest). Deterministic.
pub fn eye_positions(rays: &[SampleRay], cell: f64, max: usize) -> Vec<DVec3> {
    let cell = if cell > 0.0 { cell } else { f64::MIN_POSITIVE };
    let mut seen = std::collections::HashSet::new();
    let unique: Vec<DVec3> = rays
        .iter()
        .map(|r| r.ray.origin)
        .filter(|o| seen.insert((*o / cell).floor().as_i64vec3().to_array()))
        .collect();
    let mut chosen = Vec::new();
    let Some(&first) = unique.first() else {
        return chosen;
    };
    chosen.push(first);
    let mut gap: Vec<f64> = unique.iter().map(|p| p.distance_squared(first)).collect();
    while chosen.len() < max {
        let (best, d) = gap.iter().enumerate().fold(
            (0, 0.0),
            |acc, (i, &d)| if d > acc.1 { (i, d) } else { acc },
        );
        if d <= 0.0 {
            break;
        }
        let p = unique[best];
        chosen.push(p);
        for (g, q) in gap.iter_mut().zip(&unique) {
            *g = g.min(q.distance_squared(p));
        }
    }
    chosen
}

/// Faces whose centroid some eye in `eyes` sees front-on within the grazing threshold of
/// `params` (Eq. 5, `two_sided` honoured) and unoccluded, or already `known` visible (e.g. hit:
/// the result is the union, found without casting for those). Each face's answer depends on
/// that face alone, so the mask does not depend on the thread count.
pub fn visible_faces(
    mesh: &Mesh,
    caster: &Caster,
    eyes: &[DVec3],
    params: &SamplingParams,
    known: Vec<bool>,
) -> Vec<bool> {
    let centroids = mesh.face_centroids();
    let normals = mesh.face_normals();
    let mut visible = known;
    // Faces in the BVH's leaf order, so that each packet's rays go to nearby faces, then the
    // faces the BVH leaves out (degenerate ones, which may still be reached).
    let mut order = caster.face_order();
    let mut listed = vec![false; visible.len()];
    for &f in &order {
        listed[f as usize] = true;
    }
    order.extend((0..visible.len() as u32).filter(|&f| !listed[f as usize]));
    for &eye in eyes {
        // Only the faces not yet visible are looked at again: most are, from the first eyes
        // on (the order of the others is kept).
        order = order
            .into_par_iter()
            .filter(|&f| !visible[f as usize])
            .collect();
        let candidates: Vec<u32> = order
            .par_iter()
            .copied()
            .filter(|&f| {
                let f = f as usize;
                let d = (centroids[f].as_dvec3() - eye).normalize_or_zero();
                keep_hit(
                    normals[f].as_dvec3(),
                    d,
                    params.grazing_threshold,
                    params.two_sided,
                )
            })
            .collect();
        let reached: Vec<u32> = candidates
            .par_chunks(PACKET)
            .flat_map_iter(|faces| {
                // To each centroid, unnormalized: the centroid is at t = 1. Only hits up to
                // just past it decide, so the cast stops there; a ray with no hit that near
                // (none in practice: its own face lies there) is cast again in full.
                let dirs: Vec<DVec3> = faces
                    .iter()
                    .map(|&f| centroids[f as usize].as_dvec3() - eye)
                    .collect();
                let mut hits = vec![None; dirs.len()];
                caster.cast_bundle_within(eye, &dirs, REACH_LIMIT, &mut hits);
                for (h, &d) in hits.iter_mut().zip(&dirs) {
                    if h.is_none() {
                        *h = caster.closest_hit(eye, d);
                    }
                }
                faces
                    .iter()
                    .zip(hits)
                    .filter(|(&f, h)| {
                        h.is_some_and(|h| h.face == f || h.t >= 1.0 - REACH_TOLERANCE)
                    })
                    .map(|(&f, _)| f)
                    .collect::<Vec<u32>>()
            })
            .collect();
        for f in reached {
            visible[f as usize] = true;
        }
    }
    visible
}

/// The visibility of a recording's eye positions ([`eye_positions`] of its mesh rays, on a
/// grid of [`EYE_CELL`] of the mesh's diagonal, at most [`MAX_EYES`]), with the faces where
/// `known` holds added; returns the mask and the number of eye positions tested.
pub fn recording_visibility(
    mesh: &Mesh,
    caster: &Caster,
    recording: &Recording,
    scene: &Scene,
    params: &SamplingParams,
    known: Vec<bool>,
) -> (Visibility, usize) {
    let diagonal = mesh.aabb_diagonal() as f64;
    let rays = recording.mesh_rays(scene, diagonal);
    let eyes = eye_positions(&rays, EYE_CELL * diagonal, MAX_EYES);
    let faces = visible_faces(mesh, caster, &eyes, params, known);
    (Visibility::from_faces(mesh, faces), eyes.len())
}

#[cfg(test)]
#[path = "visibility_tests.rs"]
mod tests;
