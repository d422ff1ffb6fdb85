//! End-to-end checks of the `meshgaze` binary: outputs, summaries and bad input.

use std::path::Path;

use meshgaze_export::{read_npy_u32, read_npz_u32};

mod common;
use common::{listing, meshgaze, s, stderr};

/// Everything in `dir` (names), to prove a failed command left nothing.
#[test]
fn simulate_then_sample_writes_consistent_outputs() {
    let tmp = tempfile::tempdir().unwrap();
    let mesh = common::sphere_ply(tmp.path(), 4);
    let sim = tmp.path().join("sim");
    let o = meshgaze(&[
        "simulate",
        "--mesh",
        s(&mesh),
        "--observers",
        "3",
        "--duration",
        "4",
        "--seed",
        "2",
        "--out",
        s(&sim),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "recording.csv",
        "scene.toml",
        "truth.npy",
        "fixations.csv",
        "simulation.json",
    ] {
        assert!(sim.join(f).is_file(), "{f}");
    }
    let out = tmp.path().join("hits");
    let o = meshgaze(&[
        "sample",
        "--mesh",
        s(&mesh),
        "--gaze",
        s(&sim.join("recording.csv")),
        "--scene",
        s(&sim.join("scene.toml")),
        "--seed",
        "4",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let total = read_npy_u32(&out.join("face_hits.npy")).unwrap();
    let odd = read_npy_u32(&out.join("face_hits_odd.npy")).unwrap();
    let even = read_npy_u32(&out.join("face_hits_even.npy")).unwrap();
    let by = read_npz_u32(&out.join("face_hits_by_subject.npz")).unwrap();
    assert_eq!(total.len(), 20 * 256);
    assert_eq!(
        by.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>(),
        vec!["P01", "P02", "P03"]
    );
    for f in 0..total.len() {
        assert_eq!(total[f], odd[f] + even[f]);
        assert_eq!(total[f], by.iter().map(|(_, a)| a[f]).sum::<u32>());
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "faces",
        "subjects",
        "samples_total",
        "samples_valid",
        "rays_cast",
        "rays_hit",
        "rays_kept",
        "coverage",
        "strategy",
        "params",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(summary["samples_total"], 3 * 360);
    assert_eq!(summary["strategy"], "vcs");
    assert_eq!(summary["params"]["rays_per_sample"], 100);
    assert_eq!(summary["params"]["seed"], 4);
    let kept: u64 = total.iter().map(|&h| h as u64).sum();
    assert_eq!(summary["rays_kept"], kept);
    assert_eq!(
        summary["rays_cast"],
        summary["samples_valid"].as_u64().unwrap() * 100
    );
    let covered = total.iter().filter(|&&h| h > 0).count() as f64 / total.len() as f64;
    assert!((summary["coverage"].as_f64().unwrap() - covered).abs() < 1e-12);

    // The same seed gives the same hits; SRS casts one ray per valid sample.
    let again = tmp.path().join("again");
    let srs = tmp.path().join("srs");
    let (rec, scene) = (sim.join("recording.csv"), sim.join("scene.toml"));
    let common = [
        "--mesh",
        s(&mesh),
        "--gaze",
        s(&rec),
        "--scene",
        s(&scene),
        "--seed",
        "4",
    ];
    let o = meshgaze(
        &[
            &["sample", "--threads", "1"],
            &common[..],
            &["--out", s(&again)],
        ]
        .concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(read_npy_u32(&again.join("face_hits.npy")).unwrap(), total);
    let o = meshgaze(
        &[
            &["sample", "--strategy", "srs"],
            &common[..],
            &["--out", s(&srs)],
        ]
        .concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let srs_summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(srs.join("summary.json")).unwrap()).unwrap();
    assert_eq!(srs_summary["rays_cast"], summary["samples_valid"]);
    assert!(srs_summary["coverage"].as_f64().unwrap() < summary["coverage"].as_f64().unwrap());
}

/// Runs `sample` with a bad input and checks the error mentions `expect` and no output exists.
fn fails_cleanly(tmp: &Path, mesh: &Path, gaze: &Path, expect: &[&str]) {
    let out = tmp.join("out");
    let before = listing(tmp);
    let o = meshgaze(&[
        "sample",
        "--mesh",
        s(mesh),
        "--gaze",
        s(gaze),
        "--out",
        s(&out),
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    for x in expect {
        assert!(e.contains(x), "error {e:?} lacks {x:?}");
    }
    assert!(!e.contains("panicked"), "{e}");
    assert_eq!(listing(tmp), before, "no output files");
}

const HEADER: &str = "subject,t,origin_x,origin_y,origin_z,dir_x,dir_y,dir_z\n";

#[test]
fn bad_inputs_give_clear_errors_and_no_output() {
    let tmp = tempfile::tempdir().unwrap();
    let mesh = common::sphere_ply(tmp.path(), 4);
    let good = tmp.path().join("good.csv");
    std::fs::write(&good, format!("{HEADER}A,0,0,0,3,0,0,-1\n")).unwrap();

    let missing = tmp.path().join("missing.csv");
    std::fs::write(
        &missing,
        "subject,t,origin_x,origin_y,origin_z\nA,0,0,0,3\n",
    )
    .unwrap();
    fails_cleanly(
        tmp.path(),
        &mesh,
        &missing,
        &["missing.csv", "missing column", "dir_x"],
    );

    let malformed = tmp.path().join("malformed.csv");
    std::fs::write(
        &malformed,
        format!("{HEADER}A,0,0,0,3,0,0,-1\nA,0.01,0,0,3,0,north,-1\n"),
    )
    .unwrap();
    fails_cleanly(
        tmp.path(),
        &mesh,
        &malformed,
        &["malformed.csv", "line 3", "dir_y", "north"],
    );

    let truncated = tmp.path().join("truncated.ply");
    let bytes = std::fs::read(&mesh).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() - 100]).unwrap();
    fails_cleanly(tmp.path(), &truncated, &good, &["truncated.ply"]);

    let empty = tmp.path().join("empty.obj");
    std::fs::write(&empty, "# nothing here\n").unwrap();
    fails_cleanly(tmp.path(), &empty, &good, &["empty.obj", "empty"]);

    let nan_mesh = tmp.path().join("nan.obj");
    std::fs::write(&nan_mesh, "v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n").unwrap();
    fails_cleanly(tmp.path(), &nan_mesh, &good, &["nan.obj"]);

    let unknown = tmp.path().join("mesh.xyz");
    std::fs::write(&unknown, "1 2 3\n").unwrap();
    fails_cleanly(
        tmp.path(),
        &unknown,
        &good,
        &["mesh.xyz", "unknown mesh extension"],
    );

    let absent = tmp.path().join("absent.csv");
    fails_cleanly(tmp.path(), &mesh, &absent, &["absent.csv"]);
}

#[test]
fn nan_and_invalid_samples_are_skipped_and_counted() {
    let tmp = tempfile::tempdir().unwrap();
    let mesh = common::sphere_ply(tmp.path(), 4);
    let gaze = tmp.path().join("g.csv");
    std::fs::write(
        &gaze,
        "subject,t,origin_x,origin_y,origin_z,dir_x,dir_y,dir_z,valid\n\
         A,0,0,0,3,0,0,-1,1\nA,0.01,0,0,3,NaN,0,-1,1\nA,0.02,0,0,3,0,0,0,1\nA,0.03,0,0,3,0,0,-1,0\nA,0.04,0.1,0,3,0,0,-1,true\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    let o = meshgaze(&[
        "sample",
        "--mesh",
        s(&mesh),
        "--gaze",
        s(&gaze),
        "--strategy",
        "srs",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["samples_total"], 5);
    assert_eq!(summary["samples_valid"], 2);
    assert_eq!(summary["samples_skipped"]["non_finite"], 1);
    assert_eq!(summary["samples_skipped"]["zero_direction"], 1);
    assert_eq!(summary["samples_skipped"]["flagged_invalid"], 1);
    assert_eq!(summary["rays_kept"], 2);
}

#[test]
fn every_command_has_help() {
    for cmd in ["sample", "simulate", "diffuse", "run", "demo", "info"] {
        let o = meshgaze(&[cmd, "--help"]);
        assert!(o.status.success(), "{cmd}: {}", stderr(&o));
        assert!(String::from_utf8_lossy(&o.stdout).contains("--"), "{cmd}");
    }
}

#[test]
fn info_reports_topology() {
    let tmp = tempfile::tempdir().unwrap();
    let mesh = common::sphere_ply(tmp.path(), 4);
    let o = meshgaze(&["info", "--json", "--mesh", s(&mesh)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["load"]["faces"], 5120);
    assert_eq!(r["topology"]["components"], 1);
    assert_eq!(r["topology"]["boundary_edges"], 0);
}

#[test]
fn demo_runs_and_prints_the_table() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("demo");
    let demo = |out: &Path| {
        meshgaze(&[
            "demo",
            "--observers",
            "2",
            "--duration",
            "3",
            "--out",
            s(out),
        ])
    };
    let o = demo(&out);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("| VCS |") && text.contains("| SRS |"),
        "{text}"
    );
    for f in [
        "demo_scene.ply",
        "recording.csv",
        "scene.toml",
        "hits_vcs/face_hits.npy",
        "hits_srs/summary.json",
        "vcs_hcd/saliency.ply",
        "srs_euclidean/saliency.ply",
        "compare.json",
        "compare.md",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    assert!(
        text.contains("VCS + HCD") && text.contains("SRS + EUCLIDEAN"),
        "{text}"
    );
    let vcs = read_npy_u32(&out.join("hits_vcs/face_hits.npy")).unwrap();
    let srs = read_npy_u32(&out.join("hits_srs/face_hits.npy")).unwrap();
    let covered = |h: &[u32]| h.iter().filter(|&&x| x > 0).count();
    assert!(
        covered(&vcs) > 2 * covered(&srs),
        "VCS covers more faces than SRS"
    );
    // The README's first command can be run again: a rerun replaces the previous demo whole
    // (a stray file is gone), while a folder the demo did not write is refused.
    std::fs::write(out.join("stray.txt"), "old").unwrap();
    let again = demo(&out);
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(out.join("compare.json").is_file() && !out.join("stray.txt").exists());
    let other = tmp.path().join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "mine").unwrap();
    let refused = demo(&other);
    assert!(!refused.status.success());
    assert!(stderr(&refused).contains("--force"), "{}", stderr(&refused));
    assert!(other.join("notes.txt").is_file());
}

#[test]
fn diffuse_and_run_write_the_ground_truth() {
    use meshgaze_export::{read_npy_f32, write_npy};
    let tmp = tempfile::tempdir().unwrap();
    let mesh = common::sphere_ply(tmp.path(), 4);
    let faces = 5120;
    // A few hit faces.
    let mut hits = vec![0u32; faces];
    for f in (0..faces).step_by(301) {
        hits[f] = 3;
    }
    let hp = tmp.path().join("hits.npy");
    write_npy(&hp, &hits).unwrap();
    for (method, mode) in [
        ("hcd", "geodesic"),
        ("hcd", "heat"),
        ("euclidean", "geodesic"),
        ("direct", "geodesic"),
    ] {
        let out = tmp.path().join(format!("gt-{method}-{mode}"));
        let mut args = vec![
            "diffuse",
            "--mesh",
            s(&mesh),
            "--hits",
            s(&hp),
            "--method",
            method,
        ];
        // The HCD mode is an error with the other methods, which have none.
        if method == "hcd" {
            args.extend_from_slice(&["--hcd-mode", mode]);
        }
        args.extend_from_slice(&["--out", s(&out)]);
        let o = meshgaze(&args);
        assert!(o.status.success(), "{method}: {}", stderr(&o));
        let v = read_npy_f32(&out.join("vertex_saliency.npy")).unwrap();
        let f = read_npy_f32(&out.join("face_saliency.npy")).unwrap();
        assert_eq!((v.len(), f.len()), (2562, faces));
        assert!(v.iter().all(|x| (0.0..=1.0).contains(x)));
        assert_eq!(v.iter().cloned().fold(0.0, f32::max), 1.0);
        let ply = std::fs::read(out.join("saliency.ply")).unwrap();
        assert!(String::from_utf8_lossy(&ply[..400]).contains("property float quality"));
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["diffusion"]["method"], method);
        assert_eq!(summary["diffusion"]["sigma"], 0.02);
        assert_eq!(summary["map"]["smoothing_iterations"], 10);
        assert!(summary["mesh_hash"].is_string());
    }
    // Wrong face count: a clear error and no output.
    let short = tmp.path().join("short.npy");
    write_npy(&short, &hits[..100]).unwrap();
    let out = tmp.path().join("bad");
    let o = meshgaze(&[
        "diffuse",
        "--mesh",
        s(&mesh),
        "--hits",
        s(&short),
        "--out",
        s(&out),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("100 values") && stderr(&o).contains("5120 faces"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
    // Zero hits: an all-zero map and a warning, not NaN.
    let zero = tmp.path().join("zero.npy");
    write_npy(&zero, &vec![0u32; faces]).unwrap();
    let out = tmp.path().join("zero-gt");
    let o = meshgaze(&[
        "diffuse",
        "--mesh",
        s(&mesh),
        "--hits",
        s(&zero),
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning"));
    assert!(read_npy_f32(&out.join("vertex_saliency.npy"))
        .unwrap()
        .iter()
        .all(|&x| x == 0.0));
}

#[test]
fn run_compare_builds_six_pipelines() {
    let tmp = tempfile::tempdir().unwrap();
    let mesh = common::sphere_ply(tmp.path(), 4);
    let sim = tmp.path().join("sim");
    let o = meshgaze(&[
        "simulate",
        "--mesh",
        s(&mesh),
        "--observers",
        "4",
        "--duration",
        "3",
        "--out",
        s(&sim),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = tmp.path().join("cmp");
    let (rec, scene) = (sim.join("recording.csv"), sim.join("scene.toml"));
    let o = meshgaze(&[
        "run",
        "--mesh",
        s(&mesh),
        "--gaze",
        s(&rec),
        "--scene",
        s(&scene),
        "--compare",
        "--splits",
        "2",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("compare.json")).unwrap()).unwrap();
    let rows = c["pipelines"].as_array().unwrap();
    assert_eq!(rows.len(), 6);
    for r in rows {
        let ic = r["ic_odd_even"].as_f64().unwrap();
        assert!(ic > 0.0 && ic <= 1.0, "{r}");
        assert_eq!(r["split_half_values"].as_array().unwrap().len(), 2);
        let name = r["pipeline"].as_str().unwrap();
        assert!(
            out.join(name).join("vertex_saliency.npy").is_file(),
            "{name}"
        );
    }
    assert!(std::fs::read_to_string(out.join("compare.md"))
        .unwrap()
        .contains("VCS + HCD"));
    assert!(
        out.join("hits_vcs/face_hits.npy").is_file()
            && out.join("hits_srs/face_hits.npy").is_file()
    );
}
