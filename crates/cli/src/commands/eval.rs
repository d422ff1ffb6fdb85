//! `meshgaze eval`: a predicted saliency map against the ground truth on the same mesh, with
//! every metric of the field (CC, KL, SIM, SE, NSS, AUC-Judd, AUC-Borji, shuffled AUC), into
//! one JSON file that also records every parameter, input and rule used.

use std::path::PathBuf;

use anyhow::Result;
use meshgaze_metrics::MetricsParams;
use meshgaze_pipeline::evaluation::{evaluate_files, EvalFiles};

use crate::args::MeshArgs;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    mesh: MeshArgs,
    /// Predicted map, one value per vertex (per face with --per-face): a 1-D .npy, or a text
    /// file (.csv, .txt) with one value per line.
    #[arg(long)]
    pred: PathBuf,
    /// Ground-truth map of the same layout (e.g. vertex_saliency.npy, or a published
    /// saliency_per_face.csv with --per-face): a 1-D .npy or a text file of one value per line.
    #[arg(long)]
    truth: PathBuf,
    /// Fixated locations: an integer .npy of vertex (face) indices, or a bool or float map of
    /// the map's length (.npy, or a text file of one value per line) where true / > 0 means
    /// fixated. Default: derived from --truth (its non-zero entries if fewer than half are
    /// non-zero, else its top 10%), recorded in the output.
    #[arg(long)]
    fixations: Option<PathBuf>,
    /// Shuffled-AUC negatives: an integer .npy of vertex (face) indices, or an (n, 3) float
    /// array of other meshes' fixated points in their normalized frames (unit AABB diagonal,
    /// centred), snapped to this mesh's nearest vertex (face centroid). Without it, sauc is
    /// AUC-Borji (uniform negatives), and the output says so.
    #[arg(long)]
    negatives: Option<PathBuf>,
    /// Evaluate only where this map (bool, or numeric non-zero; .npy or a text file of one
    /// value per line) is true, e.g. the locations some ray could reach.
    #[arg(long)]
    mask: Option<PathBuf>,
    /// The maps are per face, not per vertex.
    #[arg(long)]
    per_face: bool,
    /// Seed of the random draws (AUC-Judd jitter, AUC-Borji and shuffled-AUC splits).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Random splits averaged by AUC-Borji and the shuffled AUC.
    #[arg(long, default_value_t = 100)]
    splits: usize,
    /// Threshold step of AUC-Borji and the shuffled AUC, on the min-max normalized prediction.
    #[arg(long, default_value_t = 0.1)]
    step: f64,
    /// Rank tied values as they are in AUC-Judd instead of jittering them (the MIT code
    /// jitters by 1e-7).
    #[arg(long)]
    no_judd_jitter: bool,
    /// Output file: metrics.json (written atomically).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let params = MetricsParams {
        splits: args.splits,
        step: args.step,
        seed: args.seed,
        judd_jitter: !args.no_judd_jitter,
        ..MetricsParams::default()
    };
    params.check()?;
    let prepared = args.mesh.open()?;
    let files = EvalFiles {
        mesh: &args.mesh.mesh,
        pred: &args.pred,
        truth: &args.truth,
        fixations: args.fixations.as_deref(),
        negatives: args.negatives.as_deref(),
        mask: args.mask.as_deref(),
        per_face: args.per_face,
    };
    let (scores, warnings) = evaluate_files(&prepared, &files, &params, &args.out)?;
    for w in &warnings {
        eprintln!("warning: {}", w.message);
    }
    let unit = if args.per_face { "faces" } else { "vertices" };
    println!("{}", scores.describe());
    println!(
        "{} {} evaluated, {} fixated; wrote {}",
        scores.evaluated,
        unit,
        scores.fixations,
        args.out.display()
    );
    Ok(())
}
