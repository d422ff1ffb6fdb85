//! The rough edges a new user meets, each pinned to its message: output folders that are not
//! empty, file modes, option conflicts, help defaults, negative numbers, OS errors, length
//! mismatches, missing columns, `info`'s units hint and `render` of raw hits.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::{listing, meshgaze, ok, s, stderr};

/// A sphere, and the folder of a recording of 3 simulated observers looking at it.
fn simulated(dir: &Path) -> (PathBuf, PathBuf) {
    let mesh = common::sphere_ply(dir, 3);
    common::simulate(dir, &mesh, "3", "3", &[]);
    (mesh, dir.join("sim"))
}

/// `meshgaze run` on the simulation, with `extra` flags.
fn run(mesh: &Path, sim: &Path, out: &Path, extra: &[&str]) -> Output {
    let (gaze, scene) = (sim.join("recording.csv"), sim.join("scene.toml"));
    let mut args = vec![
        "run",
        "--mesh",
        s(mesh),
        "--gaze",
        s(&gaze),
        "--scene",
        s(&scene),
        "--rays-per-sample",
        "8",
        "--splits",
        "1",
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    meshgaze(&args)
}

/// Fails with a message holding every one of `parts`.
fn fails_with(o: &Output, parts: &[&str]) {
    let e = stderr(o);
    assert!(!o.status.success(), "should fail: {e}");
    for p in parts {
        assert!(e.contains(p), "{p:?} not in: {e}");
    }
}

#[test]
fn a_non_empty_output_folder_is_refused_and_replaced_whole_with_force() {
    let tmp = tempfile::tempdir().unwrap();
    let (mesh, sim) = simulated(tmp.path());
    let out = tmp.path().join("run");
    ok(&run(&mesh, &sim, &out, &["--compare"]));
    assert!(out.join("compare.json").is_file() && out.join("vcs_hcd").is_dir());
    let before = listing(&out);
    let o = run(&mesh, &sim, &out, &[]);
    fails_with(
        &o,
        &[
            &format!(
                "{} is not empty (it holds compare.json, compare.md,",
                out.display()
            ),
            ", ...): pass --force to replace it, or choose another --out",
        ],
    );
    assert_eq!(listing(&out), before, "the refused run changed nothing");
    ok(&run(&mesh, &sim, &out, &["--force"]));
    let single = tmp.path().join("single");
    ok(&run(&mesh, &sim, &single, &[]));
    assert_eq!(
        listing(&out),
        listing(&single),
        "no stale vcs_*/ or compare.json"
    );
    assert_eq!(
        std::fs::read(out.join("vertex_saliency.npy")).unwrap(),
        std::fs::read(single.join("vertex_saliency.npy")).unwrap()
    );
    // An existing empty folder is fine.
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    ok(&run(&mesh, &sim, &empty, &[]));
    assert_eq!(listing(&empty), listing(&single));
}

#[test]
fn a_failed_run_with_force_leaves_the_old_folder_intact() {
    let tmp = tempfile::tempdir().unwrap();
    let (mesh, sim) = simulated(tmp.path());
    let out = tmp.path().join("run");
    ok(&run(&mesh, &sim, &out, &[]));
    let before = listing(&out);
    let saliency = std::fs::read(out.join("vertex_saliency.npy")).unwrap();
    // Hits of another mesh: the diffusion fails after the output folder was staged.
    let other = tmp.path().join("other");
    std::fs::create_dir(&other).unwrap();
    let small = common::sphere_ply(&other, 1);
    let o = meshgaze(&[
        "diffuse",
        "--mesh",
        s(&small),
        "--hits",
        s(&out.join("hits_vcs").join("face_hits.npy")),
        "--force",
        "--out",
        s(&out),
    ]);
    fails_with(&o, &["the hits have 1280 values but the mesh has 80 faces"]);
    assert_eq!(listing(&out), before);
    assert_eq!(
        std::fs::read(out.join("vertex_saliency.npy")).unwrap(),
        saliency
    );
    assert_eq!(
        listing(tmp.path()),
        ["other", "run", "sim", "sphere.ply"],
        "no staging left"
    );
}

#[cfg(unix)]
#[test]
fn outputs_honour_the_umask() {
    use std::os::unix::fs::PermissionsExt;
    let tmp = tempfile::tempdir().unwrap();
    let mesh = common::sphere_ply(tmp.path(), 2);
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    for (umask, file, dir) in [("022", 0o644, 0o755), ("077", 0o600, 0o700)] {
        let out = tmp.path().join(format!("sim{umask}"));
        let o = Command::new("sh")
            .arg("-c")
            .arg(format!(
                "umask {umask} && exec \"$0\" simulate --mesh \"$1\" --observers 1 --duration 1 --out \"$2\""
            ))
            .arg(env!("CARGO_BIN_EXE_meshgaze"))
            .arg(&mesh)
            .arg(&out)
            .output()
            .unwrap();
        ok(&o);
        assert_eq!(mode(&out), dir, "umask {umask}: folder");
        for name in listing(&out) {
            assert_eq!(mode(&out.join(&name)), file, "umask {umask}: {name}");
        }
    }
}

#[test]
fn options_that_would_be_ignored_are_errors_that_say_why() {
    let tmp = tempfile::tempdir().unwrap();
    let (mesh, sim) = simulated(tmp.path());
    let hits = tmp.path().join("no-hits.npy");
    let gt = tmp.path().join("gt");
    let diffuse = |extra: &[&str]| {
        let mut args = vec!["diffuse", "--mesh", s(&mesh), "--hits", s(&hits)];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--out", s(&gt)]);
        meshgaze(&args)
    };
    fails_with(
        &diffuse(&["--method", "euclidean", "--hcd-mode", "heat"]),
        &[
            "--hcd-mode would be ignored",
            "--method euclidean is not HCD",
        ],
    );
    fails_with(
        &diffuse(&["--method", "direct", "--sigma", "0.01"]),
        &["--sigma would be ignored: --method direct has no kernel"],
    );
    fails_with(
        &diffuse(&["--hcd-mode", "heat", "--merge-radius-sigmas", "0.3"]),
        &["--merge-radius-sigmas would be ignored"],
    );
    fails_with(&diffuse(&["--heat-steps", "6"]), &["pass --hcd-mode heat"]);
    let out = tmp.path().join("r");
    fails_with(
        &run(&mesh, &sim, &out, &["--strategy", "srs"]),
        &["--rays-per-sample would be ignored: --strategy srs casts one ray per sample"],
    );
    fails_with(
        &run(&mesh, &sim, &out, &["--compare", "--method", "euclidean"]),
        &["'--compare' cannot be used with '--method <METHOD>'"],
    );
    // Negative numbers reach the range check.
    fails_with(
        &diffuse(&["--sigma", "-0.1"]),
        &["sigma must be > 0, got -0.1"],
    );
    assert!(!out.exists() && !gt.exists());
}

/// The help of every command, one option per paragraph.
fn help_options(cmd: &[&str]) -> Vec<String> {
    let mut args = cmd.to_vec();
    args.push("--help");
    let text = ok(&meshgaze(&args));
    let mut options: Vec<String> = Vec::new();
    for line in text.lines() {
        if line.trim_start().starts_with('-') {
            options.push(line.trim().to_string());
        } else if let Some(last) = options.last_mut() {
            *last += " ";
            *last += line.trim();
        }
    }
    options
}

#[test]
fn help_shows_every_default_once() {
    let commands: [&[&str]; 13] = [
        &["sample"],
        &["align"],
        &["convert"],
        &["view"],
        &["diffuse"],
        &["eval"],
        &["run"],
        &["simulate"],
        &["demo"],
        &["info"],
        &["render"],
        &["study", "ablation"],
        &["study", "coverage"],
    ];
    for cmd in commands {
        for option in help_options(cmd) {
            assert!(
                option.matches("[default:").count() <= 1,
                "{cmd:?}: {option}"
            );
        }
    }
    let run = help_options(&["run"]);
    let find = |name: &str| {
        run.iter()
            .find(|o| o.starts_with(name))
            .unwrap_or_else(|| panic!("{name} in run --help"))
            .clone()
    };
    assert!(find("--splits").contains("[default: 5]"));
    assert!(find("--hcd-mode").contains("[default: geodesic]"));
    assert!(find("--heat-steps").contains("[default: 4]"));
    assert!(find("--force").contains("Replace an existing output folder whole"));
}

#[test]
fn an_os_error_is_printed_once() {
    let o = meshgaze(&["info", "--mesh", "/nonexistent.ply"]);
    fails_with(&o, &["/nonexistent.ply"]);
    assert_eq!(
        stderr(&o).matches("No such file or directory").count(),
        1,
        "{}",
        stderr(&o)
    );
    let tmp = tempfile::tempdir().unwrap();
    let mesh = common::sphere_ply(tmp.path(), 1);
    // A folder no one can create folders in, root included.
    let o = meshgaze(&[
        "simulate",
        "--mesh",
        s(&mesh),
        "--out",
        "/proc/meshgaze-out",
    ]);
    fails_with(&o, &["cannot prepare output folder /proc/meshgaze-out"]);
    assert_eq!(stderr(&o).matches("(os error").count(), 1, "{}", stderr(&o));
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let locked = tmp.path().join("locked.ply");
        std::fs::copy(&mesh, &locked).unwrap();
        std::fs::set_permissions(&locked, std::fs::Permissions::from_mode(0o000)).unwrap();
        if std::fs::read(&locked).is_err() {
            // Not root: the file is unreadable.
            let o = meshgaze(&["info", "--mesh", s(&locked)]);
            fails_with(&o, &["locked.ply", "Permission denied"]);
            assert_eq!(
                stderr(&o).matches("Permission denied").count(),
                1,
                "{}",
                stderr(&o)
            );
        }
        let ro = tmp.path().join("ro");
        std::fs::create_dir(&ro).unwrap();
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
        if std::fs::write(ro.join("probe"), b"x").is_err() {
            let o = meshgaze(&["simulate", "--mesh", s(&mesh), "--out", s(&ro.join("x"))]);
            fails_with(&o, &["Permission denied"]);
            assert_eq!(
                stderr(&o).matches("Permission denied").count(),
                1,
                "{}",
                stderr(&o)
            );
        }
    }
}

#[test]
fn a_length_mismatch_names_both_lengths_and_missing_columns_only_required_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let mesh = common::sphere_ply(tmp.path(), 2);
    let pred = tmp.path().join("pred.txt");
    std::fs::write(&pred, "0.5\n".repeat(100)).unwrap();
    let o = meshgaze(&[
        "eval",
        "--mesh",
        s(&mesh),
        "--pred",
        s(&pred),
        "--truth",
        s(&pred),
        "--out",
        s(&tmp.path().join("m.json")),
    ]);
    fails_with(
        &o,
        &["pred has 100 values, but the mesh has 162 vertices (or 320 faces with --per-face)"],
    );
    let gaze = tmp.path().join("gaze.csv");
    std::fs::write(&gaze, "subject,t,head_x\nA,0,0\n").unwrap();
    let o = meshgaze(&[
        "sample",
        "--mesh",
        s(&mesh),
        "--gaze",
        s(&gaze),
        "--out",
        s(&tmp.path().join("h")),
    ]);
    fails_with(&o, &["missing column(s) head_y", "head_qw"]);
    assert!(!stderr(&o).contains("eye_"), "{}", stderr(&o));
}

#[test]
fn info_prints_extents_and_a_units_hint() {
    let tmp = tempfile::tempdir().unwrap();
    // A sphere of 122.6 mm across.
    let sphere = meshgaze_mesh::procedural::icosphere(61.32, 2);
    let path = tmp.path().join("mm.ply");
    meshgaze_export::write_mesh_ply(&path, &sphere, None, None, &[]).unwrap();
    let text = ok(&meshgaze(&["info", "--mesh", s(&path)]));
    assert!(text.contains("  AABB              122.6"), "{text}");
    assert!(
        text.contains(
            "diagonal 212.4: likely millimetres; set units = \"mm\" or mesh_size in the scene"
        ),
        "{text}"
    );
}

#[test]
fn render_shows_raw_hits_and_unnormalized_maps_over_their_range() {
    let tmp = tempfile::tempdir().unwrap();
    let (mesh, sim) = simulated(tmp.path());
    let out = tmp.path().join("run");
    ok(&run(&mesh, &sim, &out, &[]));
    let png = |name: &str| tmp.path().join(name);
    let render = |maps: &[&Path], out: &Path| {
        let mut args = vec!["render", "--mesh", s(&mesh), "--views", "2", "--size", "96"];
        for m in maps {
            args.extend_from_slice(&["--map", s(m)]);
        }
        args.extend_from_slice(&["--out", s(out)]);
        meshgaze(&args)
    };
    let hits = out.join("hits_vcs").join("face_hits.npy");
    ok(&render(&[&hits], &png("hits.png")));
    // The same map scaled to [0, 1] renders the same views; only the bar's labels differ.
    let raw = meshgaze_export::read_values(&hits).unwrap();
    let max = raw.iter().fold(0.0f32, |m, &v| m.max(v));
    assert!(max > 1.0, "raw hits exceed 1");
    let unit: Vec<f32> = raw.iter().map(|&v| v / max).collect();
    let scaled = tmp.path().join("scaled.npy");
    meshgaze_export::write_npy(&scaled, &unit).unwrap();
    ok(&render(&[&scaled], &png("scaled.png")));
    assert_ne!(
        std::fs::read(png("hits.png")).unwrap(),
        std::fs::read(png("scaled.png")).unwrap(),
        "the bar shows the hit counts"
    );
    // Several maps from different folders: titled by folder and file, with the pipeline.
    let o = render(&[&hits, &out.join("vertex_saliency.npy")], &png("both.png"));
    ok(&o);
}
