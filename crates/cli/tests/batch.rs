//! `meshgaze batch` end to end: maps bit-identical to `meshgaze run` and `meshgaze diffuse`,
//! resume, a failing item, shards at once into one folder (through the Slurm script), and a
//! batch killed mid-run then restarted.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{meshgaze, ok, s, simulate, sphere_ply, stderr};

/// A dataset on a sphere: `items` items sharing one recording, one item with pre-computed
/// hits (the recording's, sampled by `meshgaze sample`), and three pipelines.
struct Dataset {
    _tmp: tempfile::TempDir,
    dir: PathBuf,
    mesh: PathBuf,
    recording: PathBuf,
    scene: PathBuf,
    manifest: PathBuf,
    names: Vec<String>,
}

fn dataset(subdivisions: u32, items: usize, extra_items: &str) -> Dataset {
    let tmp = tempfile::tempdir().expect("a temporary folder");
    let dir = tmp.path().to_path_buf();
    let mesh = sphere_ply(&dir, subdivisions);
    let [recording, scene, _] = simulate(&dir, &mesh, "3", "4", &["--seed", "5"]);
    ok(&meshgaze(&[
        "sample",
        "--mesh",
        s(&mesh),
        "--gaze",
        s(&recording),
        "--scene",
        s(&scene),
        "--out",
        s(&dir.join("hits")),
    ]));
    let mut text = String::from(
        "[defaults]\nscene = \"sim/scene.toml\"\nper_subject_maps = true\n\n\
         [[pipeline]]\n\n\
         [[pipeline]]\nname = \"vcs_heat\"\ndiffusion = { hcd_mode = \"heat\" }\n\n\
         [[pipeline]]\nsampling = { strategy = \"srs\" }\ndiffusion = { method = \"euclidean\" }\n\n",
    );
    let mut names = Vec::new();
    for k in 0..items {
        let name = format!("rec-{k}");
        text += &format!(
            "[[item]]\nname = \"{name}\"\nmesh = \"sphere.ply\"\ngaze = \"sim/recording.csv\"\n\n"
        );
        names.push(name);
    }
    text += "[[item]]\nname = \"hits\"\nmesh = \"sphere.ply\"\nhits = \"hits/face_hits_by_subject.npz\"\n\n";
    names.push("hits".into());
    text += extra_items;
    for line in extra_items.lines() {
        if let Some(n) = line.strip_prefix("name = ") {
            names.push(n.trim_matches('"').to_string());
        }
    }
    let manifest = dir.join("dataset.toml");
    std::fs::write(&manifest, text).expect("the manifest is written");
    Dataset {
        _tmp: tmp,
        dir,
        mesh,
        recording,
        scene,
        manifest,
        names,
    }
}

fn batch(d: &Dataset, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut a = vec!["batch", "--manifest", s(&d.manifest), "--out", s(out)];
    a.extend(extra);
    meshgaze(&a)
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The index rows as (item, status) from `index.json`, checked against `index.csv`.
fn index_rows(out: &Path) -> Vec<(String, String)> {
    let json: serde_json::Value =
        serde_json::from_slice(&read(&out.join("index.json"))).expect("index.json parses");
    let rows: Vec<(String, String)> = json["rows"]
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| {
            (
                r["item"].as_str().unwrap_or("").to_string(),
                r["status"].as_str().unwrap_or("").to_string(),
            )
        })
        .collect();
    let csv = String::from_utf8(read(&out.join("index.csv"))).expect("UTF-8");
    let csv_rows: Vec<(String, String)> = csv
        .lines()
        .skip(1)
        .map(|l| {
            let mut cells = l.split(',');
            let item = cells.next().unwrap_or("").to_string();
            (item, cells.next().unwrap_or("").to_string())
        })
        .collect();
    assert_eq!(rows, csv_rows, "index.csv and index.json agree");
    rows
}

/// Every item exactly once, all done, no staging folder left.
fn assert_complete(d: &Dataset, out: &Path) {
    let rows = index_rows(out);
    let items: Vec<&str> = rows.iter().map(|r| r.0.as_str()).collect();
    let expected: Vec<&str> = d.names.iter().map(String::as_str).collect();
    assert_eq!(items, expected, "each item once, in manifest order");
    assert!(rows.iter().all(|r| r.1 == "done"), "{rows:?}");
    let leftovers: Vec<String> = std::fs::read_dir(out.join("items"))
        .expect("items/")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    // Each pipeline of the index names the hits its maps were built from, as its summary does.
    let json: serde_json::Value =
        serde_json::from_slice(&read(&out.join("index.json"))).expect("index.json parses");
    for row in json["rows"].as_array().expect("rows") {
        let item = row["item"].as_str().unwrap_or("");
        for p in row["pipelines"].as_array().expect("pipelines") {
            let name = p["pipeline"].as_str().unwrap_or("");
            let summary: serde_json::Value = serde_json::from_slice(&read(
                &out.join("items").join(item).join(name).join("summary.json"),
            ))
            .expect("summary.json parses");
            assert_eq!(p["built_from"], summary["built_from"], "{item}/{name}");
            let path = p["built_from"]["path"].as_str().unwrap_or("");
            if item == "hits" {
                assert!(path.ends_with("face_hits_by_subject.npz"), "{path}");
            } else if item.starts_with("rec-") {
                let strategy = if name.starts_with("srs") {
                    "srs"
                } else {
                    "vcs"
                };
                assert_eq!(path, format!("../hits_{strategy}"), "{item}/{name}");
                assert_eq!(p["built_from"]["strategy"], strategy, "{item}/{name}");
            }
        }
    }
}

/// The maps and hits of every item, for comparing two runs.
fn outputs(d: &Dataset, out: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files = Vec::new();
    for n in &d.names {
        let item = out.join("items").join(n);
        for p in ["vcs_hcd", "vcs_heat", "srs_euclidean"] {
            for f in ["vertex_saliency.npy", "face_saliency.npy"] {
                let path = item.join(p).join(f);
                files.push((format!("{n}/{p}/{f}"), read(&path)));
            }
        }
        files.push((
            format!("{n}.npz"),
            read(&out.join("items").join(format!("{n}.npz"))),
        ));
    }
    files
}

#[test]
fn batch_maps_equal_run_and_diffuse_and_a_rerun_skips_every_item() {
    let d = dataset(3, 2, "");
    let out = d.dir.join("out");
    let first = ok(&batch(&d, &out, &[]));
    assert!(first.contains("3 built, 0 skipped, 0 failed"), "{first}");
    assert_complete(&d, &out);
    // `meshgaze run` on the same inputs: the same hits and maps, bit for bit.
    let run = d.dir.join("run");
    ok(&meshgaze(&[
        "run",
        "--mesh",
        s(&d.mesh),
        "--gaze",
        s(&d.recording),
        "--scene",
        s(&d.scene),
        "--out",
        s(&run),
    ]));
    let item = out.join("items/rec-0");
    for f in ["vertex_saliency.npy", "face_saliency.npy", "saliency.ply"] {
        assert_eq!(
            read(&run.join(f)),
            read(&item.join("vcs_hcd").join(f)),
            "{f}"
        );
    }
    for f in common::SAMPLE_FILES {
        assert_eq!(
            read(&run.join("hits_vcs").join(f)),
            read(&item.join("hits_vcs").join(f)),
            "{f}"
        );
    }
    // Pre-computed hits against `meshgaze diffuse` (heat), and one subject's map.
    let gt = d.dir.join("gt");
    ok(&meshgaze(&[
        "diffuse",
        "--mesh",
        s(&d.mesh),
        "--hits",
        s(&d.dir.join("hits/face_hits.npy")),
        "--hcd-mode",
        "heat",
        "--out",
        s(&gt),
    ]));
    assert_eq!(
        read(&gt.join("vertex_saliency.npy")),
        read(&out.join("items/hits/vcs_heat/vertex_saliency.npy"))
    );
    // A rerun skips every item and rewrites nothing of theirs.
    let before = outputs(&d, &out);
    let stamp = |n: &str| {
        std::fs::metadata(out.join("items").join(n).join("item.json"))
            .and_then(|m| m.modified())
            .expect("item.json")
    };
    let stamps: Vec<_> = d.names.iter().map(|n| stamp(n)).collect();
    let again = ok(&batch(&d, &out, &[]));
    assert!(again.contains("0 built, 3 skipped"), "{again}");
    assert_eq!(stamps, d.names.iter().map(|n| stamp(n)).collect::<Vec<_>>());
    assert_eq!(before, outputs(&d, &out));
    // A changed parameter is rebuilt (the display gamma: the same saliency, other colours).
    let text = std::fs::read_to_string(&d.manifest).expect("manifest");
    std::fs::write(
        &d.manifest,
        text.replace(
            "name = \"vcs_heat\"",
            "name = \"vcs_heat\"\nmap = { gamma = 0.7 }",
        ),
    )
    .expect("manifest");
    let changed = ok(&batch(&d, &out, &[]));
    assert!(changed.contains("3 built, 0 skipped"), "{changed}");
    assert_eq!(before, outputs(&d, &out));
}

#[test]
fn a_failing_item_is_in_the_index_and_the_others_finish() {
    let bad = "[[item]]\nname = \"missing\"\nmesh = \"sphere.ply\"\ngaze = \"nowhere.csv\"\n\n\
               [[item]]\nname = \"wrong-length\"\nmesh = \"sphere.ply\"\nhits = \"sim/truth.npy\"\n";
    let d = dataset(2, 1, bad);
    let out = d.dir.join("out");
    let o = batch(&d, &out, &[]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("nowhere.csv"), "{err}");
    let rows = index_rows(&out);
    let status: Vec<(&str, &str)> = rows.iter().map(|(a, b)| (a.as_str(), b.as_str())).collect();
    assert_eq!(
        status,
        [
            ("rec-0", "done"),
            ("hits", "done"),
            ("missing", "failed"),
            ("wrong-length", "failed")
        ]
    );
    let json: serde_json::Value =
        serde_json::from_slice(&read(&out.join("index.json"))).expect("index.json");
    let error = json["rows"][3]["error"].as_str().unwrap_or("");
    assert!(error.contains("faces"), "{error}");
    assert_eq!(json["failed"], 2);
}

#[test]
fn manifest_errors_name_the_file_the_line_and_the_key() {
    let d = dataset(
        1,
        1,
        "[[item]]\nname = \"x\"\nmesh = \"sphere.ply\"\ngaze = \"g.csv\"\nsigma = 0.1\n",
    );
    let o = batch(&d, &d.dir.join("out"), &[]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("dataset.toml, line"), "{err}");
    assert!(err.contains("sigma"), "{err}");
    assert!(!d.dir.join("out").exists(), "nothing written");
    std::fs::write(
        &d.manifest,
        "[[pipeline]]\ndiffusion = { sigma = -1.0 }\n[[item]]\nname = \"a\"\nmesh = \"sphere.ply\"\nhits = \"h.npy\"\n",
    )
    .expect("manifest");
    let err = stderr(&batch(&d, &d.dir.join("out"), &[]));
    assert!(err.contains("pipeline vcs_hcd: diffusion: sigma"), "{err}");
    let err = stderr(&batch(&d, &d.dir.join("out"), &["--shard", "2/2"]));
    assert!(err.contains("0 <= i < n"), "{err}");
}

/// Runs `scripts/slurm/batch.sbatch` as array task `task` of `n`, in the background.
fn slurm_task(d: &Dataset, out: &Path, task: usize, n: usize) -> std::process::Child {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/slurm/batch.sbatch");
    Command::new("bash")
        .arg(script)
        .env("MANIFEST", &d.manifest)
        .env("OUT", out)
        .env("MESHGAZE", env!("CARGO_BIN_EXE_meshgaze"))
        .env("SLURM_ARRAY_TASK_ID", (task + 1).to_string())
        .env("SLURM_ARRAY_TASK_MIN", "1")
        .env("SLURM_ARRAY_TASK_COUNT", n.to_string())
        .env("SLURM_CPUS_PER_TASK", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("bash runs")
}

#[test]
fn slurm_shards_run_at_once_into_one_folder() {
    let d = dataset(3, 5, "");
    let alone = d.dir.join("alone");
    ok(&batch(&d, &alone, &[]));
    let out = d.dir.join("shared");
    let tasks: Vec<_> = (0..3).map(|k| slurm_task(&d, &out, k, 3)).collect();
    for t in tasks {
        let o = t.wait_with_output().expect("the task ends");
        ok(&o);
    }
    assert_complete(&d, &out);
    assert_eq!(outputs(&d, &alone), outputs(&d, &out));
}

#[test]
fn a_batch_killed_mid_run_then_restarted_has_every_item_once() {
    let d = dataset(4, 8, "");
    let alone = d.dir.join("alone");
    ok(&batch(&d, &alone, &[]));
    let out = d.dir.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_meshgaze"))
        .args([
            "batch",
            "--manifest",
            s(&d.manifest),
            "--out",
            s(&out),
            "--jobs",
            "1",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("the binary runs");
    // Kill it (SIGKILL) as soon as the first item is in place.
    let start = Instant::now();
    let first = out.join("items/rec-0/item.json");
    while !first.exists() && start.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().expect("kill -9");
    let _ = child.wait();
    let done_before = d
        .names
        .iter()
        .filter(|n| {
            out.join("items")
                .join(n.as_str())
                .join("item.json")
                .exists()
        })
        .count();
    assert!(
        done_before >= 1 && done_before < d.names.len(),
        "killed mid-run: {done_before}"
    );
    let o = ok(&batch(&d, &out, &[]));
    assert!(o.contains(&format!("{done_before} skipped")), "{o}");
    assert_complete(&d, &out);
    assert_eq!(outputs(&d, &alone), outputs(&d, &out));
}
