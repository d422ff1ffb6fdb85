//! Eq. 8: per-face gaze density, accumulated from the kept hits of every ray of every sample.

use glam::DVec3;
use meshgaze_gaze::{MeshRay, Recording, Scene};
use meshgaze_mesh::Mesh;
use rayon::prelude::*;
use serde::Serialize;

use crate::{grazing::keep_hit, rng::sample_rng, view_cone::bundle, Caster, SamplingParams};

/// A usable gaze ray in the mesh frame (re-exported from the gaze stage).
pub type SampleRay = MeshRay;

/// S_raw per face (Eq. 8), with the splits needed downstream.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FaceHits {
    /// Kept hits per face over all samples of all subjects.
    pub face_hits: Vec<u32>,
    /// The same from odd-numbered samples (numbered per subject from 0), for Eq. 12.
    pub face_hits_odd: Vec<u32>,
    /// The same from even-numbered samples.
    pub face_hits_even: Vec<u32>,
    /// Per subject, in subject order.
    pub face_hits_by_subject: Vec<Vec<u32>>,
}

impl FaceHits {
    /// Fraction of faces with at least one kept hit (Table 2's coverage).
    pub fn coverage(&self) -> f64 {
        if self.face_hits.is_empty() {
            return 0.0;
        }
        self.face_hits.iter().filter(|&&h| h > 0).count() as f64 / self.face_hits.len() as f64
    }
}

/// Ray counts of one sampling run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct RayCounts {
    pub samples_cast: u64,
    pub rays_cast: u64,
    /// Rays that hit any face.
    pub rays_hit: u64,
    /// Hits that passed the grazing filter (Eq. 5).
    pub rays_kept: u64,
}

/// What `meshgaze sample` reports in summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct SamplingSummary {
    pub faces: usize,
    pub subjects: usize,
    pub samples_total: u64,
    pub samples_valid: u64,
    pub samples_skipped: meshgaze_gaze::SkipCounts,
    pub rays_cast: u64,
    pub rays_hit: u64,
    pub rays_kept: u64,
    pub coverage: f64,
    pub strategy: crate::Strategy,
    pub params: SamplingParams,
}

/// Casts every sample's rays and accumulates the kept hits per face. Samples are processed in
/// parallel; each draws from its own random stream (seed, subject, index), so the result is
/// bit-identical for any thread count. `progress` is called with the number of samples done.
pub fn sample_recording(
    mesh: &Mesh,
    caster: &Caster,
    subjects: usize,
    rays: &[SampleRay],
    params: &SamplingParams,
    progress: &(dyn Fn(u64) + Sync),
) -> (FaceHits, RayCounts) {
    let normals: Vec<DVec3> = mesh.face_normals().iter().map(|n| n.as_dvec3()).collect();
    let nf = mesh.faces.len();
    const CHUNK: usize = 512;
    // Per chunk: (sample position in `rays`, kept face) pairs in order, plus counts.
    let chunks: Vec<(Vec<(u32, u32)>, RayCounts)> = rays
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            let mut kept = Vec::with_capacity(chunk.len() * params.rays() as usize);
            let mut counts = RayCounts::default();
            let mut dirs = Vec::with_capacity(params.rays() as usize);
            let mut cast = Vec::with_capacity(params.rays() as usize);
            for (k, s) in chunk.iter().enumerate() {
                let pos = (c * CHUNK + k) as u32;
                let mut rng = sample_rng(params.seed, s.subject, s.index);
                dirs.clear();
                bundle(s.ray.direction, params, &mut rng, &mut dirs);
                cast.clear();
                cast.resize(dirs.len(), None);
                caster.cast_bundle(s.ray.origin, &dirs, &mut cast);
                counts.samples_cast += 1;
                for (&d, &hit) in dirs.iter().zip(&cast) {
                    counts.rays_cast += 1;
                    if let Some(hit) = hit {
                        counts.rays_hit += 1;
                        let n = normals[hit.face as usize];
                        if keep_hit(n, d, params.grazing_threshold, params.two_sided) {
                            counts.rays_kept += 1;
                            kept.push((pos, hit.face));
                        }
                    }
                }
            }
            progress(chunk.len() as u64);
            (kept, counts)
        })
        .collect();

    let mut hits = FaceHits {
        face_hits: vec![0; nf],
        face_hits_odd: vec![0; nf],
        face_hits_even: vec![0; nf],
        face_hits_by_subject: vec![vec![0; nf]; subjects],
    };
    let mut total = RayCounts::default();
    for (kept, counts) in chunks {
        total.samples_cast += counts.samples_cast;
        total.rays_cast += counts.rays_cast;
        total.rays_hit += counts.rays_hit;
        total.rays_kept += counts.rays_kept;
        for (pos, face) in kept {
            let s = &rays[pos as usize];
            let f = face as usize;
            hits.face_hits[f] += 1;
            if s.index % 2 == 1 {
                hits.face_hits_odd[f] += 1;
            } else {
                hits.face_hits_even[f] += 1;
            }
            if let Some(sub) = hits.face_hits_by_subject.get_mut(s.subject as usize) {
                sub[f] += 1;
            }
        }
    }
    (hits, total)
}

/// The whole acquisition stage for one recording: gaze rays into the mesh frame with the
/// scene's poses, then [`sample_recording`]. `mesh` is in the file's frame.
pub fn acquire(
    mesh: &Mesh,
    caster: &Caster,
    recording: &Recording,
    scene: &Scene,
    params: &SamplingParams,
    progress: &(dyn Fn(u64) + Sync),
) -> (FaceHits, SamplingSummary) {
    let rays = recording.mesh_rays(scene, mesh.aabb_diagonal() as f64);
    let (hits, counts) = sample_recording(
        mesh,
        caster,
        recording.subjects.len(),
        &rays,
        params,
        progress,
    );
    let summary = SamplingSummary {
        faces: mesh.faces.len(),
        subjects: recording.subjects.len(),
        samples_total: recording.samples.len() as u64,
        samples_valid: counts.samples_cast,
        samples_skipped: recording.skip_counts(),
        rays_cast: counts.rays_cast,
        rays_hit: counts.rays_hit,
        rays_kept: counts.rays_kept,
        coverage: hits.coverage(),
        strategy: params.strategy,
        params: params.clone(),
    };
    (hits, summary)
}
