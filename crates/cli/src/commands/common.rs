//! Arguments and outputs shared by several commands.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Result};
use clap::ValueEnum;
use meshgaze_export::{write_json, Existing, ExportError, OutputDir};
use meshgaze_gaze::formats::check::SelfCheck;
use meshgaze_gaze::{Recording, Scene};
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
    #[command(flatten)]
    pub load: MeshLoadArgs,
}

/// How to read a mesh file once it is known.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct MeshLoadArgs {
    /// Merge vertices closer than this fraction of the AABB diagonal (e.g. 1e-6).
    #[arg(long, value_name = "FRACTION")]
    pub weld: Option<f32>,
    /// Keep the file's face winding (default: orient each component consistently, closed ones
    /// outward).
    #[arg(long)]
    pub keep_orientation: bool,
}

/// The mesh of commands that read a recording: `--mesh`, or in a multi-stimulus session each
/// stimulus's `mesh` from its `[stimuli.NAME]` scene section.
#[derive(clap::Args, Debug, Clone)]
pub struct SessionMeshArgs {
    /// Mesh file: .obj, .ply, .off, .stl, .gltf or .glb [default: the stimulus's `mesh` in the
    /// scene's `[stimuli.NAME]` section].
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    #[command(flatten)]
    pub load: MeshLoadArgs,
}

impl MeshArgs {
    /// Loads and prepares the mesh, naming the file in any error.
    pub fn open(&self) -> Result<PreparedMesh> {
        let options = LoadOptions {
            weld_tolerance: self.load.weld,
            keep_orientation: self.load.keep_orientation,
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
    /// The self-check of a converted headset log (`--gaze-format` / `--gaze-profile`).
    pub gaze_check: Option<SelfCheck>,
}

/// One sampling run's share of a recording: its stimulus (when the recording names one), its
/// mesh, its scene (the stimulus's section over the defaults) and its samples.
pub struct Part {
    pub stimulus: Option<String>,
    pub mesh: MeshArgs,
    pub scene: Scene,
    pub recording: Recording,
    /// Samples of the whole recording that show no stimulus.
    pub without_stimulus: usize,
    pub gaze_check: Option<SelfCheck>,
}

impl Part {
    /// Opens the part's mesh; `load_s` is the time already spent reading the recording.
    pub fn open(self, load_s: f64) -> Result<Inputs> {
        let start = Instant::now();
        let prepared = self.mesh.open()?;
        Ok(Inputs {
            prepared,
            recording: self.recording,
            scene: self.scene,
            load_s: load_s + secs(start),
            fixations: None,
            weights: None,
            gaze_check: self.gaze_check,
        })
    }
}

/// The names of a recording's stimuli, for messages.
fn stimulus_list(names: &[String]) -> String {
    if names.is_empty() {
        "none".to_string()
    } else {
        names.join(", ")
    }
}

/// Reads the recording and the scene and splits them into the runs to make: the whole recording
/// with `--mesh` (as for a one-stimulus log), the `--stimulus` part, or with `session` and
/// neither flag one part per stimulus. Every stimulus must have a scene section with a mesh
/// (or `--mesh`); errors come before anything is cast. Returns the parts and the load time.
pub fn load_parts(
    mesh: &SessionMeshArgs,
    gaze: &Path,
    format: &super::convert::GazeFormatArgs,
    scene_path: Option<&Path>,
    session: bool,
) -> Result<(Vec<Part>, f64)> {
    let start = Instant::now();
    let scene = match scene_path {
        Some(p) => Scene::load(p)?,
        None => Scene::default(),
    };
    let (recording, gaze_check) = format.load(gaze, &scene)?;
    let without_stimulus = recording.stimulus_counts().1;
    let listed = stimulus_list(&recording.stimuli);
    let names: Vec<String> = match (&format.stimulus, &mesh.mesh) {
        (Some(s), _) => {
            if !recording.stimuli.contains(s) {
                bail!(
                    "--stimulus {s}: no sample of {} shows it; the recording shows: {listed}",
                    gaze.display()
                );
            }
            vec![s.clone()]
        }
        (None, Some(path)) => {
            if recording.stimuli.len() > 1 {
                bail!(
                    "{} shows {} stimuli ({listed}), but --mesh is one mesh: pick one with --stimulus, or drop --mesh to take each one's mesh from its [stimuli.NAME] scene section",
                    gaze.display(),
                    recording.stimuli.len()
                );
            }
            let part = Part {
                stimulus: None,
                mesh: MeshArgs {
                    mesh: path.clone(),
                    load: mesh.load.clone(),
                },
                scene,
                recording,
                without_stimulus,
                gaze_check: gaze_check.clone(),
            };
            return Ok((vec![part], secs(start)));
        }
        (None, None) if recording.stimuli.is_empty() => bail!(
            "no --mesh, and {} names no stimulus (no `stimulus` column or trial markers): pass --mesh",
            gaze.display()
        ),
        (None, None) if !session && recording.stimuli.len() > 1 => bail!(
            "{} shows {} stimuli ({listed}): pick one with --stimulus (`meshgaze sample` without --stimulus writes one folder per stimulus)",
            gaze.display(),
            recording.stimuli.len()
        ),
        (None, None) => recording.stimuli.clone(),
    };
    let scene_name =
        scene_path.map_or_else(|| "no --scene".to_string(), |p| p.display().to_string());
    let mut parts = Vec::new();
    for name in names {
        let (scene, section_mesh) = if scene.stimuli.is_empty() && mesh.mesh.is_some() {
            (scene.clone(), None)
        } else {
            scene.for_stimulus(&name).map_err(|m| {
                anyhow::anyhow!("{scene_name}: stimulus {name:?} of {}: {m}", gaze.display())
            })?
        };
        let Some(path) = mesh.mesh.clone().or(section_mesh) else {
            bail!(
                "{scene_name}: stimulus {name:?}: its [stimuli.{name}] section has no `mesh` (and no --mesh was given)"
            );
        };
        parts.push(Part {
            recording: recording.select_stimulus(&name),
            stimulus: Some(name),
            mesh: MeshArgs {
                mesh: path,
                load: mesh.load.clone(),
            },
            scene,
            without_stimulus,
            gaze_check: gaze_check.clone(),
        });
    }
    if session {
        for name in scene
            .stimuli
            .keys()
            .filter(|n| !recording.stimuli.contains(n))
        {
            eprintln!(
                "warning: {scene_name}: [stimuli.{name}] has no samples in {}",
                gaze.display()
            );
        }
    }
    Ok((parts, secs(start)))
}

/// Loads the inputs of one sampling run (`run`, `align`, `sample --stimulus`), and the path of
/// its mesh.
pub fn load_inputs(
    mesh: &SessionMeshArgs,
    gaze: &Path,
    format: &super::convert::GazeFormatArgs,
    scene: Option<&Path>,
) -> Result<(Inputs, PathBuf)> {
    let (mut parts, load_s) = load_parts(mesh, gaze, format, scene, false)?;
    let part = parts.remove(0);
    let path = part.mesh.mesh.clone();
    Ok((part.open(load_s)?, path))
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
            gaze_check: inputs.gaze_check.as_ref(),
        }
    }
}
