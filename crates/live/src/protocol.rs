//! The wire protocol of `meshgaze live` (docs/formats.md, "Live wire protocol"): each UDP
//! datagram or WebSocket message is either text, canonical CSV rows as `meshgaze convert`
//! writes them (a header line sets the columns of its sender), or one binary sample record
//! (little-endian, magic `MGZS`, version 1).

use std::path::Path;

use glam::{DQuat, DVec3};
use meshgaze_gaze::{GazeSample, Ray, Recording, SampleGaze};

/// The largest message accepted, in bytes; longer ones are malformed (`oversized`).
pub const MAX_MESSAGE: usize = 16 * 1024;

/// The first four bytes of a binary sample record.
pub const MAGIC: [u8; 4] = *b"MGZS";
/// The version of the binary record this server reads.
pub const VERSION: u8 = 1;
/// Bytes of a binary record before the subject and stimulus names.
pub const FIXED_LEN: usize = 134;

/// Flag bits of a binary record (byte 5).
pub const FLAG_VALID: u8 = 1;
pub const FLAG_MODEL_YAW: u8 = 2;
pub const FLAG_WORLD_RAY: u8 = 4;

/// The header assumed for CSV rows from a sender that sent none: the head-pose form with every
/// optional column, as `meshgaze convert` writes it.
pub const DEFAULT_HEADER: &str = "subject,t,head_x,head_y,head_z,head_qx,head_qy,head_qz,head_qw,eye_x,eye_y,eye_z,gaze_x,gaze_y,gaze_z,valid,model_yaw_deg,stimulus";

/// One sample off the wire, before it is given its subject's index.
#[derive(Debug, Clone, PartialEq)]
pub struct WireSample {
    pub subject: String,
    /// The stimulus shown, if the sender names one.
    pub stimulus: Option<String>,
    /// The sender's own counter (binary records only): gaps and repeats are counted, the
    /// sample's index is its arrival order.
    pub sequence: Option<u32>,
    pub t: f64,
    pub valid: bool,
    pub gaze: SampleGaze,
    pub model_yaw_deg: Option<f64>,
}

impl WireSample {
    /// The sample as a [`GazeSample`] of `subject` (an index) with `index` and `stimulus`.
    pub fn gaze_sample(&self, subject: u32, index: u32, stimulus: Option<u32>) -> GazeSample {
        GazeSample {
            subject,
            index,
            t: self.t,
            valid: self.valid,
            gaze: self.gaze,
            model_yaw_deg: self.model_yaw_deg,
            stimulus,
        }
    }
}

/// Why a message was dropped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Malformed {
    /// Longer than [`MAX_MESSAGE`].
    Oversized(usize),
    /// Starts with [`MAGIC`] but is shorter than its lengths say.
    Truncated,
    /// A binary record of another version.
    BadVersion(u8),
    /// Neither a binary record nor UTF-8 text.
    Garbage,
    /// Text that the canonical CSV reader refuses (the message says why).
    Csv(String),
    /// A non-finite time or a subject or stimulus name the canonical CSV could not hold.
    BadField(String),
    /// A connection that broke off mid-message (a half frame).
    Connection(String),
}

impl Malformed {
    /// The counter this goes into in the status report.
    pub fn kind(&self) -> &'static str {
        match self {
            Malformed::Oversized(_) => "oversized",
            Malformed::Truncated => "truncated",
            Malformed::BadVersion(_) => "bad_version",
            Malformed::Garbage => "garbage",
            Malformed::Csv(_) => "csv",
            Malformed::BadField(_) => "bad_field",
            Malformed::Connection(_) => "connection",
        }
    }
}

impl std::fmt::Display for Malformed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Malformed::Oversized(n) => write!(f, "{n} bytes, over the {MAX_MESSAGE}-byte limit"),
            Malformed::Truncated => write!(f, "a binary record cut short"),
            Malformed::BadVersion(v) => write!(f, "binary record version {v}, not {VERSION}"),
            Malformed::Garbage => write!(f, "neither a binary record nor UTF-8 text"),
            Malformed::Csv(m) => write!(f, "CSV: {m}"),
            Malformed::BadField(m) => write!(f, "{m}"),
            Malformed::Connection(m) => write!(f, "connection broken: {m}"),
        }
    }
}

/// What one sender has told the server so far: the columns of its CSV rows.
#[derive(Debug, Clone)]
pub struct Peer {
    header: String,
}

impl Default for Peer {
    fn default() -> Self {
        Peer {
            header: DEFAULT_HEADER.to_string(),
        }
    }
}

impl Peer {
    /// Decodes one message: a binary record, or text rows (a header line replaces the sender's
    /// columns and yields no sample). A message with any bad row is dropped whole.
    pub fn decode(&mut self, msg: &[u8]) -> Result<Vec<WireSample>, Malformed> {
        if msg.len() > MAX_MESSAGE {
            return Err(Malformed::Oversized(msg.len()));
        }
        if msg.starts_with(&MAGIC) {
            return decode_binary(msg).map(|s| vec![s]);
        }
        let text = std::str::from_utf8(msg).map_err(|_| Malformed::Garbage)?;
        if text.contains('\0') {
            return Err(Malformed::Garbage);
        }
        let mut header = None;
        let mut rows = String::new();
        for line in text.lines().filter(|l| !l.trim().is_empty()) {
            if line.trim_start().starts_with("subject,") {
                header = Some(line.trim().to_string());
            } else {
                rows.push_str(line);
                rows.push('\n');
            }
        }
        let header = header.unwrap_or_else(|| self.header.clone());
        let samples = if rows.is_empty() {
            Vec::new()
        } else {
            read_rows(&header, &rows)?
        };
        self.header = header;
        Ok(samples)
    }
}

/// Rows under `header` through the canonical CSV reader ([`Recording::read`]), so a streamed
/// row means exactly what the same row of a file means.
fn read_rows(header: &str, rows: &str) -> Result<Vec<WireSample>, Malformed> {
    let text = format!("{header}\n{rows}");
    let rec = Recording::read(text.as_bytes(), Path::new("message"))
        .map_err(|e| Malformed::Csv(e.to_string()))?;
    if rec.samples.len() != rows.lines().count() {
        return Err(Malformed::Csv("a row could not be read".into()));
    }
    rec.samples
        .iter()
        .map(|s| {
            if !s.t.is_finite() {
                return Err(Malformed::BadField(format!("time {}", s.t)));
            }
            Ok(WireSample {
                subject: rec.subjects[s.subject as usize].clone(),
                stimulus: rec.stimulus_of(s).map(str::to_string),
                sequence: None,
                t: s.t,
                valid: s.valid,
                gaze: s.gaze,
                model_yaw_deg: s.model_yaw_deg,
            })
        })
        .collect()
}

/// Reads a little-endian `f64` at `at`.
fn f64_at(b: &[u8], at: usize) -> f64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    f64::from_le_bytes(a)
}

/// Decodes a binary record (docs/formats.md gives the layout).
fn decode_binary(b: &[u8]) -> Result<WireSample, Malformed> {
    if b.len() < 5 {
        return Err(Malformed::Truncated);
    }
    if b[4] != VERSION {
        return Err(Malformed::BadVersion(b[4]));
    }
    if b.len() < FIXED_LEN {
        return Err(Malformed::Truncated);
    }
    let flags = b[5];
    let subject_len = u16::from_le_bytes([b[6], b[7]]) as usize;
    let stimulus_len = u16::from_le_bytes([b[8], b[9]]) as usize;
    if b.len() != FIXED_LEN + subject_len + stimulus_len {
        return Err(Malformed::Truncated);
    }
    let sequence = u32::from_le_bytes([b[10], b[11], b[12], b[13]]);
    let t = f64_at(b, 14);
    let v: Vec<f64> = (0..13).map(|k| f64_at(b, 22 + 8 * k)).collect();
    let yaw = f64_at(b, 126);
    let text = |s: &[u8]| {
        std::str::from_utf8(s)
            .map(str::to_string)
            .map_err(|_| Malformed::BadField("a name that is not UTF-8".into()))
    };
    let subject = text(&b[FIXED_LEN..FIXED_LEN + subject_len])?;
    let stimulus = text(&b[FIXED_LEN + subject_len..])?;
    if !t.is_finite() {
        return Err(Malformed::BadField(format!("time {t}")));
    }
    if subject.contains([',', '\n', '\r', '"']) {
        return Err(Malformed::BadField(format!("subject {subject:?}")));
    }
    if !stimulus.is_empty() {
        meshgaze_gaze::check_stimulus_name(&stimulus)
            .map_err(|m| Malformed::BadField(format!("stimulus: {m}")))?;
    }
    let gaze = if flags & FLAG_WORLD_RAY != 0 {
        SampleGaze::World(Ray {
            origin: DVec3::new(v[0], v[1], v[2]),
            direction: DVec3::new(v[3], v[4], v[5]),
        })
    } else {
        SampleGaze::Head {
            head_position: DVec3::new(v[0], v[1], v[2]),
            head_rotation: DQuat::from_xyzw(v[3], v[4], v[5], v[6]),
            eye_offset: DVec3::new(v[7], v[8], v[9]),
            gaze: DVec3::new(v[10], v[11], v[12]),
        }
    };
    Ok(WireSample {
        subject,
        stimulus: (!stimulus.is_empty()).then_some(stimulus),
        sequence: Some(sequence),
        t,
        valid: flags & FLAG_VALID != 0,
        gaze,
        model_yaw_deg: (flags & FLAG_MODEL_YAW != 0 && yaw.is_finite()).then_some(yaw),
    })
}

/// Encodes a sample as a binary record (what a sender writes; the tests and the benchmark
/// stream recordings with it).
pub fn encode_binary(s: &WireSample) -> Vec<u8> {
    let subject = s.subject.as_bytes();
    let stimulus = s.stimulus.as_deref().unwrap_or("").as_bytes();
    let mut flags = 0;
    if s.valid {
        flags |= FLAG_VALID;
    }
    if s.model_yaw_deg.is_some() {
        flags |= FLAG_MODEL_YAW;
    }
    let values: [f64; 13] = match s.gaze {
        SampleGaze::Head {
            head_position: p,
            head_rotation: q,
            eye_offset: e,
            gaze: g,
        } => [
            p.x, p.y, p.z, q.x, q.y, q.z, q.w, e.x, e.y, e.z, g.x, g.y, g.z,
        ],
        SampleGaze::World(r) => {
            flags |= FLAG_WORLD_RAY;
            let (o, d) = (r.origin, r.direction);
            [o.x, o.y, o.z, d.x, d.y, d.z, 0., 0., 0., 0., 0., 0., 0.]
        }
    };
    let mut b = Vec::with_capacity(FIXED_LEN + subject.len() + stimulus.len());
    b.extend_from_slice(&MAGIC);
    b.push(VERSION);
    b.push(flags);
    b.extend_from_slice(&(subject.len() as u16).to_le_bytes());
    b.extend_from_slice(&(stimulus.len() as u16).to_le_bytes());
    b.extend_from_slice(&s.sequence.unwrap_or(u32::MAX).to_le_bytes());
    b.extend_from_slice(&s.t.to_le_bytes());
    for v in values {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.extend_from_slice(&s.model_yaw_deg.unwrap_or(f64::NAN).to_le_bytes());
    b.extend_from_slice(subject);
    b.extend_from_slice(stimulus);
    b
}

/// The samples of a recording as they would come off the wire, in file order (for senders).
pub fn wire_samples(rec: &Recording) -> Vec<WireSample> {
    rec.samples
        .iter()
        .map(|s| WireSample {
            subject: rec.subjects[s.subject as usize].clone(),
            stimulus: rec.stimulus_of(s).map(str::to_string),
            sequence: Some(s.index),
            t: s.t,
            valid: s.valid,
            gaze: s.gaze,
            model_yaw_deg: s.model_yaw_deg,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> WireSample {
        WireSample {
            subject: "P01".into(),
            stimulus: Some("bunny".into()),
            sequence: Some(7),
            t: 1.25,
            valid: true,
            gaze: SampleGaze::Head {
                head_position: DVec3::new(0.1, 1.6, -2.0),
                head_rotation: DQuat::from_xyzw(0.0, 0.1, 0.0, 0.995),
                eye_offset: DVec3::new(0.03, 0.0, 0.0),
                gaze: DVec3::new(0.0, -0.1, 1.0),
            },
            model_yaw_deg: Some(12.5),
        }
    }

    #[test]
    fn binary_round_trips_bit_for_bit() {
        let s = sample();
        let b = encode_binary(&s);
        assert_eq!(b.len(), FIXED_LEN + 3 + 5);
        assert_eq!(&b[..4], b"MGZS");
        assert_eq!(b[4], 1);
        assert_eq!(b[5], FLAG_VALID | FLAG_MODEL_YAW);
        // t at byte 14, head_x at 22, model yaw at 126, names at 134.
        assert_eq!(&b[14..22], &1.25f64.to_le_bytes());
        assert_eq!(&b[22..30], &0.1f64.to_le_bytes());
        assert_eq!(&b[126..134], &12.5f64.to_le_bytes());
        assert_eq!(&b[134..], b"P01bunny");
        assert_eq!(Peer::default().decode(&b), Ok(vec![s.clone()]));
        let world = WireSample {
            gaze: SampleGaze::World(Ray {
                origin: DVec3::new(1.0, 2.0, 3.0),
                direction: DVec3::new(0.0, 0.0, -1.0),
            }),
            stimulus: None,
            model_yaw_deg: None,
            valid: false,
            ..s
        };
        assert_eq!(
            Peer::default().decode(&encode_binary(&world)),
            Ok(vec![world])
        );
    }

    #[test]
    fn csv_rows_read_as_the_canonical_reader_reads_them() {
        let mut peer = Peer::default();
        let header = "subject,t,origin_x,origin_y,origin_z,dir_x,dir_y,dir_z,valid\n";
        assert_eq!(peer.decode(header.as_bytes()), Ok(vec![]));
        let got = peer.decode(b"P02,0.5,0,0,2,0,0,-1,1\nP02,0.6,0,0,2,0,0,-1,0\n");
        let got = got.expect("two rows");
        assert_eq!(got.len(), 2);
        assert_eq!(got[0].subject, "P02");
        assert_eq!(got[0].t, 0.5);
        assert!(got[0].valid && !got[1].valid);
        assert_eq!(
            got[0].gaze.world_ray().map(|r| r.direction),
            Some(DVec3::new(0.0, 0.0, -1.0))
        );
        // Default header: the full head-pose form.
        let row = "P01,1.0,0,1.6,0,0,0,0,1,0,0,0,0,0,1,1,,bunny";
        let s = Peer::default().decode(row.as_bytes()).expect("a row");
        assert_eq!(s[0].stimulus.as_deref(), Some("bunny"));
    }

    #[test]
    fn malformed_messages_are_named() {
        let mut peer = Peer::default();
        let b = encode_binary(&sample());
        assert_eq!(peer.decode(&b[..b.len() - 1]), Err(Malformed::Truncated));
        assert_eq!(peer.decode(&b[..40]), Err(Malformed::Truncated));
        let mut v2 = b.clone();
        v2[4] = 2;
        assert_eq!(peer.decode(&v2), Err(Malformed::BadVersion(2)));
        let mut nan = b.clone();
        nan[14..22].copy_from_slice(&f64::NAN.to_le_bytes());
        assert_eq!(peer.decode(&nan).map_err(|e| e.kind()), Err("bad_field"));
        assert_eq!(peer.decode(&[0xff, 0xfe, 0x00]), Err(Malformed::Garbage));
        let huge = vec![b'a'; MAX_MESSAGE + 1];
        assert_eq!(
            peer.decode(&huge),
            Err(Malformed::Oversized(MAX_MESSAGE + 1))
        );
        assert_eq!(
            peer.decode(b"P01,1.0,0,1.6").map_err(|e| e.kind()),
            Err("csv")
        );
        assert_eq!(
            peer.decode(b"P01,abc,0,1.6,0,0,0,0,1,0,0,0,0,0,1,1,,")
                .map_err(|e| e.kind()),
            Err("csv")
        );
        // The sender's header survives a bad message.
        assert_eq!(peer.decode(sample_row().as_bytes()).map(|v| v.len()), Ok(1));
    }

    fn sample_row() -> String {
        "P01,1.0,0,1.6,0,0,0,0,1,0,0,0,0,0,1,1,,".to_string()
    }
}
