//! XDF files (Extensible Data Format 1.0, the format of Lab Streaming Layer's LabRecorder): the
//! conversion of a gaze stream (XDF Gaze meta-data convention), a head-pose stream and a marker
//! stream to the canonical [`Recording`], with the channel selection of a profile's `[xdf]`
//! section; the file itself is read by [`container`]. The layout, the channel roles and the
//! marker convention are in docs/formats.md ("XDF").

use std::collections::HashMap;
use std::path::Path;

use glam::{DQuat, DVec3};

use super::{cyclopean, joined_rows, one_subject, ConvertOptions, Eye, EyeFrame, PoseLog};
use crate::{Frame, GazeError, Recording, SampleGaze, Units};

mod container;

pub use container::{
    clock_resets, fit_line, measured_rate, Channel, ChannelFormat, ClockSegment, XdfFile,
    XdfStream, MAGIC,
};
use container::{rate_notes, reset_note};

/// A log profile's `[xdf]` section: which streams to read and which channel holds what, for
/// streams whose channels the reader does not recognise by label. Every key is optional; a key
/// given here wins over the auto-detection and over `--gaze-stream`, `--pose-stream`,
/// `--source-frame` and `--eye-frame`.
#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct XdfSelection {
    /// The gaze stream's name (default: the only stream that looks like gaze).
    pub gaze_stream: Option<String>,
    /// The head-pose stream's name (default: the gaze stream's own pose channels, else the only
    /// other stream that looks like a pose).
    pub pose_stream: Option<String>,
    /// The gaze ray's origin (eye position) channels of the gaze stream, x, y, z: labels or
    /// 0-based indices (default: `PositionX/Y/Z` or `GazeRayOriginX/Y/Z`; none gives origin 0).
    pub origin: Option<[ChannelRef; 3]>,
    /// The gaze direction channels of the gaze stream, x, y, z (default: `DirectionX/Y/Z` or
    /// `GazeRayDirectionX/Y/Z`).
    pub direction: Option<[ChannelRef; 3]>,
    /// The gaze stream's validity channel: a sample whose value is 0 (or NaN) is invalid
    /// (default: `Valid`, `IsValid` or `GazeRayIsValid`; none: every sample is valid).
    pub valid: Option<ChannelRef>,
    /// The head position channels, x, y, z: of `pose_stream` when it is set, else of the gaze
    /// stream (default: `HeadX/Y/Z` or `PosX/Y/Z`).
    pub position: Option<[ChannelRef; 3]>,
    /// The head orientation quaternion's channels in x, y, z, w order, whatever order the stream
    /// stores them in (default: `HeadQX..HeadQW` or `RotX..RotW`).
    pub rotation: Option<[ChannelRef; 4]>,
    /// Whether the gaze rays are head-relative or world rays (instead of `--eye-frame`).
    pub space: Option<Space>,
    /// The streams' axis convention (instead of `--source-frame`): a preset such as `"unity"` or
    /// `{ handedness, up, forward }`; the recording keeps this frame.
    pub frame: Option<Frame>,
}

/// `[xdf] space`: the frame the gaze rays are given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Space {
    /// Head-relative rays, placed in the world by the head pose.
    Head,
    /// Rays already in the world.
    World,
}

impl From<Space> for EyeFrame {
    fn from(s: Space) -> EyeFrame {
        match s {
            Space::Head => EyeFrame::Head,
            Space::World => EyeFrame::World,
        }
    }
}

/// A channel named in a profile: its label (`"GazeRayOriginX"`) or its 0-based index (`3`), for
/// streams whose channels have no labels.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ChannelRef {
    /// The channel at this 0-based position.
    Index(usize),
    /// The channel with this label (exact, else case-insensitive).
    Label(String),
}

impl std::fmt::Display for ChannelRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ChannelRef::Index(i) => write!(f, "{i}"),
            ChannelRef::Label(l) => write!(f, "{l:?}"),
        }
    }
}

impl<'de> serde::Deserialize<'de> for ChannelRef {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<ChannelRef, D::Error> {
        struct Visit;
        impl serde::de::Visitor<'_> for Visit {
            type Value = ChannelRef;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a channel label (a string) or a 0-based channel index")
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<ChannelRef, E> {
                usize::try_from(v)
                    .map(ChannelRef::Index)
                    .map_err(|_| E::custom(format!("channel index {v} is too large")))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<ChannelRef, E> {
                u64::try_from(v)
                    .map_err(|_| {
                        E::custom(format!(
                            "channel index {v} is negative: indices count from 0"
                        ))
                    })
                    .and_then(|v| self.visit_u64(v))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<ChannelRef, E> {
                Ok(ChannelRef::Label(v.to_string()))
            }
        }
        d.deserialize_any(Visit)
    }
}

/// What a channel carries, from its `type` (else its label): the Gaze meta-data roles meshgaze
/// reads, the head orientation quaternion `HeadQX..HeadQW`, and the Tobii XR SDK's names
/// (`GazeRayOriginX`, `GazeRayDirectionX`, `GazeRayIsValid`, head `PosX`, `RotW`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Role {
    Direction(usize),
    Position(usize),
    Head(usize),
    HeadQ(usize),
    Confidence,
    /// A 0/1 validity flag.
    Valid,
}

impl Role {
    fn of(channel: &Channel) -> Option<Role> {
        Role::parse(&channel.kind).or_else(|| Role::parse(&channel.label))
    }

    fn parse(s: &str) -> Option<Role> {
        let lower = s.trim().to_ascii_lowercase();
        // The Tobii XR SDK's `GazeRay.Origin` etc., flattened to `GazeRayOriginX`.
        let s = lower.strip_prefix("gazeray").unwrap_or(&lower);
        let axis = |rest: &str| match rest {
            "x" => Some(0),
            "y" => Some(1),
            "z" => Some(2),
            "w" => Some(3),
            _ => None,
        };
        match s {
            "confidence" => return Some(Role::Confidence),
            "valid" | "isvalid" => return Some(Role::Valid),
            _ => {}
        }
        // Longer prefixes first: `position` before `pos`, `headq` before `head`.
        for (prefix, make) in [
            ("headq", Role::HeadQ as fn(usize) -> Role),
            ("direction", Role::Direction),
            ("position", Role::Position),
            ("origin", Role::Position),
            ("head", Role::Head),
            ("rotation", Role::HeadQ),
            ("rot", Role::HeadQ),
            ("pos", Role::Head),
        ] {
            if let Some(k) = s.strip_prefix(prefix).and_then(axis) {
                let vector = !matches!(make(0), Role::HeadQ(_));
                if vector && k == 3 {
                    return None;
                }
                return Some(make(k));
            }
        }
        None
    }
}

/// Which eye a channel belongs to (`eye`; empty means both).
fn eye_of(channel: &Channel) -> Eye {
    match channel.eye.trim().to_ascii_lowercase().as_str() {
        "left" => Eye::Left,
        "right" => Eye::Right,
        _ => Eye::Combined,
    }
}

/// Metres per unit of a position channel; unknown or absent units fall back to `--units`.
fn metres(channel: &Channel, fallback: Units) -> f64 {
    match channel.unit.trim().to_ascii_lowercase().as_str() {
        "m" | "meter" | "meters" | "metre" | "metres" => 1.0,
        "cm" | "centimeters" | "centimetres" => 1e-2,
        "mm" | "millimeters" | "millimetres" => 1e-3,
        _ => fallback.to_metres(),
    }
}

/// The channel indices of each (role, eye) of a stream.
struct Layout {
    at: HashMap<(Role, Eye), usize>,
}

impl Layout {
    fn of(s: &XdfStream) -> Layout {
        let mut at = HashMap::new();
        for (i, ch) in s.channels.iter().enumerate().take(s.channel_count) {
            if let Some(role) = Role::of(ch) {
                at.entry((role, eye_of(ch))).or_insert(i);
            }
        }
        Layout { at }
    }

    fn vector(&self, make: fn(usize) -> Role, eye: Eye) -> Option<[usize; 3]> {
        Some([
            *self.at.get(&(make(0), eye))?,
            *self.at.get(&(make(1), eye))?,
            *self.at.get(&(make(2), eye))?,
        ])
    }

    fn quaternion(&self) -> Option<[usize; 4]> {
        let q = |k| self.at.get(&(Role::HeadQ(k), Eye::Combined)).copied();
        Some([q(0)?, q(1)?, q(2)?, q(3)?])
    }

    fn has_gaze(&self) -> bool {
        [Eye::Combined, Eye::Left, Eye::Right]
            .iter()
            .any(|&e| self.vector(Role::Direction, e).is_some())
    }

    fn has_pose(&self) -> bool {
        self.vector(Role::Head, Eye::Combined).is_some() && self.quaternion().is_some()
    }
}

impl XdfFile {
    fn error(&self, message: String) -> GazeError {
        GazeError::Xdf {
            path: self.path.clone(),
            message,
        }
    }

    fn list(&self) -> String {
        if self.streams.is_empty() {
            return "no streams".into();
        }
        let all: Vec<String> = self.streams.iter().map(XdfStream::describe).collect();
        all.join("; ")
    }

    /// The stream named `name` (`--gaze-stream`, `--pose-stream`), or the only one `fits`.
    fn pick(
        &self,
        name: Option<&str>,
        flag: &str,
        what: &str,
        fits: &dyn Fn(&XdfStream) -> bool,
    ) -> Result<Option<&XdfStream>, GazeError> {
        let found: Vec<&XdfStream> = match name {
            Some(n) => self.streams.iter().filter(|s| s.name == n).collect(),
            None => self.streams.iter().filter(|s| fits(s)).collect(),
        };
        match (found.as_slice(), name) {
            ([one], _) => Ok(Some(one)),
            ([], Some(n)) => Err(self.error(format!(
                "{flag} {n:?}: no stream of that name; the file holds {}",
                self.list()
            ))),
            ([], None) => Ok(None),
            (many, _) => {
                let names: Vec<String> = many.iter().map(|s| s.describe()).collect();
                Err(self.error(format!(
                    "ambiguous {what}: {} streams fit ({}); pick one by name with {flag}",
                    many.len(),
                    names.join("; ")
                )))
            }
        }
    }
}

/// One eye's channels: the position channels with their metres per unit, if any, and the
/// direction channels.
type EyeChannels = (Option<([usize; 3], f64)>, [usize; 3]);

/// Metres per unit of channel `i` of `s` (`--units` when it has no meta-data).
fn metres_at(s: &XdfStream, i: usize, fallback: Units) -> f64 {
    s.channels
        .get(i)
        .map_or(fallback.to_metres(), |c| metres(c, fallback))
}

/// The channels of `s` for messages: `0 "Timestamp", 1 "GazeRayOriginX", ...`, or how many
/// there are when they have no labels.
fn channel_list(s: &XdfStream) -> String {
    let labelled = s.channels.iter().any(|c| !c.label.trim().is_empty());
    if !labelled {
        return format!(
            "its {} channels have no labels: select them by index, 0 to {}",
            s.channel_count,
            s.channel_count.saturating_sub(1)
        );
    }
    let all: Vec<String> = (0..s.channel_count)
        .map(|i| match s.channels.get(i) {
            Some(c) if !c.label.trim().is_empty() => format!("{i} {:?}", c.label),
            _ => format!("{i} (no label)"),
        })
        .collect();
    format!("its channels are {}", all.join(", "))
}

/// The index of the channel `r` names in `s`: an index below the channel count, or the label
/// of one channel (exact, else case-insensitive). The error message lists the channels.
fn channel_index(s: &XdfStream, r: &ChannelRef) -> Result<usize, String> {
    let found = match r {
        ChannelRef::Index(i) => Some(*i).filter(|&i| i < s.channel_count),
        ChannelRef::Label(l) => {
            let n = s.channel_count.min(s.channels.len());
            let chans = &s.channels[..n];
            chans.iter().position(|c| c.label == *l).or_else(|| {
                chans
                    .iter()
                    .position(|c| c.label.trim().eq_ignore_ascii_case(l.trim()))
            })
        }
    };
    found.ok_or_else(|| {
        let what = match r {
            ChannelRef::Index(i) => format!("no channel {i}"),
            ChannelRef::Label(l) => format!("no channel labelled {l:?}"),
        };
        format!("stream {} has {what}: {}", s.describe(), channel_list(s))
    })
}

/// The indices of the channels a profile key (`[xdf] direction`, ...) names in `s`.
fn channel_indices<const N: usize>(
    file: &XdfFile,
    s: &XdfStream,
    key: &str,
    refs: &[ChannelRef; N],
) -> Result<[usize; N], GazeError> {
    let mut out = [0; N];
    for (o, r) in out.iter_mut().zip(refs) {
        *o = channel_index(s, r).map_err(|m| file.error(format!("[xdf] {key}: {m}")))?;
    }
    Ok(out)
}

/// How the ray of a sample is built from its channels: one eye (or the combined ray), or the
/// cyclopean ray of both.
#[derive(Clone, Copy)]
enum Pick {
    One(EyeChannels),
    Both(EyeChannels, EyeChannels),
}

/// The channels of a gaze stream's rays and their validity.
struct GazeChannels {
    pick: Pick,
    /// Channels that must reach `--min-confidence`.
    confidence: Vec<usize>,
    /// 0/1 validity channels that must all be non-zero.
    valid: Vec<usize>,
}

/// The gaze stream's ray and validity channels: the profile's `[xdf] origin`, `direction` and
/// `valid` where given, else those recognised by type or label (with `--eye`).
fn gaze_channels(
    file: &XdfFile,
    s: &XdfStream,
    o: &ConvertOptions,
) -> Result<GazeChannels, GazeError> {
    let sel = o.xdf.as_ref();
    let layout = Layout::of(s);
    let explicit = match sel.map(|x| (&x.origin, &x.direction)) {
        Some((Some(_), None)) => {
            return Err(file.error(format!(
                "gaze stream {}: [xdf] origin is set but direction is not: give the direction channels too",
                s.describe()
            )))
        }
        Some((origin, Some(d))) => {
            let d = channel_indices(file, s, "direction", d)?;
            let p = match origin {
                Some(p) => {
                    let p = channel_indices(file, s, "origin", p)?;
                    Some((p, metres_at(s, p[0], o.units)))
                }
                None => None,
            };
            Some((p, d))
        }
        _ => None,
    };
    let eye_rays = |eye: Eye| -> Option<EyeChannels> {
        let d = layout.vector(Role::Direction, eye)?;
        let p = layout
            .vector(Role::Position, eye)
            .map(|p| (p, metres_at(s, p[0], o.units)));
        Some((p, d))
    };
    let missing = |what: &str| {
        file.error(format!(
            "gaze stream {}: no {what} channels (DirectionX/Y/Z with eye {what}); name them with [xdf] direction in a profile",
            s.describe()
        ))
    };
    // Explicit channels are one ray, whatever `--eye` says.
    let eye = match explicit {
        Some(_) => Eye::Combined,
        None => o.eye.unwrap_or(Eye::Combined),
    };
    let pick = match (explicit, eye) {
        (Some(e), _) => Pick::One(e),
        (None, Eye::Combined) => match (
            eye_rays(Eye::Combined),
            eye_rays(Eye::Left),
            eye_rays(Eye::Right),
        ) {
            (Some(c), _, _) => Pick::One(c),
            (None, Some(l), Some(r)) => Pick::Both(l, r),
            _ => return Err(missing("both")),
        },
        (None, Eye::Left) => Pick::One(eye_rays(Eye::Left).ok_or_else(|| missing("left"))?),
        (None, Eye::Right) => Pick::One(eye_rays(Eye::Right).ok_or_else(|| missing("right"))?),
    };
    // The channel of the eye read, else both eyes' when the cyclopean ray is built from them,
    // else the stream's combined one.
    let per_eye = |role: Role| -> Vec<usize> {
        let at = |e: Eye| layout.at.get(&(role, e)).copied();
        match (at(eye), &pick) {
            (Some(c), _) => vec![c],
            (None, Pick::Both(..)) => [at(Eye::Left), at(Eye::Right)]
                .into_iter()
                .flatten()
                .collect(),
            (None, Pick::One(_)) => at(Eye::Combined).into_iter().collect(),
        }
    };
    let valid = match sel.and_then(|x| x.valid.as_ref()) {
        Some(v) => vec![channel_indices(file, s, "valid", std::array::from_ref(v))?[0]],
        None => per_eye(Role::Valid),
    };
    Ok(GazeChannels {
        pick,
        confidence: per_eye(Role::Confidence),
        valid,
    })
}

/// A gaze stream's per-sample rays: `(valid, origin or eye offset, direction)` in metres,
/// with `--eye`, the validity channels and `--min-confidence` applied.
fn gaze_rays(
    file: &XdfFile,
    s: &XdfStream,
    o: &ConvertOptions,
) -> Result<Vec<(bool, DVec3, DVec3)>, GazeError> {
    if s.format == ChannelFormat::String {
        return Err(file.error(format!(
            "gaze stream {} holds strings, not numbers",
            s.describe()
        )));
    }
    let ch = gaze_channels(file, s, o)?;
    let v3 = |row: &[f64], i: [usize; 3]| DVec3::new(row[i[0]], row[i[1]], row[i[2]]);
    let ray = |row: &[f64], (p, d): EyeChannels| {
        let origin = p.map_or(DVec3::ZERO, |(p, m)| v3(row, p) * m);
        (o.mirror(origin), o.mirror(v3(row, d)))
    };
    let min_confidence = o.min_confidence;
    Ok((0..s.times.len())
        .map(|i| {
            let row = s.row(i);
            let (origin, direction) = match ch.pick {
                Pick::One(e) => ray(row, e),
                Pick::Both(l, r) => cyclopean(ray(row, l), ray(row, r)),
            };
            let confident =
                min_confidence.is_none_or(|min| ch.confidence.iter().all(|&c| row[c] >= min));
            let flagged = ch.valid.iter().all(|&v| row[v] != 0.0 && !row[v].is_nan());
            (confident && flagged, origin, direction)
        })
        .collect())
}

/// Checks that a stream's synced timestamps never decrease.
fn check_monotonic(file: &XdfFile, s: &XdfStream, times: &[f64]) -> Result<(), GazeError> {
    for (i, w) in times.windows(2).enumerate() {
        if !(w[0].is_finite() && w[1].is_finite()) || w[1] < w[0] {
            let resets = s.clock_segments().len() - 1;
            let why = if resets > 0 {
                format!(" (its clock was reset {resets} time(s), and the segments' clock offsets do not put them in order)")
            } else {
                String::new()
            };
            return Err(file.error(format!(
                "stream {}: the timestamp of sample {} ({} s) is earlier than that of sample {} ({} s): timestamps must not decrease{why}",
                s.describe(),
                i + 1,
                w[1],
                i,
                w[0]
            )));
        }
    }
    Ok(())
}

/// The head position and orientation (x, y, z, w) channels of a pose stream: the profile's
/// `[xdf] position` and `rotation` when given, else `HeadX/Y/Z` + `HeadQX..QW` or `PosX/Y/Z`
/// + `RotX..RotW` (found by label, so a W-first quaternion reads right).
fn pose_channels(
    file: &XdfFile,
    s: &XdfStream,
    o: &ConvertOptions,
) -> Result<([usize; 3], [usize; 4]), GazeError> {
    if let Some((p, q)) = explicit_pose(file, o)? {
        return Ok((
            channel_indices(file, s, "position", p)?,
            channel_indices(file, s, "rotation", q)?,
        ));
    }
    let layout = Layout::of(s);
    match (
        layout.vector(Role::Head, Eye::Combined),
        layout.quaternion(),
    ) {
        (Some(p), Some(q)) => Ok((p, q)),
        _ => Err(file.error(format!(
            "pose stream {}: needs HeadX/Y/Z and HeadQX/QY/QZ/QW (or PosX/Y/Z and RotX/Y/Z/W) channels, or [xdf] position and rotation; {}",
            s.describe(),
            channel_list(s)
        ))),
    }
}

/// A profile's head position (x, y, z) and orientation (x, y, z, w) channels.
type PoseRefs<'o> = (&'o [ChannelRef; 3], &'o [ChannelRef; 4]);

/// The profile's `[xdf] position` and `rotation`, which go together.
fn explicit_pose<'o>(
    file: &XdfFile,
    o: &'o ConvertOptions,
) -> Result<Option<PoseRefs<'o>>, GazeError> {
    match o.xdf.as_ref().map(|x| (&x.position, &x.rotation)) {
        Some((Some(p), Some(q))) => Ok(Some((p, q))),
        Some((Some(_), None)) | Some((None, Some(_))) => Err(file.error(
            "[xdf] position and rotation go together: give both head pose keys or neither".into(),
        )),
        _ => Ok(None),
    }
}

/// A pose stream's head poses (metres), invalid and non-finite ones left out.
fn pose_log(file: &XdfFile, s: &XdfStream, o: &ConvertOptions) -> Result<PoseLog, GazeError> {
    if s.format == ChannelFormat::String {
        return Err(file.error(format!("pose stream {} holds strings", s.describe())));
    }
    let (p, q) = pose_channels(file, s, o)?;
    let m = metres_at(s, p[0], o.units);
    let times = s.synced_times();
    check_monotonic(file, s, &times)?;
    let mut log = PoseLog {
        path: file.path.clone(),
        times: Vec::with_capacity(times.len()),
        positions: Vec::with_capacity(times.len()),
        rotations: Vec::with_capacity(times.len()),
    };
    for (i, &t) in times.iter().enumerate() {
        let row = s.row(i);
        let position = DVec3::new(row[p[0]], row[p[1]], row[p[2]]) * m;
        let rotation = DQuat::from_xyzw(row[q[0]], row[q[1]], row[q[2]], row[q[3]]);
        if position.is_finite() && rotation.is_finite() && rotation.length() > 1e-9 {
            log.times.push(t);
            log.positions.push(position);
            log.rotations.push(rotation);
        }
    }
    Ok(log)
}

/// The stimulus of each gaze sample from the marker streams: `<start> NAME` opens a trial of
/// stimulus NAME at its timestamp, `<end> NAME` closes it; samples in `[start, end)` show it.
fn stimuli_from_markers(
    file: &XdfFile,
    o: &ConvertOptions,
    gaze_times: &[f64],
    recording: &mut Recording,
) -> Result<(), GazeError> {
    let mut events: Vec<(f64, bool, String, String)> = Vec::new();
    for s in &file.streams {
        let markers = s.stream_type.eq_ignore_ascii_case("markers");
        if !markers || s.format != ChannelFormat::String {
            continue;
        }
        let times = s.synced_times();
        for (i, &t) in times.iter().enumerate() {
            let value = s.strings[i * s.channel_count].trim();
            let (token, name) = value.split_once(char::is_whitespace).unwrap_or((value, ""));
            let start = token == o.marker_start;
            if !(start || token == o.marker_end) {
                continue;
            }
            let name = name.trim();
            crate::recording::check_stimulus_name(name).map_err(|m| {
                file.error(format!(
                    "marker stream {}, marker {i} {value:?} at {t} s: {m}",
                    s.describe()
                ))
            })?;
            events.push((t, start, name.to_string(), s.describe()));
        }
    }
    events.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut trials: Vec<(f64, f64, String)> = Vec::new();
    let mut open: Option<(f64, String)> = None;
    for (t, start, name, stream) in events {
        match (start, open.take()) {
            (true, None) => open = Some((t, name)),
            (true, Some((_, current))) => {
                return Err(file.error(format!(
                    "marker stream {stream}: \"{} {name}\" at {t} s while stimulus {current:?} is still open (no \"{} {current}\" before it)",
                    o.marker_start, o.marker_end
                )))
            }
            (false, Some((t0, current))) if current == name => trials.push((t0, t, name)),
            (false, other) => {
                let state = match other {
                    Some((_, c)) => format!("stimulus {c:?} is open"),
                    None => "no stimulus is open".into(),
                };
                return Err(file.error(format!(
                    "marker stream {stream}: \"{} {name}\" at {t} s, but {state}",
                    o.marker_end
                )));
            }
        }
    }
    if let Some((t0, name)) = open {
        trials.push((t0, f64::INFINITY, name));
    }
    let mut lookup = HashMap::new();
    let ids: Vec<u32> = trials
        .iter()
        .map(|(_, _, n)| recording.stimulus_id(&mut lookup, n))
        .collect();
    for (sample, &t) in recording.samples.iter_mut().zip(gaze_times) {
        let k = trials.partition_point(|tr| tr.0 <= t);
        sample.stimulus = k
            .checked_sub(1)
            .filter(|&k| t < trials[k].1)
            .map(|k| ids[k]);
    }
    Ok(())
}

/// Reads an XDF file: the gaze stream (`[xdf] gaze_stream`, `--gaze-stream`, else the one stream
/// of type `Gaze` or with direction channels), its head pose (`[xdf] pose_stream`, else its own
/// pose channels, else `--pose-stream` or the one pose stream), clock offsets applied per clock
/// segment, the pose joined by timestamp, and the stimulus of each sample from the marker
/// streams. The notes give the gaze stream's measured rate, declared rates the timestamps
/// contradict and clock resets.
pub(crate) fn read(
    path: &Path,
    o: &ConvertOptions,
) -> Result<(Recording, Frame, Vec<String>), GazeError> {
    let file = XdfFile::load(path)?;
    let sel = o.xdf.as_ref();
    let mut notes = Vec::new();
    let is_gaze = |s: &XdfStream| {
        s.format != ChannelFormat::String
            && (s.stream_type.eq_ignore_ascii_case("gaze") || Layout::of(s).has_gaze())
    };
    let (gaze_name, gaze_flag) = match sel.and_then(|x| x.gaze_stream.as_deref()) {
        Some(n) => (Some(n), "[xdf] gaze_stream"),
        None => (o.gaze_stream.as_deref(), "--gaze-stream"),
    };
    let gaze = file
        .pick(gaze_name, gaze_flag, "gaze stream", &is_gaze)?
        .ok_or_else(|| {
            file.error(format!(
                "no gaze stream (type Gaze, or DirectionX/Y/Z channels); the file holds {}; name one with --gaze-stream, or with gaze_stream and direction in a profile's [xdf] section",
                file.list()
            ))
        })?;
    if gaze.format == ChannelFormat::String {
        return Err(file.error(format!(
            "gaze stream {} holds strings, not numbers",
            gaze.describe()
        )));
    }
    let explicit_direction = sel.is_some_and(|x| x.direction.is_some());
    if !explicit_direction && !Layout::of(gaze).has_gaze() {
        return Err(file.error(format!(
            "gaze stream {}: no DirectionX/Y/Z channels (by channel type or label); name them with [xdf] direction in a profile; {}",
            gaze.describe(),
            channel_list(gaze)
        )));
    }
    let frame = match (sel.and_then(|x| x.frame), o.source_frame) {
        (Some(f), _) => f,
        (None, Some(f)) => f.handedness(),
        (None, None) => {
            return Err(file.error(
                "--from xdf: the gaze meta-data does not fix the handedness: pass --source-frame openxr (right-handed) or unity (left-handed), or set frame in a profile's [xdf] section"
                    .into(),
            ))
        }
    };
    let eye_frame = match (sel.and_then(|x| x.space), o.eye_frame) {
        (Some(s), _) => s.into(),
        (None, Some(f)) => f,
        (None, None) => declared_frame(gaze).ok_or_else(|| {
            file.error(format!(
                "gaze stream {}: its channels do not say whether the rays are head-relative or in the world (coordinate_system): pass --eye-frame head|world, or set space in a profile's [xdf] section",
                gaze.describe()
            ))
        })?,
    };
    let times = gaze.synced_times();
    check_monotonic(&file, gaze, &times)?;
    rate_notes(gaze, &times, "gaze", true, &mut notes);
    reset_note(gaze, &mut notes);
    let rays = gaze_rays(&file, gaze, o)?;
    let subject = o.subject_name(path);
    // The stream holding the head pose: the profile's pose stream, else the gaze stream when
    // the profile names pose channels or the gaze stream has its own, else the pose stream.
    let pose_named = sel.and_then(|x| x.pose_stream.as_deref());
    let own_pose =
        pose_named.is_none() && (explicit_pose(&file, o)?.is_some() || Layout::of(gaze).has_pose());
    let pose_stream = || -> Result<&XdfStream, GazeError> {
        if own_pose {
            return Ok(gaze);
        }
        let (name, flag) = match pose_named {
            Some(n) => (Some(n), "[xdf] pose_stream"),
            None => (o.pose_stream.as_deref(), "--pose-stream"),
        };
        let fits = |s: &XdfStream| s.id != gaze.id && Layout::of(s).has_pose();
        file.pick(name, flag, "pose stream", &fits)?
            .ok_or_else(|| {
                file.error(format!(
                    "head-relative gaze needs a head pose: the gaze stream has no HeadX/Y/Z + HeadQX..QW (or PosX/Y/Z + RotX..RotW) channels and no other stream has them; the file holds {}; name one with --pose-stream, or with pose_stream, position and rotation in a profile's [xdf] section",
                    file.list()
                ))
            })
    };
    let mut recording = match eye_frame {
        EyeFrame::World => {
            // Pose keys that name channels are checked even though world rays need no pose.
            if explicit_pose(&file, o)?.is_some() {
                pose_channels(&file, pose_stream()?, o)?;
            }
            let rows = rays
                .into_iter()
                .map(|(valid, origin, direction)| {
                    (valid, SampleGaze::World(crate::Ray { origin, direction }))
                })
                .collect();
            one_subject(subject, &times, rows)
        }
        EyeFrame::Head => {
            let pose = pose_stream()?;
            let log = pose_log(&file, pose, o)?;
            if pose.id != gaze.id {
                check_overlap(&file, pose, &log, &times)?;
                rate_notes(pose, &pose.synced_times(), "pose", false, &mut notes);
                reset_note(pose, &mut notes);
            }
            let rows = joined_rows(o, &log, &times, rays);
            one_subject(subject, &times, rows)
        }
    };
    stimuli_from_markers(&file, o, &times, &mut recording)?;
    Ok((recording, frame, notes))
}

/// The frame the gaze stream's direction channels declare in `coordinate_system`, if any.
fn declared_frame(s: &XdfStream) -> Option<EyeFrame> {
    let declared: Vec<&str> = s
        .channels
        .iter()
        .filter(|c| matches!(Role::of(c), Some(Role::Direction(_))))
        .map(|c| c.coordinate_system.trim())
        .filter(|c| !c.is_empty())
        .collect();
    let all = |f: &dyn Fn(&str) -> bool| !declared.is_empty() && declared.iter().all(|c| f(c));
    let lower = |c: &str| c.to_ascii_lowercase();
    if all(&|c| lower(c).starts_with("world")) {
        Some(EyeFrame::World)
    } else if all(&|c| {
        ["head", "camera", "hmd", "local"]
            .iter()
            .any(|p| lower(c).starts_with(p))
    }) {
        Some(EyeFrame::Head)
    } else {
        None
    }
}

/// Errors unless the pose stream's time span overlaps the gaze stream's.
fn check_overlap(
    file: &XdfFile,
    pose: &XdfStream,
    log: &PoseLog,
    gaze: &[f64],
) -> Result<(), GazeError> {
    let (Some(&g0), Some(&g1)) = (gaze.first(), gaze.last()) else {
        return Ok(());
    };
    match (log.times.first(), log.times.last()) {
        (Some(&p0), Some(&p1)) if p0 <= g1 && p1 >= g0 => Ok(()),
        (Some(&p0), Some(&p1)) => Err(file.error(format!(
            "pose stream {} spans {p0} s to {p1} s, which does not overlap the gaze stream's {g0} s to {g1} s (after clock offsets)",
            pose.describe()
        ))),
        _ => Err(file.error(format!(
            "pose stream {} has no valid pose",
            pose.describe()
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::container::test_support::{stream, TOBII};
    use super::*;

    #[test]
    fn tobii_xr_labels_and_w_first_quaternions_are_recognised() {
        let gaze = Layout::of(&stream("g", &TOBII, 12));
        assert_eq!(gaze.vector(Role::Position, Eye::Combined), Some([3, 4, 5]));
        assert_eq!(gaze.vector(Role::Direction, Eye::Combined), Some([6, 7, 8]));
        assert_eq!(gaze.at.get(&(Role::Valid, Eye::Combined)), Some(&9));
        assert_eq!(gaze.at.len(), 7, "no other channel has a role");
        let pose = ["PosX", "PosY", "PosZ", "RotW", "RotX", "RotY", "RotZ"];
        let pose = Layout::of(&stream("p", &pose, 7));
        assert_eq!(pose.vector(Role::Head, Eye::Combined), Some([0, 1, 2]));
        assert_eq!(
            pose.quaternion(),
            Some([4, 5, 6, 3]),
            "x, y, z, w whatever the order"
        );
        // The Gaze meta-data names still win their own roles.
        assert_eq!(Role::parse("PositionX"), Some(Role::Position(0)));
        assert_eq!(Role::parse("HeadQW"), Some(Role::HeadQ(3)));
        assert_eq!(Role::parse("PosW"), None);
    }

    #[test]
    fn channels_are_selected_by_label_or_index_and_misses_list_the_channels() {
        let s = stream("Unity.TobiiGaze", &TOBII, 12);
        let label = |l: &str| ChannelRef::Label(l.into());
        assert_eq!(channel_index(&s, &label("GazeRayIsValid")), Ok(9));
        assert_eq!(channel_index(&s, &label("gazerayisvalid")), Ok(9));
        assert_eq!(channel_index(&s, &ChannelRef::Index(11)), Ok(11));
        let e = channel_index(&s, &label("Nope")).unwrap_err();
        assert!(
            e.contains("\"Unity.TobiiGaze\"")
                && e.contains("no channel labelled \"Nope\"")
                && e.contains("0 \"Timestamp\"")
                && e.contains("11 \"IsRightEyeBlinking\""),
            "{e}"
        );
        let e = channel_index(&s, &ChannelRef::Index(12)).unwrap_err();
        assert!(e.contains("no channel 12"), "{e}");
        // Unlabelled channels: by index only, and the message says how many there are.
        let eeg = stream("BioSemi", &[], 8);
        assert_eq!(channel_index(&eeg, &ChannelRef::Index(7)), Ok(7));
        let e = channel_index(&eeg, &label("Fz")).unwrap_err();
        assert!(
            e.contains("\"BioSemi\"") && e.contains("no labels") && e.contains("0 to 7"),
            "{e}"
        );
    }

    #[test]
    fn the_xdf_section_reads_labels_indices_space_and_frame() {
        let sel: XdfSelection = toml::from_str(
            r#"
            gaze_stream = "Unity.TobiiGaze"
            origin = ["GazeRayOriginX", "GazeRayOriginY", "GazeRayOriginZ"]
            direction = [6, 7, 8]
            valid = "GazeRayIsValid"
            rotation = ["RotX", "RotY", "RotZ", "RotW"]
            position = [0, 1, 2]
            space = "world"
            frame = "unity"
            "#,
        )
        .unwrap();
        assert_eq!(
            sel.direction.as_ref().map(|d| d[2].clone()),
            Some(ChannelRef::Index(8))
        );
        assert_eq!(sel.valid, Some(ChannelRef::Label("GazeRayIsValid".into())));
        assert_eq!(sel.space, Some(Space::World));
        assert_eq!(sel.frame, Some(Frame::UNITY));
        let custom: XdfSelection =
            toml::from_str("frame = { handedness = \"left\", up = \"+z\", forward = \"+x\" }")
                .unwrap();
        assert_eq!(custom.frame, Frame::preset("unreal"));
        for bad in [
            "origin = [-1, 0, 1]",
            "direction = [0, 1]",
            "space = \"screen\"",
            "gaze = \"x\"",
        ] {
            assert!(toml::from_str::<XdfSelection>(bad).is_err(), "{bad}");
        }
        let e = toml::from_str::<XdfSelection>("valid = -2")
            .unwrap_err()
            .to_string();
        assert!(e.contains("negative"), "{e}");
    }
}
