//! Eq. 8: per-face gaze density, accumulated from the kept hits of every ray of every sample.

use glam::{DVec3, Vec3};
use meshgaze_core::morton::{self, morton3};
use meshgaze_gaze::{MeshRay, Recording, Scene};
use meshgaze_mesh::Mesh;
use rayon::prelude::*;
use serde::Serialize;

use crate::{
    grazing::keep_hit, view_cone::sample_bundle, AlignmentReport, Caster, Hit, SamplingParams,
};

/// Kept hits of one chunk of samples, bucketed by face range: (face, subject << 1 | parity).
type FaceBuckets = Vec<Vec<(u32, u32)>>;

/// A usable gaze ray in the mesh frame (re-exported from the gaze stage).
pub type SampleRay = MeshRay;

/// S_raw per face (Eq. 8), with the splits needed downstream: counts (`u32`), or with
/// duration weighting the summed weights of the kept hits (`f64`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaceHits<T = u32> {
    /// Kept hits per face over all samples of all subjects.
    pub face_hits: Vec<T>,
    /// The same from odd-numbered samples (numbered per subject from 0), for Eq. 12.
    pub face_hits_odd: Vec<T>,
    /// The same from even-numbered samples.
    pub face_hits_even: Vec<T>,
    /// Per subject, in subject order.
    pub face_hits_by_subject: Vec<Vec<T>>,
}

impl Eq for FaceHits<u32> {}

impl<T: Copy + Default + PartialOrd> FaceHits<T> {
    /// Fraction of faces with at least one kept hit (Table 2's coverage).
    pub fn coverage(&self) -> f64 {
        if self.face_hits.is_empty() {
            return 0.0;
        }
        let zero = T::default();
        self.face_hits.iter().filter(|&&h| h > zero).count() as f64 / self.face_hits.len() as f64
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

impl SamplingSummary {
    /// One line about a sampling run for the terminal.
    pub fn describe(&self) -> String {
        let skipped = self.samples_skipped;
        format!(
            "{}: {} samples ({} valid; skipped {} invalid, {} NaN, {} zero-direction), {} rays cast, {} hit, {} kept, coverage {:.2}% of {} faces",
            format!("{:?}", self.strategy).to_uppercase(),
            self.samples_total,
            self.samples_valid,
            skipped.flagged_invalid,
            skipped.non_finite,
            skipped.zero_direction,
            self.rays_cast,
            self.rays_hit,
            self.rays_kept,
            100.0 * self.coverage,
            self.faces
        )
    }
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
    let key = |_: usize, s: &SampleRay| tag(s, subjects);
    let (chunks, part_len) = cast_buckets(mesh, caster, rays, params, progress, &key);
    sum_buckets(&chunks, mesh.faces.len(), subjects, part_len, |tag| {
        (tag, 1u32)
    })
}

/// [`sample_recording`] with each kept hit of `rays[i]` weighted by `weights[i]` (e.g. the
/// duration of the fixation it stands for). Each face's weights are summed in an order fixed
/// by the samples alone, so the sums are bit-identical for any thread count.
pub fn sample_recording_weighted(
    mesh: &Mesh,
    caster: &Caster,
    subjects: usize,
    rays: &[SampleRay],
    weights: &[f64],
    params: &SamplingParams,
    progress: &(dyn Fn(u64) + Sync),
) -> (FaceHits<f64>, RayCounts) {
    assert_eq!(rays.len(), weights.len(), "one weight per ray");
    let key = |pos: usize, _: &SampleRay| pos as u32;
    let (chunks, part_len) = cast_buckets(mesh, caster, rays, params, progress, &key);
    sum_buckets(&chunks, mesh.faces.len(), subjects, part_len, |pos| {
        let pos = pos as usize;
        (tag(&rays[pos], subjects), weights[pos])
    })
}

/// A sample's subject and parity, `subject << 1 | index & 1`. Subjects past `subjects` count
/// only in the totals, as a subject that no per-subject array has.
fn tag(s: &SampleRay, subjects: usize) -> u32 {
    let subject = if (s.subject as usize) < subjects {
        s.subject
    } else {
        u32::MAX >> 1
    };
    (subject << 1) | (s.index & 1)
}

/// Phase one of [`sample_recording`]: every sample's bundle cast, its kept hits bucketed by
/// face range as (face, `key(position, sample)`), per chunk of samples, with the counts;
/// returns the chunks and the length of a face range.
fn cast_buckets(
    mesh: &Mesh,
    caster: &Caster,
    rays: &[SampleRay],
    params: &SamplingParams,
    progress: &(dyn Fn(u64) + Sync),
    key: &(dyn Fn(usize, &SampleRay) -> u32 + Sync),
) -> (Vec<(FaceBuckets, RayCounts)>, usize) {
    let nf = mesh.faces.len();
    let (normals, order) = rayon::join(
        || mesh.face_normals(),
        || SpatialOrder::new(mesh).order(caster, rays),
    );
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
    // Per chunk: per face range, (kept face, key), plus counts.
    let chunks: Vec<(FaceBuckets, RayCounts)> = order
        .par_chunks(CHUNK)
        .map(|chunk| {
            let expected = chunk.len() * params.rays() as usize / parts + SLACK;
            let mut kept: Vec<Vec<(u32, u32)>> =
                (0..parts).map(|_| Vec::with_capacity(expected)).collect();
            let mut counts = RayCounts::default();
            let mut scratch = BundleScratch::new(params);
            for &pos in chunk {
                let s = &rays[pos as usize];
                let tag = key(pos as usize, s);
                cast_sample(
                    caster,
                    &normals,
                    s,
                    params,
                    &mut scratch,
                    &mut counts,
                    |face| kept[face as usize / part_len].push((face, tag)),
                );
            }
            progress(chunk.len() as u64);
            (kept, counts)
        })
        .collect();
    (chunks, part_len)
}

/// The reusable buffers of [`cast_sample`]: one bundle's directions and hits.
#[derive(Debug, Clone, Default)]
pub struct BundleScratch {
    dirs: Vec<DVec3>,
    cast: Vec<Option<Hit>>,
}

impl BundleScratch {
    /// Buffers sized for one bundle of `params`.
    pub fn new(params: &SamplingParams) -> BundleScratch {
        BundleScratch {
            dirs: Vec::with_capacity(params.rays() as usize),
            cast: Vec::with_capacity(params.rays() as usize),
        }
    }
}

/// One sample's step of [`sample_recording`]: its bundle (Eqs. 1-4, from the sample's own
/// seeded stream) cast against the mesh, with `keep(face)` called for every hit that passes
/// the grazing filter (Eq. 5), in ray order, and the sample's rays added to `counts`.
/// `normals` are the mesh's unit face normals ([`Mesh::face_normals`]).
pub fn cast_sample(
    caster: &Caster,
    normals: &[Vec3],
    s: &SampleRay,
    params: &SamplingParams,
    scratch: &mut BundleScratch,
    counts: &mut RayCounts,
    mut keep: impl FnMut(u32),
) {
    let BundleScratch { dirs, cast } = scratch;
    sample_bundle(s, params, dirs);
    cast.clear();
    cast.resize(dirs.len(), None);
    caster.cast_bundle(s.ray.origin, dirs, cast);
    counts.samples_cast += 1;
    counts.rays_cast += dirs.len() as u64;
    for (&d, &hit) in dirs.iter().zip(cast.iter()) {
        if let Some(hit) = hit {
            counts.rays_hit += 1;
            let n = normals[hit.face as usize].as_dvec3();
            if keep_hit(n, d, params.grazing_threshold, params.two_sided) {
                counts.rays_kept += 1;
                keep(hit.face);
            }
        }
    }
}

/// Per-face hits grown one sample at a time, as samples arrive: the same counts as
/// [`sample_recording`] over the same samples in any order (integer sums commute).
#[derive(Debug, Clone)]
pub struct RunningHits {
    pub hits: FaceHits,
    pub counts: RayCounts,
    /// Faces with at least one kept hit, kept up to date so coverage costs nothing to read.
    faces_hit: usize,
    normals: Vec<Vec3>,
    scratch: BundleScratch,
}

impl RunningHits {
    /// No hits yet on `mesh`; per-subject arrays are added as subjects appear.
    pub fn new(mesh: &Mesh, params: &SamplingParams) -> RunningHits {
        let nf = mesh.faces.len();
        RunningHits {
            hits: FaceHits {
                face_hits: vec![0; nf],
                face_hits_odd: vec![0; nf],
                face_hits_even: vec![0; nf],
                face_hits_by_subject: Vec::new(),
            },
            counts: RayCounts::default(),
            faces_hit: 0,
            normals: mesh.face_normals(),
            scratch: BundleScratch::new(params),
        }
    }

    /// Casts one sample ([`cast_sample`]) and adds its kept hits to the totals, its parity's
    /// split and its subject's array; returns the sample's own counts.
    pub fn add(&mut self, caster: &Caster, s: &SampleRay, params: &SamplingParams) -> RayCounts {
        let nf = self.hits.face_hits.len();
        let by_subject = &mut self.hits.face_hits_by_subject;
        while by_subject.len() <= s.subject as usize {
            by_subject.push(vec![0; nf]);
        }
        let FaceHits {
            face_hits,
            face_hits_odd,
            face_hits_even,
            face_hits_by_subject,
        } = &mut self.hits;
        let parity = if s.index & 1 == 1 {
            face_hits_odd
        } else {
            face_hits_even
        };
        let subject = &mut face_hits_by_subject[s.subject as usize];
        let mut mine = RayCounts::default();
        let normals = &self.normals;
        let faces_hit = &mut self.faces_hit;
        cast_sample(
            caster,
            normals,
            s,
            params,
            &mut self.scratch,
            &mut mine,
            |f| {
                let f = f as usize;
                if face_hits[f] == 0 {
                    *faces_hit += 1;
                }
                face_hits[f] += 1;
                parity[f] += 1;
                subject[f] += 1;
            },
        );
        self.counts.samples_cast += mine.samples_cast;
        self.counts.rays_cast += mine.rays_cast;
        self.counts.rays_hit += mine.rays_hit;
        self.counts.rays_kept += mine.rays_kept;
        mine
    }

    /// [`FaceHits::coverage`] of the hits so far, from the running count.
    pub fn coverage(&self) -> f64 {
        let nf = self.hits.face_hits.len();
        if nf == 0 {
            0.0
        } else {
            self.faces_hit as f64 / nf as f64
        }
    }
}

/// Phase two of [`sample_recording`]: the per-face sums of the chunks' bucketed kept hits (one
/// task per face range of `part_len` faces), and the total counts. `resolve` turns a bucket's
/// key into the hit's tag (`subject << 1 | parity`) and weight.
fn sum_buckets<T>(
    chunks: &[(FaceBuckets, RayCounts)],
    nf: usize,
    subjects: usize,
    part_len: usize,
    resolve: impl Fn(u32) -> (u32, T) + Sync,
) -> (FaceHits<T>, RayCounts)
where
    T: Copy + Default + std::ops::AddAssign + Send + Sync,
{
    let parts = nf.div_ceil(part_len).max(1);
    let mut hits = FaceHits {
        face_hits: vec![T::default(); nf],
        face_hits_odd: vec![T::default(); nf],
        face_hits_even: vec![T::default(); nf],
        // One zeroed allocation each rather than clones of one: pages never hit cost nothing.
        face_hits_by_subject: (0..subjects).map(|_| vec![T::default(); nf]).collect(),
    };
    let mut total = RayCounts::default();
    for (_, counts) in chunks {
        total.samples_cast += counts.samples_cast;
        total.rays_cast += counts.rays_cast;
        total.rays_hit += counts.rays_hit;
        total.rays_kept += counts.rays_kept;
    }
    // One task per face range, each with its own slices of every array.
    let mut by_subject: Vec<Vec<&mut [T]>> = (0..parts).map(|_| Vec::new()).collect();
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
                for &(face, key) in &kept[p] {
                    let f = (face - start) as usize;
                    let (tag, w) = resolve(key);
                    all[f] += w;
                    if tag & 1 == 1 {
                        odd[f] += w;
                    } else {
                        even[f] += w;
                    }
                    if let Some(sub) = by_subject.get_mut((tag >> 1) as usize) {
                        sub[f] += w;
                    }
                }
            }
        });
    (hits, total)
}

/// Orders samples so that those looking at the same part of the mesh follow each other (a
/// Morton curve over where each gaze ray hits, or ends up near the mesh if it misses):
/// consecutive bundles then reuse the BVH nodes and triangles already in cache. Only the order
/// of work changes; every sample's hits are the same. Made once per mesh (its bounds).
#[derive(Debug, Clone, Copy)]
pub struct SpatialOrder {
    lo: DVec3,
    centre: DVec3,
    scale: f64,
}

impl SpatialOrder {
    pub fn new(mesh: &Mesh) -> SpatialOrder {
        let (lo, hi) = mesh.aabb();
        let (lo, hi) = (lo.as_dvec3(), hi.as_dvec3());
        SpatialOrder {
            lo,
            centre: (lo + hi) * 0.5,
            scale: (hi - lo).max_element().max(f64::MIN_POSITIVE),
        }
    }

    /// Positions in `rays` in curve order (ties by position).
    pub fn order(&self, caster: &Caster, rays: &[SampleRay]) -> Vec<u32> {
        let mut keyed: Vec<(u64, u32)> = rays
            .par_iter()
            .enumerate()
            .map(|(i, s)| (self.key(caster, s), i as u32))
            .collect();
        keyed.par_sort_unstable();
        keyed.into_iter().map(|(_, i)| i).collect()
    }

    /// The Morton code of where the gaze ray of `s` hits, or passes the mesh's centre.
    fn key(&self, caster: &Caster, s: &SampleRay) -> u64 {
        let (o, d) = (s.ray.origin, s.ray.direction);
        let p = match caster.closest_hit(o, d) {
            Some(h) => o + d * h.t as f64,
            None => o + d * (self.centre - o).length(),
        };
        let q = ((p - self.lo) / self.scale).clamp(DVec3::ZERO, DVec3::ONE)
            * ((1u64 << morton::BITS) - 1) as f64;
        morton3(q.x as u64, q.y as u64, q.z as u64)
    }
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
    let subjects = recording.subjects.len();
    let (hits, counts) = sample_recording(mesh, caster, subjects, &rays, params, progress);
    let summary = acquisition_summary(mesh, recording, scene, params, &rays, counts, &hits);
    (hits, summary)
}

/// The [`SamplingSummary`] of `hits` cast from `rays` (the mesh rays of `recording`), with
/// its [`AlignmentReport`]: what [`acquire`] reports, for hits grown elsewhere
/// ([`RunningHits`]).
pub fn acquisition_summary(
    mesh: &Mesh,
    recording: &Recording,
    scene: &Scene,
    params: &SamplingParams,
    rays: &[SampleRay],
    counts: RayCounts,
    hits: &FaceHits,
) -> SamplingSummary {
    let alignment = alignment_report(mesh, scene, rays, &counts, &hits.face_hits);
    summarize(mesh, recording, params, counts, hits.coverage(), alignment)
}

/// [`acquire`] with the kept hits of `recording.samples[i]` weighted by `weights[i]`
/// ([`sample_recording_weighted`]).
pub fn acquire_weighted(
    mesh: &Mesh,
    caster: &Caster,
    recording: &Recording,
    weights: &[f64],
    scene: &Scene,
    params: &SamplingParams,
    progress: &(dyn Fn(u64) + Sync),
) -> (FaceHits<f64>, SamplingSummary) {
    let diagonal = mesh.aabb_diagonal() as f64;
    let rays = recording.mesh_rays(scene, diagonal);
    // A mesh ray names its sample by (subject, index): the weight table in that layout.
    let mut table: Vec<Vec<f64>> = vec![Vec::new(); recording.subjects.len()];
    for (s, &w) in recording.samples.iter().zip(weights) {
        if let Some(t) = table.get_mut(s.subject as usize) {
            let i = s.index as usize;
            if t.len() <= i {
                t.resize(i + 1, 0.0);
            }
            t[i] = w;
        }
    }
    let ray_weights: Vec<f64> = rays
        .iter()
        .map(|r| {
            table
                .get(r.subject as usize)
                .and_then(|t| t.get(r.index as usize))
                .copied()
                .unwrap_or(0.0)
        })
        .collect();
    let subjects = recording.subjects.len();
    let (hits, counts) = sample_recording_weighted(
        mesh,
        caster,
        subjects,
        &rays,
        &ray_weights,
        params,
        progress,
    );
    let alignment = alignment_report(mesh, scene, &rays, &counts, &hits.face_hits);
    let summary = summarize(mesh, recording, params, counts, hits.coverage(), alignment);
    (hits, summary)
}

/// The [`AlignmentReport`] of one acquisition, with the scene's scale from mesh units to metres.
fn alignment_report(
    mesh: &Mesh,
    scene: &Scene,
    rays: &[SampleRay],
    counts: &RayCounts,
    face_hits: &[impl Copy + Into<f64>],
) -> AlignmentReport {
    let scale = scene.pose(0.0, mesh.aabb_diagonal() as f64).scale;
    AlignmentReport::new(
        mesh,
        rays,
        counts,
        face_hits,
        scale,
        *scene == Scene::default(),
    )
}

/// The summary of one acquisition.
fn summarize(
    mesh: &Mesh,
    recording: &Recording,
    params: &SamplingParams,
    counts: RayCounts,
    coverage: f64,
    alignment: AlignmentReport,
) -> SamplingSummary {
    SamplingSummary {
        faces: mesh.faces.len(),
        subjects: recording.subjects.len(),
        samples_total: recording.samples.len() as u64,
        samples_valid: counts.samples_cast,
        samples_skipped: recording.skip_counts(),
        rays_cast: counts.rays_cast,
        rays_hit: counts.rays_hit,
        rays_kept: counts.rays_kept,
        coverage,
        strategy: params.strategy,
        params: params.clone(),
        alignment,
    }
}
