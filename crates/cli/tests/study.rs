//! `meshgaze study` end to end on a tiny procedural set, and the real published-GT check on
//! the textured apple (skipped when ../shared is absent).

use std::path::{Path, PathBuf};

use meshgaze_export::{write_mesh_ply, write_npy};
use meshgaze_mesh::procedural;

mod common;
use common::{meshgaze, ok, s};

/// A study folder: `mesh.ply` and a sparse `fixation_time.npy`.
fn study_mesh(dir: &Path, mesh: &meshgaze_mesh::Mesh, seed: u64) {
    std::fs::create_dir_all(dir).unwrap();
    write_mesh_ply(&dir.join("mesh.ply"), mesh, None, None, &[]).unwrap();
    let truth: Vec<f32> = meshgaze_simulate::procedural_truth(mesh, seed)
        .into_iter()
        .map(|v| if v > 0.5 { v } else { 0.0 })
        .collect();
    write_npy(&dir.join("fixation_time.npy"), &truth).unwrap();
}

/// A ball and a can under `dir/data`.
fn tiny_set(dir: &Path) -> PathBuf {
    let data = dir.join("data");
    study_mesh(&data.join("ball"), &procedural::icosphere(1.0, 3), 1);
    study_mesh(
        &data.join("can"),
        &procedural::cylinder(0.5, 1.5, 40, 20),
        2,
    );
    data
}

const TINY: [&str; 10] = [
    "--observers",
    "4",
    "--duration",
    "2",
    "--bootstrap",
    "8",
    "--splits",
    "2",
    "--efficiency-sizes",
    "1,2,4",
];

/// `study ablation` on `data` into `out` with the tiny settings and two truths.
fn ablation_args<'a>(data: &'a Path, out: &'a Path) -> Vec<&'a str> {
    let mut args = vec![
        "study",
        "ablation",
        "--meshes",
        s(data),
        "--truth-widths",
        "0,0.05",
        "--out",
        s(out),
    ];
    args.extend(TINY);
    args
}

#[test]
fn study_ablation_and_coverage_on_a_tiny_set() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tiny_set(tmp.path());
    let out = tmp.path().join("ablation");
    let args = ablation_args(&data, &out);
    let stdout = ok(&meshgaze(&args));
    assert!(stdout.contains("# Ablation (Table 1)") && stdout.contains("VCS + HCD"));
    for f in [
        "table1.md",
        "table1.json",
        "params.json",
        "meshes/ball.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // The qualitative figure of each mesh and truth: a real PNG.
    let png = std::fs::read(out.join("figures/can_smooth_0.05.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    assert!(!std::fs::read_to_string(out.join("table1.md"))
        .unwrap()
        .contains("n/a"));
    // Resume: the second run reuses both meshes.
    let again = ok(&meshgaze(&args));
    assert_eq!(
        again.matches("finished earlier, reused").count(),
        2,
        "{again}"
    );

    let cov = tmp.path().join("coverage");
    let stdout = ok(&meshgaze(&[
        "study",
        "coverage",
        "--meshes",
        s(&data.join("ball/mesh.ply")),
        "--subdivisions",
        "2,4",
        "--observers",
        "4",
        "--duration",
        "2",
        "--out",
        s(&cov),
    ]));
    assert!(
        stdout.contains("# Coverage by resolution (Table 2)"),
        "{stdout}"
    );
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cov.join("table2.json")).unwrap()).unwrap();
    assert_eq!(t["meshes"].as_array().unwrap().len(), 3);
    assert_eq!(t["buckets"][0]["bucket"], "<100k");
}

/// The ablation's level 0 is the Table 1 of the study without a grid: the same tiny set gives
/// the table recorded in `tests/data/ablation_level0_table1.md` (made by the plain study when
/// the diffusion kernels became per-mesh structures), alone and as the first point of a grid,
/// byte for byte.
#[test]
fn ablation_level0_reproduces_the_table_before_the_grid() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tiny_set(tmp.path());
    let golden = include_str!("data/ablation_level0_table1.md");
    let run = |out: &Path, extra: &[&str]| {
        let mut args = ablation_args(&data, out);
        args.push("--no-figures");
        args.extend(extra);
        ok(&meshgaze(&args));
    };
    let plain = tmp.path().join("plain");
    run(&plain, &[]);
    assert_eq!(
        std::fs::read_to_string(plain.join("table1.md")).unwrap(),
        golden
    );
    let grid = tmp.path().join("grid");
    run(
        &grid,
        &[
            "--subdivide",
            "0,1",
            "--sigmas",
            "0.02,0.05",
            "--noise",
            "0.5,1",
        ],
    );
    for table in ["table1.md", "tables/L0_sigma0.02_noise0.5.md"] {
        assert_eq!(
            std::fs::read_to_string(grid.join(table)).unwrap(),
            golden,
            "{table}"
        );
    }
    let summary = std::fs::read_to_string(grid.join("summary.md")).unwrap();
    assert!(summary.contains("| 1 | "), "{summary}");
    assert!(summary.contains("VCS + HCD is best by CC in"), "{summary}");
    let levels = std::fs::read_to_string(grid.join("levels.md")).unwrap();
    assert!(
        levels.contains("## Level 1 - level 0, sigma 0.05, noise 1 deg"),
        "{levels}"
    );
}

#[test]
fn study_errors_name_the_problem() {
    let tmp = tempfile::tempdir().unwrap();
    let o = meshgaze(&[
        "study",
        "ablation",
        "--meshes",
        s(tmp.path()),
        "--out",
        s(&tmp.path().join("o")),
    ]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("fixation_time.npy"), "{e}");
}

fn apple() -> Option<PathBuf> {
    let d =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/realdata/textured-gt/apple");
    d.join("saliency_per_face.csv").is_file().then_some(d)
}

/// The published per-face GT of the textured apple drives the simulated observers; the map
/// VCS + HCD builds from their gaze must agree with that GT, face by face.
#[test]
fn apple_published_gt_is_recovered_per_face() {
    let Some(apple) = apple() else {
        eprintln!("skipped: ../shared/realdata/textured-gt/apple is absent");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let mesh = apple.join("Apple_v01_l3.obj");
    let gt = apple.join("saliency_per_face.csv");
    let sim = tmp.path().join("sim");
    ok(&meshgaze(&[
        "simulate",
        "--mesh",
        s(&mesh),
        "--truth",
        s(&gt),
        "--seed",
        "1",
        "--out",
        s(&sim),
    ]));
    let run = tmp.path().join("run");
    ok(&meshgaze(&[
        "run",
        "--mesh",
        s(&mesh),
        "--gaze",
        s(&sim.join("recording.csv")),
        "--scene",
        s(&sim.join("scene.toml")),
        "--out",
        s(&run),
    ]));
    let metrics = tmp.path().join("metrics.json");
    ok(&meshgaze(&[
        "eval",
        "--mesh",
        s(&mesh),
        "--pred",
        s(&run.join("face_saliency.npy")),
        "--truth",
        s(&gt),
        "--per-face",
        "--out",
        s(&metrics),
    ]));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&metrics).unwrap()).unwrap();
    let scores = &m["metrics"];
    let cc = scores["cc"].as_f64().unwrap();
    assert!(cc > 0.6, "CC with the published GT: {m}");
    assert!(scores["sauc"].as_f64().unwrap() > 0.6, "{m}");
}
