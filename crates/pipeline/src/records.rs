//! The JSON files the pipeline writes, one struct each, so that the schema of
//! docs/formats.md reads off the code. Imports nothing of its sibling modules: `summary.json` of a sampling run ([`SamplingRecord`])
//! and of a ground truth ([`GtRecord`]), `compare.json` ([`CompareRecord`]), `metrics.json`
//! ([`MetricsRecord`]) and `simulation.json` ([`SimulationRecord`]). Every record starts with
//! its [`Provenance`].

use std::path::Path;

use meshgaze_diffusion::DiffusionParams;
use meshgaze_gaze::Scene;
use meshgaze_map::MapParams;
use meshgaze_mesh::{MeshReport, PreparedMesh};
use meshgaze_metrics::{FixationRule, MetricsParams, Scores};
use meshgaze_sampling::SamplingSummary;
use meshgaze_simulate::SimulatorParams;
use serde::Serialize;

use meshgaze_diffusion::Method;
use meshgaze_gaze::{FixationCounts, FixationParams};
use meshgaze_sampling::{SamplingParams, Strategy, VisibilityCounts};

/// Which meshgaze wrote a file, and how it was called.
#[derive(Debug, Clone, Serialize)]
pub struct Provenance {
    pub meshgaze_version: &'static str,
    pub command_line: Vec<String>,
}

impl Provenance {
    /// The running binary's version and command line.
    pub fn now() -> Provenance {
        Provenance {
            meshgaze_version: env!("CARGO_PKG_VERSION"),
            command_line: std::env::args().collect(),
        }
    }
}

/// A mesh input: its path and its load, topology and orientation report (with content hash).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct MeshRecord<'a> {
    pub path: &'a Path,
    pub report: &'a MeshReport,
}

impl<'a> MeshRecord<'a> {
    pub fn new(path: &'a Path, prepared: &'a PreparedMesh) -> MeshRecord<'a> {
        MeshRecord {
            path,
            report: &prepared.report,
        }
    }
}

/// The scene a recording was cast in: its file (none: the default scene) and its values.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct SceneRecord<'a> {
    pub path: Option<&'a Path>,
    pub values: &'a Scene,
}

/// Seconds spent in each stage of a sampling run.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct SamplingTimings {
    pub load: f64,
    pub bvh_build: f64,
    pub cast: f64,
    pub rays_per_s: f64,
}

/// `summary.json` of `meshgaze sample` (and of `hits_<strategy>/` in `run` and `demo`).
#[derive(Debug, Clone, Serialize)]
pub struct SamplingRecord<'a> {
    #[serde(flatten)]
    pub provenance: Provenance,
    #[serde(flatten)]
    pub summary: &'a SamplingSummary,
    pub subject_names: &'a [String],
    pub mesh: MeshRecord<'a>,
    pub gaze: &'a Path,
    pub scene: SceneRecord<'a>,
    pub timings_s: SamplingTimings,
    /// How the samples cast were made from fixations (`--samples fixations`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fixations: Option<&'a FixationRecord>,
    /// Counts of `visible_faces.npy` / `visible_vertices.npy`.
    pub visibility: VisibilityRecord,
    /// The self-check of a converted headset log (docs/formats.md, "The self-check").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gaze_check: Option<&'a meshgaze_gaze::formats::check::SelfCheck>,
}

/// `summary.json` of a ground truth (`meshgaze diffuse`, `run`, and each pipeline folder of
/// `run --compare` and `demo`).
#[derive(Debug, Clone, Serialize)]
pub struct GtRecord<'a> {
    #[serde(flatten)]
    pub provenance: Provenance,
    pub faces: usize,
    pub vertices: usize,
    pub mesh_hash: &'a str,
    /// The mesh file; none where the folder sits inside a run that records it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh: Option<MeshRecord<'a>>,
    /// The per-face hits diffused, where they came from a file (`diffuse --hits`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hits: Option<&'a Path>,
    /// The hits this map was built from: always present, read by the viewer, `rating init`,
    /// the batch index and Python instead of guessing from the folder layout.
    pub built_from: &'a HitsSource,
    /// The sampling run the hits came from (`run`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sampling: Option<&'a SamplingSummary>,
    pub diffusion: &'a DiffusionParams,
    pub map: &'a MapParams,
    /// sigma_2 of Eq. 9 in the mesh's own units.
    pub sigma_in_mesh_units: f64,
    pub timings_s: GtTimings,
    /// True when there were no hits: the map is all zeros.
    pub empty: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warning: Option<&'static str>,
}

/// `compare.json` of `run --compare` and `demo`: one row per pipeline.
#[derive(Debug, Clone, Serialize)]
pub struct CompareRecord<'a> {
    #[serde(flatten)]
    pub provenance: Provenance,
    pub splits: usize,
    pub seed: u64,
    pub pipelines: &'a [CompareRow],
}

/// An input array of `meshgaze eval`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ArrayRecord<'a> {
    pub path: &'a Path,
    pub length: usize,
}

/// The mesh of `meshgaze eval`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct EvalMeshRecord<'a> {
    pub path: &'a Path,
    pub vertices: usize,
    pub faces: usize,
    pub hash: &'a str,
}

/// The evaluation mask of `meshgaze eval`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct MaskRecord<'a> {
    pub path: &'a Path,
    pub length: usize,
    /// Locations inside the mask.
    pub selected: usize,
}

/// Where the fixated locations of `meshgaze eval` came from.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "source")]
pub enum FixationsRecord<'a> {
    /// Read from `--fixations`.
    #[serde(rename = "file")]
    File {
        path: &'a Path,
        /// `indices`, `bool map` or `map (> 0)`.
        format: &'static str,
        length: usize,
        /// Distinct fixated locations.
        count: usize,
    },
    /// Derived from the truth by [`FixationRule`].
    #[serde(rename = "derived from truth")]
    Derived {
        described: String,
        count: usize,
        #[serde(flatten)]
        rule: FixationRule,
    },
}

/// How the shuffled-AUC negatives given to `meshgaze eval` were read.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum NegativesRecord<'a> {
    Indices {
        path: &'a Path,
        format: &'static str,
        given: usize,
        unique: usize,
    },
    Points {
        path: &'a Path,
        format: &'static str,
        given: usize,
        unique: usize,
        snapped_to: &'static str,
        snap_distance_max: f64,
        snap_distance_mean: f64,
    },
}

/// `metrics.json` of `meshgaze eval`.
#[derive(Debug, Clone, Serialize)]
pub struct MetricsRecord<'a> {
    #[serde(flatten)]
    pub provenance: Provenance,
    pub mesh: EvalMeshRecord<'a>,
    /// `vertex` or `face`.
    pub domain: &'static str,
    pub length: usize,
    pub pred: ArrayRecord<'a>,
    pub truth: ArrayRecord<'a>,
    pub mask: Option<MaskRecord<'a>>,
    pub fixations: FixationsRecord<'a>,
    pub negatives: Option<NegativesRecord<'a>>,
    /// How the negatives of the sAUC were drawn, in words.
    pub sauc_negatives: String,
    pub params: &'a MetricsParams,
    pub metrics: &'a Scores,
    /// Truth mass where no ray can reach (see docs/metrics.md); empty when there is none.
    pub warnings: &'a [TruthMassWarning],
}

/// Truth mass on locations that no ray can reach, in `metrics.json`'s `warnings`.
#[derive(Debug, Clone, Serialize)]
pub struct TruthMassWarning {
    /// `isolated` (vertices no face uses) or `outside_mask`.
    pub kind: &'static str,
    /// Locations of that kind with truth above 0.
    pub count: usize,
    /// Their share of the truth's total (positive) mass.
    pub mass_fraction: f64,
    /// The largest truth value among them.
    pub max: f64,
    pub message: String,
}

/// `simulation.json` of `meshgaze simulate` (and `demo`).
#[derive(Debug, Clone, Serialize)]
pub struct SimulationRecord<'a> {
    #[serde(flatten)]
    pub provenance: Provenance,
    pub observers: usize,
    pub samples: usize,
    /// Samples the simulated tracker flagged invalid (blinks, lost tracking).
    pub samples_invalid: u64,
    pub fixations: usize,
    pub params: &'a SimulatorParams,
    /// The inputs of a simulation of a mesh file; none for the demo's built-in scene.
    #[serde(flatten)]
    pub source: Option<SimulationSource<'a>>,
}

/// The inputs of `meshgaze simulate`, recorded in its `simulation.json`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct SimulationSource<'a> {
    pub mesh: MeshRecord<'a>,
    /// The truth file; null for the built-in hotspots.
    pub truth: Option<&'a Path>,
    pub elapsed_s: f64,
}

/// `alignment.json` of `meshgaze align`: the inputs, what was drawn, and the alignment report
/// of a full sampling run.
#[derive(Debug, Clone, Serialize)]
pub struct AlignRecord<'a> {
    #[serde(flatten)]
    pub provenance: Provenance,
    pub mesh: MeshRecord<'a>,
    pub gaze: &'a Path,
    pub scene: SceneRecord<'a>,
    pub strategy: meshgaze_sampling::Strategy,
    /// Samples whose gaze ray was drawn (one ray each).
    pub rays_drawn: usize,
    /// World length per mesh-file unit (metres) and the turntable yaw (degrees) of the frame
    /// the files are in.
    pub metres_per_mesh_unit: f64,
    pub frame_yaw_deg: f64,
    pub alignment: &'a meshgaze_sampling::AlignmentReport,
}

/// Where a map's per-face hits came from: `built_from` in a map's `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct HitsSource {
    /// The hits file or folder, relative to the map's folder when it sits beside it (e.g.
    /// `../hits_vcs`), else as given.
    pub path: std::path::PathBuf,
    /// The sampling strategy, when the hits were cast by meshgaze (none for a bare array).
    pub strategy: Option<Strategy>,
    /// The sampling parameters, when known.
    pub sampling: Option<SamplingParams>,
    /// The gaze recording cast, and the content hash of its file (`meshgaze_core::hash`).
    pub recording: Option<std::path::PathBuf>,
    pub recording_hash: Option<String>,
    /// The subject whose hits these are (`diffuse --subject`); none for all subjects.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub subject: Option<String>,
}

/// Seconds spent in each ground-truth stage.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct GtTimings {
    /// Preparing the kernel for this one map (for HCD geodesic the face graph and the mesh's
    /// partition); absent where the kernel was prepared once for many maps.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kernel_s: Option<f64>,
    pub diffusion_s: f64,
    pub map_s: f64,
}

impl GtTimings {
    /// Adds these stages to a stage line: the kernel where this map prepared its own, the
    /// diffusion and the map.
    pub fn add_to(&self, stages: &mut crate::progress::Stages) {
        if let Some(k) = self.kernel_s {
            stages.add("kernel", k);
        }
        stages.add("diffusion", self.diffusion_s);
        stages.add("map", self.map_s);
    }
}

/// Internal consistency of one pipeline: Eq. 12 (odd vs even samples) and split-half by
/// subject (mean over `splits` random halves, seeded).
#[derive(Debug, Clone, Serialize)]
pub struct Consistency {
    /// IC = CC(psi(E_odd), psi(E_even)) on vertex saliency.
    pub ic_odd_even: Option<f64>,
    /// Mean CC of the maps of two random halves of the subjects.
    pub ic_split_half: Option<f64>,
    pub split_half_values: Vec<f64>,
}

/// One row of the six-pipeline comparison (`compare.json`).
#[derive(Debug, Clone, Serialize)]
pub struct CompareRow {
    pub pipeline: String,
    pub strategy: Strategy,
    pub method: Method,
    pub coverage: f64,
    pub rays_kept: u64,
    pub diffusion_s: f64,
    #[serde(flatten)]
    pub consistency: Consistency,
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

/// `visibility` in a sampling `summary.json`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct VisibilityRecord {
    #[serde(flatten)]
    pub counts: VisibilityCounts,
    pub time_s: f64,
}

/// One stimulus's entry in `session.json`.
#[derive(Debug, Clone, Serialize)]
pub struct SessionEntry {
    pub stimulus: String,
    /// Its output folder, relative to `session.json`.
    pub folder: String,
    pub mesh: std::path::PathBuf,
    pub samples: usize,
    pub samples_valid: u64,
    pub rays_cast: u64,
    pub rays_kept: u64,
    pub coverage: f64,
}

impl SessionEntry {
    /// The entry of stimulus `name` sampled into the folder of its name.
    pub fn new(name: &str, mesh: &Path, samples: usize, summary: &SamplingSummary) -> Self {
        SessionEntry {
            stimulus: name.to_string(),
            folder: name.to_string(),
            mesh: mesh.to_path_buf(),
            samples,
            samples_valid: summary.samples_valid,
            rays_cast: summary.rays_cast,
            rays_kept: summary.rays_kept,
            coverage: summary.coverage,
        }
    }
}

/// `session.json`: the stimuli of a multi-stimulus `sample`, one output folder each.
#[derive(Debug, Serialize)]
pub struct SessionRecord<'a> {
    pub provenance: Provenance,
    pub gaze: &'a Path,
    pub scene: Option<&'a Path>,
    /// Samples outside every trial, not cast.
    pub samples_without_stimulus: usize,
    pub stimuli: &'a [SessionEntry],
}
