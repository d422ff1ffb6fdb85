//! Acquisition of a recording on a prepared mesh: the BVH, a cast per strategy with its
//! alignment report, the visibility masks of all of them, and fixations made from the samples.

use std::time::Instant;

use anyhow::Result;
use meshgaze_gaze::formats::check::SelfCheck;
use meshgaze_gaze::{detect_fixations, Detector, FixationParams, Recording, Scene};
use meshgaze_mesh::{Mesh, PreparedMesh};
use meshgaze_sampling::{
    sample_recording, Caster, FaceHits, RayCounts, SamplingParams, SamplingSummary, Visibility,
};

use crate::hits::Hits;
use crate::progress::Progress;
use crate::records::{FixationRecord, VisibilityRecord};
use crate::secs;

/// A mesh, a recording and its scene, loaded and checked.
pub struct Inputs {
    pub prepared: PreparedMesh,
    pub recording: Recording,
    pub scene: Scene,
    pub load_s: f64,
    /// Set when the recording holds one sample per fixation (`--samples fixations`).
    pub fixations: Option<FixationRecord>,
    /// With duration weighting: the weight of each sample of `recording`.
    pub weights: Option<Vec<f64>>,
    /// The self-check of a converted headset log (`--gaze-format` / `--gaze-profile`).
    pub gaze_check: Option<SelfCheck>,
}

/// Replaces the recording of `inputs` by one sample per fixation (with `duration_weighting`,
/// each new sample weighs its fixation's duration in seconds). Returns a warning when few
/// samples fall in fixations.
pub fn apply_fixations(
    inputs: &mut Inputs,
    params: FixationParams,
    duration_weighting: bool,
) -> Option<String> {
    let t = Instant::now();
    let found = detect_fixations(&inputs.recording, &params);
    inputs.recording = found.recording;
    let record = FixationRecord {
        params,
        counts: found.counts,
        duration_weighting,
        detection_s: secs(t),
    };
    let warning = fixation_warning(&record);
    inputs.weights = duration_weighting.then_some(found.durations);
    inputs.fixations = Some(record);
    warning
}

/// Below this share of the samples inside fixations, the detection most likely failed: in
/// free viewing most of the time is spent fixating.
const MIN_SHARE_IN_FIXATIONS: f64 = 0.3;

/// A warning when few samples fall in fixations, naming the likely cause and the flag to change.
fn fixation_warning(record: &FixationRecord) -> Option<String> {
    let c = &record.counts;
    let share = c.samples_in_fixations as f64 / c.samples_raw.max(1) as f64;
    if c.samples_raw == 0 || share >= MIN_SHARE_IN_FIXATIONS {
        return None;
    }
    let flag = match record.params.detector {
        Detector::Ivt => format!(
            "--velocity-threshold (now {} deg/s)",
            record.params.velocity_threshold_deg_s
        ),
        Detector::Idt => format!(
            "--dispersion-threshold (now {} deg)",
            record.params.dispersion_threshold_deg
        ),
    };
    Some(format!(
        "only {:.0}% of the {} samples fall in fixations ({} found): the tracker's noise is \
         probably above the detector's threshold; raise {flag} or check the recording \
         (docs/formats.md, Fixations)",
        100.0 * share,
        c.samples_raw,
        c.fixations
    ))
}

/// Casts a recording with `params`; returns the hits (weighted when `inputs` has weights),
/// summary and casting time.
pub fn cast(
    inputs: &Inputs,
    caster: &Caster,
    params: &SamplingParams,
    progress: &dyn Progress,
) -> (Hits, SamplingSummary, f64) {
    let t = Instant::now();
    let (hits, summary) = cast_recording(
        &inputs.prepared.mesh,
        caster,
        &inputs.recording,
        &inputs.scene,
        inputs.weights.as_deref(),
        params,
        progress,
    );
    (hits, summary, secs(t))
}

/// Casts `recording` in `scene` against `mesh` (Eqs. 1-5, 8): counts, or with `weights` (one
/// per sample) weighted sums.
pub fn cast_recording(
    mesh: &Mesh,
    caster: &Caster,
    recording: &Recording,
    scene: &Scene,
    weights: Option<&[f64]>,
    params: &SamplingParams,
    progress: &dyn Progress,
) -> (Hits, SamplingSummary) {
    let name = format!("{:?}", params.strategy).to_lowercase();
    progress.start(&name, recording.samples.len() as u64);
    let add = |n| progress.add(n);
    let out = match weights {
        None => {
            let (h, s) = meshgaze_sampling::acquire(mesh, caster, recording, scene, params, &add);
            (Hits::Counts(h), s)
        }
        Some(w) => {
            let (h, s) = meshgaze_sampling::acquire_weighted(
                mesh, caster, recording, w, scene, params, &add,
            );
            (Hits::Weighted(h), s)
        }
    };
    progress.finish();
    out
}

/// The masks of every strategy's hits: the recording's eye visibility is computed once, with
/// the faces hit by every strategy known visible (the union with each one's hits is the same).
pub fn visibility_of(
    mesh: &Mesh,
    caster: &meshgaze_sampling::Caster,
    (recording, scene): (&Recording, &Scene),
    params: &meshgaze_sampling::SamplingParams,
    hits: &[&Hits],
) -> (Vec<Visibility>, Vec<VisibilityRecord>) {
    let t = Instant::now();
    let known = (0..mesh.faces.len())
        .map(|f| !hits.is_empty() && hits.iter().all(|h| h.is_hit(f)))
        .collect();
    let (base, eyes) =
        meshgaze_sampling::recording_visibility(mesh, caster, recording, scene, params, known);
    let shared_s = secs(t);
    hits.iter()
        .map(|h| {
            let t = Instant::now();
            let vis = base.with_hits(mesh, |f| h.is_hit(f));
            let record = VisibilityRecord {
                counts: vis.counts(mesh, eyes),
                time_s: shared_s + secs(t),
            };
            (vis, record)
        })
        .unzip()
}

/// One strategy's acquisition: its parameters, hits, summary, casting time and visibility masks.
pub struct Cast {
    pub params: SamplingParams,
    pub hits: Hits,
    pub summary: SamplingSummary,
    pub cast_s: f64,
    pub visibility: Visibility,
    pub visibility_record: VisibilityRecord,
}

/// Every strategy's cast of one recording against one BVH.
pub struct Acquisition {
    /// Seconds building the BVH (shared by all casts).
    pub bvh_s: f64,
    /// Seconds computing the visibility masks, while the hits were handed to `write`.
    pub masks_s: f64,
    pub casts: Vec<Cast>,
}

/// Casts `inputs` once per entry of `strategies` against one BVH, calling `checked` with each
/// cast's summary as it ends (to print its alignment report, or stop under `--strict`), then
/// computes the visibility masks of all of them with `visibility`'s parameters while `write`
/// is given each cast's hits (to write them meanwhile, on another thread).
pub fn acquire(
    inputs: &Inputs,
    strategies: Vec<SamplingParams>,
    visibility: &SamplingParams,
    progress: &dyn Progress,
    checked: &mut dyn FnMut(&SamplingSummary) -> Result<()>,
    write: &(dyn Fn(&SamplingParams, &Hits) -> Result<()> + Sync),
) -> Result<Acquisition> {
    // === Build the BVH
    let t = Instant::now();
    progress.start("building the BVH", 0);
    let caster = Caster::new(&inputs.prepared.mesh);
    progress.finish();
    let bvh_s = secs(t);
    // === Cast
    let mut casts = Vec::new();
    for params in strategies {
        let (hits, summary, cast_s) = cast(inputs, &caster, &params, progress);
        checked(&summary)?;
        casts.push((params, hits, summary, cast_s));
    }
    // === Visibility, while the hits are written
    let t = Instant::now();
    let hits: Vec<&Hits> = casts.iter().map(|c| &c.1).collect();
    let mesh = &inputs.prepared.mesh;
    let shown = (&inputs.recording, &inputs.scene);
    let (written, (masks, records)) = rayon::join(
        || casts.iter().try_for_each(|c| write(&c.0, &c.1)),
        || visibility_of(mesh, &caster, shown, visibility, &hits),
    );
    written?;
    let masks_s = secs(t);
    // Its memory is returned off the critical path.
    meshgaze_core::process::drop_later(caster);
    let casts = casts
        .into_iter()
        .zip(masks.into_iter().zip(records))
        .map(
            |((params, hits, summary, cast_s), (visibility, visibility_record))| Cast {
                params,
                hits,
                summary,
                cast_s,
                visibility,
                visibility_record,
            },
        )
        .collect();
    Ok(Acquisition {
        bvh_s,
        masks_s,
        casts,
    })
}

// === Hits by participant and sample parity (the studies)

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
