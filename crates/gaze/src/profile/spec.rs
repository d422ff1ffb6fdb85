//! The log profile document: a short TOML description of a lab's own log (docs/formats.md, "Log
//! profiles"). Every key is fixed: profiles written against them must keep working. Unknown
//! keys are errors naming the profile's line.

use serde::Deserialize;

use crate::{Frame, Units};

/// A whole profile.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileSpec {
    /// A one-line description, shown by `--list-profiles`.
    #[serde(default)]
    pub description: Option<String>,
    #[serde(default)]
    pub table: TableSpec,
    /// Required for delimited logs; XDF files take their stream timestamps.
    #[serde(default)]
    pub time: Option<TimeSpec>,
    #[serde(default)]
    pub subject: Option<NameSource>,
    #[serde(default)]
    pub stimulus: Option<NameSource>,
    #[serde(default)]
    pub head: Option<HeadSpec>,
    pub gaze: GazeSpec,
    /// XDF files: which streams and channels to read (the CSV keys above are then unused).
    #[serde(default)]
    pub xdf: Option<crate::formats::xdf::XdfSelection>,
}

/// `[table]`: how the text is split into rows and fields.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// One ASCII character (`"\t"` or `"tab"` for TAB); detected among `,` `;` TAB `|` from the
    /// header line when absent.
    pub delimiter: Option<String>,
    /// Decimal mark of the numbers: `.` (default) or `,`.
    pub decimal: Option<String>,
    /// Lines starting with this character are skipped.
    pub comment: Option<String>,
    /// The 1-based line holding the column names (default 1); lines above it are skipped.
    pub header_row: Option<u64>,
}

/// `[time]`: the sample clock.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    pub column: String,
    pub unit: TimeUnit,
    /// For `unit = "datetime"`: a chrono strftime format, e.g. `"%m/%d/%Y %H:%M:%S%.f"`.
    #[serde(default)]
    pub format: Option<String>,
}

/// Units of a time column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum TimeUnit {
    #[serde(rename = "s")]
    S,
    #[serde(rename = "ms")]
    Ms,
    #[serde(rename = "us")]
    Us,
    #[serde(rename = "ns")]
    Ns,
    /// .NET `DateTime.Ticks` / Windows FILETIME: 100 ns.
    #[serde(rename = "ticks100ns")]
    Ticks100ns,
    /// Wall-clock text parsed with `[time] format`.
    #[serde(rename = "datetime")]
    Datetime,
}

impl TimeUnit {
    /// Seconds per unit (datetime is parsed to ns).
    pub fn seconds(self) -> f64 {
        match self {
            TimeUnit::S => 1.0,
            TimeUnit::Ms => 1e-3,
            TimeUnit::Us => 1e-6,
            TimeUnit::Ns | TimeUnit::Datetime => 1e-9,
            TimeUnit::Ticks100ns => 1e-7,
        }
    }
}

/// `[subject]` / `[stimulus]`: a column per row or one value for the whole log.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NameSource {
    pub column: Option<String>,
    pub value: Option<String>,
}

/// Three columns `[x, y, z]` or one column holding `"x,y,z"` packed.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum Columns {
    Packed(String),
    Split(Vec<String>),
}

impl Columns {
    /// The column names, one packed or one per part.
    pub fn names(&self) -> &[String] {
        match self {
            Columns::Packed(n) => std::slice::from_ref(n),
            Columns::Split(v) => v,
        }
    }
}

/// `[head]`: the head (HMD, camera) pose in the world.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadSpec {
    /// Frame of the pose (default `"unity"` is not assumed: required).
    pub frame: Frame,
    /// Unit of `position` (default m).
    #[serde(default)]
    pub unit: Units,
    /// `"columns"` (default): the pose is in this log; `"pose-log"`: it comes from `--pose FILE`
    /// (columns `timestamp`, `position`, `rotation` on this log's clock and unit).
    #[serde(default)]
    pub from: HeadSource,
    pub position: Option<Columns>,
    pub rotation: Option<RotationSpec>,
    /// Which pose samples are usable (e.g. a tracking flag); one condition or a list.
    #[serde(default)]
    pub valid: Option<Conditions>,
    /// `from = "pose-log"`: `"interpolate"` (default) or `"nearest"`.
    #[serde(default)]
    pub join: Option<String>,
    /// `from = "pose-log"`: gaze samples further than this from a pose are invalid (default 20).
    #[serde(default)]
    pub tolerance_ms: Option<f64>,
}

/// Where the head pose comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HeadSource {
    #[default]
    Columns,
    PoseLog,
}

/// A rotation: a quaternion (x, y, z, w columns, or x, y, z with `w = "derive"`) or Euler
/// angles.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum RotationSpec {
    Quaternion(QuaternionSpec),
    Euler(EulerSpec),
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuaternionSpec {
    /// Columns in x, y, z, w order whatever their order in the file (or x, y, z with `w`).
    pub quaternion: Columns,
    /// `"derive"`: w = sqrt(1 - x^2 - y^2 - z^2), for loggers that dropped it.
    #[serde(default)]
    pub w: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EulerSpec {
    /// Angle columns about x, y and z (in that order).
    pub euler: Columns,
    /// The order in which the rotations are applied about fixed axes (Unity's `"ZXY"`).
    pub order: String,
    /// `"deg"` or `"rad"`.
    pub unit: String,
}

/// `[gaze]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GazeSpec {
    /// `"head"`: relative to the head pose; `"world"`: world rays.
    pub space: GazeSpace,
    /// Frame of the gaze vectors (default: the head's).
    #[serde(default)]
    pub frame: Option<Frame>,
    /// Unit of `origin` and `point` (default m).
    #[serde(default)]
    pub unit: Units,
    pub origin: Option<Columns>,
    pub direction: Option<DirectionSpec>,
    /// A 3-D gaze point: direction = point - origin.
    pub point: Option<Columns>,
    pub valid: Option<Conditions>,
    /// Two eyes: `"cyclopean"` (default), `"left"`, `"right"` or `"both"` (two streams).
    #[serde(default)]
    pub combine: Option<Combine>,
    /// With `combine = "cyclopean"`: a sample with only one valid eye uses that eye alone
    /// instead of being invalid.
    #[serde(default)]
    pub one_eye: Option<bool>,
    #[serde(default)]
    pub left: Option<RaySpec>,
    #[serde(default)]
    pub right: Option<RaySpec>,
}

/// One ray: origin, and a direction or a 3-D gaze point, and its validity.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RaySpec {
    pub origin: Option<Columns>,
    pub direction: Option<DirectionSpec>,
    /// A 3-D gaze point: direction = point - origin.
    pub point: Option<Columns>,
    pub valid: Option<Conditions>,
}

/// A direction vector, or a gaze rotation applied to a forward axis.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum DirectionSpec {
    Vector(Columns),
    Rotation(GazeRotationSpec),
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GazeRotationSpec {
    pub quaternion: Columns,
    /// The gaze frame's axis the rotation turns into the gaze direction, e.g. `"+z"`.
    pub forward: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GazeSpace {
    Head,
    World,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Combine {
    Cyclopean,
    Left,
    Right,
    Both,
}

/// One validity condition or a list (all must hold).
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum Conditions {
    One(Condition),
    All(Vec<Condition>),
}

impl GazeSpec {
    /// The single (combined) ray of `[gaze]` itself.
    pub fn ray(&self) -> RaySpec {
        RaySpec {
            origin: self.origin.clone(),
            direction: self.direction.clone(),
            point: self.point.clone(),
            valid: self.valid.clone(),
        }
    }
}

impl Conditions {
    pub fn list(&self) -> Vec<&Condition> {
        match self {
            Conditions::One(c) => vec![c],
            Conditions::All(v) => v.iter().collect(),
        }
    }
}

/// A validity test on one column. Exactly one of `equals`, `true`, `min`, `all_bits`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Condition {
    pub column: String,
    /// Valid when the field equals one of these (numbers compare as numbers, strings as text).
    pub equals: Option<Vec<toml::Value>>,
    /// Valid when the field is one of these words (e.g. `["T", "True"]`).
    #[serde(rename = "true")]
    pub truthy: Option<Vec<String>>,
    /// Valid when the field is a number at least this (a confidence).
    pub min: Option<f64>,
    /// Valid when the field is an integer with all these bits set (SRanipal's mask: 3).
    pub all_bits: Option<u64>,
}
