//! `meshgaze convert`: an eye-tracker log (a vendor format, or a lab's own logger described by
//! a log profile) to canonical CSV with its self-check, and the `--gaze-format` /
//! `--gaze-profile` flags with which `sample`, `run` and `align` read such a log directly. The
//! readers live in `meshgaze_gaze::formats` and `meshgaze_gaze::profile` (docs/formats.md).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::ValueEnum;
use meshgaze_gaze::formats::check::SelfCheck;
use meshgaze_gaze::formats::{
    ConvertOptions, Converted, Eye, EyeFrame, Format, LogSource, PoseJoin, SourceFrame,
};
use meshgaze_gaze::profile::builtin;
use meshgaze_gaze::{Recording, Scene, Units};

#[derive(ValueEnum, Clone, Copy, Debug)]
pub enum EyeArg {
    Combined,
    Left,
    Right,
}

#[derive(ValueEnum, Clone, Copy, Debug)]
pub enum EyeFrameArg {
    Head,
    World,
}

#[derive(ValueEnum, Clone, Copy, Debug)]
pub enum SourceFrameArg {
    Openxr,
    Unity,
}

#[derive(ValueEnum, Clone, Copy, Debug)]
pub enum UnitsArg {
    M,
    Mm,
}

#[derive(ValueEnum, Clone, Copy, Debug)]
pub enum PoseJoinArg {
    Nearest,
    Interpolate,
}

/// How to read a vendor log; flags a format needs but that are missing are errors, not guesses.
#[derive(clap::Args, Debug, Clone)]
pub struct ConvertArgs {
    /// Head pose log (timestamp, position, rotation) for head-relative gaze (sranipal, pupil,
    /// tobii-xr / openxr with --eye-frame head, pico without head position).
    #[arg(long, value_name = "POSE_LOG")]
    pub pose: Option<PathBuf>,
    /// Subject id of the log [default: the file's stem].
    #[arg(long, value_name = "ID")]
    pub subject: Option<String>,
    /// Which eye's ray [default: combined; quest-pro: both eyes as two streams].
    #[arg(long, value_enum)]
    pub eye: Option<EyeArg>,
    /// Whether the log's rays are head-relative or in the world (required where the log does
    /// not say: tobii-xr, openxr, quest-pro's OVR layout).
    #[arg(long, value_enum)]
    pub eye_frame: Option<EyeFrameArg>,
    /// Frame of pose-based logs: OpenXR (right-handed, -z forward) or Unity after OVR's
    /// conversion (required for quest-pro's one-row-per-eye layout, and for xdf: right- or
    /// left-handed streams).
    #[arg(long, value_enum)]
    pub source_frame: Option<SourceFrameArg>,
    /// Negate x of the logged gaze origins and directions.
    #[arg(long)]
    pub mirror_x: bool,
    /// Units of head and pose-log positions where the format does not fix them.
    #[arg(long, value_enum, default_value = "m")]
    pub units: UnitsArg,
    /// Head pose at a gaze sample: the nearest pose sample or interpolated between two.
    #[arg(long, value_enum, default_value = "interpolate")]
    pub pose_join: PoseJoinArg,
    /// Gaze samples further than this from a pose sample are marked invalid.
    #[arg(long, default_value_t = 20.0, value_name = "MS")]
    pub pose_tolerance_ms: f64,
    /// Samples below this confidence are invalid [default: pupil 0.6, openxr/quest-pro 0.5;
    /// xdf: confidence not used].
    #[arg(long)]
    pub min_confidence: Option<f64>,
    /// quest-pro one-row-per-eye layout: one cyclopean ray per frame.
    #[arg(long)]
    pub combine_eyes: bool,
    /// xdf: name of the gaze stream [default: the only stream of type Gaze or with
    /// DirectionX/Y/Z channels].
    #[arg(long, value_name = "NAME")]
    pub gaze_stream: Option<String>,
    /// xdf: name of the head pose stream [default: the only other stream with HeadX/Y/Z and
    /// HeadQX/QY/QZ/QW channels].
    #[arg(long, value_name = "NAME")]
    pub pose_stream: Option<String>,
    /// xdf: the marker that opens a stimulus's trial, as in "start bunny".
    #[arg(long, default_value = "start", value_name = "TOKEN")]
    pub marker_start: String,
    /// xdf: the marker that closes it, as in "end bunny".
    #[arg(long, default_value = "end", value_name = "TOKEN")]
    pub marker_end: String,
}

impl ConvertArgs {
    pub fn options(&self) -> Result<ConvertOptions> {
        if !(self.pose_tolerance_ms.is_finite() && self.pose_tolerance_ms >= 0.0) {
            bail!(
                "--pose-tolerance-ms must be a non-negative number, not {}",
                self.pose_tolerance_ms
            );
        }
        Ok(ConvertOptions {
            subject: self.subject.clone(),
            pose: self.pose.clone(),
            eye: self.eye.map(|e| match e {
                EyeArg::Combined => Eye::Combined,
                EyeArg::Left => Eye::Left,
                EyeArg::Right => Eye::Right,
            }),
            eye_frame: self.eye_frame.map(|e| match e {
                EyeFrameArg::Head => EyeFrame::Head,
                EyeFrameArg::World => EyeFrame::World,
            }),
            source_frame: self.source_frame.map(|f| match f {
                SourceFrameArg::Openxr => SourceFrame::OpenXr,
                SourceFrameArg::Unity => SourceFrame::Unity,
            }),
            mirror_x: self.mirror_x,
            units: match self.units {
                UnitsArg::M => Units::M,
                UnitsArg::Mm => Units::Mm,
            },
            pose_join: match self.pose_join {
                PoseJoinArg::Nearest => PoseJoin::Nearest,
                PoseJoinArg::Interpolate => PoseJoin::Interpolate,
            },
            pose_tolerance_ms: self.pose_tolerance_ms,
            min_confidence: self.min_confidence,
            combine_eyes: self.combine_eyes,
            gaze_stream: self.gaze_stream.clone(),
            pose_stream: self.pose_stream.clone(),
            marker_start: self.marker_start.clone(),
            marker_end: self.marker_end.clone(),
            xdf: None,
        })
    }
}

fn parse_format(s: &str) -> Result<Format, String> {
    s.parse()
}

/// `--gaze-format` / `--gaze-profile` and the conversion flags, for commands that read a
/// recording.
#[derive(clap::Args, Debug, Clone)]
pub struct GazeFormatArgs {
    /// Format of the --gaze file: canonical, tobii-pro-unity, tobii-xr, sranipal, varjo, openxr,
    /// quest-pro, pico, pupil or xdf (docs/formats.md).
    #[arg(long, value_name = "FORMAT", default_value = "canonical", value_parser = parse_format)]
    pub gaze_format: Format,
    /// Read the --gaze file with a log profile (a TOML file, or a built-in name: see `meshgaze
    /// convert --list-profiles`) instead of --gaze-format.
    #[arg(long, value_name = "PROFILE", conflicts_with = "gaze_format")]
    pub gaze_profile: Option<String>,
    /// Turn warnings into an error, non-zero exit and nothing written: the self-check of a
    /// converted log (gaze far from the head's forward axis, eyes far from the head, time
    /// running backwards) and the alignment report (rays missing the mesh, observers inside
    /// it, ...).
    #[arg(long)]
    pub strict: bool,
    /// Cast only the samples of this stimulus (`stimulus` column or XDF trial markers), with
    /// its `[stimuli.NAME]` scene section.
    #[arg(long, value_name = "NAME")]
    pub stimulus: Option<String>,
    #[command(flatten)]
    pub convert: ConvertArgs,
}

impl GazeFormatArgs {
    /// Reads the recording at `gaze` in its format or profile, printing the self-check of a
    /// conversion to stderr and returning it (for `summary.json`). A converted log is in metres
    /// in its engine's frame; a scene that declares another frame or millimetres is an error.
    pub fn load(&self, gaze: &Path, scene: &Scene) -> Result<(Recording, Option<SelfCheck>)> {
        let source = match (&self.gaze_profile, self.gaze_format) {
            (None, Format::Canonical) => return Ok((Recording::load(gaze)?, None)),
            (Some(p), _) => LogSource::choose(None, Some(p))?,
            (None, f) => LogSource::Format(f),
        };
        let (converted, check) =
            source.read_checked(gaze, &self.convert.options()?, self.strict)?;
        eprint!("{}", check.report());
        check_scene(&check.source, &converted, scene)?;
        Ok((converted.recording, Some(check)))
    }
}

/// A converted log's frame against the scene's: they must agree, or every ray is mirrored.
fn check_scene(source: &str, converted: &Converted, scene: &Scene) -> Result<()> {
    meshgaze_gaze::formats::check_frame(converted.handedness, scene, source)
        .map_err(anyhow::Error::msg)
}

#[derive(clap::Args)]
pub struct Args {
    /// Format of the log (a code adapter); without it and --profile, the built-in profile or
    /// format whose columns the header holds is used.
    #[arg(long, value_name = "FORMAT", value_parser = parse_format)]
    pub from: Option<Format>,
    /// A log profile: a TOML file describing a lab's own logger, or a built-in name
    /// (docs/formats.md, "Log profiles").
    #[arg(long, value_name = "PROFILE", conflicts_with = "from")]
    pub profile: Option<String>,
    /// List the built-in profiles and exit.
    #[arg(long, exclusive = true)]
    pub list_profiles: bool,
    /// Print a built-in profile's TOML (a start for your own) and exit.
    #[arg(long, value_name = "NAME", exclusive = true)]
    pub show_profile: Option<String>,
    /// Make the self-check's warnings (gaze far from the head's forward axis, eyes far from the
    /// head, time running backwards) an error that writes nothing.
    #[arg(long)]
    pub strict: bool,
    /// The log(s) to convert; several logs (one per participant, each named by its file stem
    /// unless --subject is given for a single log) become one canonical CSV.
    #[arg(long = "in", value_name = "LOG", num_args = 1.., required_unless_present_any = ["list_profiles", "show_profile"])]
    pub input: Vec<PathBuf>,
    #[command(flatten)]
    pub convert: ConvertArgs,
    /// Canonical CSV to write (atomically: a temporary file renamed into place), with its
    /// self-check beside it as OUT.check.json.
    #[arg(long, required_unless_present_any = ["list_profiles", "show_profile"])]
    pub out: Option<PathBuf>,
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
    let mut converted: Option<Converted> = None;
    let mut checks: Vec<(PathBuf, SelfCheck)> = Vec::new();
    for log in &args.input {
        let (next, check) = source.read_checked(log, &options, args.strict)?;
        print!("{}: {}", log.display(), check.report());
        match &mut converted {
            None => converted = Some(next),
            Some(c) => {
                if next.handedness != c.handedness {
                    bail!(
                        "{}: its rays are in another frame than {}'s; convert them separately",
                        log.display(),
                        args.input[0].display()
                    );
                }
                c.recording.append(next.recording);
            }
        }
        checks.push((log.clone(), check));
    }
    let converted = converted.context("--in needs a log")?;
    // === Write the canonical CSV and its self-check
    let mut text = Vec::new();
    if let Some(h) = converted.handedness {
        use std::io::Write;
        writeln!(
            text,
            "# meshgaze convert {}: {} frame, metres; use handedness = {} and units = \"m\" in the scene",
            checks[0].1.source.split(" (").next().unwrap_or_default(),
            h.name(),
            toml_frame(h)
        )?;
    }
    converted.recording.write_csv(&mut text)?;
    let report = serde_json::json!({
        "logs": checks
            .iter()
            .map(|(log, check)| serde_json::json!({ "log": log, "check": check }))
            .collect::<Vec<_>>(),
    });
    let check_path = PathBuf::from(format!("{}.check.json", out.display()));
    meshgaze_export::write_atomic(
        &check_path,
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    meshgaze_export::write_atomic(&out, &text)?;
    let skipped = converted.recording.skip_counts();
    println!(
        "{} samples of {} subject(s) ({} to be skipped: {} invalid, {} NaN, {} zero-direction); wrote {} and {}",
        converted.recording.samples.len(),
        converted.recording.subjects.len(),
        skipped.total(),
        skipped.flagged_invalid,
        skipped.non_finite,
        skipped.zero_direction,
        out.display(),
        check_path.display()
    );
    Ok(())
}

/// A frame as a scene file's `handedness` value: a preset name, or its inline table.
fn toml_frame(f: meshgaze_gaze::Frame) -> String {
    match f.preset_name() {
        Some(n) => format!("\"{n}\""),
        None => f.name(),
    }
}
