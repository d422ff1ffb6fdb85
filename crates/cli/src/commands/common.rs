//! Arguments and outputs shared by several commands.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use clap::ValueEnum;
use meshgaze_export::{write_json, Existing, ExportError, OutputDir};
use meshgaze_mesh::{io::LoadOptions, PreparedMesh};
use meshgaze_sampling::{SamplingParams, SamplingSummary, Spread, Strategy};

use super::acquisition::{FixationRecord, Hits, VisibilityRecord};
use super::records::{MeshRecord, Provenance, SamplingRecord, SamplingTimings, SceneRecord};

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
        let spinner = crate::progress::spinner(&format!("loading {}", self.mesh.display()));
        let prepared = PreparedMesh::open(&self.mesh, &options);
        spinner.finish_and_clear();
        Ok(prepared?)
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
    /// Errors on view-cone flags that `strategy` would ignore: SRS casts the gaze ray alone.
    pub fn check_for(&self, strategy: Strategy) -> Result<()> {
        if strategy != Strategy::Srs {
            return Ok(());
        }
        let cone = [
            ("--rays-per-sample", self.rays_per_sample.is_some()),
            ("--view-cone-deg", self.view_cone_deg.is_some()),
            ("--sigma-deg", self.sigma_deg.is_some()),
            ("--spread", self.spread.is_some()),
        ];
        let set: Vec<&str> = cone.iter().filter(|f| f.1).map(|f| f.0).collect();
        if !set.is_empty() {
            anyhow::bail!(
                "{} would be ignored: --strategy srs casts one ray per sample, along the gaze (drop them, or use --strategy vcs)",
                set.join(", ")
            );
        }
        Ok(())
    }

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
pub fn write_hits(dir: &Path, hits: &Hits, record: &SamplingRecord) -> Result<()> {
    hits.write(dir, record.subject_names)?;
    write_json(&dir.join("summary.json"), record)?;
    Ok(())
}

/// The output folder of a command and whether an existing one may be replaced.
#[derive(clap::Args, Debug, Clone)]
pub struct OutArgs {
    /// Output folder: written whole or not at all; an existing one must be empty.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing output folder whole: none of its old files survive, and it is left
    /// as it was if the command fails.
    #[arg(long)]
    pub force: bool,
}

impl OutArgs {
    /// Creates the staging folder for `--out`.
    pub fn open(&self) -> Result<OutputDir> {
        output_dir(&self.out, self.force)
    }
}

/// Creates the staging folder for `out`; a non-empty `out` is refused unless `force`.
pub fn output_dir(out: &Path, force: bool) -> Result<OutputDir> {
    let existing = if force {
        Existing::Replace
    } else {
        Existing::Refuse
    };
    OutputDir::new(out, existing).map_err(|e| match e {
        ExportError::NotEmpty { .. } => {
            anyhow::anyhow!("{e}: pass --force to replace it, or choose another --out")
        }
        e => {
            anyhow::Error::new(e).context(format!("cannot prepare output folder {}", out.display()))
        }
    })
}

/// A mesh, a recording and its scene, loaded and checked.
pub struct Inputs {
    pub prepared: PreparedMesh,
    pub recording: meshgaze_gaze::Recording,
    pub scene: meshgaze_gaze::Scene,
    pub load_s: f64,
    /// Set when the recording holds one sample per fixation (`--samples fixations`).
    pub fixations: Option<FixationRecord>,
    /// With duration weighting: the weight of each sample of `recording`.
    pub weights: Option<Vec<f64>>,
}

/// Loads the inputs of `sample` and `run`.
pub fn load_inputs(
    mesh: &MeshArgs,
    gaze: &Path,
    format: &super::convert::GazeFormatArgs,
    scene: Option<&Path>,
) -> Result<Inputs> {
    let start = Instant::now();
    let prepared = mesh.open()?;
    let scene = match scene {
        Some(p) => meshgaze_gaze::Scene::load(p)?,
        None => meshgaze_gaze::Scene::default(),
    };
    let recording = format.load(gaze, &scene)?;
    Ok(Inputs {
        prepared,
        recording,
        scene,
        load_s: secs(start),
        fixations: None,
        weights: None,
    })
}

/// Casts a recording with a progress bar; returns the hits (weighted when `inputs` has
/// weights), summary and casting time.
pub fn cast(
    inputs: &Inputs,
    caster: &meshgaze_sampling::Caster,
    params: &SamplingParams,
) -> (Hits, SamplingSummary, f64) {
    let t = Instant::now();
    let name = format!("{:?}", params.strategy).to_lowercase();
    let bar = crate::progress::bar(inputs.recording.samples.len() as u64, &name);
    let (mesh, rec, scene) = (&inputs.prepared.mesh, &inputs.recording, &inputs.scene);
    let progress = |n| bar.inc(n);
    let (hits, summary) = match &inputs.weights {
        None => {
            let (h, s) = meshgaze_sampling::acquire(mesh, caster, rec, scene, params, &progress);
            (Hits::Counts(h), s)
        }
        Some(w) => {
            let (h, s) =
                meshgaze_sampling::acquire_weighted(mesh, caster, rec, w, scene, params, &progress);
            (Hits::Weighted(h), s)
        }
    };
    bar.finish_and_clear();
    (hits, summary, secs(t))
}

/// Where a sampling run's inputs came from, for its `summary.json`.
#[derive(Debug, Clone, Copy)]
pub struct SamplingSources<'a> {
    pub mesh: &'a Path,
    pub gaze: &'a Path,
    pub scene: Option<&'a Path>,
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
        }
    }
}
