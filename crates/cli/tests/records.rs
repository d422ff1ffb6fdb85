//! The JSON files of a whole run carry exactly the keys docs/formats.md documents, each with
//! its provenance, so a change of schema shows up here and in the record types together.

use std::collections::BTreeSet;
use std::path::Path;

use serde_json::Value;

mod common;
use common::{meshgaze, ok, s, sphere_ply};

fn read(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn keys(v: &Value) -> BTreeSet<String> {
    v.as_object()
        .expect("a JSON object")
        .keys()
        .cloned()
        .collect()
}

fn set(names: &[&str]) -> BTreeSet<String> {
    names.iter().map(|n| n.to_string()).collect()
}

const PROVENANCE: [&str; 2] = ["meshgaze_version", "command_line"];

const SAMPLING: [&str; 18] = [
    "alignment",
    "faces",
    "subjects",
    "subject_names",
    "samples_total",
    "samples_valid",
    "samples_skipped",
    "rays_cast",
    "rays_hit",
    "rays_kept",
    "coverage",
    "strategy",
    "params",
    "mesh",
    "gaze",
    "scene",
    "timings_s",
    "meshgaze_version",
];

const GT: [&str; 10] = [
    "built_from",
    "faces",
    "vertices",
    "mesh_hash",
    "diffusion",
    "map",
    "sigma_in_mesh_units",
    "timings_s",
    "empty",
    "meshgaze_version",
];

/// `extra` plus `base` plus the provenance.
fn with(base: &[&str], extra: &[&str]) -> BTreeSet<String> {
    let mut k = set(base);
    k.extend(set(extra));
    k.extend(set(&PROVENANCE));
    k
}

#[test]
fn every_json_output_has_its_documented_keys() {
    let tmp = tempfile::tempdir().unwrap();
    let mesh = sphere_ply(tmp.path(), 3);
    let sim = tmp.path().join("sim");
    #[rustfmt::skip]
    ok(&meshgaze(&["simulate", "--mesh", s(&mesh), "--observers", "2", "--duration", "2", "--out", s(&sim)]));
    let gaze = sim.join("recording.csv");
    let scene = sim.join("scene.toml");
    let run = tmp.path().join("run");
    #[rustfmt::skip]
    ok(&meshgaze(&["run", "--mesh", s(&mesh), "--gaze", s(&gaze), "--scene", s(&scene), "--compare", "--splits", "1", "--out", s(&run)]));
    let diffused = tmp.path().join("gt");
    let hits = run.join("hits_vcs/face_hits.npy");
    #[rustfmt::skip]
    ok(&meshgaze(&["diffuse", "--mesh", s(&mesh), "--hits", s(&hits), "--out", s(&diffused)]));
    let metrics = tmp.path().join("metrics.json");
    let (pred, truth) = (
        run.join("vcs_hcd/vertex_saliency.npy"),
        sim.join("truth.npy"),
    );
    #[rustfmt::skip]
    ok(&meshgaze(&["eval", "--mesh", s(&mesh), "--pred", s(&pred), "--truth", s(&truth), "--out", s(&metrics)]));

    // === Sampling summaries
    for strategy in ["vcs", "srs"] {
        let v = read(&run.join(format!("hits_{strategy}/summary.json")));
        assert_eq!(
            keys(&v),
            with(&SAMPLING, &["visibility"]),
            "hits_{strategy}"
        );
        #[rustfmt::skip]
        let vis = set(&["eye_positions", "faces_visible", "vertices_visible", "vertices_isolated", "time_s"]);
        assert_eq!(keys(&v["visibility"]), vis);
        assert_eq!(keys(&v["mesh"]), set(&["path", "report"]));
        assert_eq!(keys(&v["scene"]), set(&["path", "values"]));
        assert_eq!(
            keys(&v["timings_s"]),
            set(&["load", "bvh_build", "cast", "rays_per_s"])
        );
        assert_eq!(v["subject_names"].as_array().map(Vec::len), Some(2));
    }

    // === Ground-truth summaries
    for pipeline in [
        "srs_direct",
        "srs_euclidean",
        "srs_hcd",
        "vcs_direct",
        "vcs_euclidean",
        "vcs_hcd",
    ] {
        let v = read(&run.join(pipeline).join("summary.json"));
        assert_eq!(keys(&v), with(&GT, &[]), "{pipeline}");
        assert_eq!(v["empty"], false);
        // The hits each map was built from, as recorded (not guessed from the folders).
        let strategy = &pipeline[..3];
        let from = &v["built_from"];
        #[rustfmt::skip]
        let from_keys = set(&["path", "strategy", "sampling", "recording", "recording_hash"]);
        assert_eq!(keys(from), from_keys, "{pipeline}");
        assert_eq!(from["path"], format!("../hits_{strategy}"), "{pipeline}");
        assert_eq!(from["strategy"], strategy, "{pipeline}");
        assert_eq!(from["sampling"]["strategy"], strategy, "{pipeline}");
        let hits_summary = read(&run.join(format!("hits_{strategy}")).join("summary.json"));
        assert_eq!(from["sampling"], hits_summary["params"], "{pipeline}");
        assert_eq!(from["recording"], hits_summary["gaze"], "{pipeline}");
        assert!(from["recording_hash"]
            .as_str()
            .is_some_and(|h| h.len() == 16));
    }
    let v = read(&diffused.join("summary.json"));
    assert_eq!(keys(&v), with(&GT, &["mesh", "hits"]));
    assert_eq!(keys(&v["mesh"]), set(&["path", "report"]));
    assert_eq!(v["hits"], s(&hits));
    assert_eq!(v["built_from"]["path"], s(&hits));
    assert_eq!(
        keys(&v["timings_s"]),
        set(&["kernel_s", "diffusion_s", "map_s"])
    );

    // === compare.json
    let v = read(&run.join("compare.json"));
    assert_eq!(keys(&v), with(&["splits", "seed", "pipelines"], &[]));
    let rows = v["pipelines"].as_array().expect("pipelines is a list");
    assert_eq!(rows.len(), 6);
    for r in rows {
        #[rustfmt::skip]
        let row = set(&["pipeline", "strategy", "method", "coverage", "rays_kept", "diffusion_s", "ic_odd_even", "ic_split_half", "split_half_values"]);
        assert_eq!(keys(r), row);
    }

    // === metrics.json
    let v = read(&metrics);
    #[rustfmt::skip]
    let top = ["mesh", "domain", "length", "pred", "truth", "mask", "fixations", "negatives", "sauc_negatives", "params", "metrics"];
    assert_eq!(keys(&v), with(&top, &["warnings"]));
    assert_eq!(v["mask"], Value::Null);
    assert_eq!(v["negatives"], Value::Null);
    assert_eq!(v["fixations"]["source"], "derived from truth");
    assert_eq!(v["fixations"]["rule"], "top_fraction");
    assert_eq!(
        keys(&v["mesh"]),
        set(&["path", "vertices", "faces", "hash"])
    );

    // === simulation.json
    let v = read(&sim.join("simulation.json"));
    #[rustfmt::skip]
    let sim_keys = ["observers", "samples", "samples_invalid", "fixations", "params", "mesh", "truth", "elapsed_s"];
    assert_eq!(keys(&v), with(&sim_keys, &[]));
    assert_eq!(v["truth"], Value::Null);
}
