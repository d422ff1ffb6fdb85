//! `meshgaze convert`: an eye-tracker log (Tobii, SRanipal, Varjo, OpenXR, Quest Pro, Pico,
//! Pupil) to canonical CSV, and the `--gaze-format` flags with which `sample` and `run` read
//! such a log directly. The formats live in `meshgaze_gaze::formats` (docs/formats.md).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::ValueEnum;
use meshgaze_gaze::formats::{
    convert, ConvertOptions, Converted, Eye, EyeFrame, Format, PoseJoin, SourceFrame,
};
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

/// `--gaze-format` and its conversion flags, for commands that read a recording.
#[derive(clap::Args, Debug, Clone)]
pub struct GazeFormatArgs {
    /// Format of the --gaze file: canonical, tobii-pro-unity, tobii-xr, sranipal, varjo, openxr,
    /// quest-pro, pico, pupil or xdf (docs/formats.md).
    #[arg(long, value_name = "FORMAT", default_value = "canonical", value_parser = parse_format)]
    pub gaze_format: Format,
    /// Cast only the samples of this stimulus (`stimulus` column or XDF trial markers), with
    /// its `[stimuli.NAME]` scene section.
    #[arg(long, value_name = "NAME")]
    pub stimulus: Option<String>,
    #[command(flatten)]
    pub convert: ConvertArgs,
}

impl GazeFormatArgs {
    /// Reads the recording at `gaze` in its format. A converted log is in metres in its
    /// engine's frame; a scene that declares another handedness or millimetres is an error.
    pub fn load(&self, gaze: &Path, scene: &Scene) -> Result<Recording> {
        if self.gaze_format == Format::Canonical {
            return Ok(Recording::load(gaze)?);
        }
        let converted = convert(self.gaze_format, gaze, &self.convert.options()?)?;
        check_scene(self.gaze_format, &converted, scene)?;
        Ok(converted.recording)
    }
}

/// A converted log's frame against the scene's: they must agree, or every ray is mirrored.
fn check_scene(format: Format, converted: &Converted, scene: &Scene) -> Result<()> {
    meshgaze_gaze::formats::check_frame(
        converted.handedness,
        scene,
        &format!("--gaze-format {format}"),
    )
    .map_err(anyhow::Error::msg)
}

#[derive(clap::Args)]
pub struct Args {
    /// Format of the log.
    #[arg(long, value_name = "FORMAT", value_parser = parse_format)]
    pub from: Format,
    /// The log(s) to convert; several logs (one per participant, each named by its file stem
    /// unless --subject is given for a single log) become one canonical CSV.
    #[arg(long = "in", value_name = "LOG", num_args = 1.., required = true)]
    pub input: Vec<PathBuf>,
    #[command(flatten)]
    pub convert: ConvertArgs,
    /// Canonical CSV to write (atomically: a temporary file renamed into place).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    if args.input.len() > 1 && args.convert.subject.is_some() {
        bail!("--subject names the subject of one log; with several --in logs each is named by its file stem");
    }
    let options = args.convert.options()?;
    let mut logs = args.input.iter();
    let first = logs.next().context("--in needs a log")?;
    let mut converted = convert(args.from, first, &options)?;
    for log in logs {
        let next = convert(args.from, log, &options)?;
        if next.handedness != converted.handedness {
            bail!(
                "{}: its rays are in another frame than {}'s; convert them separately",
                log.display(),
                first.display()
            );
        }
        converted.recording.append(next.recording);
    }
    let mut text = Vec::new();
    if let Some(h) = converted.handedness {
        use std::io::Write;
        writeln!(
            text,
            "# meshgaze convert --from {}: {} frame, metres; use handedness = \"{}\" and units = \"m\" in the scene",
            args.from,
            h.name(),
            h.name()
        )?;
    }
    converted.recording.write_csv(&mut text)?;
    meshgaze_export::write_atomic(&args.out, &text)?;
    let skipped = converted.recording.skip_counts();
    let from = match args.input.len() {
        1 => first.display().to_string(),
        n => format!("{n} logs"),
    };
    println!(
        "{from}: {} samples of {} subject(s) ({} to be skipped: {} invalid, {} NaN, {} zero-direction); wrote {}",
        converted.recording.samples.len(),
        converted.recording.subjects.len(),
        skipped.total(),
        skipped.flagged_invalid,
        skipped.non_finite,
        skipped.zero_direction,
        args.out.display()
    );
    Ok(())
}
