//! The XDF reader and `--from xdf`: files written here from the XDF 1.0 specification, with a
//! gaze stream, a head-pose stream at another rate and a marker stream, each with its own clock
//! offset; world rays and stimuli checked against values computed by hand; the reader
//! cross-checked against the `xdf` crate; bad files rejected with the byte offset or stream.

#[path = "common/xdf_writer.rs"]
mod xdf_writer;

use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3};
use meshgaze_gaze::formats::xdf::XdfFile;
use meshgaze_gaze::formats::{convert, ConvertOptions, EyeFrame, Format, SourceFrame};
use meshgaze_gaze::Frame;
use xdf_writer::{ch, header_xml, Ch, XdfWriter};

const GAZE_HZ: f64 = 120.0;
const POSE_HZ: f64 = 90.0;
/// Stream clocks: gaze offset `0.5 + 1e-3 t` (a drifting clock), pose `-0.25`, markers `0.1`.
const GAZE_OFFSET: (f64, f64) = (0.5, 1e-3);
const POSE_OFFSET: f64 = -0.25;
const MARKER_OFFSET: f64 = 0.1;
/// Raw gaze clock of the first sample.
const GAZE_T0: f64 = 100.0;
const N_GAZE: usize = 240;

fn synced_gaze(raw: f64) -> f64 {
    raw + GAZE_OFFSET.0 + GAZE_OFFSET.1 * raw
}

/// The head pose at recorder time `t`: position linear in t, a rotation about +y at 0.2 rad/s
/// (so linear interpolation and slerp between pose samples are exact).
fn head_at(t: f64) -> (DVec3, DQuat) {
    (
        DVec3::new(0.1 * (t - 100.0), 1.6, 2.0),
        DQuat::from_rotation_y(0.2 * (t - 100.0)),
    )
}

/// Per gaze sample: eye offset in mm (head frame), local direction, confidence.
fn gaze_values(i: usize) -> ([f64; 3], [f64; 3], f64) {
    let a = i as f64 * 0.01;
    (
        [32.0, -5.0 + a, 10.0],
        [a.sin() * 0.3, 0.1 - 0.2 * a.cos(), -1.0],
        if i % 17 == 3 { 0.2 } else { 0.9 },
    )
}

fn gaze_channels() -> Vec<Ch<'static>> {
    vec![
        ch("PositionX", "mm", "both"),
        ch("PositionY", "mm", "both"),
        ch("PositionZ", "mm", "both"),
        ch("DirectionX", "", "both"),
        ch("DirectionY", "", "both"),
        ch("DirectionZ", "", "both"),
        ch("Confidence", "normalized", "both"),
    ]
}

fn pose_channels() -> Vec<Ch<'static>> {
    xdf_writer::POSE_LABELS
        .iter()
        .map(|l| ch(l, "m", ""))
        .collect()
}

/// Recorder times of the markers: bunny from 100.7 to 101.3 s, cube from 101.4 s to the end.
const MARKERS: [(f64, &str); 3] = [
    (100.7, "start bunny"),
    (101.3, "end bunny"),
    (101.4, "start cube"),
];

/// The session file: gaze in two chunks whose later samples omit their timestamps, the pose
/// stream over a wider span, markers, offsets, a boundary and footers.
fn session(w: &mut XdfWriter) {
    w.stream_header(
        7,
        &header_xml(
            "EyeTracker",
            "Gaze",
            "double64",
            GAZE_HZ,
            &gaze_channels(),
            Some("head"),
        ),
    );
    w.stream_header(
        9,
        &header_xml("HMD", "Pose", "double64", POSE_HZ, &pose_channels(), None),
    );
    w.stream_header(
        3,
        &header_xml(
            "Trials",
            "Markers",
            "string",
            0.0,
            &[ch("Marker", "", "")],
            None,
        ),
    );
    let gaze_row = |i: usize| {
        let (e, d, c) = gaze_values(i);
        vec![e[0], e[1], e[2], d[0], d[1], d[2], c]
    };
    for half in [0..N_GAZE / 2, N_GAZE / 2..N_GAZE] {
        let rows: Vec<(Option<f64>, Vec<f64>)> = half
            .clone()
            .map(|i| {
                let t = (i == half.start).then(|| GAZE_T0 + i as f64 / GAZE_HZ);
                (t, gaze_row(i))
            })
            .collect();
        w.samples(7, "double64", &rows);
        w.clock_offset(
            7,
            GAZE_T0 + half.start as f64 / GAZE_HZ,
            GAZE_OFFSET.0 + GAZE_OFFSET.1 * (GAZE_T0 + half.start as f64 / GAZE_HZ),
        );
    }
    w.clock_offset(
        7,
        GAZE_T0 + 3.0,
        GAZE_OFFSET.0 + GAZE_OFFSET.1 * (GAZE_T0 + 3.0),
    );
    // Pose samples (recorder times 99.9 .. 102.7 s) at 90 Hz, each with its timestamp.
    let pose: Vec<(Option<f64>, Vec<f64>)> = (0..255)
        .map(|k| {
            let t = 99.9 + k as f64 / POSE_HZ;
            let (p, q) = head_at(t);
            (
                Some(t - POSE_OFFSET),
                vec![p.x, p.y, p.z, q.x, q.y, q.z, q.w],
            )
        })
        .collect();
    w.samples(9, "double64", &pose);
    w.clock_offset(9, 100.0, POSE_OFFSET);
    w.boundary();
    let markers: Vec<(Option<f64>, Vec<&str>)> = MARKERS
        .iter()
        .map(|&(t, m)| (Some(t - MARKER_OFFSET), vec![m]))
        .collect();
    w.string_samples(3, &markers);
    w.clock_offset(3, 100.0, MARKER_OFFSET);
    w.clock_offset(3, 102.0, MARKER_OFFSET);
    for id in [7, 9, 3] {
        w.stream_footer(id, 0);
    }
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn options() -> ConvertOptions {
    ConvertOptions {
        eye_frame: Some(EyeFrame::Head),
        source_frame: Some(SourceFrame::OpenXr),
        min_confidence: Some(0.5),
        ..ConvertOptions::default()
    }
}

#[test]
fn gaze_pose_and_markers_give_the_hand_computed_rays_and_stimuli() {
    let tmp = tempfile::tempdir().unwrap();
    let mut w = XdfWriter::new();
    session(&mut w);
    let path = write(tmp.path(), "P07.xdf", &w.bytes);
    let c = convert(Format::Xdf, &path, &options()).unwrap();
    assert_eq!(c.handedness, Some(Frame::RIGHT));
    let rec = c.recording;
    assert_eq!(rec.subjects, vec!["P07"]);
    assert_eq!(rec.samples.len(), N_GAZE);
    assert_eq!(rec.stimuli, vec!["bunny", "cube"]);
    let t_first = synced_gaze(GAZE_T0);
    let mut seen = [0usize; 3];
    for (i, s) in rec.samples.iter().enumerate() {
        // Omitted timestamps are the previous one plus 1 / nominal_srate.
        let raw = GAZE_T0 + i as f64 / GAZE_HZ;
        let t = synced_gaze(raw);
        assert!((s.t - (t - t_first)).abs() < 1e-9, "sample {i}: t {}", s.t);
        let (e, d, conf) = gaze_values(i);
        assert_eq!(s.valid, conf >= 0.5, "sample {i}");
        let (p, q) = head_at(t);
        let origin = p + q * (DVec3::from(e) * 1e-3);
        let direction = (q * DVec3::from(d)).normalize();
        let ray = s.gaze.world_ray().unwrap();
        assert!((ray.origin - origin).length() < 1e-6, "sample {i}: {ray:?}");
        assert!((ray.direction - direction).length() < 1e-6, "sample {i}");
        let expected = if (100.7..101.3).contains(&t) {
            Some("bunny")
        } else if t >= 101.4 {
            Some("cube")
        } else {
            None
        };
        assert_eq!(rec.stimulus_of(s), expected, "sample {i} at {t} s");
        seen[expected.map_or(0, |n| if n == "bunny" { 1 } else { 2 })] += 1;
    }
    assert!(
        seen.iter().all(|&n| n > 10),
        "every case is exercised: {seen:?}"
    );
    // The canonical CSV carries the stimulus column, and reads back the same assignment.
    let mut csv = Vec::new();
    rec.write_csv(&mut csv).unwrap();
    let back = meshgaze_gaze::Recording::read(csv.as_slice(), Path::new("x.csv")).unwrap();
    assert_eq!(back.stimuli, rec.stimuli);
    for (a, b) in back.samples.iter().zip(&rec.samples) {
        assert_eq!(back.stimulus_of(a), rec.stimulus_of(b));
    }
    // Custom marker tokens: with "begin"/"stop" the file's markers mean nothing.
    let custom = ConvertOptions {
        marker_start: "begin".into(),
        marker_end: "stop".into(),
        ..options()
    };
    let none = convert(Format::Xdf, &path, &custom).unwrap().recording;
    assert!(none.stimuli.is_empty() && none.samples.iter().all(|s| s.stimulus.is_none()));
}

#[test]
fn nearest_join_and_world_frame_and_per_eye_channels() {
    let tmp = tempfile::tempdir().unwrap();
    // Per-eye world rays only: the combined ray is the cyclopean one; --eye left reads one eye.
    let mut w = XdfWriter::new();
    let chans: Vec<Ch> = ["left", "right"]
        .iter()
        .flat_map(|&e| xdf_writer::EYE_LABELS.map(|l| ch(l, "m", e)))
        .collect();
    w.stream_header(
        1,
        &header_xml("eyes", "Gaze", "float32", 50.0, &chans, Some("world")),
    );
    w.samples(
        1,
        "float32",
        &[
            (
                Some(5.0),
                vec![
                    -0.03, 1.5, 0.0, 0.0, 0.0, -1.0, 0.03, 1.5, 0.0, 0.5, 0.0, -1.0,
                ],
            ),
            (
                None,
                vec![
                    -0.03, 1.5, 0.0, 0.0, 0.0, -1.0, 0.03, 1.5, 0.0, 0.0, 0.5, -1.0,
                ],
            ),
        ],
    );
    let path = write(tmp.path(), "eyes.xdf", &w.bytes);
    let o = ConvertOptions {
        source_frame: Some(SourceFrame::Unity),
        ..ConvertOptions::default()
    };
    let c = convert(Format::Xdf, &path, &o).unwrap();
    assert_eq!(c.handedness, Some(Frame::UNITY));
    let r = c.recording.samples[0].gaze.world_ray().unwrap();
    let right = DVec3::new(0.5, 0.0, -1.0).normalize();
    let expected = (DVec3::NEG_Z + right).normalize();
    assert!((r.origin - DVec3::new(0.0, 1.5, 0.0)).length() < 1e-6);
    assert!((r.direction - expected).length() < 1e-6, "{r:?}");
    assert!((c.recording.samples[1].t - 0.02).abs() < 1e-12);
    let left = ConvertOptions {
        eye: Some(meshgaze_gaze::formats::Eye::Left),
        ..o.clone()
    };
    let r = convert(Format::Xdf, &path, &left)
        .unwrap()
        .recording
        .samples[1]
        .gaze
        .world_ray()
        .unwrap();
    assert!((r.origin - DVec3::new(-0.03, 1.5, 0.0)).length() < 1e-6);
    assert!((r.direction - DVec3::NEG_Z).length() < 1e-12);
}

#[test]
fn the_reader_agrees_with_the_xdf_crate() {
    // Every channel format, omitted timestamps, a drifting clock whose offsets bracket the
    // samples (the xdf crate interpolates between offsets, which equals the fitted line here).
    let mut w = XdfWriter::new();
    w.length_width = Some(4);
    let formats = ["int8", "int16", "int32", "int64", "float32", "double64"];
    for (k, f) in formats.iter().enumerate() {
        let id = k as u32 + 1;
        let chans = [ch("a", "", ""), ch("b", "", ""), ch("c", "", "")];
        w.stream_header(
            id,
            &header_xml(&format!("s{f}"), "EEG", f, 250.0, &chans, None),
        );
        w.clock_offset(id, 9.0, 0.25);
        for chunk in 0..3 {
            let rows: Vec<(Option<f64>, Vec<f64>)> = (0..40)
                .map(|i| {
                    let n = chunk * 40 + i;
                    let t = (i % 13 == 0).then(|| 10.0 + n as f64 / 250.0);
                    (
                        t,
                        vec![n as f64 - 60.0, (n % 7) as f64 * 1.5, -(n as f64) * 0.25],
                    )
                })
                .collect();
            w.samples(id, f, &rows);
        }
        w.clock_offset(id, 12.0, 0.25 + 3.0 * 2e-4);
    }
    w.stream_header(
        20,
        &header_xml("m", "Markers", "string", 0.0, &[ch("x", "", "")], None),
    );
    w.string_samples(
        20,
        &[
            (Some(10.1), vec!["start a"]),
            (Some(10.2), vec!["ünïcode ✓"]),
        ],
    );
    let ours = XdfFile::read(&w.bytes, Path::new("x.xdf")).unwrap();
    let theirs = xdf::XDFFile::from_bytes(&w.bytes).unwrap();
    assert_eq!(ours.streams.len(), theirs.streams.len());
    for s in &ours.streams {
        let t = theirs.streams.iter().find(|t| t.id == s.id).unwrap();
        assert_eq!(Some(s.name.as_str()), t.name.as_deref());
        assert_eq!(s.channel_count, t.channel_count as usize);
        assert_eq!(s.times.len(), t.samples.len());
        let synced = s.synced_times();
        for (i, sample) in t.samples.iter().enumerate() {
            let their_t = sample.timestamp.unwrap();
            assert!(
                (synced[i] - their_t).abs() < 1e-9,
                "stream {} sample {i}",
                s.id
            );
            let theirs: Vec<f64> = match &sample.values {
                xdf::Values::Int8(v) => v.iter().map(|&x| f64::from(x)).collect(),
                xdf::Values::Int16(v) => v.iter().map(|&x| f64::from(x)).collect(),
                xdf::Values::Int32(v) => v.iter().map(|&x| f64::from(x)).collect(),
                xdf::Values::Int64(v) => v.iter().map(|&x| x as f64).collect(),
                xdf::Values::Float32(v) => v.iter().map(|&x| f64::from(x)).collect(),
                xdf::Values::Float64(v) => v.clone(),
                xdf::Values::String(text) => {
                    assert_eq!(&s.strings[i], text);
                    continue;
                }
            };
            assert_eq!(s.row(i), theirs.as_slice(), "stream {} sample {i}", s.id);
        }
    }
}

/// The error of converting `bytes` with `o`, as text; it must name the file.
fn error(bytes: &[u8], o: &ConvertOptions) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let path = write(tmp.path(), "bad.xdf", bytes);
    let e = convert(Format::Xdf, &path, o).unwrap_err().to_string();
    assert!(e.contains("bad.xdf"), "{e}");
    e
}

#[test]
fn bad_files_name_the_byte_offset_or_the_streams() {
    let o = options();
    let e = error(b"subject,t\nA,0\n", &o);
    assert!(e.contains("not an XDF file") && e.contains("byte 0"), "{e}");
    let mut w = XdfWriter::new();
    session(&mut w);
    let full = w.bytes.clone();
    // Cut inside a chunk: the chunk's start and what was missing.
    let e = error(&full[..full.len() - 3], &o);
    assert!(e.contains("truncated") && e.contains("byte "), "{e}");
    // A length field whose size byte is not 1, 4 or 8.
    let mut bad = full.clone();
    bad[4] = 3;
    let e = error(&bad, &o);
    assert!(e.contains("byte 4") && e.contains("1, 4 or 8"), "{e}");
    // Samples of an unknown stream.
    let mut w = XdfWriter::new();
    w.samples(5, "double64", &[(Some(1.0), vec![1.0])]);
    let e = error(&w.bytes, &o);
    assert!(
        e.contains("stream id 5") && e.contains("no StreamHeader"),
        "{e}"
    );
    // No gaze stream: the streams found are listed.
    let mut w = XdfWriter::new();
    w.stream_header(
        1,
        &header_xml(
            "EEG amp",
            "EEG",
            "float32",
            500.0,
            &[ch("Fz", "uV", "")],
            None,
        ),
    );
    let e = error(&w.bytes, &o);
    assert!(e.contains("no gaze stream") && e.contains("EEG amp"), "{e}");
    // Two gaze streams: ambiguous, both named; --gaze-stream picks one.
    let mut w = XdfWriter::new();
    session(&mut w);
    w.stream_header(
        11,
        &header_xml(
            "EyeTracker2",
            "Gaze",
            "double64",
            GAZE_HZ,
            &gaze_channels(),
            Some("head"),
        ),
    );
    let e = error(&w.bytes, &o);
    assert!(
        e.contains("ambiguous gaze stream")
            && e.contains("EyeTracker2")
            && e.contains("--gaze-stream"),
        "{e}"
    );
    let tmp = tempfile::tempdir().unwrap();
    let two = write(tmp.path(), "two.xdf", &w.bytes);
    let picked = ConvertOptions {
        gaze_stream: Some("EyeTracker".into()),
        ..options()
    };
    assert_eq!(
        convert(Format::Xdf, &two, &picked)
            .unwrap()
            .recording
            .samples
            .len(),
        N_GAZE
    );
    let missing = ConvertOptions {
        gaze_stream: Some("Nope".into()),
        ..options()
    };
    let e = convert(Format::Xdf, &two, &missing)
        .unwrap_err()
        .to_string();
    assert!(e.contains("\"Nope\"") && e.contains("EyeTracker2"), "{e}");
    // The handedness is never guessed.
    let mut w = XdfWriter::new();
    session(&mut w);
    let e = error(
        &w.bytes,
        &ConvertOptions {
            source_frame: None,
            ..options()
        },
    );
    assert!(e.contains("--source-frame"), "{e}");
}

/// A file with one small gaze stream "g" (10 Hz) of `times`, its frame declared or not.
fn gaze_only(frame: Option<&str>, times: &[f64]) -> XdfWriter {
    let mut w = XdfWriter::new();
    w.stream_header(
        1,
        &header_xml("g", "Gaze", "double64", 10.0, &gaze_channels(), frame),
    );
    let rows: Vec<(Option<f64>, Vec<f64>)> = times
        .iter()
        .map(|&t| (Some(t), vec![0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 1.0]))
        .collect();
    w.samples(1, "double64", &rows);
    w
}

#[test]
fn bad_streams_and_markers_are_errors() {
    let o = options();
    // Head-relative gaze and no pose stream.
    let mut w = gaze_only(None, &[1.0]);
    let e = error(
        &w.bytes,
        &ConvertOptions {
            eye_frame: None,
            ..o.clone()
        },
    );
    assert!(e.contains("--eye-frame"), "{e}");
    let e = error(&w.bytes, &o);
    assert!(e.contains("needs a head pose"), "{e}");
    // A pose stream that does not overlap the gaze stream.
    w.stream_header(
        2,
        &header_xml("hmd", "Pose", "double64", 10.0, &pose_channels(), None),
    );
    w.samples(
        2,
        "double64",
        &[(Some(50.0), vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])],
    );
    let e = error(&w.bytes, &o);
    assert!(
        e.contains("does not overlap") && e.contains("\"hmd\""),
        "{e}"
    );
    // Timestamps that go back.
    let w = gaze_only(Some("world"), &[2.0, 1.0]);
    let e = error(&w.bytes, &o);
    assert!(e.contains("earlier") && e.contains("\"g\""), "{e}");
    // An end marker with no open trial, a start inside an open one, a name with a separator.
    for (markers, needle) in [
        (vec!["end bunny"], "no stimulus is open"),
        (vec!["start a", "start b"], "still open"),
        (vec!["start ../x"], "plain folder name"),
    ] {
        let mut w = gaze_only(Some("world"), &[1.0]);
        w.stream_header(
            2,
            &header_xml("mk", "Markers", "string", 0.0, &[ch("m", "", "")], None),
        );
        let rows: Vec<(Option<f64>, Vec<&str>)> = markers
            .iter()
            .enumerate()
            .map(|(i, m)| (Some(i as f64), vec![*m]))
            .collect();
        w.string_samples(2, &rows);
        let world = ConvertOptions {
            eye_frame: None,
            ..o.clone()
        };
        let e = error(&w.bytes, &world);
        assert!(e.contains(needle) && e.contains("\"mk\""), "{e}");
    }
}

/// A Tobii XR SDK session as the PicoNeo2Eye outlets write it, at 50 Hz but declaring 20 Hz:
/// gaze `Timestamp, GazeRayOriginX/Y/Z, GazeRayDirectionX/Y/Z, GazeRayIsValid` (here
/// head-relative: eye offset and direction in the head) and a pose stream `PosX, PosY, PosZ,
/// RotW, RotX, RotY, RotZ` (W first). Sample `i`: head at (0, 1.6, 0.1 i), turned 0.1 i rad about
/// +y; eye offset (0.03, 0, 0), direction +z; every fifth sample flagged invalid.
fn tobii_session() -> Vec<u8> {
    let gaze_labels = [
        "Timestamp",
        "GazeRayOriginX",
        "GazeRayOriginY",
        "GazeRayOriginZ",
        "GazeRayDirectionX",
        "GazeRayDirectionY",
        "GazeRayDirectionZ",
        "GazeRayIsValid",
    ];
    let pose_labels = ["PosX", "PosY", "PosZ", "RotW", "RotX", "RotY", "RotZ"];
    let chans = |labels: &[&'static str]| -> Vec<Ch<'static>> {
        labels.iter().map(|l| ch(l, "", "")).collect()
    };
    let mut w = XdfWriter::new();
    w.stream_header(
        1,
        &header_xml("tobii", "Gaze", "float32", 20.0, &chans(&gaze_labels), None),
    );
    w.stream_header(
        2,
        &header_xml("hmd", "MoCap", "double64", 20.0, &chans(&pose_labels), None),
    );
    let t = |i: usize| 10.0 + 0.02 * i as f64;
    let gaze: Vec<(Option<f64>, Vec<f64>)> = (0..50)
        .map(|i| {
            let valid = if i % 5 == 0 { 0.0 } else { 1.0 };
            (
                Some(t(i)),
                vec![123.0, 0.03, 0.0, 0.0, 0.0, 0.0, 1.0, valid],
            )
        })
        .collect();
    let pose: Vec<(Option<f64>, Vec<f64>)> = (0..50)
        .map(|i| {
            let q = DQuat::from_rotation_y(0.1 * i as f64);
            (
                Some(t(i)),
                vec![0.0, 1.6, 0.1 * i as f64, q.w, q.x, q.y, q.z],
            )
        })
        .collect();
    w.samples(1, "float32", &gaze);
    w.samples(2, "double64", &pose);
    w.bytes
}

#[test]
fn tobii_xr_labels_and_a_profile_by_index_give_one_recording() {
    let tmp = tempfile::tempdir().unwrap();
    let path = write(tmp.path(), "tobii.xdf", &tobii_session());
    let auto = ConvertOptions {
        source_frame: Some(SourceFrame::Unity),
        eye_frame: Some(EyeFrame::Head),
        ..Default::default()
    };
    let a = convert(Format::Xdf, &path, &auto).unwrap();
    assert_eq!(a.recording.samples.len(), 50);
    for (i, s) in a.recording.samples.iter().enumerate() {
        assert_eq!(s.valid, i % 5 != 0, "sample {i}: GazeRayIsValid");
        let q = DQuat::from_rotation_y(0.1 * i as f64);
        let head = DVec3::new(0.0, 1.6, 0.1 * i as f64);
        let r = s.gaze.world_ray().unwrap();
        assert!((r.origin - (head + q * DVec3::new(0.03, 0.0, 0.0))).length() < 1e-6);
        assert!((r.direction - q * DVec3::Z).length() < 1e-6, "sample {i}");
    }
    for needle in [
        "stream \"tobii\" declares 20 Hz but its timestamps step at 50.0 Hz: the timestamps are used",
        "stream \"hmd\" declares 20 Hz but its timestamps step at 50.0 Hz: the timestamps are used",
        "gaze stream \"tobii\": 50 samples over 1.0 s, timestamps stepping at 50.0 Hz",
    ] {
        assert!(a.notes.iter().any(|n| n.contains(needle)), "{needle}: {:?}", a.notes);
    }
    // The same channels by index, the W-first quaternion given in x, y, z, w order; the profile
    // wins over --gaze-stream, --source-frame and --eye-frame.
    let profile = |text: &str| ConvertOptions {
        source_frame: Some(SourceFrame::OpenXr),
        eye_frame: Some(EyeFrame::World),
        xdf: Some(toml::from_str(text).unwrap()),
        ..Default::default()
    };
    let keys = "gaze_stream = \"tobii\"\norigin = [1, 2, 3]\ndirection = [4, 5, 6]\nvalid = 7\npose_stream = \"hmd\"\nposition = [0, 1, 2]\nrotation = [4, 5, 6, 3]\nspace = \"head\"\nframe = \"unity\"";
    let b = ConvertOptions {
        gaze_stream: Some("nope".into()),
        ..profile(keys)
    };
    let b = convert(Format::Xdf, &path, &b).unwrap();
    assert_eq!(a.recording, b.recording);
    assert_eq!(b.handedness, Some(Frame::UNITY));
    // Keys that do not fit the file: each names the stream and lists its channels.
    for (keys, needles) in [
        (
            "gaze_stream = \"tobii\"\norigin = [1, 2, 3]\nspace = \"world\"\nframe = \"unity\"",
            vec!["origin is set but direction is not", "\"tobii\""],
        ),
        (
            "position = [\"PosX\", \"PosY\", \"PosZ\"]\nspace = \"head\"\nframe = \"unity\"",
            vec!["position and rotation go together"],
        ),
        (
            "pose_stream = \"hmd\"\nposition = [0, 1, 2]\nrotation = [\"QX\", \"QY\", \"QZ\", \"QW\"]\nspace = \"head\"\nframe = \"unity\"",
            vec!["[xdf] rotation", "\"hmd\"", "no channel labelled \"QX\"", "3 \"RotW\""],
        ),
        (
            "valid = \"IsValid\"\nspace = \"world\"\nframe = \"unity\"",
            vec!["[xdf] valid", "\"tobii\"", "7 \"GazeRayIsValid\""],
        ),
        (
            "gaze_stream = \"eyes\"\nspace = \"world\"\nframe = \"unity\"",
            vec!["[xdf] gaze_stream \"eyes\"", "\"tobii\"", "\"hmd\""],
        ),
    ] {
        let e = convert(Format::Xdf, &path, &profile(keys))
            .unwrap_err()
            .to_string();
        for n in needles {
            assert!(e.contains(n), "{n}: {e}");
        }
    }
}

#[test]
fn a_clock_reset_inside_the_gaze_stream_is_fitted_per_segment() {
    // World rays at 10 Hz; the stream's clock restarts after 60 samples (1000 s -> 0 s), with
    // offsets -900 s before and +106 s after: on the recorder's clock the samples run on.
    let mut w = gaze_only(Some("world"), &[]);
    let rows = |range: std::ops::Range<usize>, t0: f64| -> Vec<(Option<f64>, Vec<f64>)> {
        range
            .map(|i| {
                (
                    Some(t0 + 0.1 * i as f64),
                    vec![0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 1.0],
                )
            })
            .collect()
    };
    for k in 0..3 {
        w.clock_offset(1, 1000.0 + 2.0 * k as f64, -900.0);
        w.samples(1, "double64", &rows(20 * k..20 * k + 20, 1000.0));
    }
    for k in 0..3 {
        w.clock_offset(1, 1.0 + 2.0 * k as f64, 106.0);
        w.samples(1, "double64", &rows(20 * k..20 * k + 20, 0.0));
    }
    let tmp = tempfile::tempdir().unwrap();
    let path = write(tmp.path(), "reset.xdf", &w.bytes);
    let world = ConvertOptions {
        eye_frame: Some(EyeFrame::World),
        ..options()
    };
    let c = convert(Format::Xdf, &path, &world).unwrap();
    let t: Vec<f64> = c.recording.samples.iter().map(|s| s.t).collect();
    assert_eq!(t.len(), 120);
    // 100 s .. 105.9 s, then 106 s ..: relative to the first sample, 0 .. 5.9 then 6 .. 11.9.
    for (i, &ti) in t.iter().enumerate() {
        let expected = if i < 60 {
            0.1 * i as f64
        } else {
            6.0 + 0.1 * (i - 60) as f64
        };
        assert!(
            (ti - expected).abs() < 1e-9,
            "sample {i}: {ti} vs {expected}"
        );
    }
    assert!(
        c.notes
            .iter()
            .any(|n| n.contains("\"g\": its clock was reset 1 time(s), at sample 60")),
        "{:?}",
        c.notes
    );
}
