//! The alignment report of a sampling run on the terminal, and `--strict`.

use anyhow::{bail, Result};
use meshgaze_sampling::SamplingSummary;

/// Prints the alignment report of `summary` (one line on stdout, each warning on stderr as
/// `warning: ...`); with `strict`, any warning is an error, so that nothing is written.
pub fn report(summary: &SamplingSummary, strict: bool) -> Result<()> {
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
