//! The real Tobii Pro SDK for Unity log (HTC Vive Pro Eye) in ../shared/realdata/engine-logs:
//! every world ray against the quoted fields parsed by hand here, and the head form (local rays
//! composed with the HMD pose) against the world form. Skipped when ../shared is absent.

use std::path::PathBuf;

use glam::DVec3;
use meshgaze_gaze::formats::{convert, ConvertOptions, Eye, EyeFrame, Format};
use meshgaze_gaze::Frame;

fn log() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/realdata/engine-logs/tobii-pro-unity-vive-pro-eye.csv");
    if p.exists() {
        Some(p)
    } else {
        eprintln!(
            "skipped: ../shared/realdata/engine-logs/tobii-pro-unity-vive-pro-eye.csv is absent"
        );
        None
    }
}

/// The log's rows as header -> field maps, split by hand: commas outside double quotes.
fn rows(text: &str) -> Vec<std::collections::HashMap<String, String>> {
    let split = |line: &str| {
        let mut fields = vec![String::new()];
        let mut quoted = false;
        for c in line.chars() {
            match c {
                '"' => quoted = !quoted,
                ',' if !quoted => fields.push(String::new()),
                _ => fields.last_mut().unwrap().push(c),
            }
        }
        fields
    };
    let mut lines = text.lines();
    let header = split(lines.next().unwrap());
    lines
        .map(|l| header.iter().cloned().zip(split(l)).collect())
        .collect()
}

/// `(x, y, z)` or `(x, y, z, w)` by hand.
fn parts(field: &str) -> Vec<f64> {
    field
        .trim_matches(|c| c == '(' || c == ')')
        .split(", ")
        .map(|s| s.parse().unwrap())
        .collect()
}

fn v3(field: &str) -> DVec3 {
    let p = parts(field);
    assert_eq!(p.len(), 3, "{field}");
    DVec3::new(p[0], p[1], p[2])
}

/// Rotation of `v` by the unit quaternion (x, y, z, w): v + 2 w (u x v) + 2 u x (u x v).
fn rotate(q: &[f64], v: DVec3) -> DVec3 {
    let n = (q.iter().map(|c| c * c).sum::<f64>()).sqrt();
    let (u, w) = (DVec3::new(q[0], q[1], q[2]) / n, q[3] / n);
    v + 2.0 * w * u.cross(v) + 2.0 * u.cross(u.cross(v))
}

#[test]
fn every_world_ray_matches_the_quoted_fields_and_the_head_form_agrees() {
    let Some(path) = log() else { return };
    let text = std::fs::read_to_string(&path).unwrap();
    let rows = rows(&text);
    let world = convert(Format::TobiiProUnity, &path, &ConvertOptions::default()).unwrap();
    assert_eq!(world.handedness, Some(Frame::UNITY));
    assert_eq!(world.recording.samples.len(), rows.len());
    let t0: f64 = rows[0]["DeviceTimeStamp"].parse().unwrap();
    let mut valid = 0;
    for (k, (row, s)) in rows.iter().zip(&world.recording.samples).enumerate() {
        let ts: f64 = row["DeviceTimeStamp"].parse().unwrap();
        assert!((s.t - (ts - t0) * 1e-6).abs() < 1e-9, "row {k}: t");
        let flagged = row["CombinedGazeRayWorldValid"] == "True";
        assert_eq!(s.valid, flagged, "row {k}");
        match s.usable_ray() {
            Some(r) => {
                let o = v3(&row["CombinedGazeRayWorldOrigin"]);
                let d = v3(&row["CombinedGazeRayWorldDirection"]);
                let d = d / d.length();
                assert!(
                    (r.origin - o).length() < 1e-6,
                    "row {k}: {} vs {o}",
                    r.origin
                );
                assert!(
                    (r.direction - d).length() < 1e-6,
                    "row {k}: {} vs {d}",
                    r.direction
                );
                // In meshgaze's right-handed frame: z mirrored.
                let m = Frame::UNITY.vector(r.origin);
                assert!((m - DVec3::new(o.x, o.y, -o.z)).length() < 1e-6);
                valid += 1;
            }
            None => assert!(!flagged, "row {k} is flagged valid but was skipped"),
        }
    }
    assert_eq!(valid, rows.len() - 1, "the first row has no combined ray");

    for (eye, side) in [
        (Eye::Left, "Left"),
        (Eye::Right, "Right"),
        (Eye::Combined, "Combined"),
    ] {
        let head = convert(
            Format::TobiiProUnity,
            &path,
            &ConvertOptions {
                eye_frame: Some(EyeFrame::Head),
                eye: Some(eye),
                ..ConvertOptions::default()
            },
        )
        .unwrap();
        for (k, (row, s)) in rows.iter().zip(&head.recording.samples).enumerate() {
            let Some(r) = s.usable_ray() else {
                assert_eq!(k, 0, "only the first row lacks eye data");
                continue;
            };
            // By hand: pose position + R(pose) * local origin, R(pose) * local direction.
            let q = parts(&row["Pose_Rotation"]);
            assert_eq!(q.len(), 4, "Pose_Rotation is a quaternion");
            let p = v3(&row["Pose_Position"]);
            let local = |e: &str| {
                (
                    v3(&row[&format!("{e}GazeOrigin")]),
                    v3(&row[&format!("{e}GazeDirection")]),
                )
            };
            let (lo, ld) = match side {
                "Combined" => {
                    let ((a, da), (b, db)) = (local("Left"), local("Right"));
                    ((a + b) * 0.5, da / da.length() + db / db.length())
                }
                e => local(e),
            };
            let o = p + rotate(&q, lo);
            let d = rotate(&q, ld).normalize();
            assert!(
                (r.origin - o).length() < 1e-6,
                "{side} row {k}: {} vs {o}",
                r.origin
            );
            assert!((r.direction - d).length() < 1e-6, "{side} row {k}");
            // The SDK's own world ray of that eye: the same to float32 precision at ~460 m
            // (ulp 3e-5 m) and the pose interpolated from its history.
            let wo = v3(&row[&format!("{side}GazeRayWorldOrigin")]);
            let wd = v3(&row[&format!("{side}GazeRayWorldDirection")]).normalize();
            assert!(
                (r.origin - wo).length() < 5e-4,
                "{side} row {k}: head {} vs world {wo}",
                r.origin
            );
            assert!(
                r.direction.angle_between(wd) < 1e-4,
                "{side} row {k}: {}",
                r.direction.angle_between(wd)
            );
        }
    }
}
