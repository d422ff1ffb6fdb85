//! Eye-tracker log adapters: what each vendor stack writes, turned into the canonical
//! [`Recording`]. One module per format; this one holds the [`Format`] enum, header detection
//! and the shared helpers (quoted vectors, quaternions, timestamps, pose-log joins). The
//! columns, frames and transforms of every format are in docs/formats.md.

pub mod check;
mod openxr;
mod pico;
mod pupil;
mod quest_pro;
pub(crate) mod source;
mod sranipal;
mod tobii_pro_unity;
mod tobii_xr;
mod varjo;
pub mod xdf;

pub use source::LogSource;

pub(crate) use pico::unity_euler_rad;

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use glam::{DQuat, DVec3};

use crate::{Frame, GazeError, GazeSample, Recording, SampleGaze, Units};

/// A gaze log format that meshgaze reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    /// meshgaze's own CSV (docs/formats.md, "Gaze recording").
    Canonical,
    /// The Tobii Pro SDK for Unity's flattened `VRGazeData` log.
    TobiiProUnity,
    /// A log of the Tobii XR SDK's `TobiiXR_EyeTrackingData`.
    TobiiXr,
    /// HTC SRanipal `VerboseData` per eye and combined, joined with an HMD pose log.
    Sranipal,
    /// The Varjo XR plugin's example logger (`;`-separated).
    Varjo,
    /// An OpenXR eye gaze pose per sample (`XR_EXT_eye_gaze_interaction`).
    OpenXr,
    /// Meta Quest Pro: OVR eye gaze poses in Unity's frame, or the public one-row-per-eye layout.
    QuestPro,
    /// Pico Neo 3 Pro Eye CSV logs.
    Pico,
    /// Pupil Core / hmd-eyes `gaze_positions.csv`, joined with a head pose log.
    Pupil,
    /// An XDF file (Lab Streaming Layer): gaze, head pose and marker streams.
    Xdf,
}

impl Format {
    /// Every format, canonical first.
    pub const ALL: [Format; 10] = [
        Format::Canonical,
        Format::TobiiProUnity,
        Format::TobiiXr,
        Format::Sranipal,
        Format::Varjo,
        Format::OpenXr,
        Format::QuestPro,
        Format::Pico,
        Format::Pupil,
        Format::Xdf,
    ];

    /// The name used on the command line (`--from`, `--gaze-format`).
    pub fn name(self) -> &'static str {
        match self {
            Format::Canonical => "canonical",
            Format::TobiiProUnity => "tobii-pro-unity",
            Format::TobiiXr => "tobii-xr",
            Format::Sranipal => "sranipal",
            Format::Varjo => "varjo",
            Format::OpenXr => "openxr",
            Format::QuestPro => "quest-pro",
            Format::Pico => "pico",
            Format::Pupil => "pupil",
            Format::Xdf => "xdf",
        }
    }

    /// The field delimiter of the format's files.
    fn delimiter(self) -> u8 {
        match self {
            Format::Varjo => b';',
            _ => b',',
        }
    }

    /// Columns whose presence identifies the format's header (for "looks like" errors).
    fn signature(self) -> &'static [&'static str] {
        match self {
            Format::Canonical => &["subject", "t"],
            Format::TobiiProUnity => &["DeviceTimeStamp", "Pose_Rotation"],
            Format::TobiiXr => &["Timestamp", "GazeRay.IsValid"],
            Format::Sranipal => &["timestamp", "combined.eye_data_validata_bit_mask"],
            Format::Varjo => &["CaptureTime", "GazeStatus"],
            Format::OpenXr => &["time_ns", "gaze_orientation"],
            Format::QuestPro => &["ViewIndex", "GazeQX", "timestep"],
            Format::Pico => &["Timeline", "Head Rotation. x"],
            Format::Pupil => &["gaze_timestamp", "confidence"],
            // Binary: a CSV reader sees the magic at the start of its first header field.
            Format::Xdf => &["XDF:"],
        }
    }

    /// The format a header looks like, from its signature columns (delimiter-agnostic: a
    /// header split on the wrong delimiter is split again on `;`).
    pub fn detect(headers: &[String]) -> Option<Format> {
        let split: Vec<String> = headers
            .iter()
            .flat_map(|h| h.split(';').map(|s| s.trim().to_string()))
            .collect();
        let has = |sig: &[&str]| {
            sig.iter().all(|c| {
                let c = vector_part_names(c);
                split.iter().any(|h| c.iter().any(|n| n == h))
            })
        };
        Format::ALL.into_iter().rev().find(|f| has(f.signature()))
    }
}

/// `name` itself and, for a quoted vector column, the first split column names it may be
/// written as (`name.x`, ...), so detection works with either layout.
fn vector_part_names(name: &str) -> Vec<String> {
    let mut v = vec![name.to_string()];
    v.extend(SPLIT_PATTERNS.iter().map(|p| p(name, "x")));
    v
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Format {
    type Err = String;
    fn from_str(s: &str) -> Result<Format, String> {
        Format::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Format::ALL.iter().map(|f| f.name()).collect();
                format!("unknown gaze format {s:?}; known: {}", names.join(", "))
            })
    }
}

/// Which eye's ray to read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Eye {
    /// The combined (cyclopean) ray.
    Combined,
    Left,
    Right,
}

/// Whether a log's eye rays are given in the head (HMD, camera) frame or in the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EyeFrame {
    Head,
    World,
}

/// The frame of a pose-based log: OpenXR's (right-handed, -z forward) or Unity's after OVR's
/// conversion (left-handed, +z forward).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SourceFrame {
    OpenXr,
    Unity,
}

impl SourceFrame {
    pub(crate) fn handedness(self) -> Frame {
        match self {
            SourceFrame::OpenXr => Frame::RIGHT,
            SourceFrame::Unity => Frame::UNITY,
        }
    }

    /// The gaze pose's forward axis: -z in OpenXR, +z in Unity (the z mirror maps one to the
    /// other).
    fn forward(self) -> DVec3 {
        match self {
            SourceFrame::OpenXr => DVec3::NEG_Z,
            SourceFrame::Unity => DVec3::Z,
        }
    }
}

/// How a gaze sample takes its head pose from a pose log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseJoin {
    /// The pose sample nearest in time.
    Nearest,
    /// Linear in position, spherical (slerp) in rotation between the two pose samples around it.
    Interpolate,
}

/// Everything a conversion may need beyond the log itself. Flags that a format needs but the
/// user did not give are errors, never guesses.
#[derive(Debug, Clone)]
pub struct ConvertOptions {
    /// The subject id of the log (default: the file's stem).
    pub subject: Option<String>,
    /// The head pose log for formats whose gaze is head-relative with no pose of its own.
    pub pose: Option<PathBuf>,
    /// Which eye to read (default: combined; quest-pro default: both eyes as two streams).
    pub eye: Option<Eye>,
    /// Head or world rays, for formats that can be either.
    pub eye_frame: Option<EyeFrame>,
    /// OpenXR or Unity frame, for pose-based formats.
    pub source_frame: Option<SourceFrame>,
    /// Negate x of every gaze origin and direction as logged (before the format's transform).
    pub mirror_x: bool,
    /// Units of head and pose-log positions whose unit the format does not fix.
    pub units: Units,
    pub pose_join: PoseJoin,
    /// A gaze sample more than this far in time from the pose log is marked invalid.
    pub pose_tolerance_ms: f64,
    /// Samples below this confidence are marked invalid (default per format).
    pub min_confidence: Option<f64>,
    /// quest-pro one-row-per-eye layout: one cyclopean ray per frame instead of two streams.
    pub combine_eyes: bool,
    /// xdf: the name of the gaze stream (default: the only stream that looks like one).
    pub gaze_stream: Option<String>,
    /// xdf: the name of the head-pose stream (default: the only stream that looks like one).
    pub pose_stream: Option<String>,
    /// xdf: the marker token that opens a stimulus's trial (`start NAME`).
    pub marker_start: String,
    /// xdf: the marker token that closes it (`end NAME`).
    pub marker_end: String,
    /// xdf: a profile's `[xdf]` section (streams by name, channels by label or index).
    pub xdf: Option<xdf::XdfSelection>,
}

impl Default for ConvertOptions {
    fn default() -> Self {
        ConvertOptions {
            subject: None,
            pose: None,
            eye: None,
            eye_frame: None,
            source_frame: None,
            mirror_x: false,
            units: Units::M,
            pose_join: PoseJoin::Interpolate,
            pose_tolerance_ms: 20.0,
            min_confidence: None,
            combine_eyes: false,
            gaze_stream: None,
            pose_stream: None,
            marker_start: "start".into(),
            marker_end: "end".into(),
            xdf: None,
        }
    }
}

impl ConvertOptions {
    /// A logged eye vector with `--mirror-x` applied.
    fn mirror(&self, v: DVec3) -> DVec3 {
        if self.mirror_x {
            DVec3::new(-v.x, v.y, v.z)
        } else {
            v
        }
    }

    /// The subject id: `--subject`, else the log's file stem.
    fn subject_name(&self, path: &Path) -> String {
        self.subject.clone().unwrap_or_else(|| {
            path.file_stem()
                .map_or_else(|| "S01".to_string(), |s| s.to_string_lossy().into_owned())
        })
    }

    /// The pose log, required by `format` in this configuration.
    fn pose_log(&self, table: &Table, why: &str, time_scale_s: f64) -> Result<PoseLog, GazeError> {
        let path = self.pose.as_deref().ok_or_else(|| {
            table.error(
                1,
                format!("--from {}: {why}: pass --pose POSE_LOG", table.format),
            )
        })?;
        PoseLog::load(path, time_scale_s, self.units)
    }

    /// A required choice flag, or an error saying why the format cannot guess it.
    fn required<T: Copy>(
        &self,
        value: Option<T>,
        table: &Table,
        message: &str,
    ) -> Result<T, GazeError> {
        value.ok_or_else(|| table.error(1, format!("--from {}: {message}", table.format)))
    }
}

/// A converted log: the recording (positions in metres) and the handedness of its world frame,
/// which the scene must share. `None` for canonical CSV, whose frame the scene declares.
#[derive(Debug, Clone)]
pub struct Converted {
    pub recording: Recording,
    pub handedness: Option<Frame>,
    /// What the reader noticed about the file that the self-check cannot see in the samples
    /// (e.g. an XDF stream whose declared rate is not its measured one).
    pub notes: Vec<String>,
    /// Invalid samples by the reason the profile found, e.g. `` `eye_valid_L` = 25 ``.
    pub invalid_reasons: Vec<(String, u64)>,
    /// Where the time column first runs backwards, if it does.
    pub time_backwards: Option<String>,
    /// The head pose of each sample whose ray is given in the world (for the self-check);
    /// empty when the rays carry their head pose or there is none.
    pub head_poses: Vec<(DVec3, DQuat)>,
}

impl Converted {
    /// A conversion that noticed nothing beyond its samples.
    pub fn plain(recording: Recording, handedness: Option<Frame>, notes: Vec<String>) -> Converted {
        Converted {
            recording,
            handedness,
            notes,
            invalid_reasons: Vec::new(),
            time_backwards: None,
            head_poses: Vec::new(),
        }
    }
}

/// A converted log (metres, in the `handedness` of its engine, if known) against the scene it
/// is cast in: they must agree, or every ray is mirrored or scaled. `source` names the log in
/// the message (e.g. `--gaze-format varjo`).
pub fn check_frame(
    handedness: Option<Frame>,
    scene: &crate::Scene,
    source: &str,
) -> Result<(), String> {
    let Some(h) = handedness else {
        return Ok(());
    };
    if h != scene.handedness {
        return Err(format!(
            "{source} gives rays in the {} frame, but the scene says handedness = \"{}\": set handedness = \"{}\" (and give the mesh pose in that frame)",
            h.name(),
            scene.handedness.name(),
            h.name()
        ));
    }
    if scene.units != Units::M {
        return Err(format!("{source} gives positions in metres, but the scene says units = \"mm\": set units = \"m\" (mesh_position and mesh_size in metres)"));
    }
    Ok(())
}

/// Reads `path` as `format`. Row problems are errors naming the file, line and column; a
/// header that lacks a needed column names the format it looks like.
pub fn convert(
    format: Format,
    path: &Path,
    options: &ConvertOptions,
) -> Result<Converted, GazeError> {
    type Reader = fn(&Table, &ConvertOptions) -> Result<(Recording, Frame), GazeError>;
    fn unity(r: Result<Recording, GazeError>) -> Result<(Recording, Frame), GazeError> {
        r.map(|rec| (rec, Frame::UNITY))
    }
    let reader: Reader = match format {
        Format::Canonical => {
            return Recording::load(path)
                .map(|recording| Converted::plain(recording, None, Vec::new()))
        }
        Format::TobiiProUnity => |t, o| unity(tobii_pro_unity::read(t, o)),
        Format::TobiiXr => |t, o| unity(tobii_xr::read(t, o)),
        Format::Sranipal => |t, o| unity(sranipal::read(t, o)),
        Format::Varjo => |t, o| unity(varjo::read(t, o)),
        Format::OpenXr => |t, o| openxr::read(t, o, SourceFrame::OpenXr),
        Format::QuestPro => quest_pro::read,
        Format::Pico => |t, o| unity(pico::read(t, o)),
        Format::Pupil => |t, o| unity(pupil::read(t, o)),
        Format::Xdf => {
            let (recording, handedness, notes) = xdf::read(path, options)?;
            return Ok(Converted::plain(recording, Some(handedness), notes));
        }
    };
    let (recording, handedness) = reader(&Table::load(path, format)?, options)?;
    Ok(Converted::plain(recording, Some(handedness), Vec::new()))
}

/// How a vector column is laid out: one quoted `"(x, y, z)"` field or one column per part.
#[derive(Debug, Clone)]
pub(crate) enum VecCol {
    Packed(usize),
    Split(Vec<usize>),
}

/// Ways loggers name the parts of a split vector column `name`.
const SPLIT_PATTERNS: [fn(&str, &str) -> String; 4] = [
    |n, p| format!("{n}.{p}"),
    |n, p| format!("{n}_{p}"),
    |n, p| format!("{n}. {p}"),
    |n, p| format!("{n}{}", p.to_ascii_uppercase()),
];

/// A delimited log read whole: header, rows with their 1-based line numbers.
pub(crate) struct Table {
    pub path: PathBuf,
    pub format: Format,
    headers: Vec<String>,
    rows: Vec<csv::StringRecord>,
}

impl Table {
    pub fn load(path: &Path, format: Format) -> Result<Table, GazeError> {
        let file = std::fs::File::open(path).map_err(|source| GazeError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Table::read(std::io::BufReader::new(file), path, format)
    }

    /// Reads from any reader; `path` only names the source in errors.
    pub fn read<R: std::io::Read>(
        reader: R,
        path: &Path,
        format: Format,
    ) -> Result<Table, GazeError> {
        let mut rdr = csv::ReaderBuilder::new()
            .delimiter(format.delimiter())
            .trim(csv::Trim::All)
            .from_reader(reader);
        let csv_err = |e: csv::Error| GazeError::Csv {
            path: path.to_path_buf(),
            line: e.position().map_or(0, |p| p.line()),
            message: e.to_string(),
        };
        let headers = rdr
            .headers()
            .map_err(csv_err)?
            .iter()
            .map(str::to_string)
            .collect();
        let rows = rdr
            .records()
            .collect::<Result<Vec<_>, _>>()
            .map_err(csv_err)?;
        Ok(Table {
            path: path.to_path_buf(),
            format,
            headers,
            rows,
        })
    }

    pub fn error(&self, line: u64, message: String) -> GazeError {
        GazeError::Csv {
            path: self.path.clone(),
            line,
            message,
        }
    }

    /// The header error for a missing column, naming the format the header looks like.
    fn missing(&self, column: &str) -> GazeError {
        let looks = match Format::detect(&self.headers) {
            Some(f) if f == self.format => format!("a {f} log without that column"),
            Some(f) => format!("a {f} log (try --from {f})"),
            None => "no format meshgaze knows".to_string(),
        };
        self.error(
            1,
            format!(
                "header: missing column `{column}` of the {} format; the header looks like {looks}",
                self.format
            ),
        )
    }

    pub fn has(&self, name: &str) -> bool {
        self.headers.iter().any(|h| h == name)
    }

    pub fn col(&self, name: &str) -> Result<usize, GazeError> {
        self.headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| self.missing(name))
    }

    pub fn opt_col(&self, name: &str) -> Option<usize> {
        self.headers.iter().position(|h| h == name)
    }

    /// A vector column of `n` parts (`x y z` or `x y z w`), packed or split.
    pub fn vec_col(&self, name: &str, n: usize) -> Result<VecCol, GazeError> {
        self.opt_vec_col(name, n).ok_or_else(|| self.missing(name))
    }

    pub fn opt_vec_col(&self, name: &str, n: usize) -> Option<VecCol> {
        if let Some(i) = self.opt_col(name) {
            return Some(VecCol::Packed(i));
        }
        SPLIT_PATTERNS.iter().find_map(|pattern| {
            ["x", "y", "z", "w"][..n]
                .iter()
                .map(|p| self.opt_col(&pattern(name, p)))
                .collect::<Option<Vec<usize>>>()
                .map(VecCol::Split)
        })
    }

    pub fn rows(&self) -> impl ExactSizeIterator<Item = Row<'_>> {
        self.rows.iter().map(move |rec| Row {
            table: self,
            rec,
            line: rec.position().map_or(0, |p| p.line()),
        })
    }

    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// The time column in seconds (raw value times `scale_s`), checked finite and
    /// non-decreasing.
    pub fn times(&self, column: usize, scale_s: f64) -> Result<Vec<f64>, GazeError> {
        let mut out = Vec::with_capacity(self.len());
        let mut previous: Option<(f64, u64)> = None;
        for row in self.rows() {
            let raw = row.num(column)?;
            if !raw.is_finite() {
                return Err(row.field_error(column, "a finite timestamp"));
            }
            if let Some((p, line)) = previous {
                if raw < p {
                    return Err(self.error(
                        row.line,
                        format!(
                            "column `{}`: timestamp {raw} is earlier than {p} on line {line}: timestamps must not decrease",
                            self.headers[column]
                        ),
                    ));
                }
            }
            previous = Some((raw, row.line));
            out.push(raw * scale_s);
        }
        Ok(out)
    }
}

/// One row of a [`Table`].
pub(crate) struct Row<'a> {
    table: &'a Table,
    rec: &'a csv::StringRecord,
    pub line: u64,
}

impl Row<'_> {
    pub fn field(&self, i: usize) -> &str {
        self.rec.get(i).unwrap_or("")
    }

    /// The error for field `i` that is not `expected`, naming file, line and column.
    pub fn field_error(&self, i: usize, expected: &'static str) -> GazeError {
        GazeError::Field {
            path: self.table.path.clone(),
            line: self.line,
            column: self.table.headers.get(i).cloned().unwrap_or_default(),
            value: self.field(i).to_string(),
            expected,
        }
    }

    /// A number; empty is NaN (loggers leave invalid fields empty).
    pub fn num(&self, i: usize) -> Result<f64, GazeError> {
        // Empty is NaN: loggers leave invalid fields empty.
        crate::profile::table::parse_number(self.field(i).as_bytes(), false)
            .ok_or_else(|| self.field_error(i, "a number"))
    }

    /// A flag: `True/False`, `Valid/Invalid`, `1/0`, `yes/no`.
    pub fn flag(&self, i: usize) -> Result<bool, GazeError> {
        match self.field(i).to_ascii_lowercase().as_str() {
            "1" | "true" | "valid" | "yes" => Ok(true),
            "0" | "false" | "invalid" | "no" => Ok(false),
            _ => Err(self.field_error(i, "a flag (True/False, Valid/Invalid, 1/0)")),
        }
    }

    fn parts<const N: usize>(&self, c: &VecCol) -> Result<[f64; N], GazeError> {
        match c {
            VecCol::Packed(i) => parse_vector::<N>(self.field(*i)).ok_or_else(|| {
                self.field_error(
                    *i,
                    if N == 3 {
                        "a vector (x, y, z)"
                    } else {
                        "a quaternion (x, y, z, w)"
                    },
                )
            }),
            VecCol::Split(cols) => {
                let mut out = [0.0; N];
                for (o, &i) in out.iter_mut().zip(cols) {
                    *o = self.num(i)?;
                }
                Ok(out)
            }
        }
    }

    pub fn vec3(&self, c: &VecCol) -> Result<DVec3, GazeError> {
        self.parts::<3>(c).map(DVec3::from_array)
    }

    pub fn quat(&self, c: &VecCol) -> Result<DQuat, GazeError> {
        self.parts::<4>(c).map(DQuat::from_array)
    }
}

/// A vector printed by Unity or a logger: `(x, y, z)`, `[x, y, z]` or bare `x, y, z` (also
/// space-separated); exactly `N` parts. An empty field is all NaN.
pub(crate) fn parse_vector<const N: usize>(field: &str) -> Option<[f64; N]> {
    let mut out = [0.0; N];
    crate::profile::table::parse_parts(field, &[','], &mut out).then_some(out)
}

/// The cyclopean ray of two eye rays: the mean origin and the normalized sum of the unit
/// directions (Tobii's combined ray is built this way from its two eye rays).
pub fn cyclopean(left: (DVec3, DVec3), right: (DVec3, DVec3)) -> (DVec3, DVec3) {
    let origin = (left.0 + right.0) * 0.5;
    let direction = (left.1.normalize_or_zero() + right.1.normalize_or_zero()).normalize_or_zero();
    (origin, direction)
}

/// A one-subject recording from `(t, valid, gaze)` rows in log order; `t` is made relative to
/// the first row, and samples are numbered from 0.
pub(crate) fn one_subject(name: String, times: &[f64], rows: Vec<(bool, SampleGaze)>) -> Recording {
    let t0 = times.first().copied().unwrap_or(0.0);
    let samples = rows
        .into_iter()
        .zip(times)
        .enumerate()
        .map(|(index, ((valid, gaze), &t))| GazeSample {
            subject: 0,
            index: index as u32,
            t: t - t0,
            valid,
            gaze,
            model_yaw_deg: None,
            stimulus: None,
        })
        .collect();
    Recording {
        subjects: vec![name],
        samples,
        stimuli: Vec::new(),
    }
}

/// Local eye rays plus a head pose log: the head form of each sample, invalid where the pose log
/// has no pose within the tolerance.
pub(crate) fn join_with_pose(
    table: &Table,
    options: &ConvertOptions,
    pose: &PoseLog,
    times: &[f64],
    local: Vec<(bool, DVec3, DVec3)>,
) -> Result<Recording, GazeError> {
    pose.check_overlap(table, times)?;
    let rows = joined_rows(options, pose, times, local);
    Ok(one_subject(options.subject_name(&table.path), times, rows))
}

/// The head form of each local eye ray `(valid, eye offset, gaze)` at `times`, with the head
/// pose from `pose`; invalid where the pose log has none within the tolerance.
pub(crate) fn joined_rows(
    options: &ConvertOptions,
    pose: &PoseLog,
    times: &[f64],
    local: Vec<(bool, DVec3, DVec3)>,
) -> Vec<(bool, SampleGaze)> {
    let tolerance_s = options.pose_tolerance_ms * 1e-3;
    local
        .into_iter()
        .zip(times)
        .map(
            |((valid, eye_offset, gaze), &t)| match pose.at(t, options.pose_join, tolerance_s) {
                Some((head_position, head_rotation)) => (
                    valid,
                    SampleGaze::Head {
                        head_position,
                        head_rotation,
                        eye_offset,
                        gaze,
                    },
                ),
                None => (
                    false,
                    SampleGaze::Head {
                        head_position: DVec3::NAN,
                        head_rotation: DQuat::IDENTITY,
                        eye_offset,
                        gaze,
                    },
                ),
            },
        )
        .collect()
}

/// A head pose log: `timestamp` (the gaze log's clock and unit), `position` (x, y, z) and
/// `rotation` (x, y, z, w), packed or split, optional `valid`; in the gaze output's frame.
pub(crate) struct PoseLog {
    path: PathBuf,
    times: Vec<f64>,
    positions: Vec<DVec3>,
    rotations: Vec<DQuat>,
}

impl PoseLog {
    pub fn load(path: &Path, time_scale_s: f64, units: Units) -> Result<PoseLog, GazeError> {
        let table = Table::load(path, Format::Canonical)?;
        let missing = |c: &str| {
            table.error(
                1,
                format!(
                    "header: missing column `{c}` of a pose log (timestamp, position, rotation)"
                ),
            )
        };
        let tc = table
            .opt_col("timestamp")
            .ok_or_else(|| missing("timestamp"))?;
        let pc = table
            .opt_vec_col("position", 3)
            .ok_or_else(|| missing("position"))?;
        let rc = table
            .opt_vec_col("rotation", 4)
            .ok_or_else(|| missing("rotation"))?;
        let vc = table.opt_col("valid");
        let mut times = Vec::with_capacity(table.len());
        let mut positions = Vec::with_capacity(table.len());
        let mut rotations = Vec::with_capacity(table.len());
        let all_times = table.times(tc, time_scale_s)?;
        for (row, t) in table.rows().zip(all_times) {
            let valid = match vc {
                Some(i) => row.flag(i)?,
                None => true,
            };
            let p = row.vec3(&pc)? * units.to_metres();
            let q = row.quat(&rc)?;
            if valid && p.is_finite() && q.is_finite() && q.length() > 1e-9 {
                times.push(t);
                positions.push(p);
                rotations.push(q);
            }
        }
        Ok(PoseLog {
            path: path.to_path_buf(),
            times,
            positions,
            rotations,
        })
    }

    /// Errors unless the pose log's time span overlaps the gaze log's.
    fn check_overlap(&self, table: &Table, gaze_times: &[f64]) -> Result<(), GazeError> {
        let (Some(&g0), Some(&g1)) = (gaze_times.first(), gaze_times.last()) else {
            return Ok(());
        };
        let span = match (self.times.first(), self.times.last()) {
            (Some(&p0), Some(&p1)) if p0 <= g1 && p1 >= g0 => return Ok(()),
            (Some(&p0), Some(&p1)) => format!("spans {p0} s to {p1} s"),
            _ => "has no valid pose".to_string(),
        };
        Err(table.error(
            2,
            format!(
                "column `timestamp` of the pose log {} {span}, which does not overlap the gaze log's timestamps ({g0} s to {g1} s, from line 2 on)",
                self.path.display()
            ),
        ))
    }

    /// The head pose at `t` (s), or `None` when no pose sample is within `tolerance_s`.
    pub fn at(&self, t: f64, join: PoseJoin, tolerance_s: f64) -> Option<(DVec3, DQuat)> {
        let k = self.times.partition_point(|&x| x < t);
        let pose = |i: usize| (self.positions[i], self.rotations[i]);
        let after = (k < self.times.len()).then_some(k);
        let before = k.checked_sub(1);
        if let Some(a) = after.filter(|&a| self.times[a] == t) {
            return Some(pose(a));
        }
        let near = |i: usize| (self.times[i] - t).abs() <= tolerance_s;
        match (join, before, after) {
            (PoseJoin::Interpolate, Some(b), Some(a)) if near(b) && near(a) => {
                let s = (t - self.times[b]) / (self.times[a] - self.times[b]);
                let (p0, q0) = pose(b);
                let (p1, q1) = pose(a);
                Some((p0.lerp(p1, s), q0.normalize().slerp(q1.normalize(), s)))
            }
            (PoseJoin::Interpolate, Some(_), Some(_)) => None,
            _ => [before, after]
                .into_iter()
                .flatten()
                .filter(|&i| near(i))
                .min_by(|&i, &j| {
                    (self.times[i] - t)
                        .abs()
                        .total_cmp(&(self.times[j] - t).abs())
                })
                .map(pose),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vectors_parse_in_every_printed_form() {
        assert_eq!(
            parse_vector::<3>("(1, -2.5, 3e-3)"),
            Some([1.0, -2.5, 3e-3])
        );
        assert_eq!(parse_vector::<3>("[1 2 3]"), Some([1.0, 2.0, 3.0]));
        let nan = parse_vector::<3>("(NaN, NaN, NaN)").unwrap();
        assert!(nan.iter().all(|v| v.is_nan()));
        assert!(parse_vector::<3>("").unwrap().iter().all(|v| v.is_nan()));
        assert_eq!(parse_vector::<3>("(1, 2)"), None);
        assert_eq!(parse_vector::<3>("(1, 2, 3, 4)"), None);
        assert_eq!(parse_vector::<4>("(1, x, 3, 4)"), None);
    }

    #[test]
    fn formats_round_trip_their_names_and_detect_their_headers() {
        for f in Format::ALL {
            assert_eq!(f.name().parse::<Format>(), Ok(f));
            let headers: Vec<String> = f.signature().iter().map(|s| s.to_string()).collect();
            assert_eq!(Format::detect(&headers), Some(f), "{f}");
        }
        assert!("tobii"
            .parse::<Format>()
            .unwrap_err()
            .contains("tobii-pro-unity"));
        assert_eq!(Format::detect(&["a".to_string(), "b".to_string()]), None);
    }

    fn pose_log(text: &str) -> PoseLog {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("pose.csv");
        std::fs::write(&p, text).unwrap();
        PoseLog::load(&p, 1.0, Units::M).unwrap()
    }

    #[test]
    fn pose_join_nearest_and_interpolated_within_tolerance() {
        let q = DQuat::from_rotation_y(1.0);
        let log = pose_log(&format!(
            "timestamp,position,rotation\n0,\"(0, 0, 0)\",\"(0, 0, 0, 1)\"\n1,\"(2, 0, 0)\",\"({}, {}, {}, {})\"\n",
            q.x, q.y, q.z, q.w
        ));
        let (p, r) = log.at(0.25, PoseJoin::Interpolate, 1.0).unwrap();
        assert!((p - DVec3::new(0.5, 0.0, 0.0)).length() < 1e-12);
        assert!((r * DVec3::Z - DQuat::from_rotation_y(0.25) * DVec3::Z).length() < 1e-12);
        let (p, _) = log.at(0.25, PoseJoin::Nearest, 1.0).unwrap();
        assert_eq!(p, DVec3::ZERO);
        assert_eq!(
            log.at(1.0, PoseJoin::Interpolate, 0.0).unwrap().0,
            DVec3::new(2.0, 0.0, 0.0)
        );
        assert!(log.at(0.5, PoseJoin::Interpolate, 0.4).is_none());
        assert!(log.at(0.5, PoseJoin::Nearest, 0.4).is_none());
        assert_eq!(
            log.at(1.1, PoseJoin::Interpolate, 0.2).unwrap().0,
            DVec3::new(2.0, 0.0, 0.0)
        );
        assert!(log.at(1.3, PoseJoin::Interpolate, 0.2).is_none());
    }
}
