//! A writer of XDF 1.0 files from the specification (magic `XDF:`, chunks of
//! `[NumLengthBytes][Length][Tag][Content]`), to make test fixtures and benchmark inputs.
//! Shared by the gaze tests, the CLI tests and the `xdf_session` example.

#![allow(dead_code)] // each user takes its own subset

/// The channels of one eye's ray (Gaze meta-data types).
pub const EYE_LABELS: [&str; 6] = [
    "PositionX",
    "PositionY",
    "PositionZ",
    "DirectionX",
    "DirectionY",
    "DirectionZ",
];

/// The channels of a head pose: position and orientation quaternion.
pub const POSE_LABELS: [&str; 7] = [
    "HeadX", "HeadY", "HeadZ", "HeadQX", "HeadQY", "HeadQZ", "HeadQW",
];

/// One channel's meta-data: label, type, unit, eye.
#[derive(Debug, Clone, Copy)]
pub struct Ch<'a> {
    pub label: &'a str,
    pub kind: &'a str,
    pub unit: &'a str,
    pub eye: &'a str,
}

/// A channel whose label is also its type, with a unit and an eye.
pub fn ch<'a>(label: &'a str, unit: &'a str, eye: &'a str) -> Ch<'a> {
    Ch {
        label,
        kind: label,
        unit,
        eye,
    }
}

/// The StreamHeader XML of a stream; `coordinate_system` is written on every channel when set.
pub fn header_xml(
    name: &str,
    stream_type: &str,
    format: &str,
    srate: f64,
    channels: &[Ch],
    coordinate_system: Option<&str>,
) -> String {
    let mut x = format!(
        "<?xml version=\"1.0\"?><info><name>{name}</name><type>{stream_type}</type><channel_count>{}</channel_count><nominal_srate>{srate}</nominal_srate><channel_format>{format}</channel_format><source_id>test</source_id><desc><channels>",
        channels.len().max(1)
    );
    for c in channels {
        x += &format!(
            "<channel><label>{}</label><type>{}</type><unit>{}</unit><eye>{}</eye>",
            c.label, c.kind, c.unit, c.eye
        );
        if let Some(cs) = coordinate_system {
            x += &format!("<coordinate_system>{cs}</coordinate_system>");
        }
        x += "</channel>";
    }
    x + "</channels></desc></info>"
}

/// A numeric sample value in one of XDF's channel formats.
fn put_value(out: &mut Vec<u8>, format: &str, v: f64) {
    match format {
        "double64" => out.extend(v.to_le_bytes()),
        "float32" => out.extend((v as f32).to_le_bytes()),
        "int8" => out.extend((v as i8).to_le_bytes()),
        "int16" => out.extend((v as i16).to_le_bytes()),
        "int32" => out.extend((v as i32).to_le_bytes()),
        "int64" => out.extend((v as i64).to_le_bytes()),
        other => panic!("not a numeric format: {other}"),
    }
}

/// A variable-length integer in `width` bytes (1, 4 or 8), or the smallest that holds `n`.
pub fn varlen(out: &mut Vec<u8>, n: u64, width: Option<u8>) {
    let w = width.unwrap_or(if n < 256 {
        1
    } else if n <= u64::from(u32::MAX) {
        4
    } else {
        8
    });
    out.push(w);
    match w {
        1 => out.push(n as u8),
        4 => out.extend((n as u32).to_le_bytes()),
        _ => out.extend(n.to_le_bytes()),
    }
}

/// An XDF file being written.
pub struct XdfWriter {
    pub bytes: Vec<u8>,
    /// Width of every chunk's length field (None: the smallest).
    pub length_width: Option<u8>,
}

impl Default for XdfWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl XdfWriter {
    /// The magic and the FileHeader chunk.
    pub fn new() -> XdfWriter {
        let mut w = XdfWriter {
            bytes: b"XDF:".to_vec(),
            length_width: None,
        };
        w.chunk(
            1,
            b"<?xml version=\"1.0\"?><info><version>1.0</version></info>",
        );
        w
    }

    /// One chunk: `[NumLengthBytes][Length = 2 + content][Tag u16][Content]`.
    pub fn chunk(&mut self, tag: u16, content: &[u8]) {
        varlen(&mut self.bytes, 2 + content.len() as u64, self.length_width);
        self.bytes.extend(tag.to_le_bytes());
        self.bytes.extend(content);
    }

    pub fn stream_header(&mut self, id: u32, xml: &str) {
        let mut c = id.to_le_bytes().to_vec();
        c.extend(xml.as_bytes());
        self.chunk(2, &c);
    }

    /// A Samples chunk of numeric rows; a `None` timestamp is omitted (deduced by readers).
    pub fn samples(&mut self, id: u32, format: &str, rows: &[(Option<f64>, Vec<f64>)]) {
        self.sample_chunk(id, rows, |c, values| {
            for &v in values {
                put_value(c, format, v);
            }
        });
    }

    /// A Samples chunk of string rows.
    pub fn string_samples(&mut self, id: u32, rows: &[(Option<f64>, Vec<&str>)]) {
        self.sample_chunk(id, rows, |c, values| {
            for v in values {
                varlen(c, v.len() as u64, None);
                c.extend(v.as_bytes());
            }
        });
    }

    /// `[StreamId][NumSamples]` then per sample `[TimeStampBytes 0|8][TimeStamp][values]`.
    fn sample_chunk<V>(
        &mut self,
        id: u32,
        rows: &[(Option<f64>, V)],
        put: impl Fn(&mut Vec<u8>, &V),
    ) {
        let mut c = id.to_le_bytes().to_vec();
        varlen(&mut c, rows.len() as u64, None);
        for (t, values) in rows {
            match t {
                Some(t) => {
                    c.push(8);
                    c.extend(t.to_le_bytes());
                }
                None => c.push(0),
            }
            put(&mut c, values);
        }
        self.chunk(3, &c);
    }

    /// A ClockOffset chunk: the offset measured at `time` (stream clock).
    pub fn clock_offset(&mut self, id: u32, time: f64, offset: f64) {
        let mut c = id.to_le_bytes().to_vec();
        c.extend(time.to_le_bytes());
        c.extend(offset.to_le_bytes());
        self.chunk(4, &c);
    }

    /// A Boundary chunk (its fixed 16-byte signature).
    pub fn boundary(&mut self) {
        self.chunk(
            5,
            &[
                0x43, 0xA5, 0x46, 0xDC, 0xCB, 0xF5, 0x41, 0x0F, 0xB3, 0x0E, 0xD5, 0x46, 0x73, 0x83,
                0xCB, 0xE4,
            ],
        );
    }

    pub fn stream_footer(&mut self, id: u32, sample_count: usize) {
        let mut c = id.to_le_bytes().to_vec();
        c.extend(
            format!(
                "<?xml version=\"1.0\"?><info><sample_count>{sample_count}</sample_count></info>"
            )
            .as_bytes(),
        );
        self.chunk(6, &c);
    }
}

/// One head-form sample: time, head pose `[x, y, z, qx, qy, qz, qw]`, eye offset, gaze.
pub type HeadRow = (f64, [f64; 7], [f64; 3], [f64; 3]);

/// The gaze-and-pose layout of a canonical head-form recording: a gaze stream (PositionX/Y/Z =
/// eye offset in the head, DirectionX/Y/Z = gaze in the head, eye both) and a pose stream
/// (HeadX/Y/Z, HeadQX..QW), both `double64` with every timestamp written, in the head frame.
pub fn head_form_xdf(rows: &[HeadRow], srate: f64) -> Vec<u8> {
    let mut w = XdfWriter::new();
    let gaze_ch: Vec<Ch> = EYE_LABELS
        .iter()
        .map(|l| ch(l, if l.starts_with("Pos") { "m" } else { "" }, "both"))
        .collect();
    let pose_ch: Vec<Ch> = POSE_LABELS.iter().map(|l| ch(l, "m", "")).collect();
    w.stream_header(
        1,
        &header_xml("gaze", "Gaze", "double64", srate, &gaze_ch, Some("head")),
    );
    w.stream_header(
        2,
        &header_xml("hmd", "Pose", "double64", srate, &pose_ch, None),
    );
    for chunk in rows.chunks(500) {
        let gaze: Vec<(Option<f64>, Vec<f64>)> = chunk
            .iter()
            .map(|(t, _, e, g)| (Some(*t), vec![e[0], e[1], e[2], g[0], g[1], g[2]]))
            .collect();
        let pose: Vec<(Option<f64>, Vec<f64>)> = chunk
            .iter()
            .map(|(t, p, _, _)| (Some(*t), p.to_vec()))
            .collect();
        w.samples(1, "double64", &gaze);
        w.samples(2, "double64", &pose);
    }
    w.stream_footer(1, rows.len());
    w.stream_footer(2, rows.len());
    w.bytes
}

/// The head-form rows of a canonical recording, one list per subject; `None` for a recording
/// in world-ray form.
pub fn head_rows(recording: &meshgaze_gaze::Recording) -> Option<Vec<Vec<HeadRow>>> {
    let mut out = vec![Vec::new(); recording.subjects.len()];
    for s in &recording.samples {
        let row = match s.gaze {
            meshgaze_gaze::SampleGaze::Head {
                head_position: p,
                head_rotation: q,
                eye_offset,
                gaze,
            } => (
                s.t,
                [p.x, p.y, p.z, q.x, q.y, q.z, q.w],
                eye_offset.to_array(),
                gaze.to_array(),
            ),
            meshgaze_gaze::SampleGaze::World(_) => return None,
        };
        out[s.subject as usize].push(row);
    }
    Some(out)
}
