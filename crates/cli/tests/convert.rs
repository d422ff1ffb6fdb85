//! `meshgaze convert` and `--gaze-format` end to end: the real Tobii Pro Unity log cast against a
//! mesh in front of the wearer (skipped when ../shared is absent), bit-identical hits through
//! `convert` and directly, and bad input that leaves no output.

mod common;

use std::path::{Path, PathBuf};

use common::{meshgaze, ok, s, sphere_ply, stderr};

fn real_log() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/realdata/engine-logs/tobii-pro-unity-vive-pro-eye.csv");
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipped: ../shared/realdata/engine-logs is absent");
        None
    }
}

/// A Unity-frame scene with the sphere 2 m along the log's combined gaze (origin about
/// (432.39, 407.22, 462.19), direction about (0.815, -0.228, -0.533)).
fn scene_file(dir: &Path, handedness: &str) -> PathBuf {
    let p = dir.join("scene.toml");
    let (o, d) = ([432.3862, 407.2167, 462.1914], [0.8149, -0.2280, -0.5329]);
    let at: Vec<String> = (0..3).map(|i| format!("{}", o[i] + 2.0 * d[i])).collect();
    std::fs::write(
        &p,
        format!(
            "units = \"m\"\nhandedness = \"{handedness}\"\nmesh_position = [{}]\n",
            at.join(", ")
        ),
    )
    .unwrap();
    p
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn the_real_tobii_log_is_cast_against_a_mesh_in_front_of_the_wearer() {
    let Some(log) = real_log() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let mesh = sphere_ply(d, 3);
    let scene = scene_file(d, "unity");
    // `meshgaze sample` of `gaze` (with `flags`) into `d/out`.
    let sample = |gaze: &Path, scene: &Path, out: &str, flags: &[&str]| {
        let out = d.join(out);
        let mut args = vec![
            "sample",
            "--mesh",
            s(&mesh),
            "--gaze",
            s(gaze),
            "--scene",
            s(scene),
        ];
        args.extend(flags);
        args.extend(["--out", s(&out)]);
        (meshgaze(&args), out)
    };
    let tobii = ["--gaze-format", "tobii-pro-unity"];
    let (o, direct) = sample(
        &log,
        &scene,
        "direct",
        &[tobii[0], tobii[1], "--strategy", "srs"],
    );
    ok(&o);
    let rec = summary(&direct);
    assert_eq!(rec["samples_total"], 5);
    assert_eq!(rec["samples_valid"], 4);
    assert_eq!(
        rec["rays_hit"], 4,
        "every valid gaze ray hits the sphere: {rec}"
    );
    assert_eq!(rec["rays_kept"], 4);
    // The same through an intermediate canonical CSV.
    let csv = d.join("gaze.csv");
    ok(&meshgaze(&[
        "convert",
        "--from",
        "tobii-pro-unity",
        "--in",
        s(&log),
        "--out",
        s(&csv),
    ]));
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(
        text.starts_with("# meshgaze convert --from tobii-pro-unity: unity frame"),
        "{text}"
    );
    let (o, via) = sample(&csv, &scene, "via", &["--strategy", "srs"]);
    ok(&o);
    for f in ["face_hits.npy", "face_hits_odd.npy", "face_hits_even.npy"] {
        assert_eq!(
            std::fs::read(direct.join(f)).unwrap(),
            std::fs::read(via.join(f)).unwrap(),
            "{f}"
        );
    }
    // The same log read with the adapter's profile: the same hits, and its self-check on stderr.
    let (o, profiled) = sample(
        &log,
        &scene,
        "profiled",
        &["--gaze-profile", "tobii-pro-unity", "--strategy", "srs"],
    );
    ok(&o);
    assert!(
        stderr(&o).contains("self-check (--profile tobii-pro-unity)"),
        "{}",
        stderr(&o)
    );
    for f in ["face_hits.npy", "face_hits_odd.npy", "face_hits_even.npy"] {
        assert_eq!(
            std::fs::read(direct.join(f)).unwrap(),
            std::fs::read(profiled.join(f)).unwrap(),
            "{f}"
        );
    }
    // VCS over the head form: the bundles land on the sphere too.
    let (o, head) = sample(
        &log,
        &scene,
        "head",
        &[tobii[0], tobii[1], "--eye-frame", "head"],
    );
    ok(&o);
    let rec = summary(&head);
    assert_eq!(rec["samples_valid"], 4);
    assert!(rec["rays_kept"].as_u64().unwrap() > 300, "{rec}");
    // A right-handed scene for a Unity log is refused, not silently mirrored.
    let (o, _) = sample(&log, &scene_file(d, "right"), "wrong", &tobii);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("handedness = \"unity\""),
        "{}",
        stderr(&o)
    );
    assert!(!d.join("wrong").exists());
}

#[test]
fn bad_logs_are_errors_naming_file_line_and_column_and_write_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let out = d.join("gaze.csv");
    let cases: [(&str, &str, &[&str], &[&str]); 4] = [
        (
            "missing.csv",
            "Timestamp,GazeRay.Origin,GazeRay.Direction\n1,\"(0, 0, 0)\",\"(0, 0, 1)\"\n",
            &["--from", "tobii-xr", "--eye-frame", "world"],
            &["missing.csv", "line 1", "`GazeRay.IsValid`"],
        ),
        (
            "vector.csv",
            "Timestamp,GazeRay.Origin,GazeRay.Direction,GazeRay.IsValid\n1,\"(0, 0, 0)\",\"(0, 0, 1)\",True\n2,\"(0, 0)\",\"(0, 0, 1)\",True\n",
            &["--from", "tobii-xr", "--eye-frame", "world"],
            &["vector.csv", "line 3", "GazeRay.Origin", "(0, 0)"],
        ),
        (
            "order.csv",
            "Timestamp,GazeRay.Origin,GazeRay.Direction,GazeRay.IsValid\n2,\"(0, 0, 0)\",\"(0, 0, 1)\",True\n1,\"(0, 0, 0)\",\"(0, 0, 1)\",True\n",
            &["--from", "tobii-xr", "--eye-frame", "world"],
            &["order.csv", "line 3", "Timestamp", "decrease"],
        ),
        (
            "local.csv",
            "Timestamp,GazeRay.Origin,GazeRay.Direction,GazeRay.IsValid\n1,\"(0, 0, 0)\",\"(0, 0, 1)\",True\n2,\"(0, 0, 0)\",\"(0, 0, 1)\",True\n",
            &["--from", "tobii-xr", "--eye-frame", "head", "--pose", "POSE"],
            &["local.csv", "pose.csv", "line 2", "`timestamp`", "does not overlap"],
        ),
    ];
    let pose = d.join("pose.csv");
    std::fs::write(
        &pose,
        "timestamp,position,rotation\n10,\"(0, 0, 0)\",\"(0, 0, 0, 1)\"\n",
    )
    .unwrap();
    for (name, text, flags, expected) in cases {
        let log = d.join(name);
        std::fs::write(&log, text).unwrap();
        let mut args = vec!["convert", "--in", s(&log), "--out", s(&out)];
        args.extend(
            flags
                .iter()
                .map(|f| if *f == "POSE" { s(&pose) } else { f }),
        );
        let o = meshgaze(&args);
        assert!(!o.status.success(), "{name} was accepted");
        let e = stderr(&o);
        for x in expected {
            assert!(e.contains(x), "{name}: {x:?} not in {e}");
        }
        assert!(!out.exists(), "{name} left an output file");
    }
    // A correct log converts, and reads back as canonical CSV.
    let log = d.join("order.csv");
    std::fs::write(&log, "Timestamp,GazeRay.Origin,GazeRay.Direction,GazeRay.IsValid\n1,\"(0, 1.5, 0)\",\"(0, 0, 1)\",True\n1.5,\"(0, 1.5, 0)\",\"(0, 0, 1)\",False\n").unwrap();
    ok(&meshgaze(&[
        "convert",
        "--from",
        "tobii-xr",
        "--eye-frame",
        "world",
        "--subject",
        "P07",
        "--in",
        s(&log),
        "--out",
        s(&out),
    ]));
    let text = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(
        rows[0],
        "subject,t,origin_x,origin_y,origin_z,dir_x,dir_y,dir_z,valid"
    );
    assert_eq!(
        rows[1],
        "P07,0.000000,0.0000000,1.5000000,0.0000000,0.0000000,0.0000000,1.0000000,1"
    );
    assert_eq!(
        rows[2],
        "P07,0.500000,0.0000000,1.5000000,0.0000000,0.0000000,0.0000000,1.0000000,0"
    );
}

#[test]
fn several_logs_convert_into_one_recording_named_by_their_stems() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let header = "Timestamp,GazeRay.Origin,GazeRay.Direction,GazeRay.IsValid\n";
    let logs = [
        (
            "P01",
            "1,\"(0, 1.5, 0)\",\"(0, 0, 1)\",True\n2,\"(0, 1.5, 0)\",\"(0, 0.1, 1)\",True\n",
        ),
        (
            "P02",
            "1,\"(0.1, 1.5, 0)\",\"(0, 0, 1)\",False\n3,\"(0, 1.6, 0)\",\"(0.2, 0, 1)\",True\n",
        ),
    ];
    let flags = ["--from", "tobii-xr", "--eye-frame", "world"];
    let mut paths = Vec::new();
    let mut expected = String::new();
    for (stem, rows) in logs {
        let log = d.join(format!("{stem}.csv"));
        std::fs::write(&log, format!("{header}{rows}")).unwrap();
        // One log at a time, then the rows concatenated under one header.
        let one = d.join(format!("{stem}-canonical.csv"));
        let mut args = vec!["convert", "--in", s(&log), "--out", s(&one)];
        args.extend(flags);
        ok(&meshgaze(&args));
        let text = std::fs::read_to_string(&one).unwrap();
        let lines = text.lines().filter(|l| !l.starts_with('#'));
        let skip = usize::from(!expected.is_empty());
        for line in lines.skip(skip) {
            expected.push_str(line);
            expected.push('\n');
        }
        paths.push(log);
    }
    let out = d.join("all.csv");
    let mut args = vec![
        "convert",
        "--in",
        s(&paths[0]),
        s(&paths[1]),
        "--out",
        s(&out),
    ];
    args.extend(flags);
    ok(&meshgaze(&args));
    let text = std::fs::read_to_string(&out).unwrap();
    let got: String = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_eq!(got, expected);
    assert!(got.contains("\nP01,") && got.contains("\nP02,"), "{got}");
    // --subject names one log; with two it is an error, and nothing is written.
    let refused = d.join("refused.csv");
    let mut args = vec![
        "convert",
        "--subject",
        "X",
        "--in",
        s(&paths[0]),
        s(&paths[1]),
    ];
    args.extend(["--out", s(&refused)]);
    args.extend(flags);
    let o = meshgaze(&args);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--subject"), "{}", stderr(&o));
    assert!(!refused.exists());
}
