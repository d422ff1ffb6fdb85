//! `meshgaze sample`: a recording cast against a mesh, per-face hits out.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use meshgaze_export::write_json;
use meshgaze_sampling::{SamplingParams, SamplingSummary};
use serde::Serialize;

use super::acquisition::{acquire_strategies, apply_fixations, write_visibility, FixationArgs};
use crate::progress::Stages;

use super::common::{
    load_parts, secs, write_hits, OutArgs, Part, SamplingArgs, SamplingSources, SessionMeshArgs,
    StrategyArg,
};
use super::records::Provenance;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub mesh: SessionMeshArgs,
    /// Gaze recording in the canonical CSV format (docs/formats.md). Without --mesh and
    /// --stimulus, a session with many stimuli: one output folder per stimulus.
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

/// One stimulus's entry in `session.json`.
#[derive(Debug, Clone, Serialize)]
pub struct SessionEntry {
    pub stimulus: String,
    /// Its output folder, relative to `session.json`.
    pub folder: String,
    pub mesh: PathBuf,
    pub samples: usize,
    pub samples_valid: u64,
    pub rays_cast: u64,
    pub rays_kept: u64,
    pub coverage: f64,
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

pub fn run(args: Args) -> Result<()> {
    // === Parse
    let mut stages = Stages::start();
    args.sampling.check_for(args.strategy.into())?;
    let params = args.sampling.params(args.strategy.into())?;
    let session = args.gaze_format.stimulus.is_none() && args.mesh.mesh.is_none();
    let (parts, load_s) = load_parts(
        &args.mesh,
        &args.gaze,
        &args.gaze_format,
        args.scene.as_deref(),
        session,
    )?;
    let out = args.out.open()?;
    if !session {
        let mut rays_per_s = 0.0;
        for part in parts {
            rays_per_s = sample_part(&args, &params, part, load_s, out.path(), &mut stages)?.1;
        }
        let dir = out.commit()?;
        println!(
            "{:.2} M rays/s; wrote {}; {}",
            rays_per_s / 1e6,
            dir.display(),
            stages.summary()
        );
        return Ok(());
    }
    // === One folder per stimulus
    let mut entries = Vec::new();
    let mut load_s = load_s;
    let mut samples_without_stimulus = 0;
    for part in parts {
        let Some(name) = part.stimulus.clone() else {
            continue;
        };
        println!("== stimulus {name}");
        samples_without_stimulus = part.without_stimulus;
        let mesh = part.mesh.mesh.clone();
        let samples = part.recording.samples.len();
        let dir = out.path().join(&name);
        std::fs::create_dir_all(&dir)?;
        let (summary, rays_per_s) = sample_part(&args, &params, part, load_s, &dir, &mut stages)?;
        println!("{:.2} M rays/s", rays_per_s / 1e6);
        load_s = 0.0;
        entries.push(SessionEntry {
            stimulus: name.clone(),
            folder: name,
            mesh,
            samples,
            samples_valid: summary.samples_valid,
            rays_cast: summary.rays_cast,
            rays_kept: summary.rays_kept,
            coverage: summary.coverage,
        });
    }
    if samples_without_stimulus > 0 {
        println!("{samples_without_stimulus} samples show no stimulus and were not cast");
    }
    let record = SessionRecord {
        provenance: Provenance::now(),
        gaze: &args.gaze,
        scene: args.scene.as_deref(),
        samples_without_stimulus,
        stimuli: &entries,
    };
    write_json(&out.path().join("session.json"), &record)?;
    let dir = out.commit()?;
    println!(
        "wrote {} ({} stimuli); {}",
        dir.display(),
        entries.len(),
        stages.summary()
    );
    Ok(())
}

/// Casts one part of the recording and writes its hits, visibility masks and `summary.json`
/// into `dir` (staged); returns its sampling summary and casting speed (rays/s).
fn sample_part(
    args: &Args,
    params: &SamplingParams,
    part: Part,
    load_s: f64,
    dir: &Path,
    stages: &mut Stages,
) -> Result<(SamplingSummary, f64)> {
    let mesh_path = part.mesh.mesh.clone();
    let mut inputs = part.open(load_s)?;
    apply_fixations(&mut inputs, &args.fixations)?;
    // === Cast
    let (bvh_s, acquired) = acquire_strategies(
        &inputs,
        vec![params.clone()],
        params,
        args.gaze_format.strict,
    )?;
    let Some(a) = acquired.into_iter().next() else {
        anyhow::bail!("nothing was cast");
    };
    // === Write
    let sources = SamplingSources {
        mesh: &mesh_path,
        gaze: &args.gaze,
        scene: args.scene.as_deref(),
    };
    let record = sources.record(&inputs, &a.summary, bvh_s, a.cast_s, a.visibility_record);
    let t = Instant::now();
    write_hits(dir, &a.hits, &record)?;
    write_visibility(dir, &a.visibility)?;
    for (name, s) in [
        ("load", inputs.load_s),
        ("BVH", bvh_s),
        ("casting", a.cast_s),
        ("visibility", a.visibility_record.time_s),
        ("writing", secs(t)),
    ] {
        stages.add(name, s);
    }
    let rays_per_s = record.timings_s.rays_per_s;
    Ok((a.summary, rays_per_s))
}
