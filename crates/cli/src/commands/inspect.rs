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
    if let Ok(file) = meshgaze_gaze::formats::xdf::XdfFile::load(&args.log) {
        print!("{}", xdf_report(&file));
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

/// An XDF file's streams: name, type, channels by index and label, declared and measured rate.
fn xdf_report(file: &meshgaze_gaze::formats::xdf::XdfFile) -> String {
    use meshgaze_gaze::formats::xdf::measured_rate;
    let mut s = format!(
        "XDF file {}: {} streams\n",
        file.path.display(),
        file.streams.len()
    );
    for st in &file.streams {
        s += &format!("  {}\n", st.describe());
        let times = st.synced_times();
        if let Some(r) = measured_rate(&times) {
            let off = st.nominal_srate > 0.0 && (r / st.nominal_srate - 1.0).abs() > 0.1;
            s += &format!(
                "    measured {r:.1} Hz{}\n",
                if off {
                    " (the declared rate is wrong: the timestamps are used)"
                } else {
                    ""
                }
            );
        }
        let labels: Vec<String> = st
            .channels
            .iter()
            .enumerate()
            .map(|(i, c)| {
                if c.label.is_empty() {
                    format!("{i}")
                } else {
                    format!("{i}: {}", c.label)
                }
            })
            .collect();
        s += &format!("    channels: {}\n", labels.join(", "));
    }
    s
}
