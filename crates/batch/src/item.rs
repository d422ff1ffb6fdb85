//! One item: its hits (cast from a recording, or read), every pipeline's maps through the
//! mesh's prepared diffusion, and its folder, training export and `item.json`, written into a
//! staging folder and renamed into place so an item is there whole or not at all.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};
use std::time::Instant;

use meshgaze_diffusion::PreparedDiffusion;
use meshgaze_export::{
    read_array, read_npz_arrays, write_json, write_npy, write_npz, Existing, OutputDir,
};
use meshgaze_gaze::formats::{Format, LogSource};
use meshgaze_gaze::{Recording, Scene};
use meshgaze_map::SaliencyMap;
use meshgaze_mesh::{io::LoadOptions, PreparedMesh};
use meshgaze_pipeline::acquisition::{cast_recording, visibility_of};
use meshgaze_pipeline::ground_truth::saliency_map;
use meshgaze_pipeline::inputs::read_recording;
use meshgaze_pipeline::run::file_hash;
use meshgaze_pipeline::simulation::truth_per_vertex;
use meshgaze_pipeline::{write_ground_truth, Hits, HitsSource, Quiet};
use meshgaze_sampling::{Caster, FaceHits, SamplingParams, SamplingSummary, Strategy};
use rayon::prelude::*;
use serde::Serialize;

use crate::index::{IndexRow, PipelineRow, Status, Timings};
use crate::manifest::{Manifest, ResolvedItem, Source};
use crate::npz::{self, Entry};
use crate::{item_dir, items_dir, ITEM_RECORD};

/// A mesh loaded and prepared once for all the items that show it.
pub struct LoadedMesh {
    pub prepared: PreparedMesh,
    pub load_s: f64,
    pub topology_s: f64,
}

impl LoadedMesh {
    /// Reads `item`'s mesh with its load options.
    pub fn open(item: &ResolvedItem) -> Result<LoadedMesh, String> {
        let options = LoadOptions {
            weld_tolerance: item.weld,
            keep_orientation: item.keep_orientation,
        };
        let t = Instant::now();
        let (mesh, report) =
            meshgaze_mesh::io::load(&item.mesh, &options).map_err(|e| e.to_string())?;
        let load_s = secs(t);
        let t = Instant::now();
        let prepared = PreparedMesh::new(mesh, report, options.keep_orientation);
        Ok(LoadedMesh {
            prepared,
            load_s,
            topology_s: secs(t),
        })
    }
}

/// What the items of one mesh share: the BVH and each pipeline's prepared diffusion, built by
/// the first item that needs them. `Sync`: items of one mesh may run in parallel.
pub struct MeshContext<'m> {
    pub mesh: &'m LoadedMesh,
    caster: OnceLock<Caster>,
    /// Per distinct diffusion parameters of the manifest's pipelines.
    kernels: Vec<OnceLock<PreparedDiffusion<'m>>>,
    /// Pipeline -> its kernel.
    kernel_of: Vec<usize>,
    /// Mesh stages not yet counted by an item: load and topology, then BVH and prepare as
    /// they are built.
    unclaimed: Mutex<Timings>,
}

impl<'m> MeshContext<'m> {
    pub fn new(mesh: &'m LoadedMesh, manifest: &Manifest) -> Self {
        let mut distinct: Vec<&meshgaze_diffusion::DiffusionParams> = Vec::new();
        let kernel_of = manifest
            .pipelines
            .iter()
            .map(|p| match distinct.iter().position(|d| **d == p.diffusion) {
                Some(k) => k,
                None => {
                    distinct.push(&p.diffusion);
                    distinct.len() - 1
                }
            })
            .collect();
        MeshContext {
            mesh,
            caster: OnceLock::new(),
            kernels: distinct.iter().map(|_| OnceLock::new()).collect(),
            kernel_of,
            unclaimed: Mutex::new(Timings {
                load_s: mesh.load_s,
                topology_s: mesh.topology_s,
                ..Timings::default()
            }),
        }
    }

    fn add_unclaimed(&self, f: impl FnOnce(&mut Timings)) {
        f(&mut self.unclaimed.lock().unwrap_or_else(|p| p.into_inner()));
    }

    /// The mesh stages this item is the first to count.
    fn claim(&self) -> Timings {
        std::mem::take(&mut *self.unclaimed.lock().unwrap_or_else(|p| p.into_inner()))
    }

    fn caster(&self) -> &Caster {
        self.caster.get_or_init(|| {
            let t = Instant::now();
            let c = Caster::new(&self.mesh.prepared.mesh);
            self.add_unclaimed(|u| u.bvh_s += secs(t));
            c
        })
    }

    fn kernel(&self, manifest: &Manifest, pipeline: usize) -> &PreparedDiffusion<'m> {
        let k = self.kernel_of[pipeline];
        self.kernels[k].get_or_init(|| {
            let t = Instant::now();
            let p = &self.mesh.prepared;
            let kernel = PreparedDiffusion::new(
                &p.mesh,
                &p.topology,
                &manifest.pipelines[pipeline].diffusion,
            );
            self.add_unclaimed(|u| u.prepare_s += secs(t));
            kernel
        })
    }
}

/// What became of one item in this run.
#[derive(Debug, Clone, PartialEq)]
pub struct ItemOutcome {
    /// Done now, skipped (already done with the same parameter hash), or failed.
    pub status: RunStatus,
    /// Its index row as written to its `item.json`.
    pub row: IndexRow,
}

/// What a run did with an item.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunStatus {
    Built,
    Skipped,
    Failed,
}

fn secs(t: Instant) -> f64 {
    t.elapsed().as_secs_f64()
}

/// The content hash of the parameter key and input files, one field at a time.
struct Fnv(meshgaze_core::hash::Fnv1a);

impl Fnv {
    fn new() -> Self {
        Fnv(meshgaze_core::hash::Fnv1a::new())
    }
    fn add(&mut self, bytes: &[u8]) {
        self.0.write(bytes);
        // Field separator, so ("ab", "c") and ("a", "bc") differ.
        self.0.write(&[0xff]);
    }
}

/// The parameter hash of item `index`: its manifest entry with the defaults applied, the
/// pipelines, meshgaze's version, and the bytes of its input files (so a changed recording
/// or mesh is rebuilt).
pub fn param_hash(manifest: &Manifest, index: usize) -> Result<String, String> {
    #[derive(Serialize)]
    struct Key<'a> {
        version: &'a str,
        item: &'a crate::manifest::Item,
        defaults: &'a crate::manifest::ItemDefaults,
        pipelines: &'a [crate::manifest::Pipeline],
    }
    let item = manifest
        .items
        .get(index)
        .ok_or_else(|| format!("no item {index}"))?;
    let resolved = manifest
        .resolve(index)
        .ok_or_else(|| format!("item {}: give gaze or hits", item.name))?;
    let key = Key {
        version: env!("CARGO_PKG_VERSION"),
        item,
        defaults: &manifest.defaults,
        pipelines: &manifest.pipelines,
    };
    let mut h = Fnv::new();
    h.add(
        serde_json::to_string(&key)
            .map_err(|e| e.to_string())?
            .as_bytes(),
    );
    let mut files = vec![resolved.mesh.clone()];
    files.extend(resolved.truth.clone());
    match &resolved.source {
        Source::Recording {
            gaze,
            scene,
            profile,
            ..
        } => {
            files.push(gaze.clone());
            files.extend(scene.clone());
            // A profile file is an input: editing it makes the item stale.
            files.extend(profile.as_ref().map(PathBuf::from).filter(|p| p.is_file()));
        }
        Source::Hits(h) => files.push(h.clone()),
    }
    for f in files {
        let bytes = std::fs::read(&f).map_err(|e| format!("{}: {e}", f.display()))?;
        h.add(&bytes);
    }
    Ok(format!("{:016x}", h.0.finish()))
}

/// Whether item `name` under `out` is done with parameter hash `hash`, its export present.
pub fn is_done(out: &Path, name: &str, hash: &str) -> Option<IndexRow> {
    let row = crate::index::read_row(out, name)?;
    (row.status == Status::Done && row.param_hash == hash && export_path(out, name).is_file())
        .then_some(row)
}

/// `<out>/items/<name>.npz`.
pub fn export_path(out: &Path, name: &str) -> PathBuf {
    items_dir(out).join(format!("{name}.npz"))
}

/// One source of per-face hits: the item's, its odd and even samples' (Eq. 12), and each
/// subject's.
struct ItemHits {
    total: Vec<f64>,
    odd_even: Option<(Vec<f64>, Vec<f64>)>,
    subjects: Vec<(String, Vec<f64>)>,
    coverage: f64,
    /// Where they came from, for each map's `built_from`.
    source: HitsSource,
}

impl ItemHits {
    fn from_counts(h: &FaceHits<u32>, names: &[String], source: HitsSource) -> ItemHits {
        let f = |v: &[u32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
        ItemHits {
            total: f(&h.face_hits),
            odd_even: Some((f(&h.face_hits_odd), f(&h.face_hits_even))),
            subjects: names
                .iter()
                .cloned()
                .zip(h.face_hits_by_subject.iter().map(|v| f(v)))
                .collect(),
            coverage: h.coverage(),
            source,
        }
    }
}

/// Reads pre-computed hits: a 1-D `.npy`, or one array per subject in an `.npz` (their sum is
/// the item's). Values must be finite and >= 0; the length must be the mesh's face count.
fn read_hits(path: &Path, faces: usize) -> Result<ItemHits, String> {
    let npz = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("npz"));
    let arrays = if npz {
        read_npz_arrays(path).map_err(|e| e.to_string())?
    } else {
        vec![(String::new(), read_array(path).map_err(|e| e.to_string())?)]
    };
    let mut subjects = Vec::new();
    for (name, array) in arrays {
        array.one_d(path, "hits").map_err(|e| e.to_string())?;
        let values = array.values.into_f64();
        if let Some(i) = values.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err(format!(
                "{}: hits must be finite and >= 0, but index {i} of {name:?} is {}",
                path.display(),
                values[i]
            ));
        }
        if values.len() != faces {
            return Err(format!(
                "{}: {} hits but the mesh has {faces} faces (were they sampled on another mesh?)",
                path.display(),
                values.len()
            ));
        }
        subjects.push((name, values));
    }
    let mut total = vec![0.0; faces];
    for (_, v) in &subjects {
        for (t, x) in total.iter_mut().zip(v) {
            *t += x;
        }
    }
    let coverage = total.iter().filter(|&&v| v > 0.0).count() as f64 / faces.max(1) as f64;
    if !npz {
        subjects.clear();
    }
    Ok(ItemHits {
        total,
        odd_even: None,
        subjects,
        coverage,
        source: meshgaze_pipeline::run::hits_file_source(path, None),
    })
}

/// A recording item's gaze log, scene, (format, profile) and stimulus.
type RecordingSource<'a> = (
    &'a Path,
    Option<&'a Path>,
    (Option<&'a str>, Option<&'a str>),
    Option<&'a str>,
);

/// A recording item's casting inputs: the recording (its stimulus's samples) and the scene.
fn item_recording(
    gaze: &Path,
    scene: Option<&Path>,
    reader: (Option<&str>, Option<&str>),
    stimulus: Option<&str>,
) -> Result<(Recording, Scene), String> {
    let (format, profile) = reader;
    let mut scene = match scene {
        Some(p) => Scene::load(p).map_err(|e| e.to_string())?,
        None => Scene::default(),
    };
    let source = match (format, profile) {
        (None, None) => None,
        (format, profile) => {
            let format = format.map(str::parse::<Format>).transpose()?;
            Some(LogSource::choose(format, profile).map_err(|e| e.to_string())?)
        }
    };
    let options = meshgaze_gaze::formats::ConvertOptions::default();
    let (mut recording, _) =
        read_recording(gaze, source.as_ref(), &options, false, &scene, &mut |_| {})
            .map_err(|e| e.to_string())?;
    if let Some(name) = stimulus {
        if !recording.stimuli.iter().any(|s| s == name) {
            return Err(format!(
                "{}: no sample shows stimulus {name:?}; the recording shows: {}",
                gaze.display(),
                recording.stimuli.join(", ")
            ));
        }
        recording = recording.select_stimulus(name);
        scene = scene.for_stimulus(name)?.0;
    } else if recording.stimuli.len() > 1 {
        return Err(format!(
            "{} shows {} stimuli ({}): name the item's stimulus",
            gaze.display(),
            recording.stimuli.len(),
            recording.stimuli.join(", ")
        ));
    }
    Ok((recording, scene))
}

/// `summary.json` of a pipeline's folder in an item.
#[derive(Serialize)]
struct PipelineRecord<'a> {
    item: &'a str,
    pipeline: &'a str,
    faces: usize,
    vertices: usize,
    mesh_hash: &'a str,
    sampling: Option<&'a SamplingParams>,
    diffusion: &'a meshgaze_diffusion::DiffusionParams,
    map: &'a meshgaze_map::MapParams,
    sigma_in_mesh_units: f64,
    coverage: f64,
    ic_odd_even: Option<f64>,
    subjects: Vec<&'a str>,
    empty: bool,
    /// The hits the map was built from (`meshgaze_pipeline::HitsSource`).
    built_from: HitsSource,
}

/// The hits folder of each distinct sampling parameter set: `hits_<strategy>`, then
/// `hits_<strategy>_2`, ... for more with the same strategy.
fn hits_folders(params: &[SamplingParams]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for (k, p) in params.iter().enumerate() {
        let base = format!("hits_{:?}", p.strategy).to_lowercase();
        let n = params[..k]
            .iter()
            .filter(|q| q.strategy == p.strategy)
            .count();
        out.push(if n == 0 {
            base
        } else {
            format!("{base}_{}", n + 1)
        });
    }
    out
}

fn write_hits_folder(
    dir: &Path,
    hits: &FaceHits<u32>,
    summary: &SamplingSummary,
    subjects: &[String],
    visibility: &meshgaze_sampling::Visibility,
) -> Result<(), String> {
    let e = |e: meshgaze_export::ExportError| e.to_string();
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    write_npy(&dir.join("face_hits.npy"), &hits.face_hits).map_err(e)?;
    write_npy(&dir.join("face_hits_odd.npy"), &hits.face_hits_odd).map_err(e)?;
    write_npy(&dir.join("face_hits_even.npy"), &hits.face_hits_even).map_err(e)?;
    let by: Vec<(String, &[u32])> = subjects
        .iter()
        .cloned()
        .zip(hits.face_hits_by_subject.iter().map(Vec::as_slice))
        .collect();
    write_npz(&dir.join("face_hits_by_subject.npz"), &by).map_err(e)?;
    let bytes = |v: &[bool]| v.iter().map(|&b| u8::from(b)).collect::<Vec<u8>>();
    write_npy(&dir.join("visible_faces.npy"), &bytes(&visibility.faces)).map_err(e)?;
    write_npy(
        &dir.join("visible_vertices.npy"),
        &bytes(&visibility.vertices),
    )
    .map_err(e)?;
    write_json(&dir.join("summary.json"), summary).map_err(e)?;
    Ok(())
}

/// An item's hits: one per distinct sampling of the pipelines (one for pre-computed hits),
/// which one each pipeline takes, and the number of subjects.
struct HitSources {
    hits: Vec<ItemHits>,
    of: Vec<usize>,
    subjects: usize,
}

/// Casts a recording item with every distinct sampling parameter set of the pipelines and
/// writes each one's hits folder into `stage`. Returns per pipeline the index of its hits.
fn cast_item(
    ctx: &MeshContext,
    manifest: &Manifest,
    source: RecordingSource<'_>,
    stage: &Path,
    timings: &mut Timings,
) -> Result<HitSources, String> {
    let t = Instant::now();
    let (recording, scene) = item_recording(source.0, source.1, source.2, source.3)?;
    timings.load_s += secs(t);
    let mut distinct: Vec<SamplingParams> = Vec::new();
    let of: Vec<usize> = manifest
        .pipelines
        .iter()
        .map(|p| match distinct.iter().position(|d| *d == p.sampling) {
            Some(k) => k,
            None => {
                distinct.push(p.sampling.clone());
                distinct.len() - 1
            }
        })
        .collect();
    let caster = ctx.caster();
    let mesh = &ctx.mesh.prepared.mesh;
    let t = Instant::now();
    let mut out = Vec::new();
    let folders = hits_folders(&distinct);
    let recording_hash = file_hash(source.0);
    for (params, folder) in distinct.iter().zip(&folders) {
        let (hits, summary) =
            cast_recording(mesh, caster, &recording, &scene, None, params, &Quiet);
        let visibility_params = SamplingParams {
            strategy: Strategy::default(),
            ..params.clone()
        };
        let shown = (&recording, &scene);
        let (mut masks, _) = visibility_of(mesh, caster, shown, &visibility_params, &[&hits]);
        let (Some(visibility), Hits::Counts(hits)) = (masks.pop(), hits) else {
            return Err("a cast without weights gave no counts or no masks".to_string());
        };
        write_hits_folder(
            &stage.join(folder),
            &hits,
            &summary,
            &recording.subjects,
            &visibility,
        )?;
        let source = HitsSource {
            path: Path::new("..").join(folder),
            strategy: Some(params.strategy),
            sampling: Some(params.clone()),
            recording: Some(source.0.to_path_buf()),
            recording_hash: recording_hash.clone(),
            subject: None,
        };
        out.push(ItemHits::from_counts(&hits, &recording.subjects, source));
    }
    timings.sampling_s += secs(t);
    Ok(HitSources {
        hits: out,
        of,
        subjects: recording.subjects.len(),
    })
}

/// Builds the maps of one pipeline from `hits`: the item's, odd and even, and per subject when
/// asked, all at once through the mesh's prepared diffusion.
fn pipeline_maps(
    ctx: &MeshContext,
    manifest: &Manifest,
    pipeline: usize,
    hits: &ItemHits,
    per_subject: bool,
) -> Vec<SaliencyMap> {
    let kernel = ctx.kernel(manifest, pipeline);
    let map = &manifest.pipelines[pipeline].map;
    let mut sets: Vec<&[f64]> = vec![&hits.total];
    if let Some((odd, even)) = &hits.odd_even {
        sets.push(odd);
        sets.push(even);
    }
    if per_subject {
        sets.extend(hits.subjects.iter().map(|(_, h)| h.as_slice()));
    }
    sets.par_iter()
        .map(|h| saliency_map(&ctx.mesh.prepared, kernel, h, map))
        .collect()
}

/// Processes item `index` of `manifest` into `out` with the mesh's shared `ctx`: skipped when
/// done with the same parameter hash (unless `force`), else built in a staging folder and
/// renamed into place. Never panics on bad input; a failure is recorded in the item's
/// `item.json` (status failed, the error).
pub fn process_item(
    manifest: &Manifest,
    index: usize,
    out: &Path,
    ctx: &MeshContext,
    force: bool,
) -> ItemOutcome {
    let name = manifest
        .items
        .get(index)
        .map_or_else(|| format!("#{index}"), |i| i.name.clone());
    let started = Instant::now();
    let hash = match param_hash(manifest, index) {
        Ok(h) => h,
        Err(e) => return fail(out, &name, String::new(), e, started),
    };
    if !force {
        if let Some(row) = is_done(out, &name, &hash) {
            return ItemOutcome {
                status: RunStatus::Skipped,
                row,
            };
        }
    }
    let built = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        build_item(manifest, index, out, ctx, &hash, started)
    }))
    .unwrap_or_else(|panic| {
        let message = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown".into());
        Err(format!("internal error: {message}"))
    });
    match built {
        Ok(row) => ItemOutcome {
            status: RunStatus::Built,
            row,
        },
        Err(e) => fail(out, &name, hash, e, started),
    }
}

/// Records item `index` as failed with `error` (its mesh could not be loaded, say).
pub(crate) fn fail_item(
    manifest: &Manifest,
    index: usize,
    out: &Path,
    error: String,
) -> ItemOutcome {
    let name = manifest
        .items
        .get(index)
        .map_or_else(|| format!("#{index}"), |i| i.name.clone());
    let hash = param_hash(manifest, index).unwrap_or_default();
    fail(out, &name, hash, error, Instant::now())
}

/// Records a failed item (its folder then holds only `item.json`).
fn fail(out: &Path, name: &str, hash: String, error: String, started: Instant) -> ItemOutcome {
    let mut row = IndexRow::pending(name);
    row.status = Status::Failed;
    row.error = Some(error);
    row.param_hash = hash;
    row.timings.total_s = secs(started);
    let stored = staging(out, name).and_then(|stage| {
        write_json(&stage.file(ITEM_RECORD), &row).map_err(|e| e.to_string())?;
        commit(stage)
    });
    if let Err(e) = stored {
        if let Some(err) = row.error.as_mut() {
            err.push_str(&format!(" (and its item.json could not be written: {e})"));
        }
    }
    ItemOutcome {
        status: RunStatus::Failed,
        row,
    }
}

/// The staging folder of an item beside its folder (`items/.meshgaze-staging-NAME-...`), after
/// removing what a killed run of this item left (only its shard writes it).
fn staging(out: &Path, name: &str) -> Result<OutputDir, String> {
    let items = items_dir(out);
    std::fs::create_dir_all(&items).map_err(|e| format!("{}: {e}", items.display()))?;
    OutputDir::remove_leftovers(&items, name).map_err(|e| e.to_string())?;
    OutputDir::tagged(&item_dir(out, name), Existing::Replace, name).map_err(|e| e.to_string())
}

/// Moves a staged item into place.
fn commit(stage: OutputDir) -> Result<(), String> {
    stage.commit().map(|_| ()).map_err(|e| e.to_string())
}

fn build_item(
    manifest: &Manifest,
    index: usize,
    out: &Path,
    ctx: &MeshContext,
    hash: &str,
    started: Instant,
) -> Result<IndexRow, String> {
    let item = manifest
        .resolve(index)
        .ok_or_else(|| format!("no item {index}"))?;
    let prepared = &ctx.mesh.prepared;
    let faces = prepared.mesh.faces.len();
    let stage = staging(out, &item.name)?;
    let mut timings = Timings::default();
    // === Hits
    let sources = match &item.source {
        Source::Recording {
            gaze,
            scene,
            format,
            profile,
            stimulus,
        } => cast_item(
            ctx,
            manifest,
            (
                gaze,
                scene.as_deref(),
                (format.as_deref(), profile.as_deref()),
                stimulus.as_deref(),
            ),
            stage.path(),
            &mut timings,
        )?,
        Source::Hits(path) => {
            let t = Instant::now();
            let hits = read_hits(path, faces)?;
            timings.load_s += secs(t);
            HitSources {
                subjects: hits.subjects.len(),
                hits: vec![hits],
                of: vec![0; manifest.pipelines.len()],
            }
        }
    };
    // === Maps
    let mut rows = Vec::new();
    let mut entries_data: Vec<(String, Vec<SaliencyMap>, &ItemHits)> = Vec::new();
    for (k, pipeline) in manifest.pipelines.iter().enumerate() {
        let hits = &sources.hits[sources.of[k]];
        // Building the kernel is the mesh's set-up, not this pipeline's maps.
        let _ = ctx.kernel(manifest, k);
        let t = Instant::now();
        let maps = pipeline_maps(ctx, manifest, k, hits, item.per_subject_maps);
        let maps_s = secs(t);
        timings.maps_s += maps_s;
        let ic_odd_even = hits
            .odd_even
            .as_ref()
            .and_then(|_| meshgaze_metrics::cc(&maps[1].vertex_saliency, &maps[2].vertex_saliency));
        rows.push(PipelineRow {
            pipeline: pipeline.name(),
            coverage: hits.coverage,
            ic_odd_even,
            maps: maps.len(),
            maps_s,
            built_from: Some(hits.source.clone()),
        });
        entries_data.push((pipeline.name(), maps, hits));
    }
    // === Write
    let t = Instant::now();
    let e = |e: meshgaze_export::ExportError| e.to_string();
    let mut entries: Vec<(String, Entry)> = Vec::new();
    let positions: Vec<f32> = prepared
        .mesh
        .positions
        .iter()
        .flat_map(|p| p.to_array())
        .collect();
    let tris: Vec<u32> = prepared.mesh.faces.iter().flatten().copied().collect();
    entries.push((
        "vertices".into(),
        Entry::F32(&positions, vec![prepared.mesh.positions.len() as u64, 3]),
    ));
    entries.push(("faces".into(), Entry::U32(&tris, vec![faces as u64, 3])));
    let truth = match &item.truth {
        Some(path) => Some(
            truth_per_vertex(prepared, path, &item.mesh).map_err(|e| format!("truth: {e:#}"))?,
        ),
        None => None,
    };
    if let Some(t) = &truth {
        entries.push((
            "truth/vertex_saliency".into(),
            Entry::F32(t, vec![t.len() as u64]),
        ));
    }
    for (k, (pname, maps, hits)) in entries_data.iter().enumerate() {
        let gt = &maps[0];
        let dir = stage.path().join(pname);
        std::fs::create_dir_all(&dir).map_err(|err| format!("{}: {err}", dir.display()))?;
        write_ground_truth(&dir, &prepared.mesh, gt).map_err(|e| e.to_string())?;
        let pipeline = &manifest.pipelines[k];
        let record = PipelineRecord {
            item: &item.name,
            pipeline: pname,
            faces,
            vertices: prepared.mesh.positions.len(),
            mesh_hash: &prepared.report.hash,
            sampling: matches!(item.source, Source::Recording { .. }).then_some(&pipeline.sampling),
            diffusion: &pipeline.diffusion,
            map: &pipeline.map,
            sigma_in_mesh_units: pipeline.diffusion.sigma * prepared.report.aabb_diagonal as f64,
            coverage: rows[k].coverage,
            ic_odd_even: rows[k].ic_odd_even,
            subjects: hits.subjects.iter().map(|(n, _)| n.as_str()).collect(),
            empty: gt.empty,
            built_from: hits.source.clone(),
        };
        write_json(&dir.join("summary.json"), &record).map_err(e)?;
        entries.push((
            format!("{pname}/vertex_saliency"),
            Entry::F32(&gt.vertex_saliency, vec![gt.vertex_saliency.len() as u64]),
        ));
        entries.push((
            format!("{pname}/face_saliency"),
            Entry::F32(&gt.face_saliency, vec![gt.face_saliency.len() as u64]),
        ));
        if item.per_subject_maps {
            let first = if hits.odd_even.is_some() { 3 } else { 1 };
            for ((sname, _), m) in hits.subjects.iter().zip(&maps[first..]) {
                entries.push((
                    format!("{pname}/subjects/{sname}"),
                    Entry::F32(&m.vertex_saliency, vec![m.vertex_saliency.len() as u64]),
                ));
            }
        }
    }
    npz::write(&export_path(out, &item.name), &entries).map_err(e)?;
    timings.write_s = secs(t);
    let shared = ctx.claim();
    timings.load_s += shared.load_s;
    timings.topology_s = shared.topology_s;
    timings.bvh_s = shared.bvh_s;
    timings.prepare_s = shared.prepare_s;
    timings.total_s = secs(started);
    let row = IndexRow {
        item: item.name.clone(),
        status: Status::Done,
        error: None,
        faces,
        vertices: prepared.mesh.positions.len(),
        subjects: sources.subjects,
        param_hash: hash.to_string(),
        mesh_hash: prepared.report.hash.clone(),
        pipelines: rows,
        timings,
    };
    // item.json last: the folder is renamed into place whole, the export is already there.
    write_json(&stage.file(ITEM_RECORD), &row).map_err(e)?;
    commit(stage)?;
    Ok(row)
}
