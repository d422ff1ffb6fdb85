//! `meshgaze sample`: a recording cast against a mesh, per-face hits out.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use meshgaze_sampling::{Caster, SamplingSummary};

use super::acquisition::{apply_fixations, visibility_of, write_visibility, FixationArgs};
use crate::progress::Stages;

use super::common::{
    cast, load_inputs, secs, write_hits, MeshArgs, OutArgs, SamplingArgs, SamplingSources,
    StrategyArg,
};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub mesh: MeshArgs,
    /// Gaze recording in the canonical CSV format (docs/formats.md).
    #[arg(long)]
    pub gaze: PathBuf,
    #[command(flatten)]
    pub gaze_format: super::convert::GazeFormatArgs,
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
    /// Turn alignment warnings (rays missing the mesh, observers inside it, ...) into an
    /// error: non-zero exit, nothing written.
    #[arg(long)]
    pub strict: bool,
    #[command(flatten)]
    pub out: OutArgs,
}

/// One line about a sampling run for the terminal.
pub fn describe(summary: &SamplingSummary) -> String {
    let skipped = summary.samples_skipped;
    format!(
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
    )
}

pub fn run(args: Args) -> Result<()> {
    // === Parse
    let mut stages = Stages::start();
    args.sampling.check_for(args.strategy.into())?;
    let params = args.sampling.params(args.strategy.into())?;
    let mut inputs = load_inputs(
        &args.mesh,
        &args.gaze,
        &args.gaze_format,
        args.scene.as_deref(),
    )?;
    apply_fixations(&mut inputs, &args.fixations)?;
    let out = args.out.open()?;
    // === Cast
    let t = Instant::now();
    let caster = Caster::new(&inputs.prepared.mesh);
    let bvh_s = secs(t);
    let (hits, summary, cast_s) = cast(&inputs, &caster, &params);
    println!("{}", describe(&summary));
    super::alignment::report(&summary, args.strict)?;
    let mesh = &inputs.prepared.mesh;
    let (vis, vis_record) = visibility_of(mesh, &caster, &inputs, &params, &[&hits]);
    // === Write
    let sources = SamplingSources {
        mesh: &args.mesh.mesh,
        gaze: &args.gaze,
        scene: args.scene.as_deref(),
    };
    let vis_s = vis_record[0].time_s;
    let record = sources.record(&inputs, &summary, bvh_s, cast_s, vis_record[0]);
    let t = Instant::now();
    write_hits(out.path(), &hits, &record)?;
    write_visibility(out.path(), &vis[0])?;
    let dir = out.commit()?;
    for (name, s) in [
        ("load", inputs.load_s),
        ("BVH", bvh_s),
        ("casting", cast_s),
        ("visibility", vis_s),
        ("writing", secs(t)),
    ] {
        stages.add(name, s);
    }
    println!(
        "{:.2} M rays/s; wrote {}; {}",
        record.timings_s.rays_per_s / 1e6,
        dir.display(),
        stages.summary()
    );
    Ok(())
}
