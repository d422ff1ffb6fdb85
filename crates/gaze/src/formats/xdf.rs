//! XDF files (Extensible Data Format 1.0, the format of Lab Streaming Layer's LabRecorder): a
//! small reader of the chunk layout, and the conversion of a gaze stream (XDF Gaze meta-data
//! convention), a head-pose stream and a marker stream to the canonical [`Recording`]. The
//! layout, the channel roles and the marker convention are in docs/formats.md ("XDF").

use std::collections::HashMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3};

use super::{cyclopean, joined_rows, one_subject, ConvertOptions, Eye, EyeFrame, PoseLog};
use crate::{Frame, GazeError, Recording, SampleGaze, Units};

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

/// The four bytes every XDF file starts with.
pub const MAGIC: &[u8; 4] = b"XDF:";

/// Chunk tags of XDF 1.0.
mod tag {
    pub const FILE_HEADER: u16 = 1;
    pub const STREAM_HEADER: u16 = 2;
    pub const SAMPLES: u16 = 3;
    pub const CLOCK_OFFSET: u16 = 4;
    pub const BOUNDARY: u16 = 5;
    pub const STREAM_FOOTER: u16 = 6;
}

/// The value type of a stream's channels (`channel_format`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelFormat {
    Float32,
    Double64,
    Int8,
    Int16,
    Int32,
    Int64,
    String,
}

impl ChannelFormat {
    fn parse(s: &str) -> Option<ChannelFormat> {
        Some(match s {
            "float32" => ChannelFormat::Float32,
            "double64" => ChannelFormat::Double64,
            "int8" => ChannelFormat::Int8,
            "int16" => ChannelFormat::Int16,
            "int32" => ChannelFormat::Int32,
            "int64" => ChannelFormat::Int64,
            "string" => ChannelFormat::String,
            _ => return None,
        })
    }

    /// Bytes per value of a numeric format.
    fn size(self) -> usize {
        match self {
            ChannelFormat::Int8 => 1,
            ChannelFormat::Int16 => 2,
            ChannelFormat::Float32 | ChannelFormat::Int32 => 4,
            ChannelFormat::Double64 | ChannelFormat::Int64 => 8,
            ChannelFormat::String => 0,
        }
    }
}

/// One channel's meta-data (`desc/channels/channel`): all optional, empty when absent.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Channel {
    pub label: String,
    /// The channel's `type` (Gaze meta-data: `DirectionX`, `PositionX`, `Confidence`, ...).
    pub kind: String,
    pub unit: String,
    /// `left`, `right` or `both`.
    pub eye: String,
    pub coordinate_system: String,
}

/// One stream of an XDF file, its samples in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct XdfStream {
    pub id: u32,
    pub name: String,
    pub stream_type: String,
    pub channel_count: usize,
    /// 0 for irregular streams (markers).
    pub nominal_srate: f64,
    pub format: ChannelFormat,
    pub channels: Vec<Channel>,
    /// Timestamps in the stream's own clock, as recorded or deduced (previous + 1 / srate).
    pub times: Vec<f64>,
    /// Numeric values as `f64`, sample-major (`times.len() * channel_count`).
    pub values: Vec<f64>,
    /// String values, sample-major, for `string` streams.
    pub strings: Vec<String>,
    /// `(collection time, offset)` of each ClockOffset chunk, in file order.
    pub clock_offsets: Vec<(f64, f64)>,
    /// Byte offset of the stream's header chunk (for error messages).
    pub header_offset: usize,
    /// The last timestamp read, from which the next omitted one is deduced.
    last_time: f64,
    /// How many samples had been read when each ClockOffset chunk came (file order), to place
    /// a clock reset among the samples.
    offset_samples: Vec<usize>,
}

/// One stretch of a stream's clock between resets (see [`XdfStream::clock_segments`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ClockSegment {
    /// Its ClockOffset measurements (indices into `clock_offsets`).
    pub offsets: Range<usize>,
    /// The samples its correction applies to (indices into `times`).
    pub samples: Range<usize>,
    /// `(a, b)` of `offset(t) = a + b t`, fitted to its measurements.
    pub fit: (f64, f64),
}

impl XdfStream {
    /// `"NAME" (id N, type T, C channels, R Hz, S samples)`, for messages.
    pub fn describe(&self) -> String {
        let rate = if self.nominal_srate > 0.0 {
            format!("{} Hz", self.nominal_srate)
        } else {
            "irregular rate".into()
        };
        format!(
            "{:?} (id {}, type {:?}, {} channel{}, {rate}, {} samples)",
            self.name,
            self.id,
            self.stream_type,
            self.channel_count,
            if self.channel_count == 1 { "" } else { "s" },
            self.times.len()
        )
    }

    /// The clock correction `offset(t) = a + b t` from a least-squares line through all the
    /// ClockOffset measurements, ignoring clock resets (see [`Self::clock_segments`], which
    /// [`Self::synced_times`] uses). One measurement gives a constant, none gives zero.
    pub fn clock_fit(&self) -> (f64, f64) {
        fit_line(&self.clock_offsets)
    }

    /// The stretches of the stream's clock between resets, as pyxdf's `handle_clock_resets`
    /// finds them ([`clock_resets`]), each with its own fitted line. A reset between two
    /// measurements is placed at the largest timestamp jump of the samples written between them
    /// (and the next measurement). One segment spans everything when the clock was never reset.
    pub fn clock_segments(&self) -> Vec<ClockSegment> {
        let n = self.times.len();
        let at = |k: usize| self.offset_samples.get(k).copied().unwrap_or(n).min(n);
        let resets = clock_resets(&self.clock_offsets);
        let mut out = Vec::with_capacity(resets.len() + 1);
        let (mut first_offset, mut first_sample) = (0, 0);
        for (j, &r) in resets.iter().enumerate() {
            let lo = at(r).max(first_sample);
            let mut hi = at(r + 2);
            if let Some(&next) = resets.get(j + 1) {
                hi = hi.min(at(next));
            }
            let step = |b: usize| (self.times[b] - self.times[b - 1]).abs();
            let jump = (lo.max(1)..=hi.min(n.saturating_sub(1)))
                .filter(|&b| step(b).is_finite())
                .max_by(|&x, &y| step(x).total_cmp(&step(y)));
            let b = jump.unwrap_or_else(|| at(r + 1).max(first_sample));
            let offsets = first_offset..r + 1;
            out.push(ClockSegment {
                fit: fit_line(&self.clock_offsets[offsets.clone()]),
                offsets,
                samples: first_sample..b,
            });
            first_offset = r + 1;
            first_sample = b;
        }
        let offsets = first_offset..self.clock_offsets.len();
        out.push(ClockSegment {
            fit: fit_line(&self.clock_offsets[offsets.clone()]),
            offsets,
            samples: first_sample..n,
        });
        out
    }

    /// The timestamps in the recording computer's clock: `t + a + b t` with the line of the
    /// clock segment each sample belongs to (see [`Self::clock_segments`]).
    pub fn synced_times(&self) -> Vec<f64> {
        let mut out = self.times.clone();
        for seg in self.clock_segments() {
            let (a, b) = seg.fit;
            if a == 0.0 && b == 0.0 {
                continue;
            }
            for t in &mut out[seg.samples] {
                *t += a + b * *t;
            }
        }
        out
    }

    /// The values of sample `i` (numeric streams).
    pub fn row(&self, i: usize) -> &[f64] {
        &self.values[i * self.channel_count..(i + 1) * self.channel_count]
    }
}

/// The least-squares line `offset(t) = a + b t` through `(t, offset)` measurements: a constant
/// for one (or for measurements all at one time), zero for none.
pub fn fit_line(offsets: &[(f64, f64)]) -> (f64, f64) {
    match offsets {
        [] => return (0.0, 0.0),
        [one] => return (one.1, 0.0),
        _ => {}
    }
    let n = offsets.len() as f64;
    let mt = offsets.iter().map(|o| o.0).sum::<f64>() / n;
    let mv = offsets.iter().map(|o| o.1).sum::<f64>() / n;
    let (mut stt, mut stv) = (0.0, 0.0);
    for &(t, v) in offsets {
        stt += (t - mt) * (t - mt);
        stv += (t - mt) * (v - mv);
    }
    if stt <= 0.0 {
        return (mv, 0.0);
    }
    let b = stv / stt;
    (mv - b * mt, b)
}

/// The median of `v` (the mean of the two middle values for an even count); `None` if empty.
fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    Some(if v.len().is_multiple_of(2) {
        (v[m - 1] + v[m]) / 2.0
    } else {
        v[m]
    })
}

/// The clock resets among ClockOffset measurements `(time, offset)`: each `k` such that the
/// clock was reset between measurements `k` and `k + 1`. As pyxdf's `handle_clock_resets`: the
/// collection time goes back, or jumps more than 5 s and 5 median absolute deviations past the
/// median interval, AND the offset jumps more than 1 s and 10 deviations past its median change.
pub fn clock_resets(offsets: &[(f64, f64)]) -> Vec<usize> {
    if offsets.len() < 2 {
        return Vec::new();
    }
    let dt: Vec<f64> = offsets.windows(2).map(|w| w[1].0 - w[0].0).collect();
    let dv: Vec<f64> = offsets
        .windows(2)
        .map(|w| (w[1].1 - w[0].1).abs())
        .collect();
    // A robust scale: the median absolute deviation from the median (plus an epsilon).
    let centre = |d: &[f64]| {
        let m = median(d.to_vec()).unwrap_or(0.0);
        let mad = median(d.iter().map(|x| (x - m).abs()).collect()).unwrap_or(0.0) + f64::EPSILON;
        (m, mad)
    };
    let (mt, madt) = centre(&dt);
    let (mv, madv) = centre(&dv);
    (0..dt.len())
        .filter(|&k| {
            let time = dt[k] < 0.0 || ((dt[k] - mt) / madt > 5.0 && dt[k] - mt > 5.0);
            let value = (dv[k] - mv) / madv > 10.0 && dv[k] - mv > 1.0;
            time && value
        })
        .collect()
}

/// The rate the timestamps step at, in Hz: 1 / the median of the positive steps; `None` for
/// fewer than two samples or no positive step.
pub fn measured_rate(times: &[f64]) -> Option<f64> {
    let steps: Vec<f64> = times
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    median(steps).map(|m| 1.0 / m)
}

/// Notes on a stream's rate: the measured one when `always`, and a declared `nominal_srate`
/// more than 10% off the measured one (the timestamps are used either way).
fn rate_notes(s: &XdfStream, times: &[f64], what: &str, always: bool, notes: &mut Vec<String>) {
    let measured = measured_rate(times);
    if always {
        let span = match (times.first(), times.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        };
        notes.push(match measured {
            Some(r) => format!(
                "{what} stream {:?}: {} samples over {span:.1} s, timestamps stepping at {r:.1} Hz (median step)",
                s.name,
                times.len()
            ),
            None => format!(
                "{what} stream {:?}: {} sample(s), too few to measure a rate",
                s.name,
                times.len()
            ),
        });
    }
    if let Some(r) = measured {
        let declared = s.nominal_srate;
        if declared > 0.0 && ((r - declared) / declared).abs() > 0.1 {
            notes.push(format!(
                "stream {:?} declares {declared} Hz but its timestamps step at {r:.1} Hz: the timestamps are used",
                s.name
            ));
        }
    }
}

/// A note on a stream whose clock was reset, if it was (the offsets are fitted per segment).
fn reset_note(s: &XdfStream, notes: &mut Vec<String>) {
    let segs = s.clock_segments();
    if segs.len() < 2 {
        return;
    }
    let at: Vec<String> = segs[1..]
        .iter()
        .map(|g| {
            let k = g.samples.start;
            match s.times.get(k) {
                Some(t) => format!("sample {k} ({t} s on its own clock)"),
                None => format!("sample {k}"),
            }
        })
        .collect();
    notes.push(format!(
        "stream {:?}: its clock was reset {} time(s), at {}: each segment's clock offsets are fitted apart (as pyxdf's handle_clock_resets does)",
        s.name,
        segs.len() - 1,
        at.join(", ")
    ));
}

/// An XDF file read whole.
#[derive(Debug, Clone, PartialEq)]
pub struct XdfFile {
    pub path: PathBuf,
    pub streams: Vec<XdfStream>,
}

/// A little-endian reader over the file's bytes that names the byte offset in its errors.
struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
    path: &'a Path,
}

impl<'a> Cursor<'a> {
    fn error(&self, at: usize, message: String) -> GazeError {
        GazeError::Xdf {
            path: self.path.to_path_buf(),
            message: format!("byte {at}: {message}"),
        }
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], GazeError> {
        let left = self.bytes.len() - self.pos;
        if n > left {
            return Err(self.error(
                self.pos,
                format!("truncated: {what} needs {n} bytes, but only {left} remain"),
            ));
        }
        let out = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(out)
    }

    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], GazeError> {
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N, what)?);
        Ok(out)
    }

    fn u32(&mut self, what: &str) -> Result<u32, GazeError> {
        self.array::<4>(what).map(u32::from_le_bytes)
    }

    fn f64(&mut self, what: &str) -> Result<f64, GazeError> {
        self.array::<8>(what).map(f64::from_le_bytes)
    }

    /// A variable-length integer: one byte giving its size (1, 4 or 8), then the value.
    fn varlen(&mut self, what: &str) -> Result<u64, GazeError> {
        let at = self.pos;
        match self.array::<1>(what)?[0] {
            1 => Ok(u64::from(self.array::<1>(what)?[0])),
            4 => Ok(u64::from(self.u32(what)?)),
            8 => self.array::<8>(what).map(u64::from_le_bytes),
            b => Err(self.error(
                at,
                format!("{what}: a variable-length integer must say it is 1, 4 or 8 bytes long, not {b}"),
            )),
        }
    }
}

impl XdfFile {
    pub fn load(path: &Path) -> Result<XdfFile, GazeError> {
        let bytes = std::fs::read(path).map_err(|source| GazeError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        XdfFile::read(&bytes, path)
    }

    /// Parses a whole file: the magic, a FileHeader chunk first, then stream headers, samples,
    /// clock offsets, boundaries and footers in any order (unknown chunk tags are skipped, as the
    /// specification asks). Any malformed or truncated chunk is an error naming its byte offset.
    pub fn read(bytes: &[u8], path: &Path) -> Result<XdfFile, GazeError> {
        let mut c = Cursor {
            bytes,
            pos: 0,
            path,
        };
        if bytes.get(..4) != Some(MAGIC.as_slice()) {
            let start = String::from_utf8_lossy(&bytes[..bytes.len().min(4)]).into_owned();
            return Err(c.error(
                0,
                format!("not an XDF file: it starts with {start:?}, not the magic \"XDF:\""),
            ));
        }
        c.pos = 4;
        let mut streams: Vec<XdfStream> = Vec::new();
        let mut by_id: HashMap<u32, usize> = HashMap::new();
        let mut first = true;
        while c.pos < bytes.len() {
            let start = c.pos;
            let len = c.varlen("chunk length")?;
            let len = usize::try_from(len).unwrap_or(usize::MAX);
            if len < 2 {
                return Err(c.error(
                    start,
                    format!("chunk length {len} is shorter than its 2-byte tag"),
                ));
            }
            let content = c.take(len, "chunk")?;
            let tag = u16::from_le_bytes([content[0], content[1]]);
            let end = c.pos;
            // Reads of the body stay inside the chunk.
            let mut body = Cursor {
                bytes: &bytes[..end],
                pos: end - len + 2,
                path,
            };
            if first && tag != tag::FILE_HEADER {
                return Err(c.error(
                    start,
                    format!("the first chunk must be the FileHeader (tag 1), found tag {tag}"),
                ));
            }
            first = false;
            match tag {
                tag::FILE_HEADER => {
                    let xml = xml_text(&body, end, "FileHeader")?;
                    check_file_header(&body, start, &xml)?;
                }
                tag::STREAM_HEADER => {
                    let id = body.u32("stream id")?;
                    let xml = xml_text(&body, end, "StreamHeader")?;
                    if by_id.contains_key(&id) {
                        return Err(
                            c.error(start, format!("a second StreamHeader for stream id {id}"))
                        );
                    }
                    let stream = stream_header(&body, start, id, &xml)?;
                    by_id.insert(id, streams.len());
                    streams.push(stream);
                }
                tag::SAMPLES => {
                    let id = body.u32("stream id")?;
                    let Some(&k) = by_id.get(&id) else {
                        return Err(c.error(
                            start,
                            format!("Samples chunk of stream id {id}, which has no StreamHeader before it"),
                        ));
                    };
                    read_samples(&mut body, &mut streams[k])?;
                    if body.pos != end {
                        return Err(c.error(
                            body.pos,
                            format!(
                                "Samples chunk of stream id {id} (at byte {start}) has {} bytes left over after its samples",
                                end - body.pos
                            ),
                        ));
                    }
                }
                tag::CLOCK_OFFSET => {
                    let id = body.u32("stream id")?;
                    let time = body.f64("clock offset collection time")?;
                    let value = body.f64("clock offset value")?;
                    let Some(&k) = by_id.get(&id) else {
                        return Err(c.error(
                            start,
                            format!("ClockOffset chunk of stream id {id}, which has no StreamHeader before it"),
                        ));
                    };
                    if time.is_finite() && value.is_finite() {
                        let s = &mut streams[k];
                        s.clock_offsets.push((time, value));
                        s.offset_samples.push(s.times.len());
                    }
                }
                tag::BOUNDARY | tag::STREAM_FOOTER => {}
                _ => {}
            }
        }
        if first {
            return Err(c.error(4, "no chunks after the magic: the file is empty".into()));
        }
        Ok(XdfFile {
            path: path.to_path_buf(),
            streams,
        })
    }
}

/// The XML text of a header chunk, from the cursor to the chunk's end.
fn xml_text(body: &Cursor, end: usize, what: &str) -> Result<String, GazeError> {
    std::str::from_utf8(&body.bytes[body.pos..end])
        .map(str::to_string)
        .map_err(|e| body.error(body.pos, format!("{what} XML is not UTF-8: {e}")))
}

fn parse_xml<'x>(
    body: &Cursor,
    at: usize,
    what: &str,
    xml: &'x str,
) -> Result<roxmltree::Document<'x>, GazeError> {
    roxmltree::Document::parse(xml)
        .map_err(|e| body.error(at, format!("{what} chunk: malformed XML: {e}")))
}

fn check_file_header(body: &Cursor, at: usize, xml: &str) -> Result<(), GazeError> {
    let doc = parse_xml(body, at, "FileHeader", xml)?;
    let version = child_text(doc.root_element(), "version");
    match version.as_deref() {
        None | Some("1.0") | Some("1") => Ok(()),
        Some(v) => Err(body.error(at, format!("XDF version {v:?}: only 1.0 is known"))),
    }
}

/// The trimmed text of `node`'s first child element called `name`.
fn child_text(node: roxmltree::Node, name: &str) -> Option<String> {
    node.children()
        .find(|n| n.has_tag_name(name))
        .map(|n| n.text().unwrap_or("").trim().to_string())
}

fn stream_header(body: &Cursor, at: usize, id: u32, xml: &str) -> Result<XdfStream, GazeError> {
    let doc = parse_xml(body, at, "StreamHeader", xml)?;
    let info = doc.root_element();
    let field = |name: &str| -> Result<String, GazeError> {
        child_text(info, name)
            .ok_or_else(|| body.error(at, format!("StreamHeader of stream id {id}: no <{name}>")))
    };
    let bad = |name: &str, value: &str| {
        body.error(
            at,
            format!("StreamHeader of stream id {id}: cannot read <{name}> {value:?}"),
        )
    };
    let count = field("channel_count")?;
    let channel_count: usize = count
        .parse()
        .ok()
        .filter(|&n| n > 0)
        .ok_or_else(|| bad("channel_count", &count))?;
    let srate = field("nominal_srate")?;
    let nominal_srate: f64 = srate
        .parse()
        .ok()
        .filter(|r: &f64| r.is_finite() && *r >= 0.0)
        .ok_or_else(|| bad("nominal_srate", &srate))?;
    let fmt = field("channel_format")?;
    let format = ChannelFormat::parse(&fmt).ok_or_else(|| bad("channel_format", &fmt))?;
    let channels = info
        .children()
        .find(|n| n.has_tag_name("desc"))
        .and_then(|d| d.children().find(|n| n.has_tag_name("channels")))
        .map(|chs| {
            chs.children()
                .filter(|n| n.has_tag_name("channel"))
                .map(|ch| {
                    let t = |name: &str| child_text(ch, name).unwrap_or_default();
                    Channel {
                        label: t("label"),
                        kind: t("type"),
                        unit: t("unit"),
                        eye: t("eye"),
                        coordinate_system: t("coordinate_system"),
                    }
                })
                .collect()
        })
        .unwrap_or_default();
    Ok(XdfStream {
        id,
        name: child_text(info, "name").unwrap_or_default(),
        stream_type: child_text(info, "type").unwrap_or_default(),
        channel_count,
        nominal_srate,
        format,
        channels,
        times: Vec::new(),
        values: Vec::new(),
        strings: Vec::new(),
        clock_offsets: Vec::new(),
        header_offset: at,
        last_time: 0.0,
        offset_samples: Vec::new(),
    })
}

/// The samples of one Samples chunk: a count, then per sample an optional timestamp (0 or 8
/// bytes flagged by a byte; an omitted one is the previous plus 1 / nominal_srate, as pyxdf
/// deduces it) and the channel values.
fn read_samples(c: &mut Cursor, s: &mut XdfStream) -> Result<(), GazeError> {
    let n = c.varlen("sample count")?;
    let left = c.bytes.len() - c.pos;
    // Each sample takes at least one byte (its timestamp flag): a larger count is corrupt.
    if n > left as u64 {
        return Err(c.error(
            c.pos,
            format!(
                "stream id {}: the chunk says {n} samples but holds only {left} bytes",
                s.id
            ),
        ));
    }
    let n = n as usize;
    let step = if s.nominal_srate > 0.0 {
        1.0 / s.nominal_srate
    } else {
        0.0
    };
    s.times.reserve(n);
    let width = s.format.size() * s.channel_count;
    for _ in 0..n {
        let at = c.pos;
        let t = match c.array::<1>("timestamp flag")?[0] {
            0 => s.last_time + step,
            8 => c.f64("timestamp")?,
            b => {
                return Err(c.error(
                    at,
                    format!(
                        "stream id {}: a sample's timestamp is 0 or 8 bytes long, not {b}",
                        s.id
                    ),
                ))
            }
        };
        s.last_time = t;
        s.times.push(t);
        if s.format == ChannelFormat::String {
            for _ in 0..s.channel_count {
                let len = c.varlen("string length")?;
                let raw = c.take(usize::try_from(len).unwrap_or(usize::MAX), "string value")?;
                s.strings.push(String::from_utf8_lossy(raw).into_owned());
            }
            continue;
        }
        let raw = c.take(width, "sample values")?;
        let size = s.format.size();
        s.values
            .extend(raw.chunks_exact(size).map(|b| match s.format {
                ChannelFormat::Float32 => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                ChannelFormat::Double64 => {
                    f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])
                }
                ChannelFormat::Int8 => f64::from(b[0] as i8),
                ChannelFormat::Int16 => f64::from(i16::from_le_bytes([b[0], b[1]])),
                ChannelFormat::Int32 => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                ChannelFormat::Int64 => {
                    i64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f64
                }
                ChannelFormat::String => f64::NAN,
            }));
    }
    Ok(())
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
    use super::*;

    /// A numeric stream with these channel labels and no samples.
    fn stream(name: &str, labels: &[&str], count: usize) -> XdfStream {
        XdfStream {
            id: 1,
            name: name.into(),
            stream_type: "Gaze".into(),
            channel_count: count,
            nominal_srate: 20.0,
            format: ChannelFormat::Float32,
            channels: labels
                .iter()
                .map(|l| Channel {
                    label: l.to_string(),
                    ..Channel::default()
                })
                .collect(),
            times: Vec::new(),
            values: Vec::new(),
            strings: Vec::new(),
            clock_offsets: Vec::new(),
            header_offset: 0,
            last_time: 0.0,
            offset_samples: Vec::new(),
        }
    }

    const TOBII: [&str; 12] = [
        "Timestamp",
        "ConvergenceDistance",
        "ConvergenceDistanceIsValid",
        "GazeRayOriginX",
        "GazeRayOriginY",
        "GazeRayOriginZ",
        "GazeRayDirectionX",
        "GazeRayDirectionY",
        "GazeRayDirectionZ",
        "GazeRayIsValid",
        "IsLeftEyeBlinking",
        "IsRightEyeBlinking",
    ];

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

    #[test]
    fn the_rate_is_the_median_step() {
        let mut t: Vec<f64> = (0..100).map(|i| 10.0 + i as f64 / 72.0).collect();
        // A pause and a repeated timestamp do not move the median.
        t[50..].iter_mut().for_each(|x| *x += 3.0);
        t.insert(10, t[10]);
        let r = measured_rate(&t).unwrap();
        assert!((r - 72.0).abs() < 1e-6, "{r}");
        assert_eq!(measured_rate(&[1.0]), None);
        assert_eq!(measured_rate(&[1.0, 1.0]), None);
        let mut s = stream("Unity.TobiiGaze", &TOBII, 12);
        let mut notes = Vec::new();
        rate_notes(&s, &t, "gaze", true, &mut notes);
        assert_eq!(notes.len(), 2, "{notes:?}");
        assert!(notes[0].contains("101 samples") && notes[0].contains("72.0 Hz"));
        assert_eq!(
            notes[1],
            "stream \"Unity.TobiiGaze\" declares 20 Hz but its timestamps step at 72.0 Hz: the timestamps are used"
        );
        // Within 10% of the declared rate: no second note.
        s.nominal_srate = 70.0;
        notes.clear();
        rate_notes(&s, &t, "gaze", true, &mut notes);
        assert_eq!(notes.len(), 1, "{notes:?}");
    }

    #[test]
    fn clock_resets_split_the_offsets_and_the_samples() {
        // Offsets every 5 s on a stream clock near 1000 s, then the clock restarts near 0 s
        // with another offset: one reset, between measurements 3 and 4.
        let mut offsets: Vec<(f64, f64)> = (0..4)
            .map(|k| (1000.0 + 5.0 * k as f64, -900.0 + 1e-4 * k as f64))
            .collect();
        offsets.extend((0..5).map(|k| (2.0 + 5.0 * k as f64, 300.0 - 1e-4 * k as f64)));
        assert_eq!(clock_resets(&offsets), vec![3]);
        // Drift and jitter alone are no reset; nor is a late measurement with the same offset.
        let mut calm: Vec<(f64, f64)> = (0..20)
            .map(|k| (5.0 * k as f64, 0.25 + 1e-3 * (k % 3) as f64))
            .collect();
        calm[10].0 += 30.0;
        assert!(clock_resets(&calm).is_empty());
        assert!(clock_resets(&offsets[..1]).is_empty());

        // Samples at 10 Hz: 1000..1017.9 s, then 0..24.9 s; offsets written every 50 samples.
        let mut s = stream("g", &[], 1);
        s.times = (0..180).map(|i| 1000.0 + 0.1 * i as f64).collect();
        s.times.extend((0..250).map(|i| 0.1 * i as f64));
        s.values = vec![0.0; s.times.len()];
        s.clock_offsets = offsets;
        s.offset_samples = vec![0, 50, 100, 150, 200, 250, 300, 350, 400];
        let segs = s.clock_segments();
        assert_eq!(segs.len(), 2);
        assert_eq!(
            (segs[0].offsets.clone(), segs[0].samples.clone()),
            (0..4, 0..180)
        );
        assert_eq!(
            (segs[1].offsets.clone(), segs[1].samples.clone()),
            (4..9, 180..430)
        );
        let synced = s.synced_times();
        assert!((synced[0] - 100.0).abs() < 1e-3 && (synced[180] - 300.0).abs() < 1e-3);
        assert!(synced.windows(2).all(|w| w[1] > w[0]));
        let mut notes = Vec::new();
        reset_note(&s, &mut notes);
        assert!(
            notes[0].contains("reset 1 time") && notes[0].contains("sample 180"),
            "{notes:?}"
        );
        // Without resets, one segment with the whole line (the former clock_fit).
        s.clock_offsets.truncate(4);
        assert_eq!(s.clock_segments().len(), 1);
        assert_eq!(s.clock_segments()[0].fit, s.clock_fit());
    }
}
