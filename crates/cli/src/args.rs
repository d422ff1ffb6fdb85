//! The arguments several commands share, parsed into the library's parameter structs: the
//! mesh, the output folder, sampling, fixations, the gaze log's format, diffusion and map, and
//! the simulator. Imports no command module.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use clap::ValueEnum;
use meshgaze_diffusion::{DiffusionParams, HcdMode, Method};
use meshgaze_export::{Existing, ExportError, OutputDir};
use meshgaze_gaze::formats::check::SelfCheck;
use meshgaze_gaze::formats::{
    ConvertOptions, Eye, EyeFrame, Format, LogSource, PoseJoin, SourceFrame,
};
use meshgaze_gaze::{Detector, FixationParams, Recording, Scene, Units, UpAxis};
use meshgaze_map::{Colormap, MapParams};
use meshgaze_mesh::{io::LoadOptions, PreparedMesh};
use meshgaze_pipeline::inputs::Part;
use meshgaze_pipeline::SamplingSources as Sources;
use meshgaze_sampling::{SamplingParams, Spread, Strategy};
use meshgaze_simulate::SimulatorParams;

/// Flag choices that mirror a library enum variant for variant (clap names them in kebab
/// case: `half-normal`), each with its conversion to the library's type.
macro_rules! choices {
    ($($arg:ident => $lib:ident { $($v:ident),+ })+) => { $(
        #[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
        pub(crate) enum $arg { $($v),+ }

        impl From<$arg> for $lib {
            fn from(a: $arg) -> $lib {
                match a { $($arg::$v => $lib::$v),+ }
            }
        }
    )+ };
}

choices! {
    StrategyArg => Strategy { Vcs, Srs }
    SpreadArg => Spread { HalfNormal, Bivariate }
    MethodArg => Method { Hcd, Euclidean, Direct }
    HcdModeArg => HcdMode { Geodesic, Heat }
    ColormapArg => Colormap { Jet, Turbo, Viridis, Gray }
    DetectorArg => Detector { Ivt, Idt }
    EyeArg => Eye { Combined, Left, Right }
    EyeFrameArg => EyeFrame { Head, World }
    UnitsArg => Units { M, Mm }
    PoseJoinArg => PoseJoin { Nearest, Interpolate }
    UpAxisArg => UpAxis { Y, Z }
}

/// How to load the mesh.
#[derive(clap::Args, Debug, Clone)]
pub(crate) struct MeshArgs {
    /// Mesh file: .obj, .ply, .off, .stl, .gltf or .glb.
    #[arg(long)]
    pub mesh: PathBuf,
    #[command(flatten)]
    pub load: MeshLoadArgs,
}

/// How to read a mesh file once it is known.
#[derive(clap::Args, Debug, Clone, Default)]
pub(crate) struct MeshLoadArgs {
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
pub(crate) struct SessionMeshArgs {
    /// Mesh file: .obj, .ply, .off, .stl, .gltf or .glb [default: the stimulus's `mesh` in the
    /// scene's `[stimuli.NAME]` section].
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    #[command(flatten)]
    pub load: MeshLoadArgs,
}

impl MeshLoadArgs {
    /// The load options of these flags.
    pub(crate) fn options(&self) -> LoadOptions {
        LoadOptions {
            weld_tolerance: self.weld,
            keep_orientation: self.keep_orientation,
        }
    }
}

impl MeshArgs {
    /// Loads and prepares the mesh, naming the file in any error.
    pub(crate) fn open(&self) -> Result<PreparedMesh> {
        let bars = crate::progress::Bars::default();
        meshgaze_pipeline::inputs::open_mesh(&self.mesh, &self.load.options(), &bars)
    }
}

/// Sampling flags; each unset flag keeps the paper's default from [`SamplingParams`].
#[derive(clap::Args, Debug, Clone, Default)]
pub(crate) struct SamplingArgs {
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
    pub(crate) fn check_for(&self, strategy: Strategy) -> Result<()> {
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
    pub(crate) fn params(&self, strategy: Strategy) -> Result<SamplingParams> {
        let d = SamplingParams::default();
        let p = SamplingParams {
            strategy,
            rays_per_sample: self.rays_per_sample.unwrap_or(d.rays_per_sample),
            view_cone_deg: self.view_cone_deg.unwrap_or(d.view_cone_deg),
            sigma_deg: self.sigma_deg.or(d.sigma_deg),
            spread: self.spread.map_or(d.spread, Spread::from),
            grazing_threshold: self.grazing_threshold.unwrap_or(d.grazing_threshold),
            two_sided: self.two_sided || d.two_sided,
            seed: self.seed.unwrap_or(d.seed),
        };
        p.check().map_err(anyhow::Error::msg)?;
        Ok(p)
    }
}

/// The output folder of a command and whether an existing one may be replaced.
#[derive(clap::Args, Debug, Clone)]
pub(crate) struct OutArgs {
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
    pub(crate) fn open(&self) -> Result<OutputDir> {
        output_dir(&self.out, self.force)
    }
}

/// Creates the staging folder for `out`; a non-empty `out` is refused unless `force`.
pub(crate) fn output_dir(out: &Path, force: bool) -> Result<OutputDir> {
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

/// Diffusion and map flags; unset flags keep the defaults of [`DiffusionParams`] and
/// [`MapParams`].
#[derive(clap::Args, Debug, Clone, Default)]
pub(crate) struct GtArgs {
    /// HCD evaluation: truncated geodesics (faithful to Eq. 9) or the heat kernel
    /// [default: geodesic].
    #[arg(long, value_enum)]
    pub hcd_mode: Option<HcdModeArg>,
    /// sigma_2 as a fraction of the AABB diagonal [default: 0.02].
    #[arg(long)]
    pub sigma: Option<f64>,
    /// Kernel cut-off in sigmas [default: 3].
    #[arg(long)]
    pub cutoff_sigmas: Option<f64>,
    /// Geodesic mode: cluster scale r in sigmas; hit faces within 2 r of a seed share its
    /// search, 0 searches from every hit face [default: 0.5].
    #[arg(long)]
    pub merge_radius_sigmas: Option<f64>,
    /// Heat mode: linear solves with one factorisation [default: 4].
    #[arg(long)]
    pub heat_steps: Option<u32>,
    /// lambda of the Laplacian smoothing, Eq. 11 [default: 0.5].
    #[arg(long)]
    pub smoothing_lambda: Option<f64>,
    /// Iterations of Eq. 11 [default: 10].
    #[arg(long)]
    pub smoothing_iterations: Option<u32>,
    /// Display gamma [default: 0.5].
    #[arg(long)]
    pub gamma: Option<f64>,
    /// Colormap of the PLY colours [default: jet].
    #[arg(long, value_enum)]
    pub colormap: Option<ColormapArg>,
}

impl GtArgs {
    /// Errors on flags that `method` would ignore (a recorded parameter that did nothing), for
    /// the commands that build one method; `--compare` and the studies use them all.
    pub(crate) fn check_for(&self, method: Method) -> Result<()> {
        let kernel = [
            ("--sigma", self.sigma.is_some()),
            ("--cutoff-sigmas", self.cutoff_sigmas.is_some()),
        ];
        let hcd = [
            ("--hcd-mode", self.hcd_mode.is_some()),
            ("--merge-radius-sigmas", self.merge_radius_sigmas.is_some()),
            ("--heat-steps", self.heat_steps.is_some()),
        ];
        let (ignored, why): (Vec<&str>, &str) = match method {
            Method::Direct => (
                kernel.iter().chain(&hcd).filter(|f| f.1).map(|f| f.0).collect(),
                "--method direct has no kernel",
            ),
            Method::Euclidean => (
                hcd.iter().filter(|f| f.1).map(|f| f.0).collect(),
                "these set how HCD evaluates its kernel, and --method euclidean is not HCD (drop them, or use --method hcd)",
            ),
            Method::Hcd => match self.hcd_mode {
                Some(HcdModeArg::Heat) if self.merge_radius_sigmas.is_some() => (
                    vec!["--merge-radius-sigmas"],
                    "it clusters the geodesic searches, and --hcd-mode heat has none",
                ),
                Some(HcdModeArg::Geodesic) | None if self.heat_steps.is_some() => (
                    vec!["--heat-steps"],
                    "it sets the heat method's solves, and the HCD mode is geodesic (pass --hcd-mode heat)",
                ),
                _ => (Vec::new(), ""),
            },
        };
        if !ignored.is_empty() {
            bail!("{} would be ignored: {why}", ignored.join(", "));
        }
        Ok(())
    }

    pub(crate) fn diffusion(&self, method: Method) -> Result<DiffusionParams> {
        let d = DiffusionParams::default();
        let p = DiffusionParams {
            method,
            hcd_mode: self.hcd_mode.map_or(d.hcd_mode, HcdMode::from),
            sigma: self.sigma.unwrap_or(d.sigma),
            cutoff_sigmas: self.cutoff_sigmas.unwrap_or(d.cutoff_sigmas),
            merge_radius_sigmas: self.merge_radius_sigmas.unwrap_or(d.merge_radius_sigmas),
            heat_steps: self.heat_steps.unwrap_or(d.heat_steps),
        };
        p.check().map_err(anyhow::Error::msg)?;
        Ok(p)
    }

    pub(crate) fn map(&self) -> Result<MapParams> {
        let d = MapParams::default();
        let p = MapParams {
            smoothing_lambda: self.smoothing_lambda.unwrap_or(d.smoothing_lambda),
            smoothing_iterations: self.smoothing_iterations.unwrap_or(d.smoothing_iterations),
            gamma: self.gamma.unwrap_or(d.gamma),
            colormap: self.colormap.map_or(d.colormap, Colormap::from),
        };
        p.check().map_err(anyhow::Error::msg)?;
        Ok(p)
    }
}

#[derive(ValueEnum, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) enum SamplesArg {
    /// Every tracker sample.
    #[default]
    Raw,
    /// One sample per detected fixation.
    Fixations,
}

/// Fixation flags of `sample` and `run`; unset ones keep the defaults of [`FixationParams`].
#[derive(clap::Args, Debug, Clone, Default)]
pub(crate) struct FixationArgs {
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
    pub(crate) fn params(&self) -> Result<Option<FixationParams>> {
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
            Some(d) => d.into(),
            None => Detector::Ivt,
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

#[derive(ValueEnum, Clone, Copy, Debug)]
pub(crate) enum SourceFrameArg {
    Openxr,
    Unity,
}

/// How to read a vendor log; flags a format needs but that are missing are errors, not guesses.
#[derive(clap::Args, Debug, Clone)]
pub(crate) struct ConvertArgs {
    /// Head pose log (timestamp, position, rotation) for head-relative gaze (sranipal, pupil,
    /// tobii-xr / openxr with --eye-frame head, pico without head position).
    #[arg(long, value_name = "POSE_LOG")]
    pub pose: Option<PathBuf>,
    /// Subject id of the log [default: the file's stem].
    #[arg(long, value_name = "ID")]
    pub subject: Option<String>,
    /// Which eye's ray [default: combined; quest-pro: both eyes as two streams].
    #[arg(long, value_enum)]
    pub eye: Option<EyeArg>,
    /// Whether the log's rays are head-relative or in the world (required where the log does
    /// not say: tobii-xr, openxr, quest-pro's OVR layout).
    #[arg(long, value_enum)]
    pub eye_frame: Option<EyeFrameArg>,
    /// Frame of pose-based logs: OpenXR (right-handed, -z forward) or Unity after OVR's
    /// conversion (required for quest-pro's one-row-per-eye layout, and for xdf: right- or
    /// left-handed streams).
    #[arg(long, value_enum)]
    pub source_frame: Option<SourceFrameArg>,
    /// Negate x of the logged gaze origins and directions.
    #[arg(long)]
    pub mirror_x: bool,
    /// Units of head and pose-log positions where the format does not fix them.
    #[arg(long, value_enum, default_value = "m")]
    pub units: UnitsArg,
    /// Head pose at a gaze sample: the nearest pose sample or interpolated between two.
    #[arg(long, value_enum, default_value = "interpolate")]
    pub pose_join: PoseJoinArg,
    /// Gaze samples further than this from a pose sample are marked invalid.
    #[arg(long, default_value_t = 20.0, value_name = "MS")]
    pub pose_tolerance_ms: f64,
    /// Samples below this confidence are invalid [default: pupil 0.6, openxr/quest-pro 0.5;
    /// xdf: confidence not used].
    #[arg(long)]
    pub min_confidence: Option<f64>,
    /// quest-pro one-row-per-eye layout: one cyclopean ray per frame.
    #[arg(long)]
    pub combine_eyes: bool,
    /// xdf: name of the gaze stream [default: the only stream of type Gaze or with
    /// DirectionX/Y/Z channels].
    #[arg(long, value_name = "NAME")]
    pub gaze_stream: Option<String>,
    /// xdf: name of the head pose stream [default: the only other stream with HeadX/Y/Z and
    /// HeadQX/QY/QZ/QW channels].
    #[arg(long, value_name = "NAME")]
    pub pose_stream: Option<String>,
    /// xdf: the marker that opens a stimulus's trial, as in "start bunny".
    #[arg(long, default_value = "start", value_name = "TOKEN")]
    pub marker_start: String,
    /// xdf: the marker that closes it, as in "end bunny".
    #[arg(long, default_value = "end", value_name = "TOKEN")]
    pub marker_end: String,
}

impl ConvertArgs {
    pub(crate) fn options(&self) -> Result<ConvertOptions> {
        if !(self.pose_tolerance_ms.is_finite() && self.pose_tolerance_ms >= 0.0) {
            bail!(
                "--pose-tolerance-ms must be a non-negative number, not {}",
                self.pose_tolerance_ms
            );
        }
        Ok(ConvertOptions {
            subject: self.subject.clone(),
            pose: self.pose.clone(),
            eye: self.eye.map(Eye::from),
            eye_frame: self.eye_frame.map(EyeFrame::from),
            source_frame: self.source_frame.map(|f| match f {
                SourceFrameArg::Openxr => SourceFrame::OpenXr,
                SourceFrameArg::Unity => SourceFrame::Unity,
            }),
            mirror_x: self.mirror_x,
            units: self.units.into(),
            pose_join: self.pose_join.into(),
            pose_tolerance_ms: self.pose_tolerance_ms,
            min_confidence: self.min_confidence,
            combine_eyes: self.combine_eyes,
            gaze_stream: self.gaze_stream.clone(),
            pose_stream: self.pose_stream.clone(),
            marker_start: self.marker_start.clone(),
            marker_end: self.marker_end.clone(),
            xdf: None,
        })
    }
}

pub(crate) fn parse_format(s: &str) -> Result<Format, String> {
    s.parse()
}

/// `--gaze-format` / `--gaze-profile` and the conversion flags, for commands that read a
/// recording.
#[derive(clap::Args, Debug, Clone)]
pub(crate) struct GazeFormatArgs {
    /// Format of the --gaze file: canonical, tobii-pro-unity, tobii-xr, sranipal, varjo, openxr,
    /// quest-pro, pico, pupil or xdf (docs/formats.md).
    #[arg(long, value_name = "FORMAT", default_value = "canonical", value_parser = parse_format)]
    pub gaze_format: Format,
    /// Read the --gaze file with a log profile (a TOML file, or a built-in name: see `meshgaze
    /// convert --list-profiles`) instead of --gaze-format.
    #[arg(long, value_name = "PROFILE", conflicts_with = "gaze_format")]
    pub gaze_profile: Option<String>,
    /// Turn warnings into an error, non-zero exit and nothing written: the self-check of a
    /// converted log (gaze far from the head's forward axis, eyes far from the head, time
    /// running backwards) and the alignment report (rays missing the mesh, observers inside
    /// it, ...).
    #[arg(long)]
    pub strict: bool,
    /// Cast only the samples of this stimulus (`stimulus` column or XDF trial markers), with
    /// its `[stimuli.NAME]` scene section.
    #[arg(long, value_name = "NAME")]
    pub stimulus: Option<String>,
    #[command(flatten)]
    pub convert: ConvertArgs,
}

impl GazeFormatArgs {
    /// Reads the recording at `gaze` in its format or profile
    /// ([`meshgaze_pipeline::inputs::read_recording`]), printing the self-check of a conversion
    /// to stderr and returning it (for `summary.json`).
    pub(crate) fn load(
        &self,
        gaze: &Path,
        scene: &Scene,
    ) -> Result<(Recording, Option<SelfCheck>)> {
        let source = match (&self.gaze_profile, self.gaze_format) {
            (None, Format::Canonical) => None,
            (Some(p), _) => Some(LogSource::choose(None, Some(p))?),
            (None, f) => Some(LogSource::Format(f)),
        };
        let options = self.convert.options()?;
        meshgaze_pipeline::inputs::read_recording(
            gaze,
            source.as_ref(),
            &options,
            self.strict,
            scene,
            &mut |check| eprint!("{}", check.report()),
        )
    }
}

/// Observer model flags; unset flags keep the defaults of [`SimulatorParams`] (docs/simulator.md).
#[derive(clap::Args, Debug, Clone, Default)]
pub(crate) struct SimulatorArgs {
    /// Simulator parameters as TOML (any field of docs/simulator.md); flags override it.
    #[arg(long, value_name = "TOML")]
    pub sim_params: Option<PathBuf>,
    /// Number of observers [default: 22].
    #[arg(long)]
    pub observers: Option<usize>,
    /// Trial length per observer in seconds [default: 25].
    #[arg(long)]
    pub duration: Option<f64>,
    /// Tracker rate in Hz [default: 90].
    #[arg(long)]
    pub rate: Option<f64>,
    /// Turntable speed in deg/s [default: 15].
    #[arg(long)]
    pub turntable: Option<f64>,
    /// Angular tracker noise, degrees per axis [default: 0.5].
    #[arg(long)]
    pub noise_deg: Option<f64>,
    /// World size (AABB diagonal) of the shown mesh in metres.
    #[arg(long)]
    pub mesh_size: Option<f64>,
    /// The mesh file's up axis [default: y].
    #[arg(long, value_enum)]
    pub up_axis: Option<UpAxisArg>,
}

impl SimulatorArgs {
    /// The parameters: file, then flags, then `seed` if given, over the defaults.
    pub(crate) fn params(&self, seed: Option<u64>) -> Result<SimulatorParams> {
        let mut p = match &self.sim_params {
            Some(path) => SimulatorParams::load(path).map_err(anyhow::Error::msg)?,
            None => SimulatorParams::default(),
        };
        if let Some(v) = self.observers {
            p.observers = v;
        }
        if let Some(v) = self.duration {
            p.duration_s = v;
        }
        if let Some(v) = self.rate {
            p.rate_hz = v;
        }
        if let Some(v) = self.turntable {
            p.turntable_deg_s = v;
        }
        if let Some(v) = self.noise_deg {
            p.tracker_noise_deg = v;
        }
        if let Some(v) = self.mesh_size {
            p.mesh_size_m = v;
        }
        if let Some(v) = self.up_axis {
            p.up_axis = v.into();
        }
        if let Some(v) = seed {
            p.seed = v;
        }
        p.check()?;
        Ok(p)
    }
}

#[derive(clap::Args)]
pub(crate) struct SampleArgs {
    #[command(flatten)]
    pub mesh: SessionMeshArgs,
    /// Gaze recording in the canonical CSV format (docs/formats.md). Without --mesh and
    /// --stimulus, a session with many stimuli: one output folder per stimulus.
    #[arg(long)]
    pub gaze: PathBuf,
    #[command(flatten)]
    pub gaze_format: GazeFormatArgs,
    /// Scene file (TOML): how the mesh was shown. Without it the mesh sits in world space as
    /// stored, unrotated.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// View Cone Sampling (100 rays per sample) or Single Ray Sampling.
    #[arg(long, value_enum, default_value = "vcs")]
    pub strategy: StrategyArg,
    #[command(flatten)]
    pub sampling: SamplingArgs,
    #[command(flatten)]
    pub fixations: FixationArgs,
    #[command(flatten)]
    pub out: OutArgs,
}

/// Seconds since `t`.
pub(crate) fn secs(t: std::time::Instant) -> f64 {
    t.elapsed().as_secs_f64()
}

impl SampleArgs {
    /// Reads the recording and the scene and splits them into the runs to make (one per
    /// stimulus with `session`); returns the parts and the load time.
    pub(crate) fn parts(&self, session: bool) -> Result<(Vec<Part>, f64)> {
        let start = std::time::Instant::now();
        let scene = match &self.scene {
            Some(p) => Scene::load(p)?,
            None => Scene::default(),
        };
        let (recording, gaze_check) = self.gaze_format.load(&self.gaze, &scene)?;
        let split = meshgaze_pipeline::inputs::Split {
            gaze: &self.gaze,
            scene_path: self.scene.as_deref(),
            mesh: self.mesh.mesh.as_deref(),
            stimulus: self.gaze_format.stimulus.as_deref(),
            session,
        };
        let (parts, warnings) =
            meshgaze_pipeline::inputs::split_parts(recording, scene, gaze_check, &split)?;
        for w in warnings {
            eprintln!("warning: {w}");
        }
        Ok((parts, secs(start)))
    }

    /// The inputs of one sampling run (`run`, `align`) with fixations applied, and the path of
    /// its mesh.
    pub(crate) fn inputs(&self) -> Result<(meshgaze_pipeline::Inputs, PathBuf)> {
        let (mut parts, load_s) = self.parts(false)?;
        let part = parts.remove(0);
        let path = part.mesh.clone();
        let mut inputs = self.open(part, load_s)?;
        crate::print::fixations(&mut inputs, &self.fixations)?;
        Ok((inputs, path))
    }

    /// Opens a part's mesh with the mesh flags.
    pub(crate) fn open(&self, part: Part, load_s: f64) -> Result<meshgaze_pipeline::Inputs> {
        part.open(
            &self.mesh.load.options(),
            load_s,
            &crate::progress::Bars::default(),
        )
    }

    /// Where the run's inputs came from, for its records (the gaze file's hash is computed
    /// once per command, not once per stimulus).
    pub(crate) fn sources<'a>(&'a self, mesh: &'a Path, hash: &Option<String>) -> Sources<'a> {
        Sources::new(mesh, &self.gaze, self.scene.as_deref(), hash.clone())
    }
}
