//! What `sample` and `run` cast and write beyond the raw hits: fixations instead of raw samples
//! (`--samples fixations`, optionally duration-weighted), hits as counts or weights, and the
//! visibility masks `visible_faces.npy` / `visible_vertices.npy`.

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Result};
use clap::ValueEnum;
use meshgaze_export::{read_array, read_npz_arrays, write_npy, write_npz, Array, Values};
use meshgaze_gaze::{detect_fixations, Detector, FixationCounts, FixationParams};
use meshgaze_mesh::Mesh;
use meshgaze_sampling::{
    Caster, FaceHits, SamplingParams, SamplingSummary, Visibility, VisibilityCounts,
};
use serde::Serialize;

use super::common::{cast, secs, Inputs};

#[derive(ValueEnum, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SamplesArg {
    /// Every tracker sample.
    #[default]
    Raw,
    /// One sample per detected fixation.
    Fixations,
}

#[derive(ValueEnum, Clone, Copy, Debug)]
pub enum DetectorArg {
    Ivt,
    Idt,
}

/// Fixation flags of `sample` and `run`; unset ones keep the defaults of [`FixationParams`].
#[derive(clap::Args, Debug, Clone, Default)]
pub struct FixationArgs {
    /// Cast every raw sample, or one sample per fixation (mean head pose and gaze).
    #[arg(long, value_enum, default_value = "raw")]
    pub samples: SamplesArg,
    /// Fixation detector: velocity threshold (I-VT) or dispersion threshold (I-DT)
    /// [default: ivt].
    #[arg(long, value_enum)]
    pub fixation_detector: Option<DetectorArg>,
    /// I-VT velocity threshold in deg/s of head-frame gaze [default: 30].
    #[arg(long, value_name = "DEG_S")]
    pub velocity_threshold: Option<f64>,
    /// I-DT dispersion threshold in degrees (horizontal plus vertical range) [default: 1].
    #[arg(long, value_name = "DEG")]
    pub dispersion_threshold: Option<f64>,
    /// Shortest fixation kept, in ms [default: 60 for I-VT, 100 for I-DT].
    #[arg(long, value_name = "MS")]
    pub min_fixation_ms: Option<f64>,
    /// Merge adjacent fixations at most this far apart in time, in ms; 0 turns merging off
    /// [default: 75].
    #[arg(long, value_name = "MS")]
    pub merge_gap_ms: Option<f64>,
    /// ... and at most this far apart in direction, in degrees [default: 0.5].
    #[arg(long, value_name = "DEG")]
    pub merge_angle_deg: Option<f64>,
    /// Weight each fixation's hits by its duration in seconds: face_hits.npy becomes float64.
    #[arg(long)]
    pub duration_weighting: bool,
}

impl FixationArgs {
    /// The detection parameters with `--samples fixations`; none with raw samples, where any
    /// fixation flag is an error.
    pub fn params(&self) -> Result<Option<FixationParams>> {
        if self.samples == SamplesArg::Raw {
            let set = [
                ("--fixation-detector", self.fixation_detector.is_some()),
                ("--velocity-threshold", self.velocity_threshold.is_some()),
                (
                    "--dispersion-threshold",
                    self.dispersion_threshold.is_some(),
                ),
                ("--min-fixation-ms", self.min_fixation_ms.is_some()),
                ("--merge-gap-ms", self.merge_gap_ms.is_some()),
                ("--merge-angle-deg", self.merge_angle_deg.is_some()),
                ("--duration-weighting", self.duration_weighting),
            ];
            if let Some((flag, _)) = set.iter().find(|(_, on)| *on) {
                bail!("{flag} applies to fixations: add --samples fixations");
            }
            return Ok(None);
        }
        let detector = match self.fixation_detector {
            Some(DetectorArg::Idt) => Detector::Idt,
            Some(DetectorArg::Ivt) | None => Detector::Ivt,
        };
        let d = FixationParams::new(detector);
        let p = FixationParams {
            velocity_threshold_deg_s: self
                .velocity_threshold
                .unwrap_or(d.velocity_threshold_deg_s),
            dispersion_threshold_deg: self
                .dispersion_threshold
                .unwrap_or(d.dispersion_threshold_deg),
            min_duration_s: self.min_fixation_ms.map_or(d.min_duration_s, |ms| ms / 1e3),
            merge_max_gap_s: self.merge_gap_ms.map_or(d.merge_max_gap_s, |ms| ms / 1e3),
            merge_max_angle_deg: self.merge_angle_deg.unwrap_or(d.merge_max_angle_deg),
            ..d
        };
        p.check().map_err(anyhow::Error::msg)?;
        Ok(Some(p))
    }
}

/// `fixations` in a sampling `summary.json`: how the samples cast were made.
#[derive(Debug, Clone, Serialize)]
pub struct FixationRecord {
    pub params: FixationParams,
    #[serde(flatten)]
    pub counts: FixationCounts,
    /// Whether each fixation's hits weigh its duration in seconds (face hits are float64).
    pub duration_weighting: bool,
    pub detection_s: f64,
}

/// Replaces the recording of `inputs` by one sample per fixation when `args` asks for it,
/// recording how, and with duration weighting each new sample's weight.
pub fn apply_fixations(inputs: &mut Inputs, args: &FixationArgs) -> Result<()> {
    let Some(params) = args.params()? else {
        return Ok(());
    };
    let t = Instant::now();
    let found = detect_fixations(&inputs.recording, &params);
    inputs.recording = found.recording;
    let record = FixationRecord {
        params,
        counts: found.counts,
        duration_weighting: args.duration_weighting,
        detection_s: secs(t),
    };
    println!(
        "{} fixations from {} samples (mean {:.0} ms)",
        record.counts.fixations,
        record.counts.samples_raw,
        1e3 * record.counts.mean_duration_s
    );
    if let Some(w) = fixation_warning(&record) {
        eprintln!("warning: {w}");
    }
    inputs.weights = args.duration_weighting.then_some(found.durations);
    inputs.fixations = Some(record);
    Ok(())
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

/// Per-face hits of one strategy: counts, or duration-weighted sums.
#[derive(Debug, Clone, PartialEq)]
pub enum Hits {
    Counts(FaceHits<u32>),
    Weighted(FaceHits<f64>),
}

/// The same selection of a [`FaceHits`] of either kind, as `f64`.
macro_rules! as_f64 {
    ($hits:expr, |$h:ident| $pick:expr) => {
        match $hits {
            Hits::Counts($h) => $pick.iter().map(|&x| f64::from(x)).collect(),
            Hits::Weighted($h) => $pick.clone(),
        }
    };
}

impl Hits {
    /// S_raw per face as `f64` (exact for counts).
    pub fn face_hits(&self) -> Vec<f64> {
        as_f64!(self, |h| h.face_hits)
    }

    pub fn odd(&self) -> Vec<f64> {
        as_f64!(self, |h| h.face_hits_odd)
    }

    pub fn even(&self) -> Vec<f64> {
        as_f64!(self, |h| h.face_hits_even)
    }

    pub fn subjects(&self) -> usize {
        match self {
            Hits::Counts(h) => h.face_hits_by_subject.len(),
            Hits::Weighted(h) => h.face_hits_by_subject.len(),
        }
    }

    /// The summed hits of `subjects`: counts are summed as integers, then converted.
    pub fn sum_subjects(&self, subjects: &[usize]) -> Vec<f64> {
        fn sum<T: Copy + Default + std::ops::AddAssign>(h: &FaceHits<T>, s: &[usize]) -> Vec<T> {
            let mut out = vec![T::default(); h.face_hits.len()];
            for &k in s {
                for (o, &x) in out.iter_mut().zip(&h.face_hits_by_subject[k]) {
                    *o += x;
                }
            }
            out
        }
        match self {
            Hits::Counts(h) => sum(h, subjects).into_iter().map(f64::from).collect(),
            Hits::Weighted(h) => sum(h, subjects),
        }
    }

    /// Whether face `f` has a kept hit.
    pub fn is_hit(&self, f: usize) -> bool {
        match self {
            Hits::Counts(h) => h.face_hits[f] > 0,
            Hits::Weighted(h) => h.face_hits[f] > 0.0,
        }
    }

    /// Writes `face_hits.npy`, the odd/even splits and `face_hits_by_subject.npz` (`uint32`,
    /// or `float64` when weighted).
    pub fn write(&self, dir: &Path, subject_names: &[String]) -> Result<()> {
        match self {
            Hits::Counts(h) => write_face_hits(dir, h, subject_names),
            Hits::Weighted(h) => write_face_hits(dir, h, subject_names),
        }
    }
}

fn write_face_hits<T: npyz::AutoSerialize + Copy>(
    dir: &Path,
    hits: &FaceHits<T>,
    subject_names: &[String],
) -> Result<()> {
    write_npy(&dir.join("face_hits.npy"), &hits.face_hits)?;
    write_npy(&dir.join("face_hits_odd.npy"), &hits.face_hits_odd)?;
    write_npy(&dir.join("face_hits_even.npy"), &hits.face_hits_even)?;
    let by: Vec<(String, &[T])> = subject_names
        .iter()
        .cloned()
        .zip(hits.face_hits_by_subject.iter().map(Vec::as_slice))
        .collect();
    write_npz(&dir.join("face_hits_by_subject.npz"), &by)?;
    Ok(())
}

/// `visibility` in a sampling `summary.json`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct VisibilityRecord {
    #[serde(flatten)]
    pub counts: VisibilityCounts,
    pub time_s: f64,
}

/// Writes `visible_faces.npy` and `visible_vertices.npy` (`uint8`, 1 = visible).
pub fn write_visibility(dir: &Path, vis: &Visibility) -> Result<()> {
    let bytes = |v: &[bool]| v.iter().map(|&b| u8::from(b)).collect::<Vec<u8>>();
    write_npy(&dir.join("visible_faces.npy"), &bytes(&vis.faces))?;
    write_npy(&dir.join("visible_vertices.npy"), &bytes(&vis.vertices))?;
    Ok(())
}

/// The masks of every strategy's hits: the recording's eye visibility is computed once, with
/// the faces hit by every strategy known visible (the union with each one's hits is the same).
pub fn visibility_of(
    mesh: &Mesh,
    caster: &meshgaze_sampling::Caster,
    inputs: &Inputs,
    params: &meshgaze_sampling::SamplingParams,
    hits: &[&Hits],
) -> (Vec<Visibility>, Vec<VisibilityRecord>) {
    let t = Instant::now();
    let known = (0..mesh.faces.len())
        .map(|f| !hits.is_empty() && hits.iter().all(|h| h.is_hit(f)))
        .collect();
    let (base, eyes) = meshgaze_sampling::recording_visibility(
        mesh,
        caster,
        &inputs.recording,
        &inputs.scene,
        params,
        known,
    );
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

/// Per-face hits from a file for `diffuse --hits`: a 1-D `.npy` of any integer or float dtype
/// (counts, or duration-weighted or external weights), or with `subject` that subject's array
/// of a `face_hits_by_subject.npz`. Negative, NaN and infinite values are errors naming the
/// file and index.
pub fn read_hits(path: &Path, subject: Option<&str>) -> Result<Vec<f64>> {
    let npz = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("npz"));
    let array = match (npz, subject) {
        (true, Some(name)) => {
            let mut arrays = read_npz_arrays(path)?;
            match arrays.iter().position(|(n, _)| n == name) {
                Some(i) => arrays.swap_remove(i).1,
                None => bail!(
                    "{}: no subject {name:?}; the subjects are {}",
                    path.display(),
                    subject_list(&arrays)
                ),
            }
        }
        (true, None) => bail!(
            "{}: an .npz holds one array per subject ({}): pick one with --subject",
            path.display(),
            subject_list(&read_npz_arrays(path)?)
        ),
        (false, Some(_)) => bail!(
            "--subject picks one array of a face_hits_by_subject.npz, but {} is not an .npz",
            path.display()
        ),
        (false, None) => read_array(path)?,
    };
    let what = match subject {
        Some(name) => format!("hits of subject {name}"),
        None => "hits".to_string(),
    };
    array.one_d(path, &what)?;
    let bad = |i: usize, v: &dyn std::fmt::Display| {
        anyhow::anyhow!(
            "{}: {what} must be finite and >= 0, but index {i} is {v}",
            path.display()
        )
    };
    match array.values {
        Values::Int(v) => v
            .into_iter()
            .enumerate()
            .map(|(i, x)| if x < 0 { Err(bad(i, &x)) } else { Ok(x as f64) })
            .collect(),
        Values::Float(v) => {
            if let Some(i) = v.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(bad(i, &v[i]));
            }
            Ok(v)
        }
        Values::Bool(_) => bail!(
            "{}: {what} must be integer or float counts, got dtype {}",
            path.display(),
            array.descr
        ),
    }
}

/// The names of an `.npz`'s arrays, comma-separated.
fn subject_list(arrays: &[(String, Array)]) -> String {
    let names: Vec<&str> = arrays.iter().map(|(n, _)| n.as_str()).collect();
    names.join(", ")
}

/// One strategy's acquisition: its parameters, hits, summary, casting time and visibility masks.
pub struct Acquired {
    pub params: SamplingParams,
    pub hits: Hits,
    pub summary: SamplingSummary,
    pub cast_s: f64,
    pub visibility: Visibility,
    pub visibility_record: VisibilityRecord,
}

/// Casts `inputs` once per entry of `strategies` against one BVH, printing and checking each
/// cast's alignment report (an error under `strict`), then computes the visibility masks of
/// all of them with `visibility`'s parameters. Returns the BVH build time and the casts.
pub fn acquire_strategies(
    inputs: &Inputs,
    strategies: Vec<SamplingParams>,
    visibility: &SamplingParams,
    strict: bool,
) -> Result<(f64, Vec<Acquired>)> {
    // === Build the BVH
    let t = Instant::now();
    let spinner = crate::progress::spinner("building the BVH");
    let caster = Caster::new(&inputs.prepared.mesh);
    spinner.finish_and_clear();
    let bvh_s = secs(t);
    // === Cast
    let mut casts = Vec::new();
    for params in strategies {
        let (hits, summary, cast_s) = cast(inputs, &caster, &params);
        println!("{}", super::sample::describe(&summary));
        super::alignment::report(&summary, strict)?;
        casts.push((params, hits, summary, cast_s));
    }
    // === Visibility
    let hits: Vec<&Hits> = casts.iter().map(|c| &c.1).collect();
    let mesh = &inputs.prepared.mesh;
    let (masks, records) = visibility_of(mesh, &caster, inputs, visibility, &hits);
    let acquired = casts
        .into_iter()
        .zip(masks.into_iter().zip(records))
        .map(
            |((params, hits, summary, cast_s), (visibility, visibility_record))| Acquired {
                params,
                hits,
                summary,
                cast_s,
                visibility,
                visibility_record,
            },
        )
        .collect();
    Ok((bvh_s, acquired))
}
