//! `meshgaze inspect`: what a log it has never seen holds (separator, clock and rate, vectors,
//! quaternions, Euler angles, validity codes, repeated head poses) and a draft profile with a
//! `# CHECK` on every guess. The analysis lives in `meshgaze_gaze::profile::inspect`.

use std::path::PathBuf;

use anyhow::Result;

#[derive(clap::Args)]
pub struct Args {
    /// The log to look at.
    pub log: PathBuf,
    /// Write a draft profile here (fill in each `frame`, check the CHECK lines, then `meshgaze
    /// convert --profile DRAFT`).
    #[arg(long, value_name = "DRAFT_TOML")]
    pub out: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    let inspection = meshgaze_gaze::profile::inspect::inspect(&args.log)?;
    print!("{}", inspection.report());
    if let Some(out) = &args.out {
        meshgaze_export::write_atomic(out, inspection.draft().as_bytes())?;
        println!(
            "wrote the draft profile {}: fill in every `frame` (it is never guessed), check the lines marked CHECK, then run\n  meshgaze convert --profile {} --in {} --out gaze.csv",
            out.display(),
            out.display(),
            args.log.display()
        );
    }
    Ok(())
}
