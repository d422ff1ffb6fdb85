//! Arguments and outputs shared by several commands.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::ValueEnum;
use meshgaze_export::{write_json, write_npy, write_npz, OutputDir};
use meshgaze_mesh::{io::LoadOptions, PreparedMesh};
use meshgaze_sampling::{FaceHits, SamplingParams, SamplingSummary, Spread, Strategy};
use serde_json::{json, Value};

/// How to load the mesh.
#[derive(clap::Args, Debug, Clone)]
pub struct MeshArgs {
    /// Mesh file: .obj, .ply, .off, .stl, .gltf or .glb.
    #[arg(long)]
    pub mesh: PathBuf,
    /// Merge vertices closer than this fraction of the AABB diagonal (e.g. 1e-6).
    #[arg(long, value_name = "FRACTION")]
    pub weld: Option<f32>,
    /// Keep the file's face winding (default: orient each component consistently, closed ones
    /// outward).
    #[arg(long)]
    pub keep_orientation: bool,
}

impl MeshArgs {
    /// Loads and prepares the mesh, naming the file in any error.
    pub fn open(&self) -> Result<PreparedMesh> {
        let options = LoadOptions {
            weld_tolerance: self.weld,
            keep_orientation: self.keep_orientation,
        };
        Ok(PreparedMesh::open(&self.mesh, &options)?)
    }
}

#[derive(ValueEnum, Clone, Copy, Debug)]
pub enum StrategyArg {
    Vcs,
    Srs,
}

#[derive(ValueEnum, Clone, Copy, Debug)]
pub enum SpreadArg {
    HalfNormal,
    Bivariate,
}

/// Sampling flags; each unset flag keeps the paper's default from [`SamplingParams`].
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SamplingArgs {
    /// Rays per gaze sample for VCS [default: 100].
    #[arg(long)]
    pub rays_per_sample: Option<u32>,
    /// Foveal cone apex angle R_f in degrees [default: 5].
    #[arg(long)]
    pub view_cone_deg: Option<f64>,
    /// sigma_1 of the spread in degrees [default: R_f / 6].
    #[arg(long)]
    pub sigma_deg: Option<f64>,
    /// Spread of the ray offsets [default: half-normal (Eq. 1)].
    #[arg(long, value_enum)]
    pub spread: Option<SpreadArg>,
    /// Grazing filter: keep hits with n . (-d) above this [default: 0.1].
    #[arg(long)]
    pub grazing_threshold: Option<f64>,
    /// Test |n . d| instead, accepting back faces (two-sided meshes).
    #[arg(long)]
    pub two_sided: bool,
    /// Seed of the per-sample random streams [default: 0].
    #[arg(long)]
    pub seed: Option<u64>,
}

impl SamplingArgs {
    /// The parameters for `strategy`, flags applied over the defaults.
    pub fn params(&self, strategy: Strategy) -> Result<SamplingParams> {
        let d = SamplingParams::default();
        let p = SamplingParams {
            strategy,
            rays_per_sample: self.rays_per_sample.unwrap_or(d.rays_per_sample),
            view_cone_deg: self.view_cone_deg.unwrap_or(d.view_cone_deg),
            sigma_deg: self.sigma_deg.or(d.sigma_deg),
            spread: match self.spread {
                Some(SpreadArg::HalfNormal) => Spread::HalfNormal,
                Some(SpreadArg::Bivariate) => Spread::Bivariate,
                None => d.spread,
            },
            grazing_threshold: self.grazing_threshold.unwrap_or(d.grazing_threshold),
            two_sided: self.two_sided || d.two_sided,
            seed: self.seed.unwrap_or(d.seed),
        };
        p.check().map_err(anyhow::Error::msg)?;
        Ok(p)
    }
}

impl From<StrategyArg> for Strategy {
    fn from(s: StrategyArg) -> Strategy {
        match s {
            StrategyArg::Vcs => Strategy::Vcs,
            StrategyArg::Srs => Strategy::Srs,
        }
    }
}

/// Seconds since `t`.
pub fn secs(t: Instant) -> f64 {
    t.elapsed().as_secs_f64()
}

/// Writes the hits and `summary.json` of one sampling run into `dir` (already staged).
pub fn write_hits(
    dir: &Path,
    hits: &FaceHits,
    summary: &SamplingSummary,
    subjects: &[String],
    extra: Value,
) -> Result<()> {
    write_npy(&dir.join("face_hits.npy"), &hits.face_hits)?;
    write_npy(&dir.join("face_hits_odd.npy"), &hits.face_hits_odd)?;
    write_npy(&dir.join("face_hits_even.npy"), &hits.face_hits_even)?;
    let by: Vec<(String, &[u32])> = subjects
        .iter()
        .cloned()
        .zip(hits.face_hits_by_subject.iter().map(Vec::as_slice))
        .collect();
    write_npz(&dir.join("face_hits_by_subject.npz"), &by)?;
    let mut value = serde_json::to_value(summary)?;
    if let (Value::Object(map), Value::Object(more)) = (&mut value, extra) {
        map.insert("subject_names".into(), json!(subjects));
        map.extend(more);
    }
    write_json(&dir.join("summary.json"), &value)?;
    Ok(())
}

/// Creates the staging folder for `out`.
pub fn output_dir(out: &Path) -> Result<OutputDir> {
    OutputDir::new(out).with_context(|| format!("cannot prepare output folder {}", out.display()))
}

/// The `meshgaze` version and command line, for every summary.
pub fn provenance() -> Value {
    json!({
        "meshgaze_version": env!("CARGO_PKG_VERSION"),
        "command_line": std::env::args().collect::<Vec<_>>(),
    })
}

/// A mesh, a recording and its scene, loaded and checked.
pub struct Inputs {
    pub prepared: PreparedMesh,
    pub recording: meshgaze_gaze::Recording,
    pub scene: meshgaze_gaze::Scene,
    pub load_s: f64,
}

/// Loads the inputs of `sample` and `run`.
pub fn load_inputs(mesh: &MeshArgs, gaze: &Path, scene: Option<&Path>) -> Result<Inputs> {
    let start = Instant::now();
    let prepared = mesh.open()?;
    let scene = match scene {
        Some(p) => meshgaze_gaze::Scene::load(p)?,
        None => meshgaze_gaze::Scene::default(),
    };
    let recording = meshgaze_gaze::Recording::load(gaze)?;
    Ok(Inputs {
        prepared,
        recording,
        scene,
        load_s: secs(start),
    })
}

/// Casts a recording with a progress bar; returns the hits, summary and casting time.
pub fn cast(
    inputs: &Inputs,
    caster: &meshgaze_sampling::Caster,
    params: &SamplingParams,
) -> (FaceHits, SamplingSummary, f64) {
    let t = Instant::now();
    let name = format!("{:?}", params.strategy).to_lowercase();
    let bar = crate::progress::bar(inputs.recording.samples.len() as u64, &name);
    let (hits, summary) = meshgaze_sampling::acquire(
        &inputs.prepared.mesh,
        caster,
        &inputs.recording,
        &inputs.scene,
        params,
        &|n| bar.inc(n),
    );
    bar.finish_and_clear();
    (hits, summary, secs(t))
}

/// The provenance and inputs of a sampling run, for its summary.json.
pub fn sampling_extra(
    mesh: &Value,
    gaze: &Value,
    scene: &meshgaze_gaze::Scene,
    scene_path: &Value,
    timings: Value,
) -> Value {
    let mut extra = provenance();
    if let Value::Object(m) = &mut extra {
        m.insert("mesh".into(), mesh.clone());
        m.insert("gaze".into(), gaze.clone());
        m.insert(
            "scene".into(),
            json!({ "path": scene_path, "values": scene }),
        );
        m.insert("timings_s".into(), timings);
    }
    extra
}
