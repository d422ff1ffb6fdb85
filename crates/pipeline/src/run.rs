//! A recording to hits folders: every strategy cast once against one BVH, each strategy's hits,
//! visibility masks and `summary.json` written to `hits_<strategy>/`, and the record of where
//! a map's hits came from.

use std::path::Path;

use anyhow::Result;
use meshgaze_export::write_json;
use meshgaze_sampling::{SamplingParams, SamplingSummary, Strategy};

use crate::acquisition::{acquire, visibility_of, Inputs};
use crate::hits::{write_visibility, Hits};
use crate::progress::Progress;
use crate::records::{
    HitsSource, MeshRecord, Provenance, SamplingRecord, SamplingTimings, SceneRecord,
    VisibilityRecord,
};

/// Where a sampling run's inputs came from, for its `summary.json` and the `built_from` of
/// the maps made from its hits.
#[derive(Debug, Clone)]
pub struct SamplingSources<'a> {
    pub mesh: &'a Path,
    pub gaze: &'a Path,
    pub scene: Option<&'a Path>,
    /// The content hash of the gaze file ([`file_hash`]).
    pub recording_hash: Option<String>,
}

impl<'a> SamplingSources<'a> {
    /// The sources of a run whose gaze file has the content hash `recording_hash`
    /// ([`file_hash`], computed once per recording).
    pub fn new(
        mesh: &'a Path,
        gaze: &'a Path,
        scene: Option<&'a Path>,
        recording_hash: Option<String>,
    ) -> Self {
        SamplingSources {
            mesh,
            gaze,
            scene,
            recording_hash,
        }
    }
}

impl SamplingSources<'_> {
    /// The `summary.json` of one sampling run over `inputs`.
    pub fn record<'a>(
        &'a self,
        inputs: &'a Inputs,
        summary: &'a SamplingSummary,
        bvh_s: f64,
        cast_s: f64,
        visibility: VisibilityRecord,
    ) -> SamplingRecord<'a> {
        SamplingRecord {
            provenance: Provenance::now(),
            summary,
            subject_names: &inputs.recording.subjects,
            mesh: MeshRecord::new(self.mesh, &inputs.prepared),
            gaze: self.gaze,
            scene: SceneRecord {
                path: self.scene,
                values: &inputs.scene,
            },
            timings_s: SamplingTimings {
                load: inputs.load_s,
                bvh_build: bvh_s,
                cast: cast_s,
                rays_per_s: summary.rays_cast as f64 / cast_s.max(1e-9),
            },
            fixations: inputs.fixations.as_ref(),
            visibility,
            gaze_check: inputs.gaze_check.as_ref(),
        }
    }

    /// `built_from` of a map made from the hits of `params` written to `folder` (a path as
    /// seen from the map's folder).
    pub fn hits_source(&self, folder: &Path, params: &SamplingParams) -> HitsSource {
        HitsSource {
            path: folder.to_path_buf(),
            strategy: Some(params.strategy),
            sampling: Some(params.clone()),
            recording: Some(self.gaze.to_path_buf()),
            recording_hash: self.recording_hash.clone(),
            subject: None,
        }
    }
}

/// The content hash of a file (its bytes), as hex; none when it cannot be read.
pub fn file_hash(path: &Path) -> Option<String> {
    let bytes = std::fs::read(path).ok()?;
    Some(format!(
        "{:016x}",
        meshgaze_core::hash::content_hash(&bytes)
    ))
}

/// Writes the hits and `summary.json` of one sampling run into `dir` (already staged).
pub fn write_hits(dir: &Path, hits: &Hits, record: &SamplingRecord) -> Result<()> {
    hits.write(dir, record.subject_names)?;
    write_json(&dir.join("summary.json"), record)?;
    Ok(())
}

/// The hits of one strategy, sampled once.
pub struct Sampled {
    pub strategy: Strategy,
    pub hits: Hits,
    pub summary: SamplingSummary,
    /// Seconds building the BVH (shared by all strategies) and casting this one.
    pub bvh_s: f64,
    pub cast_s: f64,
    /// Where the hits were written, for the `built_from` of maps beside them.
    pub source: HitsSource,
}

/// The folder of a strategy's hits in a run: `hits_vcs`, `hits_srs`.
pub fn hits_folder(strategy: Strategy) -> String {
    format!("hits_{strategy:?}").to_lowercase()
}

/// Samples `params` (one per strategy) and writes each one's hits and visibility masks into
/// `dir/hits_<strategy>/`, with the visibility masks of `visibility`'s parameters; `checked`
/// sees each cast's summary as it ends (the alignment report, `--strict`).
pub fn sample_strategies(
    dir: &Path,
    inputs: &Inputs,
    params: Vec<SamplingParams>,
    visibility: &SamplingParams,
    sources: &SamplingSources,
    progress: &dyn Progress,
    checked: &mut dyn FnMut(&SamplingSummary) -> Result<()>,
) -> Result<Vec<Sampled>> {
    let names = &inputs.recording.subjects;
    let write = |p: &SamplingParams, hits: &Hits| {
        let sub = dir.join(hits_folder(p.strategy));
        std::fs::create_dir_all(&sub)?;
        hits.write(&sub, names)
    };
    let acquired = acquire(inputs, params, visibility, progress, checked, &write)?;
    let bvh_s = acquired.bvh_s;
    let mut out = Vec::new();
    for a in acquired.casts {
        let strategy = a.params.strategy;
        let folder = hits_folder(strategy);
        let sub = dir.join(&folder);
        let record = sources.record(inputs, &a.summary, bvh_s, a.cast_s, a.visibility_record);
        write_json(&sub.join("summary.json"), &record)?;
        write_visibility(&sub, &a.visibility)?;
        let source = sources.hits_source(&Path::new("..").join(&folder), &a.params);
        out.push(Sampled {
            strategy,
            hits: a.hits,
            summary: a.summary,
            bvh_s,
            cast_s: a.cast_s,
            source,
        });
    }
    Ok(out)
}

/// `built_from` of a map made from a hits file: what the `summary.json` beside it (a
/// `meshgaze sample` folder) says of its strategy, parameters and recording, else the file
/// alone.
pub fn hits_file_source(path: &Path, subject: Option<&str>) -> HitsSource {
    #[derive(serde::Deserialize)]
    struct Beside {
        params: SamplingParams,
        gaze: std::path::PathBuf,
    }
    let beside = path
        .parent()
        .map(|d| d.join("summary.json"))
        .and_then(|p| std::fs::read_to_string(p).ok())
        .and_then(|text| serde_json::from_str::<Beside>(&text).ok());
    HitsSource {
        path: path.to_path_buf(),
        strategy: beside.as_ref().map(|b| b.params.strategy),
        recording_hash: beside.as_ref().and_then(|b| file_hash(&b.gaze)),
        recording: beside.as_ref().map(|b| b.gaze.clone()),
        sampling: beside.map(|b| b.params),
        subject: subject.map(str::to_string),
    }
}

/// Hits cast elsewhere (live acquisition) written as `meshgaze sample` writes a folder: the
/// hits, the visibility masks of `params` and `summary.json` (no load or casting times).
pub struct HitsFolder<'a> {
    pub prepared: &'a meshgaze_mesh::PreparedMesh,
    pub caster: &'a meshgaze_sampling::Caster,
    pub recording: &'a meshgaze_gaze::Recording,
    pub scene: &'a meshgaze_gaze::Scene,
    pub params: &'a SamplingParams,
    pub mesh_path: &'a Path,
    pub gaze_path: &'a Path,
    pub scene_path: Option<&'a Path>,
}

impl HitsFolder<'_> {
    /// Writes `hits` with `summary` into `dir` (a staging folder).
    pub fn write(&self, dir: &Path, hits: &Hits, summary: &SamplingSummary) -> Result<()> {
        let mesh = &self.prepared.mesh;
        let shown = (self.recording, self.scene);
        let (mut masks, mut records) =
            visibility_of(mesh, self.caster, shown, self.params, &[hits]);
        let (Some(visibility), Some(visibility_record)) = (masks.pop(), records.pop()) else {
            anyhow::bail!("no visibility masks for the hits");
        };
        let record = SamplingRecord {
            provenance: Provenance::now(),
            summary,
            subject_names: &self.recording.subjects,
            mesh: MeshRecord::new(self.mesh_path, self.prepared),
            gaze: self.gaze_path,
            scene: SceneRecord {
                path: self.scene_path,
                values: self.scene,
            },
            timings_s: SamplingTimings {
                load: 0.0,
                bvh_build: 0.0,
                cast: 0.0,
                rays_per_s: 0.0,
            },
            fixations: None,
            visibility: visibility_record,
            gaze_check: None,
        };
        write_hits(dir, hits, &record)?;
        write_visibility(dir, &visibility)?;
        Ok(())
    }
}

/// One sampling run written to a folder: its summary and the seconds of each stage.
pub struct SampledInto {
    pub summary: SamplingSummary,
    pub bvh_s: f64,
    pub cast_s: f64,
    pub visibility_s: f64,
    pub write_s: f64,
    pub rays_per_s: f64,
}

/// Casts `inputs` with `params` and writes its hits, visibility masks and `summary.json` into
/// `dir` (staged), as `meshgaze sample` does; `checked` sees the cast's summary first.
pub fn sample_into(
    dir: &Path,
    inputs: &Inputs,
    params: &SamplingParams,
    sources: &SamplingSources,
    progress: &dyn Progress,
    checked: &mut dyn FnMut(&SamplingSummary) -> Result<()>,
) -> Result<SampledInto> {
    let write = |_: &SamplingParams, hits: &Hits| hits.write(dir, &inputs.recording.subjects);
    let acquired = acquire(
        inputs,
        vec![params.clone()],
        params,
        progress,
        checked,
        &write,
    )?;
    let (bvh_s, masks_s) = (acquired.bvh_s, acquired.masks_s);
    let Some(a) = acquired.casts.into_iter().next() else {
        anyhow::bail!("nothing was cast");
    };
    let record = sources.record(inputs, &a.summary, bvh_s, a.cast_s, a.visibility_record);
    let t = std::time::Instant::now();
    write_json(&dir.join("summary.json"), &record)?;
    write_visibility(dir, &a.visibility)?;
    let rays_per_s = record.timings_s.rays_per_s;
    // The hits' memory is returned off the critical path.
    meshgaze_core::process::drop_later(a.hits);
    Ok(SampledInto {
        bvh_s,
        cast_s: a.cast_s,
        visibility_s: masks_s,
        write_s: crate::secs(t),
        rays_per_s,
        summary: a.summary,
    })
}

/// The one map of `meshgaze run`: `sampled`'s hits to the ground truth, written into `dir`
/// beside its `hits_<strategy>/` folder, with a `summary.json` naming the mesh, the sampling
/// run and the hits.
pub fn write_run_map(
    dir: &Path,
    inputs: &Inputs,
    sampled: &Sampled,
    mesh_path: &Path,
    diffusion: &meshgaze_diffusion::DiffusionParams,
    map: &meshgaze_map::MapParams,
    progress: &dyn Progress,
) -> Result<(meshgaze_map::SaliencyMap, crate::GtTimings)> {
    let prepared = &inputs.prepared;
    let hits = sampled.hits.face_hits();
    let (gt, timings) = crate::ground_truth_once(prepared, &hits, diffusion, map, progress)?;
    // The map sits in the run's folder, beside `hits_<strategy>/`.
    let mut built_from = sampled.source.clone();
    let folder = built_from
        .path
        .strip_prefix("..")
        .unwrap_or(&built_from.path);
    built_from.path = Path::new(".").join(folder);
    let record = crate::GtRecord {
        mesh: Some(MeshRecord::new(mesh_path, prepared)),
        sampling: Some(&sampled.summary),
        ..crate::gt_record(prepared, diffusion, map, &built_from, &gt, timings)
    };
    crate::write_map(dir, &prepared.mesh, &gt, &record)?;
    Ok((gt, timings))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hits file from `meshgaze sample` names its strategy, parameters and recording (with
    /// the recording's hash); a bare array names only itself.
    #[test]
    fn the_source_of_a_hits_file_is_read_from_the_summary_beside_it() {
        let dir = tempfile::tempdir().unwrap();
        let gaze = dir.path().join("rec.csv");
        std::fs::write(&gaze, b"abc").unwrap();
        let hits_dir = dir.path().join("hits");
        std::fs::create_dir(&hits_dir).unwrap();
        let params = SamplingParams {
            strategy: Strategy::Srs,
            ..SamplingParams::default()
        };
        let summary = serde_json::json!({ "params": params, "gaze": gaze });
        std::fs::write(hits_dir.join("summary.json"), summary.to_string()).unwrap();
        let file = hits_dir.join("face_hits.npy");
        let s = hits_file_source(&file, Some("P01"));
        assert_eq!(s.path, file);
        assert_eq!(s.strategy, Some(Strategy::Srs));
        assert_eq!(s.sampling, Some(params));
        assert_eq!(s.recording.as_deref(), Some(gaze.as_path()));
        // FNV-1a 64 of "abc".
        assert_eq!(s.recording_hash.as_deref(), Some("e71fa2190541574b"));
        assert_eq!(s.subject.as_deref(), Some("P01"));
        let bare = hits_file_source(&dir.path().join("other.npy"), None);
        assert_eq!(
            (bare.strategy, bare.sampling, bare.recording),
            (None, None, None)
        );
    }
}
