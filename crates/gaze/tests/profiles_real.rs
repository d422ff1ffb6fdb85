//! Every public lab log in ../shared/realdata/engine-logs/public read with the built-in profile
//! that header detection picks: sample counts, the self-check's physics (gaze near the head's
//! forward axis, eyes near the head), and clear errors for the logs that cannot convert alone.
//! Skipped when ../shared is absent.

use std::io::Write;
use std::path::{Path, PathBuf};

use meshgaze_gaze::formats::check::SelfCheck;
use meshgaze_gaze::formats::{ConvertOptions, LogSource};

fn public(rel: &str) -> Option<PathBuf> {
    let root = std::env::var_os("MESHGAZE_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    let p = root.join("realdata/engine-logs/public").join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipped: {} is absent", p.display());
        None
    }
}

/// Converts with the reader detected from the header (as `meshgaze convert --in LOG` does),
/// which must be the built-in profile `expect_profile`; returns the self-check.
fn convert(path: &Path, expect_profile: &str, o: &ConvertOptions) -> SelfCheck {
    let (_, check) = LogSource::Detect.read(path, o).unwrap();
    assert!(
        check
            .source
            .starts_with(&format!("--profile {expect_profile} (detected")),
        "{}",
        check.source
    );
    eprintln!("{}", check.report());
    check
}

/// A pose log with the identity pose at every timestamp of `column` (the gaze log's clock).
fn identity_pose_log(path: &Path, delimiter: char, column: &str, dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(delimiter).collect();
    let i = header.iter().position(|h| h.trim() == column).unwrap();
    let out = dir.join("pose.csv");
    let mut f = std::fs::File::create(&out).unwrap();
    writeln!(
        f,
        "timestamp,position_x,position_y,position_z,rotation_x,rotation_y,rotation_z,rotation_w"
    )
    .unwrap();
    for line in lines.filter(|l| !l.trim().is_empty()) {
        let t = line.split(delimiter).nth(i).unwrap().trim();
        writeln!(f, "{t},0,1.6,0,0,0,0,1").unwrap();
    }
    out
}

#[test]
fn vive_pro_eye_sranipal_logger() {
    let Some(p) = public("sranipal-eyedentify3d/TESTNA01_360VR_Fist3.csv") else {
        return;
    };
    let c = convert(&p, "eyedentify3d-vive", &ConvertOptions::default());
    // 1,665 rows and a blank last line (which pandas reads as a 1,666th row of NaN).
    assert_eq!(c.samples, 1665);
    let angle = c.gaze_head_angle_deg.unwrap();
    assert!(angle.median < 25.0, "{angle:?}");
    let eye = c.eye_head_distance_m.unwrap();
    // Per-eye origins are ~5.4 cm from the headset's reference point; cyclopean ~3.8 cm.
    assert!(eye.median < 0.08 && eye.median > 0.01, "{eye:?}");
    assert!((c.rate_hz.unwrap() - 125.0).abs() < 10.0, "{:?}", c.rate_hz);
    let repeated = c.repeated_head_poses.unwrap();
    assert!(repeated > 0.15 && repeated < 0.35, "{repeated}");
    assert!(
        c.invalid.iter().any(|r| r.reason.contains("eye_valid_")),
        "{:?}",
        c.invalid
    );
    assert!(c.warnings.is_empty(), "{:?}", c.warnings);
}

#[test]
fn header_only_sranipal_file_is_a_clear_error() {
    let Some(p) = public("sranipal-eyedentify3d/TESTVA03_2D_Spread9_HEADER_ONLY.csv") else {
        return;
    };
    let e = LogSource::Detect
        .read(&p, &ConvertOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("header but no rows"), "{e}");
}

#[test]
fn pico_neo_3_logger() {
    let Some(p) = public("pico-eyedentify3d/boxing_VR.csv") else {
        return;
    };
    let c = convert(&p, "eyedentify3d-pico", &ConvertOptions::default());
    assert_eq!(c.samples, 492);
    assert_eq!(c.samples - c.usable, 6, "{:?}", c.invalid);
    assert!((c.rate_hz.unwrap() - 90.0).abs() < 5.0, "{:?}", c.rate_hz);
    assert!(c.gaze_head_angle_deg.unwrap().median < 25.0);
    assert!(c.warnings.is_empty(), "{:?}", c.warnings);
}

/// A log with no head pose: detected as `profile`, an error naming `--pose` without one, and
/// converted with an identity pose log on the clock of its `clock` column.
fn with_identity_pose(p: &Path, profile: &str, clock: &str) -> SelfCheck {
    let e = LogSource::Detect
        .read(p, &ConvertOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("--pose"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let pose = identity_pose_log(p, ',', clock, dir.path());
    let o = ConvertOptions {
        pose: Some(pose),
        ..ConvertOptions::default()
    };
    convert(p, profile, &o)
}

#[test]
fn varjo_base_export_needs_a_pose_log() {
    let Some(p) =
        public("varjo-base-export/varjobase_varjo_gaze_output_2021-06-21_17-14-49-439.csv")
    else {
        return;
    };
    let c = with_identity_pose(&p, "varjo-base", "raw_timestamp");
    assert_eq!(c.samples, 4299);
    assert!(c.gaze_head_angle_deg.unwrap().median < 25.0);
}

#[test]
fn pupil_player_export_needs_a_pose_log() {
    let Some(p) = public("pupil-core-player/core_gaze_positions_tutorial10.csv") else {
        return;
    };
    let c = with_identity_pose(&p, "pupil-player", "gaze_timestamp");
    assert_eq!(c.samples, 2054);
    assert!(c.usable > 1500, "{}", c.usable);
}
