//! What the commands print about a pipeline step: a sampling run in one line, its alignment
//! report (and `--strict`), the fixations made from the samples.

use anyhow::{bail, Result};
use meshgaze_pipeline::Inputs;
use meshgaze_sampling::SamplingSummary;

use crate::args::FixationArgs;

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

/// Prints a cast's line and its alignment report (one line on stdout, each warning on stderr
/// as `warning: ...`); with `strict`, any warning is an error, so that nothing is written.
pub fn cast(summary: &SamplingSummary, strict: bool) -> Result<()> {
    println!("{}", describe(summary));
    alignment(summary, strict)
}

/// The alignment report of `summary` and `--strict`.
pub fn alignment(summary: &SamplingSummary, strict: bool) -> Result<()> {
    let a = &summary.alignment;
    println!("{}", a.describe());
    for w in &a.warnings {
        eprintln!("warning: {w}");
    }
    if strict && !a.warnings.is_empty() {
        bail!(
            "--strict: {} alignment warning(s) for {}; nothing written",
            a.warnings.len(),
            format!("{:?}", summary.strategy).to_uppercase()
        );
    }
    Ok(())
}

/// Replaces the recording of `inputs` by one sample per fixation when `args` asks for it,
/// printing how many were found and any warning.
pub fn fixations(inputs: &mut Inputs, args: &FixationArgs) -> Result<()> {
    let Some(params) = args.params()? else {
        return Ok(());
    };
    let warning = meshgaze_pipeline::apply_fixations(inputs, params, args.duration_weighting);
    if let Some(c) = inputs.fixations.as_ref().map(|r| &r.counts) {
        println!(
            "{} fixations from {} samples (mean {:.0} ms)",
            c.fixations,
            c.samples_raw,
            1e3 * c.mean_duration_s
        );
    }
    if let Some(w) = warning {
        eprintln!("warning: {w}");
    }
    Ok(())
}
