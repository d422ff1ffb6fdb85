//! Acquisition for the studies: one cast of a recording per strategy, keeping hits per
//! (participant, sample parity) so that every split of Eq. 12 and every participant subset can
//! be formed afterwards. SRS and VCS replay the same recording, so they share each sample's
//! central gaze ray.

use meshgaze_gaze::{Recording, Scene};
use meshgaze_mesh::Mesh;
use meshgaze_sampling::{sample_recording, Caster, FaceHits, RayCounts, SamplingParams};

/// Kept hits of one strategy by part: `parts[2 s + p]` holds participant `s`'s hits from the
/// samples whose index has parity `p` (1 = odd).
pub struct PartHits {
    pub parts: Vec<Vec<u32>>,
    /// All kept hits per face.
    pub face_hits: Vec<u32>,
    /// Fraction of faces with at least one kept hit.
    pub coverage: f64,
    pub counts: RayCounts,
}

/// Casts `recording` with `params`. Each (participant, parity) is cast as its own subject, so
/// the random streams are those of subject `2 s + p`; the result is as deterministic as
/// [`sample_recording`].
pub fn acquire_parts(
    mesh: &Mesh,
    caster: &Caster,
    recording: &Recording,
    scene: &Scene,
    params: &SamplingParams,
    progress: &(dyn Fn(u64) + Sync),
) -> PartHits {
    let mut rays = recording.mesh_rays(scene, mesh.aabb_diagonal() as f64);
    for r in &mut rays {
        r.subject = 2 * r.subject + (r.index & 1);
    }
    let (hits, counts): (FaceHits, RayCounts) = sample_recording(
        mesh,
        caster,
        2 * recording.subjects.len(),
        &rays,
        params,
        progress,
    );
    PartHits {
        coverage: hits.coverage(),
        face_hits: hits.face_hits,
        parts: hits.face_hits_by_subject,
        counts,
    }
}
