//! `meshgaze study downstream` and `meshgaze predict` end to end: a dataset of four simulated
//! items built by `meshgaze batch` (each with its truth), classic and learned predictors over
//! two folds, the tables, resume, the trained model through `predict` and `eval`, and bad
//! datasets refused before anything is written.

mod common;

use std::path::{Path, PathBuf};

use common::{meshgaze, ok, s, stderr};
use glam::Vec3;
use meshgaze_export::{read_npy_f32, write_mesh_ply};
use meshgaze_mesh::procedural;
use serde_json::Value;

/// Four meshes (spheres with a bump in different places), each with simulated observers, a
/// manifest with the four pipelines of Table 3 and the simulator's truth, and its batch output.
fn dataset(dir: &Path) -> PathBuf {
    let mut manifest = String::new();
    for p in ["srs_euclidean", "srs_hcd", "vcs_euclidean", "vcs_hcd"] {
        let (a, d) = p.split_once('_').expect("a pipeline name");
        manifest += &format!(
            "[[pipeline]]\nsampling = {{ strategy = \"{a}\" }}\ndiffusion = {{ method = \"{d}\" }}\n\n"
        );
    }
    for k in 0..4 {
        let mut mesh = procedural::icosphere(0.5, 3);
        let centre = Vec3::new(
            (k as f32 * 1.7).cos(),
            0.3 * k as f32 - 0.4,
            (k as f32 * 1.7).sin(),
        )
        .normalize();
        for p in &mut mesh.positions {
            let d2 = (p.normalize() - centre).length_squared();
            *p *= 1.0 + 0.25 * (-d2 / 0.05).exp();
        }
        let path = dir.join(format!("m{k}.ply"));
        write_mesh_ply(&path, &mesh, None, None, &[]).expect("the mesh is written");
        let sim = dir.join(format!("sim{k}"));
        ok(&meshgaze(&[
            "simulate",
            "--mesh",
            s(&path),
            "--observers",
            "3",
            "--duration",
            "3",
            "--seed",
            &k.to_string(),
            "--out",
            s(&sim),
        ]));
        manifest += &format!(
            "[[item]]\nname = \"m{k}\"\nmesh = \"m{k}.ply\"\ngaze = \"sim{k}/recording.csv\"\nscene = \"sim{k}/scene.toml\"\ntruth = \"sim{k}/truth.npy\"\n\n"
        );
    }
    let toml = dir.join("dataset.toml");
    std::fs::write(&toml, manifest).expect("the manifest is written");
    let out = dir.join("dataset");
    ok(&meshgaze(&[
        "batch",
        "--manifest",
        s(&toml),
        "--out",
        s(&out),
    ]));
    out
}

fn json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("valid JSON")
}

const STUDY: [&str; 10] = [
    "--models",
    "lee2005,uniform,pointnet",
    "--folds",
    "2",
    "--epochs",
    "3",
    "--points",
    "256",
    "--width",
    "0.25",
];

#[test]
fn table3_from_a_batch_dataset_with_both_protocols_and_resume() {
    let tmp = tempfile::tempdir().expect("a temporary folder");
    let dir = tmp.path();
    let data = dataset(dir);
    let out = dir.join("table3");
    let mut args = vec![
        "study",
        "downstream",
        "--dataset",
        s(&data),
        "--out",
        s(&out),
    ];
    args.extend(STUDY);
    let first = ok(&meshgaze(&args));
    assert!(first.contains("Table 3"), "{first}");

    // === The folds: two of two meshes, beside the dataset's index and in the study.
    let folds = json(&data.join("folds.json"));
    assert_eq!(folds, json(&out.join("folds.json")));
    let items = folds["items"].as_array().expect("items");
    assert_eq!(items.len(), 4);
    for f in 0..2 {
        assert_eq!(items.iter().filter(|i| i[1] == f).count(), 2, "{folds}");
    }

    // === The tables: every model on every pipeline's ground truth; against the truth, one
    // row for each classic predictor and one per pipeline for the learned one.
    let table = json(&out.join("table3.json"));
    let protocols = table["protocols"].as_array().expect("protocols");
    assert_eq!(protocols.len(), 2);
    let rows = |p: usize| protocols[p]["rows"].as_array().expect("rows").clone();
    assert_eq!(rows(0).len(), 12);
    assert_eq!(rows(1).len(), 6);
    for r in rows(0).iter().chain(&rows(1)) {
        assert_eq!(r["meshes"], 4, "{r}");
        if r["model"] != "uniform" {
            let cc = r["mean"]["cc"].as_f64().expect("a CC");
            assert!((-1.0..=1.0).contains(&cc), "{r}");
        }
    }
    // The paired differences: VCS + HCD minus SRS + Euclidean and the four one-factor ones.
    let diffs = protocols[0]["differences"].as_array().expect("differences");
    let contrasts: std::collections::BTreeSet<&str> = diffs
        .iter()
        .map(|d| d["contrast"].as_str().expect("a contrast"))
        .collect();
    assert_eq!(contrasts.len(), 5, "{contrasts:?}");
    assert!(contrasts.contains("vcs_hcd - srs_euclidean"));
    let md = std::fs::read_to_string(out.join("table3.md")).expect("table3.md");
    assert!(md.contains("| pointnet | VCS + HCD |"), "{md}");
    assert!(md.contains("own ground truth") && md.contains("independent truth"));

    // === Cells: one per classic model, one per (pipeline, fold) for PointNet; the folds are
    // the same for every pipeline, and no test mesh was trained on.
    for p in ["srs_euclidean", "vcs_hcd"] {
        for f in 0..2 {
            let cell = json(
                &out.join("cells")
                    .join(format!("pointnet__{p}__fold{f}.json")),
            );
            let train: Vec<&str> = cell["train"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap())
                .collect();
            let test: Vec<&str> = cell["test"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap())
                .collect();
            assert!(train.iter().all(|t| !test.contains(t)), "{cell}");
            assert_eq!((train.len(), test.len()), (2, 2));
            let other = json(
                &out.join("cells")
                    .join(format!("pointnet__srs_hcd__fold{f}.json")),
            );
            assert_eq!(cell["test"], other["test"]);
            assert_eq!(cell["curve"].as_array().unwrap().len(), 3);
        }
    }
    assert!(out.join("figures/curves_pointnet.png").is_file());
    let pred = read_npy_f32(&out.join("predictions/lee2005/m0.npy")).expect("a prediction");
    assert_eq!(pred.len(), procedural::icosphere(0.5, 3).positions.len());

    // === Resume: a rerun reuses every cell and writes the same table.
    let again = meshgaze(&args);
    assert!(again.status.success(), "{}", stderr(&again));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&again.stdout),
        stderr(&again)
    );
    assert_eq!(text.matches("reused").count(), 10, "{text}");
    assert_eq!(json(&out.join("table3.json")), table);

    // === One cell's model depends on neither the thread count nor the study's other cells.
    let alone = dir.join("alone");
    let mut a = vec![
        "--threads",
        "1",
        "study",
        "downstream",
        "--dataset",
        s(&data),
        "--out",
        s(&alone),
    ];
    a.extend(&STUDY[2..]);
    a.extend(["--models", "pointnet", "--pipelines", "vcs_hcd"]);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_meshgaze"))
        .args(&a)
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .expect("the binary runs");
    assert!(o.status.success(), "{}", stderr(&o));
    for f in 0..2 {
        let name = format!("models/pointnet__vcs_hcd__fold{f}.safetensors");
        let (x, y) = (
            std::fs::read(out.join(&name)),
            std::fs::read(alone.join(&name)),
        );
        assert!(
            x.is_ok() && x.ok() == y.ok(),
            "{name} differs on one thread"
        );
    }

    // === The trained model predicts through `meshgaze predict`, and `eval` scores it.
    let model = out.join("models/pointnet__vcs_hcd__fold0.safetensors");
    let mesh = dir.join("m1.ply");
    let p = dir.join("predicted");
    ok(&meshgaze(&[
        "predict",
        "--mesh",
        s(&mesh),
        "--model",
        s(&model),
        "--out",
        s(&p),
    ]));
    let v = read_npy_f32(&p.join("vertex_saliency.npy")).expect("the map");
    assert_eq!(v.len(), pred.len());
    assert!(v.iter().all(|x| (0.0..=1.0).contains(x)));
    let summary = json(&p.join("summary.json"));
    assert_eq!(summary["predictor"], "model");
    assert_eq!(summary["model"]["provenance"]["pipeline"], "vcs_hcd");
    assert!(p.join("saliency.ply").is_file());
    ok(&meshgaze(&[
        "eval",
        "--mesh",
        s(&mesh),
        "--pred",
        s(&p.join("vertex_saliency.npy")),
        "--truth",
        s(&dir.join("sim1/truth.npy")),
        "--out",
        s(&dir.join("scores.json")),
    ]));
    let classic = dir.join("lee");
    ok(&meshgaze(&[
        "predict",
        "--mesh",
        s(&mesh),
        "--method",
        "lee2005",
        "--out",
        s(&classic),
    ]));
    assert_eq!(json(&classic.join("summary.json"))["predictor"], "lee2005");
}

/// A folder that is no batch output, a pipeline the dataset lacks, or more folds than items:
/// a message naming the file or the flag, a failing exit, and no output folder.
#[test]
fn bad_datasets_are_refused_before_anything_is_written() {
    let tmp = tempfile::tempdir().expect("a temporary folder");
    let dir = tmp.path();
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let out = dir.join("out");
    let run = |dataset: &Path, extra: &[&str]| {
        let mut a = vec![
            "study",
            "downstream",
            "--dataset",
            s(dataset),
            "--out",
            s(&out),
        ];
        a.extend(extra);
        let o = meshgaze(&a);
        assert!(!o.status.success());
        assert!(!out.exists(), "nothing is written");
        stderr(&o)
    };
    let e = run(&empty, &[]);
    assert!(e.contains("index.json"), "{e}");
    let data = dataset(dir);
    let e = run(&data, &["--pipelines", "vcs_heat"]);
    assert!(
        e.contains("index.json") && e.contains("no pipeline vcs_heat"),
        "{e}"
    );
    let e = run(&data, &["--folds", "5"]);
    assert!(e.contains("4 finished items for 5 folds"), "{e}");
    let e = run(&data, &["--models", "pointnett"]);
    assert!(e.contains("pointnett"), "{e}");
    // An index without a finished item: a dataset without maps.
    let index = data.join("index.json");
    let text = std::fs::read_to_string(&index).unwrap();
    std::fs::write(
        &index,
        text.replace("\"status\": \"done\"", "\"status\": \"failed\""),
    )
    .unwrap();
    let e = run(&data, &[]);
    assert!(e.contains("no finished items"), "{e}");
}
