//! `meshgaze diffuse`: per-face hits to the saliency ground truth (Eqs. 9-11).

use std::path::PathBuf;

use anyhow::{Context, Result};
use meshgaze_diffusion::Method;
use meshgaze_export::read_npy_u32;

use super::common::{output_dir, MeshArgs};
use super::gt::{ground_truth, gt_summary, write_ground_truth, GtArgs, MethodArg};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    mesh: MeshArgs,
    /// Per-face hits (`face_hits.npy` from `meshgaze sample`).
    #[arg(long)]
    hits: PathBuf,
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
    let diffusion = args.gt.diffusion(args.method.into())?;
    let map = args.gt.map()?;
    let prepared = args.mesh.open()?;
    let hits = read_npy_u32(&args.hits)?;
    let out = output_dir(&args.out)?;
    let (gt, timings) = ground_truth(&prepared, &hits, &diffusion, &map)
        .with_context(|| format!("{} on {}", args.hits.display(), args.mesh.mesh.display()))?;
    if gt.empty {
        eprintln!(
            "warning: {} has no hits: the map is all zeros",
            args.hits.display()
        );
    }
    let mut summary = gt_summary(&prepared, &diffusion, &map, &gt, timings);
    if let serde_json::Value::Object(m) = &mut summary {
        m.insert("mesh".into(), serde_json::json!(args.mesh.mesh));
        m.insert("hits".into(), serde_json::json!(args.hits));
    }
    write_ground_truth(out.path(), &prepared, &gt, summary)?;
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
