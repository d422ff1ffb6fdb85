//! What the commands print about a pipeline step: a sampling run in one line, its alignment
//! report (and `--strict`), the fixations made from the samples.

use anyhow::{bail, Result};
use meshgaze_pipeline::Inputs;
use meshgaze_sampling::SamplingSummary;

use crate::args::FixationArgs;

/// Prints a cast's line and its alignment report (one line on stdout, each warning on stderr
/// as `warning: ...`); with `strict`, any warning is an error, so that nothing is written.
pub(crate) fn cast(summary: &SamplingSummary, strict: bool) -> Result<()> {
    println!("{}", summary.describe());
    alignment(summary, strict)
}

/// The alignment report of `summary` and `--strict`.
pub(crate) fn alignment(summary: &SamplingSummary, strict: bool) -> Result<()> {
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
pub(crate) fn fixations(inputs: &mut Inputs, args: &FixationArgs) -> Result<()> {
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
