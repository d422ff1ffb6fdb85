//! `meshgaze sample`: a recording cast against a mesh, per-face hits out.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use meshgaze_gaze::{Recording, Scene};
use meshgaze_sampling::{acquire, Caster};
use serde_json::json;

use super::common::{
    output_dir, provenance, secs, write_hits, MeshArgs, SamplingArgs, StrategyArg,
};
use crate::progress;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    mesh: MeshArgs,
    /// Gaze recording in the canonical CSV format (docs/formats.md).
    #[arg(long)]
    gaze: PathBuf,
    /// Scene file (TOML): how the mesh was shown. Without it the mesh sits in world space as
    /// stored, unrotated.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// View Cone Sampling (100 rays per sample) or Single Ray Sampling.
    #[arg(long, value_enum, default_value = "vcs")]
    strategy: StrategyArg,
    #[command(flatten)]
    sampling: SamplingArgs,
    /// Output folder (created; written whole or not at all).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let start = Instant::now();
    let params = args.sampling.params(args.strategy.into())?;
    let prepared = args.mesh.open()?;
    let scene = match &args.scene {
        Some(p) => Scene::load(p)?,
        None => Scene::default(),
    };
    let recording = Recording::load(&args.gaze)?;
    let load_s = secs(start);
    let out = output_dir(&args.out)?;

    let t = Instant::now();
    let caster = Caster::new(&prepared.mesh);
    let bvh_s = secs(t);

    let t = Instant::now();
    let bar = progress::bar(recording.samples.len() as u64, "casting");
    let (hits, summary) = acquire(&prepared.mesh, &caster, &recording, &scene, &params, &|n| {
        bar.inc(n)
    });
    bar.finish_and_clear();
    let cast_s = secs(t);

    let mut extra = provenance();
    if let serde_json::Value::Object(m) = &mut extra {
        m.insert(
            "mesh".into(),
            json!({ "path": args.mesh.mesh, "report": prepared.report }),
        );
        m.insert("gaze".into(), json!(args.gaze));
        m.insert(
            "scene".into(),
            json!({ "path": args.scene, "values": scene }),
        );
        m.insert(
            "timings_s".into(),
            json!({ "load": load_s, "bvh_build": bvh_s, "cast": cast_s, "rays_per_s": summary.rays_cast as f64 / cast_s.max(1e-9) }),
        );
    }
    write_hits(out.path(), &hits, &summary, &recording.subjects, extra)?;
    let dir = out.commit()?;

    let skipped = summary.samples_skipped;
    println!(
        "{}: {} samples ({} valid; skipped {} invalid, {} NaN, {} zero-direction), {} rays cast, {} hit, {} kept, coverage {:.2}% of {} faces",
        format!("{:?}", summary.strategy).to_uppercase(),
        summary.samples_total,
        summary.samples_valid,
        skipped.flagged_invalid,
        skipped.non_finite,
        skipped.zero_direction,
        summary.rays_cast,
        summary.rays_hit,
        summary.rays_kept,
        100.0 * summary.coverage,
        summary.faces
    );
    println!(
        "BVH {:.3} s, casting {:.3} s ({:.2} M rays/s); wrote {}",
        bvh_s,
        cast_s,
        summary.rays_cast as f64 / cast_s.max(1e-9) / 1e6,
        dir.display()
    );
    Ok(())
}
