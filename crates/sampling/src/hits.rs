//! Eq. 8: per-face gaze density, accumulated from the kept hits of every ray of every sample.

use glam::DVec3;
use meshgaze_gaze::{MeshRay, Recording, Scene};
use meshgaze_mesh::Mesh;
use rayon::prelude::*;
use serde::Serialize;

use crate::{grazing::keep_hit, view_cone::sample_bundle, AlignmentReport, Caster, SamplingParams};

/// Kept hits of one chunk of samples, bucketed by face range: (face, subject << 1 | parity).
type FaceBuckets = Vec<Vec<(u32, u32)>>;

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
    /// Where the rays start and land relative to the mesh, with warnings.
    pub alignment: AlignmentReport,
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
    let nf = mesh.faces.len();
    let (normals, order) =
        rayon::join(|| mesh.face_normals(), || spatial_order(mesh, caster, rays));
    // Kept hits are bucketed by face range so that the ranges can be summed in parallel; the
    // counts do not depend on how the work is split.
    // At most this many face ranges, whatever the thread count.
    const MAX_PARTS: usize = 64;
    // Samples per work item.
    const CHUNK: usize = 256;
    // Spare capacity per bucket over its expected share of the kept hits.
    const SLACK: usize = 16;
    let parts = rayon::current_num_threads().clamp(1, MAX_PARTS);
    let part_len = nf.div_ceil(parts).max(1);
    // Per chunk: per face range, (kept face, subject << 1 | sample parity), plus counts.
    let chunks: Vec<(FaceBuckets, RayCounts)> = order
        .par_chunks(CHUNK)
        .map(|chunk| {
            let expected = chunk.len() * params.rays() as usize / parts + SLACK;
            let mut kept: Vec<Vec<(u32, u32)>> =
                (0..parts).map(|_| Vec::with_capacity(expected)).collect();
            let mut counts = RayCounts::default();
            let mut dirs = Vec::with_capacity(params.rays() as usize);
            let mut cast = Vec::with_capacity(params.rays() as usize);
            for &pos in chunk {
                let s = &rays[pos as usize];
                // Subjects past `subjects` count only in the totals, as a subject that no
                // per-subject array has.
                let subject = if (s.subject as usize) < subjects {
                    s.subject
                } else {
                    u32::MAX >> 1
                };
                let tag = (subject << 1) | (s.index & 1);
                sample_bundle(s, params, &mut dirs);
                cast.clear();
                cast.resize(dirs.len(), None);
                caster.cast_bundle(s.ray.origin, &dirs, &mut cast);
                counts.samples_cast += 1;
                counts.rays_cast += dirs.len() as u64;
                for (&d, &hit) in dirs.iter().zip(&cast) {
                    if let Some(hit) = hit {
                        counts.rays_hit += 1;
                        let n = normals[hit.face as usize].as_dvec3();
                        if keep_hit(n, d, params.grazing_threshold, params.two_sided) {
                            counts.rays_kept += 1;
                            kept[hit.face as usize / part_len].push((hit.face, tag));
                        }
                    }
                }
            }
            progress(chunk.len() as u64);
            (kept, counts)
        })
        .collect();
    sum_buckets(&chunks, nf, subjects, part_len)
}

/// Phase two of [`sample_recording`]: the per-face sums of the chunks' bucketed kept hits (one
/// task per face range of `part_len` faces), and the total counts.
fn sum_buckets(
    chunks: &[(FaceBuckets, RayCounts)],
    nf: usize,
    subjects: usize,
    part_len: usize,
) -> (FaceHits, RayCounts) {
    let parts = nf.div_ceil(part_len).max(1);
    let mut hits = FaceHits {
        face_hits: vec![0; nf],
        face_hits_odd: vec![0; nf],
        face_hits_even: vec![0; nf],
        // One zeroed allocation each rather than clones of one: pages never hit cost nothing.
        face_hits_by_subject: (0..subjects).map(|_| vec![0; nf]).collect(),
    };
    let mut total = RayCounts::default();
    for (_, counts) in chunks {
        total.samples_cast += counts.samples_cast;
        total.rays_cast += counts.rays_cast;
        total.rays_hit += counts.rays_hit;
        total.rays_kept += counts.rays_kept;
    }
    // One task per face range, each with its own slices of every array.
    let mut by_subject: Vec<Vec<&mut [u32]>> = (0..parts).map(|_| Vec::new()).collect();
    for sub in hits.face_hits_by_subject.iter_mut() {
        for (p, slice) in sub.chunks_mut(part_len).enumerate() {
            by_subject[p].push(slice);
        }
    }
    hits.face_hits
        .par_chunks_mut(part_len)
        .zip(hits.face_hits_odd.par_chunks_mut(part_len))
        .zip(hits.face_hits_even.par_chunks_mut(part_len))
        .zip(by_subject.par_iter_mut())
        .enumerate()
        .for_each(|(p, (((all, odd), even), by_subject))| {
            let start = (p * part_len) as u32;
            for (kept, _) in chunks {
                for &(face, tag) in &kept[p] {
                    let f = (face - start) as usize;
                    all[f] += 1;
                    if tag & 1 == 1 {
                        odd[f] += 1;
                    } else {
                        even[f] += 1;
                    }
                    if let Some(sub) = by_subject.get_mut((tag >> 1) as usize) {
                        sub[f] += 1;
                    }
                }
            }
        });
    (hits, total)
}

/// Positions in `rays` ordered so that samples looking at the same part of the mesh follow each
/// other (a Morton curve over where each gaze ray hits, or ends up near the mesh if it misses):
/// consecutive bundles then reuse the BVH nodes and triangles already in cache. Only the order
/// of work changes; every sample's hits are the same.
fn spatial_order(mesh: &Mesh, caster: &Caster, rays: &[SampleRay]) -> Vec<u32> {
    let (lo, hi) = mesh.aabb();
    let (lo, hi) = (lo.as_dvec3(), hi.as_dvec3());
    let centre = (lo + hi) * 0.5;
    let scale = (hi - lo).max_element().max(f64::MIN_POSITIVE);
    let mut keyed: Vec<(u64, u32)> = rays
        .par_iter()
        .enumerate()
        .map(|(i, s)| {
            let (o, d) = (s.ray.origin, s.ray.direction);
            let p = match caster.closest_hit(o, d) {
                Some(h) => o + d * h.t as f64,
                None => o + d * (centre - o).length(),
            };
            let q = ((p - lo) / scale).clamp(DVec3::ZERO, DVec3::ONE)
                * ((1u64 << MORTON_BITS) - 1) as f64;
            (morton3(q.x as u64, q.y as u64, q.z as u64), i as u32)
        })
        .collect();
    keyed.par_sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// Bits per coordinate of a 3-D Morton code in a `u64`.
const MORTON_BITS: u32 = 21;

/// Interleaves the low `MORTON_BITS` bits of `x`, `y` and `z` (the standard "binary magic
/// numbers" spread).
fn morton3(x: u64, y: u64, z: u64) -> u64 {
    fn spread(mut v: u64) -> u64 {
        v &= 0x1f_ffff;
        v = (v | (v << 32)) & 0x001f_0000_0000_ffff;
        v = (v | (v << 16)) & 0x001f_0000_ff00_00ff;
        v = (v | (v << 8)) & 0x100f_00f0_0f00_f00f;
        v = (v | (v << 4)) & 0x10c3_0c30_c30c_30c3;
        v = (v | (v << 2)) & 0x1249_2492_4924_9249;
        v
    }
    spread(x) | (spread(y) << 1) | (spread(z) << 2)
}

/// The whole acquisition stage for one recording: gaze rays into the mesh frame with the
/// scene's poses, then [`sample_recording`], and the [`AlignmentReport`] of the run. `mesh`
/// is in the file's frame.
pub fn acquire(
    mesh: &Mesh,
    caster: &Caster,
    recording: &Recording,
    scene: &Scene,
    params: &SamplingParams,
    progress: &(dyn Fn(u64) + Sync),
) -> (FaceHits, SamplingSummary) {
    let diagonal = mesh.aabb_diagonal() as f64;
    let rays = recording.mesh_rays(scene, diagonal);
    let (hits, counts) = sample_recording(
        mesh,
        caster,
        recording.subjects.len(),
        &rays,
        params,
        progress,
    );
    let alignment = AlignmentReport::new(
        mesh,
        &rays,
        &counts,
        &hits.face_hits,
        scene.pose(0.0, diagonal).scale,
        *scene == Scene::default(),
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
        alignment,
    };
    (hits, summary)
}
