//! `meshgaze diffuse`: per-face hits to the saliency ground truth (Eqs. 9-11).

use std::path::PathBuf;

use anyhow::{Context, Result};
use meshgaze_diffusion::Method;

use super::acquisition::read_hits;
use super::common::{output_dir, MeshArgs};
use super::gt::{ground_truth, gt_record, write_ground_truth, GtArgs, MethodArg};
use super::records::{GtRecord, MeshRecord};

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
    /// Output folder: vertex_saliency.npy, face_saliency.npy, saliency.ply, summary.json.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    // === Parse
    let diffusion = args.gt.diffusion(args.method.into())?;
    let map = args.gt.map()?;
    let prepared = args.mesh.open()?;
    let hits = read_hits(&args.hits, args.subject.as_deref())?;
    let out = output_dir(&args.out)?;
    // === Diffuse and map
    let (gt, timings) = ground_truth(&prepared, &hits, &diffusion, &map)
        .with_context(|| format!("{} on {}", args.hits.display(), args.mesh.mesh.display()))?;
    if gt.empty {
        eprintln!(
            "warning: {} has no hits: the map is all zeros",
            args.hits.display()
        );
    }
    // === Write
    let record = GtRecord {
        mesh: Some(MeshRecord::new(&args.mesh.mesh, &prepared)),
        hits: Some(&args.hits),
        ..gt_record(&prepared, &diffusion, &map, &gt, timings)
    };
    write_ground_truth(out.path(), &prepared, &gt, &record)?;
    let dir = out.commit()?;
    let method = match diffusion.method {
        Method::Hcd => format!("HCD ({:?})", diffusion.hcd_mode).to_lowercase(),
        m => format!("{m:?}").to_lowercase(),
    };
    println!(
        "{method}: diffusion {:.3} s, map {:.3} s; wrote {}",
        timings.diffusion_s,
        timings.map_s,
        dir.display()
    );
    Ok(())
}
