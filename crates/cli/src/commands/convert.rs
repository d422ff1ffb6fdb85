//! `meshgaze convert`: an eye-tracker log (a vendor format, or a lab's own logger described by
//! a log profile) to canonical CSV with its self-check, and the `--gaze-format` /
//! `--gaze-profile` flags with which `sample`, `run` and `align` read such a log directly. The
//! readers live in `meshgaze_gaze::formats` and `meshgaze_gaze::profile` (docs/formats.md).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use meshgaze_gaze::formats::{Format, LogSource};
use meshgaze_gaze::profile::builtin;
use meshgaze_pipeline::conversion::convert_logs;

use crate::args::{parse_format, ConvertArgs};

#[derive(clap::Args)]
pub struct Args {
    /// Format of the log (a code adapter); without it and --profile, the built-in profile or
    /// format whose columns the header holds is used.
    #[arg(long, value_name = "FORMAT", value_parser = parse_format)]
    from: Option<Format>,
    /// A log profile: a TOML file describing a lab's own logger, or a built-in name
    /// (docs/formats.md, "Log profiles").
    #[arg(long, value_name = "PROFILE", conflicts_with = "from")]
    profile: Option<String>,
    /// List the built-in profiles and exit.
    #[arg(long, exclusive = true)]
    list_profiles: bool,
    /// Print a built-in profile's TOML (a start for your own) and exit.
    #[arg(long, value_name = "NAME", exclusive = true)]
    show_profile: Option<String>,
    /// Make the self-check's warnings (gaze far from the head's forward axis, eyes far from the
    /// head, time running backwards) an error that writes nothing.
    #[arg(long)]
    strict: bool,
    /// The log(s) to convert; several logs (one per participant, each named by its file stem
    /// unless --subject is given for a single log) become one canonical CSV.
    #[arg(long = "in", value_name = "LOG", num_args = 1.., required_unless_present_any = ["list_profiles", "show_profile"])]
    input: Vec<PathBuf>,
    #[command(flatten)]
    convert: ConvertArgs,
    /// Canonical CSV to write (atomically: a temporary file renamed into place), with its
    /// self-check beside it as OUT.check.json.
    #[arg(long, required_unless_present_any = ["list_profiles", "show_profile"])]
    out: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    if args.list_profiles {
        for p in builtin::all()? {
            println!("{:<20} {}", p.name, p.spec.description.unwrap_or_default());
        }
        return Ok(());
    }
    if let Some(name) = &args.show_profile {
        print!("{}", builtin::builtin(name)?.text);
        return Ok(());
    }
    let out = args.out.clone().context("--out is required")?;
    if args.input.len() > 1 && args.convert.subject.is_some() {
        bail!("--subject names the subject of one log; with several --in logs each is named by its file stem");
    }
    let options = args.convert.options()?;
    let source = LogSource::choose(args.from, args.profile.as_deref())?;
    // === Read and check every log; nothing is written unless all pass
    let conversion = convert_logs(
        &source,
        &args.input,
        &options,
        args.strict,
        &mut |log, c| print!("{}: {}", log.display(), c.report()),
    )?;
    // === Write the canonical CSV and its self-check
    let check_path = conversion.write(&out)?;
    let recording = &conversion.converted.recording;
    let skipped = recording.skip_counts();
    println!(
        "{} samples of {} subject(s) ({} to be skipped: {} invalid, {} NaN, {} zero-direction); wrote {} and {}",
        recording.samples.len(),
        recording.subjects.len(),
        skipped.total(),
        skipped.flagged_invalid,
        skipped.non_finite,
        skipped.zero_direction,
        out.display(),
        check_path.display()
    );
    Ok(())
}
