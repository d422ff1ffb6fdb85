//! `meshgaze study`: the reproducible studies of docs/results.md. `ablation` regenerates the
//! paper's Table 1 on real attention fields through the simulator; `coverage` its Table 2.
//! The rater study in the browser is `meshgaze rating` (meshgaze-rating).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use meshgaze_diffusion::Method;
use meshgaze_sampling::Strategy;
use meshgaze_study::coverage::CoverageMesh;
use meshgaze_study::{AblationParams, CoverageParams};

use crate::args::{secs, GtArgs, SamplingArgs, SimulatorArgs};
use crate::progress::Bars;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    study: Study,
}

#[derive(clap::Subcommand)]
enum Study {
    /// Table 1: six pipelines (SRS/VCS x Direct/Euclidean/HCD) against real attention fields.
    Ablation(Box<AblationArgs>),
    /// Table 2: VCS and SRS coverage by face-count bucket.
    Coverage(Box<CoverageArgs>),
    /// Table 3: predictors trained on each pipeline's maps of a `meshgaze batch` dataset,
    /// k-fold over meshes, scored against their own ground truth and the items' truth.
    Downstream(Box<DownstreamArgs>),
}

#[derive(clap::Args)]
struct DownstreamArgs {
    /// A `meshgaze batch` output folder (its `index.json` and `items/*.npz`).
    #[arg(long)]
    dataset: PathBuf,
    /// pointnet, dgcnn, lee2005, curvature, uniform [default: pointnet,lee2005].
    #[arg(long, value_delimiter = ',')]
    models: Option<Vec<String>>,
    /// The dataset's pipelines [default: srs_euclidean,srs_hcd,vcs_euclidean,vcs_hcd].
    #[arg(long, value_delimiter = ',')]
    pipelines: Option<Vec<String>>,
    /// Folds over meshes [default: 4].
    #[arg(long)]
    folds: Option<usize>,
    /// Training epochs [default: 50].
    #[arg(long)]
    epochs: Option<usize>,
    /// Surface points per shape [default: 4096].
    #[arg(long)]
    points: Option<usize>,
    /// Width multiplier of the networks' layers [default: 1].
    #[arg(long)]
    width: Option<f32>,
    /// Seed of the folds, weights, points and bootstrap [default: 0].
    #[arg(long)]
    seed: Option<u64>,
    /// Output folder; rerunning into it reuses the cells already finished.
    #[arg(long)]
    out: PathBuf,
}

#[derive(clap::Args)]
struct AblationArgs {
    /// Folders with a mesh and its `<truth-field>.npy`, or folders of such folders.
    #[arg(long, num_args = 1.., required = true)]
    meshes: Vec<PathBuf>,
    /// Name of the per-vertex truth field file, without `.npy`.
    #[arg(long, default_value = "fixation_time")]
    truth_field: String,
    /// Truth definitions: 0 = the raw field, w > 0 = smoothed along the surface with
    /// sigma = w of the diagonal [default: 0,0.01,0.02].
    #[arg(long, value_delimiter = ',')]
    truth_widths: Option<Vec<f64>>,
    /// Random participant halves for the split-half IC [default: 10].
    #[arg(long)]
    splits: Option<usize>,
    /// Bootstrap replicates over participants [default: 200].
    #[arg(long)]
    bootstrap: Option<usize>,
    /// Participant counts of the sample-efficiency curve [default: 1,2,4,8,16,22].
    #[arg(long, value_delimiter = ',')]
    efficiency_sizes: Option<Vec<usize>>,
    /// Random subsets per point of the efficiency curve [default: 10].
    #[arg(long)]
    efficiency_draws: Option<usize>,
    /// Skip the per-mesh figures.
    #[arg(long)]
    no_figures: bool,
    /// Midpoint subdivision levels of every mesh (each level 4x the faces); the recordings are
    /// simulated once on level 0 and replayed at every level [default: 0].
    #[arg(long, value_delimiter = ',')]
    subdivide: Option<Vec<u32>>,
    /// Kernel widths of the maps, fractions of the AABB diagonal [default: --sigma].
    #[arg(long, value_delimiter = ',')]
    sigmas: Option<Vec<f64>>,
    /// Simulator angular noise levels in degrees [default: --noise-deg].
    #[arg(long, value_delimiter = ',')]
    noise: Option<Vec<f64>>,
    /// From this subdivision level on, HCD uses the heat kernel, and each cell records the CC
    /// of the heat and geodesic all-participant maps [default: geodesic at every level].
    #[arg(long)]
    heat_from_level: Option<u32>,
    #[command(flatten)]
    sim: SimulatorArgs,
    #[command(flatten)]
    sampling: SamplingArgs,
    #[command(flatten)]
    gt: GtArgs,
    /// Output folder; rerunning into it reuses the meshes already finished.
    #[arg(long)]
    out: PathBuf,
}

#[derive(clap::Args)]
struct CoverageArgs {
    /// Mesh files or folders searched recursively.
    #[arg(long, num_args = 1.., required = true)]
    meshes: Vec<PathBuf>,
    /// Icosphere subdivision levels to add as procedural meshes [default: 4,5,6,7,8].
    #[arg(long, value_delimiter = ',')]
    subdivisions: Option<Vec<u32>>,
    #[command(flatten)]
    sim: SimulatorArgs,
    #[command(flatten)]
    sampling: SamplingArgs,
    /// Output folder; rerunning into it reuses the meshes already finished.
    #[arg(long)]
    out: PathBuf,
}

/// A progress bar over the study's steps; notes go above it, or to stdout without a terminal.
pub fn run(args: Args) -> Result<()> {
    match args.study {
        Study::Ablation(a) => ablation(*a),
        Study::Coverage(a) => coverage(*a),
        Study::Downstream(a) => downstream(*a),
    }
}

fn downstream(a: DownstreamArgs) -> Result<()> {
    let start = Instant::now();
    let d = meshgaze_study::downstream::DownstreamParams::default();
    let params = meshgaze_study::downstream::DownstreamParams {
        models: a.models.unwrap_or(d.models.clone()),
        pipelines: a.pipelines.unwrap_or(d.pipelines.clone()),
        folds: a.folds.unwrap_or(d.folds),
        epochs: a.epochs.unwrap_or(d.epochs),
        points: a.points.unwrap_or(d.points),
        width: a.width.unwrap_or(d.width),
        seed: a.seed.unwrap_or(d.seed),
        ..d
    };
    let table =
        meshgaze_study::downstream::run_downstream(&a.dataset, &a.out, &params, &Bars::default())
            .with_context(|| format!("study into {}", a.out.display()))?;
    println!("\n{}", table.markdown());
    println!("wrote {} in {:.1} s", a.out.display(), secs(start));
    Ok(())
}

fn ablation(a: AblationArgs) -> Result<()> {
    let start = Instant::now();
    let d = AblationParams::default();
    let seed = a.sampling.seed.unwrap_or(d.seed);
    let params = AblationParams {
        truth_widths: a.truth_widths.unwrap_or(d.truth_widths),
        splits: a.splits.unwrap_or(d.splits),
        bootstrap: a.bootstrap.unwrap_or(d.bootstrap),
        efficiency_sizes: a.efficiency_sizes.unwrap_or(d.efficiency_sizes),
        efficiency_draws: a.efficiency_draws.unwrap_or(d.efficiency_draws),
        seed,
        simulator: a.sim.params(Some(seed))?,
        sampling: a.sampling.params(Strategy::Vcs)?,
        diffusion: a.gt.diffusion(Method::Hcd)?,
        map: a.gt.map()?,
        subdivide: a.subdivide.unwrap_or(d.subdivide),
        sigmas: a.sigmas.unwrap_or_default(),
        noise_deg: a.noise.unwrap_or_default(),
        heat_from_level: a.heat_from_level,
        ..d
    };
    let meshes = meshgaze_study::discover(&a.meshes, &a.truth_field)?;
    println!(
        "ablation on {} meshes ({}), truths {:?}, {} observers each",
        meshes.len(),
        meshes
            .iter()
            .map(|m| m.name.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        params.truth_widths,
        params.simulator.observers
    );
    let bar = Bars::default();
    let render = meshgaze_render::RenderParams {
        views: 4,
        size: 320,
        up: params.simulator.up_axis,
        ..Default::default()
    }
    .with_map(&params.map);
    let figure = |m: &meshgaze_study::ablation::LoadedMesh,
                  maps: &meshgaze_study::ablation::MeshMaps,
                  png: &std::path::Path| {
        meshgaze_study::qualitative(&m.prepared.mesh, maps, &render, png)
    };
    let results = meshgaze_study::run_ablation(
        &meshes,
        &a.out,
        &params,
        (!a.no_figures).then_some(&figure as meshgaze_study::FigureFn),
        &bar,
    )
    .with_context(|| format!("study into {}", a.out.display()))?;
    let table = std::fs::read_to_string(a.out.join("table1.md")).unwrap_or_default();
    println!("\n{table}");
    if meshgaze_study::grid::points(&params).len() > 1 {
        let summary = std::fs::read_to_string(a.out.join("summary.md")).unwrap_or_default();
        println!("\n{summary}");
    }
    println!(
        "wrote {} ({} meshes) in {:.1} s",
        a.out.display(),
        results.len(),
        secs(start)
    );
    Ok(())
}

fn coverage(a: CoverageArgs) -> Result<()> {
    let start = Instant::now();
    let d = CoverageParams::default();
    let seed = a.sampling.seed.unwrap_or(d.seed);
    let params = CoverageParams {
        procedural_subdivisions: a.subdivisions.unwrap_or(d.procedural_subdivisions),
        seed,
        simulator: a.sim.params(Some(seed))?,
        sampling: a.sampling.params(Strategy::Vcs)?,
    };
    let mut meshes = meshgaze_study::coverage::discover(&a.meshes)?;
    meshes.extend(
        params
            .procedural_subdivisions
            .iter()
            .map(|&subdivisions| CoverageMesh::Icosphere { subdivisions }),
    );
    println!("coverage on {} meshes", meshes.len());
    let bar = Bars::default();
    let rows = meshgaze_study::run_coverage(&meshes, &a.out, &params, &bar)
        .with_context(|| format!("study into {}", a.out.display()))?;
    println!("\n{}", meshgaze_study::table2_markdown(&rows));
    println!("wrote {} in {:.1} s", a.out.display(), secs(start));
    Ok(())
}
