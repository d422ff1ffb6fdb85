//! Log profiles from the command line, on the public lab logs in ../shared (skipped when it is
//! absent): header detection with the self-check printed and written, `inspect` drafts that
//! convert once their frames are filled in, `--strict`, and logs that cannot convert alone
//! leaving nothing behind.

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};

use common::{meshgaze, ok, s, stderr};

fn public(rel: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/realdata/engine-logs/public")
        .join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipped: {} is absent", p.display());
        None
    }
}

const VIVE: &str = "sranipal-eyedentify3d/TESTNA01_360VR_Fist3.csv";
const PICO: &str = "pico-eyedentify3d/boxing_VR.csv";
const VARJO: &str = "varjo-base-export/varjobase_varjo_gaze_output_2021-06-21_17-14-49-439.csv";
const PUPIL: &str = "pupil-core-player/core_gaze_positions_tutorial10.csv";

/// A pose log with one identity pose per row of `log`, on the clock of its `column`.
fn identity_pose_log(log: &Path, delimiter: char, column: &str, out: &Path) -> PathBuf {
    let text = std::fs::read_to_string(log).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(delimiter).collect();
    let i = header.iter().position(|h| h.trim() == column).unwrap();
    let mut f = std::fs::File::create(out).unwrap();
    writeln!(f, "timestamp,position,rotation").unwrap();
    for line in lines.filter(|l| !l.trim().is_empty()) {
        let t = line.split(delimiter).nth(i).unwrap().trim();
        writeln!(f, "{t},\"(0, 1.6, 0)\",\"(0, 0, 0, 1)\"").unwrap();
    }
    out.to_path_buf()
}

/// The data rows of a canonical CSV.
fn rows(csv: &Path) -> usize {
    std::fs::read_to_string(csv)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .count()
        - 1
}

#[test]
fn header_detection_prints_and_writes_the_self_check() {
    let Some(log) = public(VIVE) else { return };
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("gaze.csv");
    let text = ok(&meshgaze(&["convert", "--in", s(&log), "--out", s(&out)]));
    assert!(
        text.contains("--profile eyedentify3d-vive (detected from the header)"),
        "{text}"
    );
    assert!(text.contains("gaze to head forward: median"), "{text}");
    assert_eq!(rows(&out), 1665);
    let check: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.path().join("gaze.csv.check.json")).unwrap(),
    )
    .unwrap();
    let c = &check["logs"][0]["check"];
    assert_eq!(c["samples"], 1665);
    assert!(c["gaze_head_angle_deg"]["median"].as_f64().unwrap() < 25.0);
    assert!(c["eye_head_distance_m"]["median"].as_f64().unwrap() < 0.08);
    let head = std::fs::read_to_string(&out).unwrap();
    assert!(
        head.starts_with("# meshgaze convert --profile eyedentify3d-vive: unity frame"),
        "{head}"
    );
}

#[test]
fn a_wrong_gaze_frame_is_a_warning_and_under_strict_an_error_that_writes_nothing() {
    let Some(log) = public(VIVE) else { return };
    let d = tempfile::tempdir().unwrap();
    let shown = ok(&meshgaze(&[
        "convert",
        "--show-profile",
        "eyedentify3d-vive",
    ]));
    // SRanipal's +z-forward eye vectors read as OpenXR's -z-forward ones point backwards.
    let wrong = shown.replace("frame = \"sranipal\"", "frame = \"openxr\"");
    assert_ne!(wrong, shown);
    let profile = d.path().join("wrong.toml");
    std::fs::write(&profile, wrong).unwrap();
    let out = d.path().join("gaze.csv");
    let text = ok(&meshgaze(&[
        "convert",
        "--profile",
        s(&profile),
        "--in",
        s(&log),
        "--out",
        s(&out),
    ]));
    assert!(
        text.contains("warning: the gaze is a median") && text.contains("[gaze] frame"),
        "{text}"
    );
    std::fs::remove_file(&out).unwrap();
    std::fs::remove_file(d.path().join("gaze.csv.check.json")).unwrap();
    let o = meshgaze(&[
        "convert",
        "--strict",
        "--profile",
        s(&profile),
        "--in",
        s(&log),
        "--out",
        s(&out),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--strict: the self-check failed"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists() && !d.path().join("gaze.csv.check.json").exists());
}

#[test]
fn logs_that_cannot_convert_alone_leave_nothing_behind() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("gaze.csv");
    let cases = [
        (
            "sranipal-eyedentify3d/TESTVA03_2D_Spread9_HEADER_ONLY.csv",
            "header but no rows",
        ),
        (VARJO, "pass --pose POSE_LOG"),
        (PUPIL, "pass --pose POSE_LOG"),
        ("xdf-example-files/minimal.xdf", "SendDataC"),
    ];
    for (rel, expected) in cases {
        let Some(log) = public(rel) else { continue };
        let o = meshgaze(&["convert", "--in", s(&log), "--out", s(&out)]);
        assert!(!o.status.success(), "{rel}");
        assert!(stderr(&o).contains(expected), "{rel}: {}", stderr(&o));
        assert!(
            std::fs::read_dir(d.path()).unwrap().next().is_none(),
            "{rel} left a file"
        );
    }
}

#[test]
fn inspect_drafts_convert_once_their_frames_are_filled_in() {
    let d = tempfile::tempdir().unwrap();
    for (rel, delimiter, clock, samples) in [
        (VIVE, ';', "", 1665),
        (PICO, '\t', "", 492),
        (VARJO, ',', "raw_timestamp", 4299),
        (PUPIL, ',', "gaze_timestamp", 2054),
    ] {
        let Some(log) = public(rel) else { continue };
        let draft = d.path().join("draft.toml");
        let report = ok(&meshgaze(&["inspect", s(&log), "--out", s(&draft)]));
        assert!(
            report.contains("separator") && report.contains("wrote the draft profile"),
            "{report}"
        );
        let text = std::fs::read_to_string(&draft).unwrap();
        assert!(text.contains("# CHECK"), "{text}");
        let out = d.path().join("gaze.csv");
        let mut args = vec![
            "convert".to_string(),
            "--profile".into(),
            s(&draft).into(),
            "--in".into(),
            s(&log).into(),
            "--out".into(),
            s(&out).into(),
        ];
        if !clock.is_empty() {
            let pose = identity_pose_log(&log, delimiter, clock, &d.path().join("pose.csv"));
            args.extend(["--pose".to_string(), s(&pose).to_string()]);
        }
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        // Frames are never guessed: the draft as written does not convert, and writes nothing.
        let o = meshgaze(&argv);
        assert!(
            !o.status.success() && stderr(&o).contains("FILL IN"),
            "{rel}: {}",
            stderr(&o)
        );
        assert!(!out.exists());
        // Only the frame filled in: it converts.
        std::fs::write(&draft, text.replace("\"FILL IN\"", "\"unity\"")).unwrap();
        ok(&meshgaze(&argv));
        assert_eq!(rows(&out), samples, "{rel}");
        std::fs::remove_file(&out).unwrap();
    }
}

#[test]
fn built_in_profiles_are_listed_and_shown() {
    let list = ok(&meshgaze(&["convert", "--list-profiles"]));
    for name in [
        "eyedentify3d-vive",
        "eyedentify3d-pico",
        "varjo-base",
        "pupil-player",
        "tobii-pro-unity",
        "varjo",
    ] {
        assert!(list.lines().any(|l| l.starts_with(name)), "{list}");
    }
    let shown = ok(&meshgaze(&["convert", "--show-profile", "pupil-player"]));
    assert!(
        shown.contains("[gaze]") && shown.contains("min = 0.6"),
        "{shown}"
    );
    let o = meshgaze(&["convert", "--show-profile", "nope"]);
    assert!(!o.status.success() && stderr(&o).contains("varjo-base"));
}

#[test]
fn inspect_lists_an_xdf_files_streams_and_their_measured_rates() {
    let Some(log) = public("xdf-piconeo2eye/test_pico_lsl.xdf") else {
        return;
    };
    let report = ok(&meshgaze(&["inspect", s(&log)]));
    assert!(
        report.contains("\"Unity.TobiiGaze\"") && report.contains("GazeRayDirectionX"),
        "{report}"
    );
    assert!(report.contains("the declared rate is wrong"), "{report}");
    let d = tempfile::tempdir().unwrap();
    let o = meshgaze(&["inspect", s(&log), "--out", s(&d.path().join("draft.toml"))]);
    assert!(
        !o.status.success() && stderr(&o).contains("[xdf]"),
        "{}",
        stderr(&o)
    );
    assert!(!d.path().join("draft.toml").exists());
}
