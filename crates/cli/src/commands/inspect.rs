//! `meshgaze inspect`: what a log it has never seen holds (separator, clock and rate, vectors,
//! quaternions, Euler angles, validity codes, repeated head poses) and a draft profile with a
//! `# CHECK` on every guess. The analysis lives in `meshgaze_gaze::profile::inspect`.

use std::path::PathBuf;

use anyhow::Result;

#[derive(clap::Args)]
pub struct Args {
    /// The log to look at.
    log: PathBuf,
    /// Write a draft profile here (fill in each `frame`, check the CHECK lines, then `meshgaze
    /// convert --profile DRAFT`).
    #[arg(long, value_name = "DRAFT_TOML")]
    out: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    if let Ok(file) = meshgaze_gaze::formats::xdf::XdfFile::load(&args.log) {
        print!("{}", file.report());
        if args.out.is_some() {
            anyhow::bail!("{}: an XDF file needs no delimited-log draft: read it with `meshgaze convert --from xdf`, or a profile with an [xdf] section naming the streams and channels listed above (docs/formats.md, \"[xdf]\")", args.log.display());
        }
        return Ok(());
    }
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
