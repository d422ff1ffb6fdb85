//! The XDF reader on real LabRecorder files, read in place (never copied into the repository):
//! a Pico Neo 2 Eye session (Tobii XR SDK world rays in Unity's frame, a head pose stream and
//! JSON markers naming the object in focus) and two example files of xdf-modules (a clock reset;
//! a small hand-made file). Each test prints a note and passes when its file is absent.
//! The files are under `<shared>/realdata/engine-logs/public`, `<shared>` being
//! `$MESHGAZE_SHARED` or `../shared` beside the workspace.

use std::path::{Path, PathBuf};

use glam::DVec3;
use meshgaze_gaze::formats::xdf::{measured_rate, XdfFile, XdfSelection};
use meshgaze_gaze::formats::{convert, ConvertOptions, EyeFrame, Format, SourceFrame};
use meshgaze_gaze::Frame;

/// A real file by its path under `public/`, or `None` (with a note) when it is absent.
fn real(rel: &str) -> Option<PathBuf> {
    let shared = std::env::var_os("MESHGAZE_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    let path = shared.join("realdata/engine-logs/public").join(rel);
    if path.is_file() {
        Some(path)
    } else {
        eprintln!("skipped: {} is absent", path.display());
        None
    }
}

const PICO: &str = "xdf-piconeo2eye/test_pico_lsl.xdf";

fn selection(text: &str) -> XdfSelection {
    toml::from_str(text).unwrap()
}

/// The profile section that names the Pico session's streams and channels one by one.
const PICO_PROFILE: &str = r#"
gaze_stream = "Unity.TobiiGaze"
origin = ["GazeRayOriginX", "GazeRayOriginY", "GazeRayOriginZ"]
direction = ["GazeRayDirectionX", "GazeRayDirectionY", "GazeRayDirectionZ"]
valid = "GazeRayIsValid"
pose_stream = "Unity.VRHeadPose"
position = ["PosX", "PosY", "PosZ"]
rotation = ["RotX", "RotY", "RotZ", "RotW"]
space = "world"
frame = "unity"
"#;

#[test]
fn the_pico_session_converts_by_flags_and_by_profile_alike() {
    let Some(path) = real(PICO) else { return };
    let flags = ConvertOptions {
        source_frame: Some(SourceFrame::Unity),
        eye_frame: Some(EyeFrame::World),
        ..Default::default()
    };
    let a = convert(Format::Xdf, &path, &flags).unwrap();
    let profile = ConvertOptions {
        xdf: Some(selection(PICO_PROFILE)),
        ..Default::default()
    };
    let b = convert(Format::Xdf, &path, &profile).unwrap();
    assert_eq!(a.recording.samples.len(), 2192);
    assert_eq!(a.recording, b.recording, "the two ways give one recording");
    assert_eq!(a.handedness, Some(Frame::UNITY));
    assert_eq!(b.handedness, Some(Frame::UNITY));
    assert_eq!(a.notes, b.notes);
    for n in &a.notes {
        println!("note: {n}");
    }
    let gaze_note = a
        .notes
        .iter()
        .find(|n| n.contains("gaze stream \"Unity.TobiiGaze\": 2192 samples"));
    assert!(gaze_note.is_some(), "{:?}", a.notes);
    let rate = a
        .notes
        .iter()
        .find(|n| {
            n.starts_with("stream \"Unity.TobiiGaze\" declares 20 Hz but its timestamps step at")
        })
        .unwrap_or_else(|| panic!("no rate note: {:?}", a.notes));
    assert!(rate.ends_with("Hz: the timestamps are used"), "{rate}");
    // The measured rate, about 71.8 Hz (pyxdf's effective rate), from the synced timestamps.
    let file = XdfFile::load(&path).unwrap();
    let gaze = file
        .streams
        .iter()
        .find(|s| s.name == "Unity.TobiiGaze")
        .unwrap();
    let hz = measured_rate(&gaze.synced_times()).unwrap();
    println!("measured {hz:.2} Hz, declared {} Hz", gaze.nominal_srate);
    assert!((70.0..74.0).contains(&hz), "{hz}");
    assert!(rate.contains(&format!("{hz:.1} Hz")), "{rate}");
    // The recording spans the samples' timestamps (~30.5 s), not 2192 / 20 Hz = 110 s.
    let last = a.recording.samples.last().unwrap().t;
    assert!((last - 30.51).abs() < 0.05, "{last}");
    let valid = a.recording.samples.iter().filter(|s| s.valid).count();
    println!("{valid} of 2192 samples flagged valid (GazeRayIsValid)");
    assert!(valid > 1000 && valid <= 2192);
    // The head pose stream's W-first quaternion reads as a unit rotation whose forward (+z in
    // Unity) is near the gaze direction most of the time.
    let head = ConvertOptions {
        xdf: Some(XdfSelection {
            space: None,
            ..selection(PICO_PROFILE)
        }),
        eye_frame: Some(EyeFrame::Head),
        ..Default::default()
    };
    let h = convert(Format::Xdf, &path, &head).unwrap();
    let mut angles: Vec<f64> = h
        .recording
        .samples
        .iter()
        .zip(&a.recording.samples)
        .filter(|(_, w)| w.valid)
        .filter_map(|(s, w)| match s.gaze {
            meshgaze_gaze::SampleGaze::Head { head_rotation, .. } if s.valid => {
                let forward = (head_rotation.normalize() * DVec3::Z).normalize();
                let gaze = w.gaze.world_ray()?.direction;
                Some(forward.angle_between(gaze).to_degrees())
            }
            _ => None,
        })
        .collect();
    angles.sort_by(f64::total_cmp);
    let median = angles[angles.len() / 2];
    println!(
        "head forward vs gaze: median {median:.1} deg over {} samples",
        angles.len()
    );
    assert!(angles.len() > 1000 && median < 25.0, "{median}");
}

#[test]
fn gaze_points_at_the_object_the_markers_say_is_in_focus() {
    let Some(path) = real(PICO) else { return };
    let o = ConvertOptions {
        source_frame: Some(SourceFrame::Unity),
        eye_frame: Some(EyeFrame::World),
        ..Default::default()
    };
    let rec = convert(Format::Xdf, &path, &o).unwrap().recording;
    // Marker and gaze timestamps on the recorder's clock (each stream's clock offsets).
    let file = XdfFile::load(&path).unwrap();
    let stream = |name: &str| file.streams.iter().find(|s| s.name == name).unwrap();
    let t0 = stream("Unity.TobiiGaze").synced_times()[0];
    let markers = stream("Unity.GameEvents");
    let marker_times = markers.synced_times();
    // Focus intervals: from a `_hasFocus: true` marker until the next marker.
    let mut focus: Vec<(f64, f64, String, DVec3)> = Vec::new();
    for (i, text) in markers.strings.iter().enumerate() {
        let v: serde_json::Value = serde_json::from_str(text).unwrap();
        let info = &v["ObjectInfo"];
        if info["_hasFocus"].as_bool() != Some(true) {
            continue;
        }
        let p = &info["_position"];
        let c = |k: &str| p[k].as_f64().unwrap();
        let end = marker_times.get(i + 1).copied().unwrap_or(f64::INFINITY);
        let name = info["_identity"].as_str().unwrap().to_string();
        focus.push((
            marker_times[i],
            end,
            name,
            DVec3::new(c("x"), c("y"), c("z")),
        ));
    }
    assert!(focus.len() > 10, "{}", focus.len());
    let mut angles = Vec::new();
    let mut objects = std::collections::BTreeSet::new();
    for s in rec.samples.iter().filter(|s| s.valid) {
        let t = t0 + s.t;
        let Some((_, _, name, target)) = focus.iter().find(|f| f.0 <= t && t < f.1) else {
            continue;
        };
        // Unity's frame as is: the objects' positions are in it too. Zero rays are skipped.
        let Some(ray) = s.gaze.world_ray() else {
            continue;
        };
        angles.push(
            ray.direction
                .angle_between(*target - ray.origin)
                .to_degrees(),
        );
        objects.insert(name.clone());
    }
    angles.sort_by(f64::total_cmp);
    let median = angles[angles.len() / 2];
    println!(
        "gaze vs object in focus: median {median:.2} deg over {} samples, {} focus intervals, objects {objects:?}",
        angles.len(),
        focus.len()
    );
    assert!(angles.len() > 200, "{}", angles.len());
    assert!(median < 8.0, "median {median} deg");
}

#[test]
fn a_clock_reset_is_split_into_segments_and_a_file_without_gaze_lists_its_streams() {
    let Some(path) = real("xdf-example-files/clock_resets.xdf") else {
        return;
    };
    let file = XdfFile::load(&path).unwrap();
    let eeg = file.streams.iter().find(|s| s.name == "BioSemi").unwrap();
    let segs = eeg.clock_segments();
    println!(
        "BioSemi: {} samples, clock segments {:?}",
        eeg.times.len(),
        segs.iter().map(|g| g.samples.clone()).collect::<Vec<_>>()
    );
    assert_eq!(segs.len(), 2);
    // The stream's own clock jumps back from ~653288 s to ~100 s there.
    let b = segs[1].samples.start;
    assert!(eeg.times[b - 1] > 6e5 && eeg.times[b] < 1e3);
    let synced = eeg.synced_times();
    assert!(
        synced.windows(2).all(|w| w[1] >= w[0]),
        "synced times in order"
    );
    for s in &file.streams {
        assert_eq!(s.clock_segments().len(), 2, "{}", s.name);
    }
    // No gaze: the streams are listed with type, channels and rate.
    let o = ConvertOptions {
        source_frame: Some(SourceFrame::OpenXr),
        eye_frame: Some(EyeFrame::World),
        ..Default::default()
    };
    let e = convert(Format::Xdf, &path, &o).unwrap_err().to_string();
    println!("{e}");
    for needle in [
        "no gaze stream",
        "\"MyMarkerStream\"",
        "type \"Markers\"",
        "\"BioSemi\"",
        "type \"EEG\"",
        "8 channels",
        "100 Hz",
        "irregular rate",
    ] {
        assert!(e.contains(needle), "{needle}: {e}");
    }
    // Channels by index make the EEG stream a (meaningless) gaze stream across the reset.
    let by_index = ConvertOptions {
        xdf: Some(selection(
            "gaze_stream = \"BioSemi\"\norigin = [0, 1, 2]\ndirection = [3, 4, 5]\nspace = \"world\"\nframe = \"openxr\"",
        )),
        ..Default::default()
    };
    let c = convert(Format::Xdf, &path, &by_index).unwrap();
    assert_eq!(c.recording.samples.len(), 27815);
    assert!(c.recording.samples.windows(2).all(|w| w[1].t >= w[0].t));
    let reset = c.notes.iter().find(|n| n.contains("reset 1 time"));
    assert!(
        reset.is_some_and(|n| n.contains("\"BioSemi\"")),
        "{:?}",
        c.notes
    );
    // A label on an unlabelled stream, or an index past its channels: named and listed.
    for (keys, needle) in [
        (
            "direction = [\"Fz\", \"Cz\", \"Pz\"]",
            "no channel labelled \"Fz\"",
        ),
        ("direction = [3, 4, 8]", "no channel 8"),
    ] {
        let o = ConvertOptions {
            xdf: Some(selection(&format!(
                "gaze_stream = \"BioSemi\"\n{keys}\nspace = \"world\"\nframe = \"openxr\""
            ))),
            ..Default::default()
        };
        let e = convert(Format::Xdf, &path, &o).unwrap_err().to_string();
        assert!(
            e.contains("[xdf] direction")
                && e.contains(needle)
                && e.contains("\"BioSemi\"")
                && e.contains("no labels: select them by index, 0 to 7"),
            "{e}"
        );
    }
}

#[test]
fn the_minimal_file_loads_and_names_its_streams() {
    let Some(path) = real("xdf-example-files/minimal.xdf") else {
        return;
    };
    let file = XdfFile::load(&path).unwrap();
    let names: Vec<&str> = file.streams.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["SendDataC", "SendDataString"]);
    assert!(file.streams.iter().all(|s| s.times.len() == 9));
    let o = ConvertOptions {
        source_frame: Some(SourceFrame::OpenXr),
        eye_frame: Some(EyeFrame::World),
        ..Default::default()
    };
    let e = convert(Format::Xdf, &path, &o).unwrap_err().to_string();
    println!("{e}");
    assert!(
        e.contains("no gaze stream")
            && e.contains("\"SendDataC\"")
            && e.contains("\"SendDataString\"")
            && e.contains("minimal.xdf"),
        "{e}"
    );
}
