//! `meshgaze predict`: a saliency predictor's map of a mesh (a classic one, or a model trained
//! by `meshgaze study downstream`), written like `diffuse` writes a ground truth.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use meshgaze_map::MapParams;
use meshgaze_pipeline::prediction::{describe, predict_map, PredictionRecord, Predictor};
use meshgaze_pipeline::records::MeshRecord;
use meshgaze_pipeline::write_map;
use meshgaze_predict::{Lee2005Params, Method};

use crate::args::{secs, MeshArgs, OutArgs};

#[derive(clap::Args)]
#[group(id = "predictor", required = true, args = ["method", "model"])]
pub struct Args {
    #[command(flatten)]
    mesh: MeshArgs,
    /// A classic predictor: Lee et al. 2005 mesh saliency, smoothed |mean curvature|, uniform.
    #[arg(long, value_parser = ["lee2005", "curvature", "uniform"])]
    method: Option<String>,
    /// A trained model (`models/*.safetensors` of `meshgaze study downstream`).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Lee 2005's epsilon, a fraction of the AABB diagonal [default: 0.003].
    #[arg(long)]
    epsilon: Option<f64>,
    /// Seed of a model's surface points.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    // The output folder: vertex_saliency.npy, face_saliency.npy, saliency.ply, summary.json.
    #[command(flatten)]
    out: OutArgs,
}

pub fn run(args: Args) -> Result<()> {
    // === Parse
    let start = Instant::now();
    let lee = Lee2005Params {
        epsilon: args.epsilon.unwrap_or(Lee2005Params::default().epsilon),
        ..Lee2005Params::default()
    };
    let predictor = match (&args.method, &args.model) {
        (_, Some(path)) => Predictor::load(path)?,
        (Some(m), None) => Predictor::Classic(
            m.parse::<Method>().map_err(anyhow::Error::msg)?,
            lee.clone(),
        ),
        (None, None) => anyhow::bail!("give --method or --model"),
    };
    let prepared = args.mesh.open()?;
    let out = args.out.open()?;
    // === Predict
    let map = MapParams::default();
    let gt = predict_map(&prepared, &predictor, &map, args.seed)
        .with_context(|| format!("predicting on {}", args.mesh.mesh.display()))?;
    // === Write
    let (name, model) = describe(&predictor, args.model.as_deref());
    let record = PredictionRecord {
        mesh: MeshRecord::new(&args.mesh.mesh, &prepared),
        predictor: name,
        lee2005: matches!(predictor, Predictor::Classic(..)).then_some(&lee),
        model,
        seed: args.seed,
        map: &map,
        elapsed_s: secs(start),
    };
    write_map(out.path(), &prepared.mesh, &gt, &record)?;
    let dir = out.commit()?;
    println!("{name}: wrote {} in {:.2} s", dir.display(), secs(start));
    Ok(())
}
