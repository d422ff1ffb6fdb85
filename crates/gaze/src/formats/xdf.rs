//! XDF files (Extensible Data Format 1.0, the format of Lab Streaming Layer's LabRecorder): a
//! small reader of the chunk layout, and the conversion of a gaze stream (XDF Gaze meta-data
//! convention), a head-pose stream and a marker stream to the canonical [`Recording`]. The
//! layout, the channel roles and the marker convention are in docs/formats.md ("XDF").

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3};

use super::{cyclopean, joined_rows, one_subject, ConvertOptions, Eye, EyeFrame, PoseLog};
use crate::{GazeError, Frame, Recording, SampleGaze, Units};

/// A log profile's `[xdf]` section: which streams to read and, for streams whose channels are
/// not labelled by the Gaze meta-data convention, which channel holds what.
#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct XdfSelection {
    /// The gaze stream's name (default: the only stream that looks like gaze).
    pub gaze_stream: Option<String>,
    /// The head-pose stream's name (default: the only other stream that looks like a pose).
    pub pose_stream: Option<String>,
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
}

impl XdfStream {
    /// `"NAME" (id N, type T)`, for messages.
    pub fn describe(&self) -> String {
        format!(
            "{:?} (id {}, type {:?}, {} channels, {} samples)",
            self.name,
            self.id,
            self.stream_type,
            self.channel_count,
            self.times.len()
        )
    }

    /// The clock correction `offset(t) = a + b t` from a least-squares line through the
    /// ClockOffset measurements (pyxdf's clock synchronisation without clock-reset detection,
    /// which fits robustly; both agree on clean offsets). One measurement gives a constant, none
    /// gives zero.
    pub fn clock_fit(&self) -> (f64, f64) {
        let n = self.clock_offsets.len() as f64;
        match self.clock_offsets.len() {
            0 => return (0.0, 0.0),
            1 => return (self.clock_offsets[0].1, 0.0),
            _ => {}
        }
        let mt = self.clock_offsets.iter().map(|o| o.0).sum::<f64>() / n;
        let mv = self.clock_offsets.iter().map(|o| o.1).sum::<f64>() / n;
        let (mut stt, mut stv) = (0.0, 0.0);
        for &(t, v) in &self.clock_offsets {
            stt += (t - mt) * (t - mt);
            stv += (t - mt) * (v - mv);
        }
        if stt <= 0.0 {
            return (mv, 0.0);
        }
        let b = stv / stt;
        (mv - b * mt, b)
    }

    /// The timestamps in the recording computer's clock: `t + a + b t` (see [`Self::clock_fit`]).
    pub fn synced_times(&self) -> Vec<f64> {
        let (a, b) = self.clock_fit();
        if a == 0.0 && b == 0.0 {
            return self.times.clone();
        }
        self.times.iter().map(|&t| t + (a + b * t)).collect()
    }

    /// The values of sample `i` (numeric streams).
    pub fn row(&self, i: usize) -> &[f64] {
        &self.values[i * self.channel_count..(i + 1) * self.channel_count]
    }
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
                        streams[k].clock_offsets.push((time, value));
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
/// reads, plus the head orientation quaternion `HeadQX..HeadQW`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Role {
    Direction(usize),
    Position(usize),
    Head(usize),
    HeadQ(usize),
    Confidence,
}

impl Role {
    fn of(channel: &Channel) -> Option<Role> {
        Role::parse(&channel.kind).or_else(|| Role::parse(&channel.label))
    }

    fn parse(s: &str) -> Option<Role> {
        let s = s.trim().to_ascii_lowercase();
        let axis = |rest: &str| match rest {
            "x" => Some(0),
            "y" => Some(1),
            "z" => Some(2),
            "w" => Some(3),
            _ => None,
        };
        if s == "confidence" {
            return Some(Role::Confidence);
        }
        for (prefix, make) in [
            ("headq", Role::HeadQ as fn(usize) -> Role),
            ("direction", Role::Direction),
            ("position", Role::Position),
            ("head", Role::Head),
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

/// A gaze stream's per-sample rays: `(valid, origin or eye offset, direction)` in metres,
/// with `--eye` and `--min-confidence` applied.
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
    let layout = Layout::of(s);
    let eye_rays = |eye: Eye| -> Option<EyeChannels> {
        let d = layout.vector(Role::Direction, eye)?;
        let p = layout
            .vector(Role::Position, eye)
            .map(|p| (p, metres(&s.channels[p[0]], o.units)));
        Some((p, d))
    };
    let combined = eye_rays(Eye::Combined);
    let (left, right) = (eye_rays(Eye::Left), eye_rays(Eye::Right));
    let v3 = |row: &[f64], i: [usize; 3]| DVec3::new(row[i[0]], row[i[1]], row[i[2]]);
    let ray = |row: &[f64], (p, d): EyeChannels| {
        let origin = p.map_or(DVec3::ZERO, |(p, m)| v3(row, p) * m);
        (o.mirror(origin), o.mirror(v3(row, d)))
    };
    enum Pick {
        One(EyeChannels),
        Both(EyeChannels, EyeChannels),
    }
    let missing = |what: &str| {
        file.error(format!(
            "gaze stream {}: no {what} channels (DirectionX/Y/Z with eye {what})",
            s.describe()
        ))
    };
    let eye = o.eye.unwrap_or(Eye::Combined);
    let pick = match eye {
        Eye::Combined => match (combined, left, right) {
            (Some(c), _, _) => Pick::One(c),
            (None, Some(l), Some(r)) => Pick::Both(l, r),
            _ => return Err(missing("both")),
        },
        Eye::Left => Pick::One(left.ok_or_else(|| missing("left"))?),
        Eye::Right => Pick::One(right.ok_or_else(|| missing("right"))?),
    };
    // The confidence of the eye read, else the stream's combined one; both eyes' when the
    // cyclopean ray is built from them.
    let conf = |e: Eye| layout.at.get(&(Role::Confidence, e)).copied();
    let confidence: Vec<usize> = match (conf(eye), &pick) {
        (Some(c), _) => vec![c],
        (None, Pick::Both(..)) => [conf(Eye::Left), conf(Eye::Right)]
            .into_iter()
            .flatten()
            .collect(),
        (None, Pick::One(_)) => conf(Eye::Combined).into_iter().collect(),
    };
    let min_confidence = o.min_confidence;
    Ok((0..s.times.len())
        .map(|i| {
            let row = s.row(i);
            let (origin, direction) = match pick {
                Pick::One(e) => ray(row, e),
                Pick::Both(l, r) => cyclopean(ray(row, l), ray(row, r)),
            };
            let valid = min_confidence.is_none_or(|min| confidence.iter().all(|&c| row[c] >= min));
            (valid, origin, direction)
        })
        .collect())
}

/// Checks that a stream's synced timestamps never decrease.
fn check_monotonic(file: &XdfFile, s: &XdfStream, times: &[f64]) -> Result<(), GazeError> {
    for (i, w) in times.windows(2).enumerate() {
        if !(w[0].is_finite() && w[1].is_finite()) || w[1] < w[0] {
            return Err(file.error(format!(
                "stream {}: the timestamp of sample {} ({} s) is earlier than that of sample {} ({} s): timestamps must not decrease",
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

/// A pose stream's head poses (metres), invalid and non-finite ones left out.
fn pose_log(file: &XdfFile, s: &XdfStream, o: &ConvertOptions) -> Result<PoseLog, GazeError> {
    let layout = Layout::of(s);
    let (Some(p), Some(q)) = (
        layout.vector(Role::Head, Eye::Combined),
        layout.quaternion(),
    ) else {
        return Err(file.error(format!(
            "pose stream {}: needs HeadX/Y/Z and HeadQX/QY/QZ/QW channels",
            s.describe()
        )));
    };
    if s.format == ChannelFormat::String {
        return Err(file.error(format!("pose stream {} holds strings", s.describe())));
    }
    let m = metres(&s.channels[p[0]], o.units);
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

/// Reads an XDF file: the gaze stream (`--gaze-stream`, else the one stream of type `Gaze` or
/// with DirectionX/Y/Z channels), its head pose (its own HeadX/Y/Z + HeadQX..QW channels, else
/// the pose stream), clock offsets applied, the pose joined by timestamp, and the stimulus of
/// each sample from the marker streams.
pub(crate) fn read(
    path: &Path,
    o: &ConvertOptions,
) -> Result<(Recording, Frame, Vec<String>), GazeError> {
    let file = XdfFile::load(path)?;
    let frame = o.source_frame.ok_or_else(|| {
        file.error(
            "--from xdf: the gaze meta-data does not fix the handedness: pass --source-frame openxr (right-handed) or unity (left-handed)"
                .into(),
        )
    })?;
    let is_gaze = |s: &XdfStream| {
        s.format != ChannelFormat::String
            && (s.stream_type.eq_ignore_ascii_case("gaze") || Layout::of(s).has_gaze())
    };
    let gaze = file
        .pick(
            o.gaze_stream.as_deref(),
            "--gaze-stream",
            "gaze stream",
            &is_gaze,
        )?
        .ok_or_else(|| {
            file.error(format!(
                "no gaze stream (type Gaze, or DirectionX/Y/Z channels); the file holds {}",
                file.list()
            ))
        })?;
    if !Layout::of(gaze).has_gaze() {
        return Err(file.error(format!(
            "gaze stream {}: no DirectionX/Y/Z channels (by channel type or label)",
            gaze.describe()
        )));
    }
    let eye_frame = match o.eye_frame {
        Some(f) => f,
        None => declared_frame(gaze).ok_or_else(|| {
            file.error(format!(
                "gaze stream {}: its channels do not say whether the rays are head-relative or in the world (coordinate_system): pass --eye-frame head|world",
                gaze.describe()
            ))
        })?,
    };
    let times = gaze.synced_times();
    check_monotonic(&file, gaze, &times)?;
    let rays = gaze_rays(&file, gaze, o)?;
    let subject = o.subject_name(path);
    let own = Layout::of(gaze);
    let mut recording = match eye_frame {
        EyeFrame::World => {
            let rows = rays
                .into_iter()
                .map(|(valid, origin, direction)| {
                    (valid, SampleGaze::World(crate::Ray { origin, direction }))
                })
                .collect();
            one_subject(subject, &times, rows)
        }
        EyeFrame::Head if own.has_pose() => {
            let log = pose_log(&file, gaze, o)?;
            let rows = joined_rows(o, &log, &times, rays);
            one_subject(subject, &times, rows)
        }
        EyeFrame::Head => {
            let fits = |s: &XdfStream| s.id != gaze.id && Layout::of(s).has_pose();
            let pose = file
                .pick(o.pose_stream.as_deref(), "--pose-stream", "pose stream", &fits)?
                .ok_or_else(|| {
                    file.error(format!(
                        "head-relative gaze needs a head pose: the gaze stream has no HeadX/Y/Z + HeadQX..QW channels and no other stream has them; the file holds {}",
                        file.list()
                    ))
                })?;
            let log = pose_log(&file, pose, o)?;
            check_overlap(&file, pose, &log, &times)?;
            let rows = joined_rows(o, &log, &times, rays);
            one_subject(subject, &times, rows)
        }
    };
    stimuli_from_markers(&file, o, &times, &mut recording)?;
    Ok((recording, frame.handedness(), Vec::new()))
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
