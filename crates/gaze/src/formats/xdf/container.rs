//! The XDF container (Extensible Data Format 1.0, the format of Lab Streaming Layer's
//! LabRecorder): chunks, stream headers, samples and clock offsets, read whole into streams,
//! with the clock correction per segment between resets. It knows nothing of gaze: the
//! conversion to a recording is the parent module's. The layout is in docs/formats.md ("XDF").

use std::collections::HashMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

use crate::GazeError;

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
pub(super) fn rate_notes(
    s: &XdfStream,
    times: &[f64],
    what: &str,
    always: bool,
    notes: &mut Vec<String>,
) {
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
pub(super) fn reset_note(s: &XdfStream, notes: &mut Vec<String>) {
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
    /// An XDF file's streams: name, type, channels by index and label, declared and measured rate.
    pub fn report(&self) -> String {
        let mut s = format!(
            "XDF file {}: {} streams\n",
            self.path.display(),
            self.streams.len()
        );
        for st in &self.streams {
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

/// Streams for the tests of this module and of the conversion: built in memory, no file.
#[cfg(test)]
pub(super) mod test_support {
    use super::{Channel, ChannelFormat, XdfStream};

    /// A numeric stream with these channel labels and no samples.
    pub fn stream(name: &str, labels: &[&str], count: usize) -> XdfStream {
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

    pub const TOBII: [&str; 12] = [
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
}

#[cfg(test)]
mod tests {
    use super::test_support::{stream, TOBII};
    use super::*;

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
