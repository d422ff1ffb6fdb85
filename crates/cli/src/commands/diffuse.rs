//! `meshgaze diffuse`: per-face hits to the saliency ground truth (Eqs. 9-11).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use meshgaze_pipeline::ground_truth::method_name;
use meshgaze_pipeline::records::MeshRecord;
use meshgaze_pipeline::run::hits_file_source;
use meshgaze_pipeline::{ground_truth_once, gt_record, read_hits, write_map, GtRecord};

use crate::args::{secs, GtArgs, MeshArgs, MethodArg, OutArgs};
use crate::progress::{Bars, Stages};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    mesh: MeshArgs,
    /// Per-face hits: `face_hits.npy` from `meshgaze sample` (counts, or float64 when
    /// duration-weighted), any 1-D integer or float .npy of non-negative values, or a
    /// `face_hits_by_subject.npz` with --subject.
    #[arg(long)]
    hits: PathBuf,
    /// The subject whose hits to take from a `face_hits_by_subject.npz`.
    #[arg(long)]
    subject: Option<String>,
    /// HCD (geodesic diffusion), the Euclidean baseline, or Direct (no kernel).
    #[arg(long, value_enum, default_value = "hcd")]
    method: MethodArg,
    #[command(flatten)]
    gt: GtArgs,
    // The output folder: vertex_saliency.npy, face_saliency.npy, saliency.ply, summary.json.
    #[command(flatten)]
    out: OutArgs,
}

pub fn run(args: Args) -> Result<()> {
    // === Parse
    let mut stages = Stages::start();
    args.gt.check_for(args.method.into())?;
    let diffusion = args.gt.diffusion(args.method.into())?;
    let map = args.gt.map()?;
    let t = Instant::now();
    let prepared = args.mesh.open()?;
    let hits = read_hits(&args.hits, args.subject.as_deref())?;
    stages.add("load", secs(t));
    let out = args.out.open()?;
    // === Diffuse and map
    let (gt, timings) = ground_truth_once(&prepared, &hits, &diffusion, &map, &Bars::default())
        .with_context(|| format!("{} on {}", args.hits.display(), args.mesh.mesh.display()))?;
    if gt.empty {
        eprintln!(
            "warning: {} has no hits: the map is all zeros",
            args.hits.display()
        );
    }
    // === Write
    let built_from = hits_file_source(&args.hits, args.subject.as_deref());
    let record = GtRecord {
        mesh: Some(MeshRecord::new(&args.mesh.mesh, &prepared)),
        hits: Some(&args.hits),
        ..gt_record(&prepared, &diffusion, &map, &built_from, &gt, timings)
    };
    write_map(out.path(), &prepared.mesh, &gt, &record)?;
    let dir = out.commit()?;
    timings.add_to(&mut stages);
    println!(
        "{}: wrote {}; {}",
        method_name(&diffusion),
        dir.display(),
        stages.summary()
    );
    Ok(())
}
