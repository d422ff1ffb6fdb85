//! End-to-end checks of `meshgaze eval`: metrics.json against the library, per-vertex and
//! per-face maps, index / map / point inputs, and bad input (an error naming the file, and no
//! metrics.json left behind).

use std::path::{Path, PathBuf};

use meshgaze_export::{write_mesh_ply, write_npy};
use meshgaze_mesh::{procedural, Mesh, Normalization};
use meshgaze_metrics::{derive_fixations, evaluate, shuffled_negatives, MetricsParams};
use serde_json::Value;

mod common;
use common::{listing, meshgaze, s, stderr};

/// A sphere of radius 0.5 (642 vertices, 1280 faces), off-centre so that normalization
/// matters, as binary PLY.
fn sphere(dir: &Path) -> (Mesh, PathBuf) {
    let mut m = procedural::icosphere(0.5, 3);
    for p in &mut m.positions {
        *p = *p * 3.0 + glam::Vec3::new(10.0, -2.0, 5.0);
    }
    let path = dir.join("sphere.ply");
    write_mesh_ply(&path, &m, None, None, &[]).unwrap();
    (m, path)
}

/// A Gaussian bump of width 0.15 (normalized units) around `centre` at `points`.
fn bump(points: &[glam::Vec3], centre: glam::Vec3) -> Vec<f32> {
    points
        .iter()
        .map(|p| (-(*p - centre).length_squared() / (2.0 * 0.15 * 0.15)).exp())
        .collect()
}

/// A 2-D little-endian float32 .npy, as `numpy.save` writes it.
fn write_points(path: &Path, points: &[[f32; 3]]) {
    let mut header = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, 3), }}",
        points.len()
    );
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for p in points {
        for c in p {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    std::fs::write(path, bytes).unwrap();
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("metrics.json exists"))
        .expect("valid JSON")
}

/// Everything in `dir`, to prove a failed command left nothing (no temporary file either).
const METRICS: [&str; 8] = [
    "cc",
    "kl",
    "sim",
    "se",
    "nss",
    "auc_judd",
    "auc_borji",
    "sauc",
];

#[test]
fn eval_per_vertex_matches_the_library() {
    let tmp = tempfile::tempdir().unwrap();
    let (mesh, mesh_path) = sphere(tmp.path());
    let norm = Normalization::of(&mesh);
    let sites: Vec<glam::Vec3> = mesh.positions.iter().map(|&p| norm.apply(p)).collect();
    let truth = bump(&sites, glam::Vec3::new(0.3, 0.0, 0.0));
    let pred: Vec<f32> = bump(&sites, glam::Vec3::new(0.25, 0.05, 0.0))
        .iter()
        .zip(&truth)
        .map(|(a, b)| 0.7 * a + 0.3 * b + 0.01)
        .collect();
    // Other meshes' fixations: a cluster near the truth's bump and one on the far side.
    let others: Vec<[f32; 3]> = (0..40)
        .map(|i| {
            let t = i as f32 * 0.1;
            if i % 2 == 0 {
                [0.33, 0.05 * t.sin(), 0.05 * t.cos()]
            } else {
                [-0.33, 0.1 * t.cos(), 0.1 * t.sin()]
            }
        })
        .collect();
    let (pp, tp, np) = (
        tmp.path().join("pred.npy"),
        tmp.path().join("truth.npy"),
        tmp.path().join("others.npy"),
    );
    write_npy(&pp, &pred).unwrap();
    write_npy(&tp, &truth).unwrap();
    write_points(&np, &others);
    let out = tmp.path().join("scores").join("metrics.json");
    let o = meshgaze(&[
        "eval",
        "--mesh",
        s(&mesh_path),
        "--pred",
        s(&pp),
        "--truth",
        s(&tp),
        "--negatives",
        s(&np),
        "--seed",
        "7",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j = read_json(&out);

    // The same numbers as the library on the same inputs.
    let fix = derive_fixations(&truth, None).unwrap();
    let negs = shuffled_negatives(&sites, &others).unwrap();
    let params = MetricsParams {
        seed: 7,
        ..Default::default()
    };
    let want = evaluate(
        &pred,
        &truth,
        &fix.indices,
        Some(&negs.indices),
        None,
        &params,
    )
    .unwrap();
    let want = serde_json::to_value(&want).unwrap();
    for k in METRICS {
        let (a, b) = (j["metrics"][k].as_f64().unwrap(), want[k].as_f64().unwrap());
        assert!((a - b).abs() < 1e-12, "{k}: {a} vs {b}");
    }
    assert!(j["metrics"]["cc"].as_f64().unwrap() > 0.8);
    assert!(j["metrics"]["sauc"].as_f64().unwrap() > 0.5);
    assert_eq!(j["metrics"]["sauc_variant"], "shuffled");
    assert_eq!(j["metrics"]["negatives"], negs.indices.len());

    // Every parameter, input and rule is recorded.
    assert_eq!(j["domain"], "vertex");
    assert_eq!(j["length"], 642);
    assert_eq!(j["mesh"]["vertices"], 642);
    assert_eq!(j["mesh"]["faces"], 1280);
    assert_eq!(j["pred"]["path"], s(&pp));
    assert_eq!(j["pred"]["length"], 642);
    assert_eq!(j["truth"]["path"], s(&tp));
    assert_eq!(j["params"]["splits"], 100);
    assert_eq!(j["params"]["step"], 0.1);
    assert_eq!(j["params"]["seed"], 7);
    assert_eq!(j["params"]["eps"], f64::EPSILON);
    assert_eq!(j["params"]["judd_jitter"], true);
    assert_eq!(j["fixations"]["source"], "derived from truth");
    assert_eq!(j["fixations"]["rule"], "top_fraction");
    assert_eq!(j["fixations"]["fraction"], 0.1);
    assert_eq!(j["fixations"]["count"], 65);
    assert_eq!(j["negatives"]["path"], s(&np));
    assert_eq!(j["negatives"]["given"], 40);
    assert!(j["negatives"]["snap_distance_max"].as_f64().unwrap() < 0.1);
    assert!(j["sauc_negatives"]
        .as_str()
        .unwrap()
        .starts_with("shuffled"));
    assert_eq!(j["mask"], Value::Null);
    assert!(j["command_line"].is_array() && j["meshgaze_version"].is_string());
    assert_eq!(listing(out.parent().unwrap()), vec!["metrics.json"]);

    // Without negatives, sauc is AUC-Borji and the output says so.
    let out2 = tmp.path().join("borji.json");
    let o = meshgaze(&[
        "eval",
        "--mesh",
        s(&mesh_path),
        "--pred",
        s(&pp),
        "--truth",
        s(&tp),
        "--out",
        s(&out2),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j2 = read_json(&out2);
    assert_eq!(j2["metrics"]["sauc_variant"], "borji");
    assert_eq!(j2["metrics"]["sauc"], j2["metrics"]["auc_borji"]);
    assert_eq!(j2["negatives"], Value::Null);
    assert!(j2["sauc_negatives"].as_str().unwrap().starts_with("borji"));
    assert_eq!(j2["metrics"]["cc"], j["metrics"]["cc"]);
}

#[test]
fn eval_per_face_with_index_fixations_and_a_mask() {
    let tmp = tempfile::tempdir().unwrap();
    let (mesh, mesh_path) = sphere(tmp.path());
    let norm = Normalization::of(&mesh);
    let centroids: Vec<glam::Vec3> = mesh
        .face_centroids()
        .into_iter()
        .map(|c| norm.apply(c))
        .collect();
    let truth = bump(&centroids, glam::Vec3::new(0.0, 0.3, 0.0));
    let pred = bump(&centroids, glam::Vec3::new(0.0, 0.28, 0.05));
    let fixations: Vec<u32> = (0..1280u32).filter(|&f| truth[f as usize] > 0.8).collect();
    let mask: Vec<f32> = centroids
        .iter()
        .map(|c| if c.z > -0.2 { 1.0 } else { 0.0 })
        .collect();
    let negatives: Vec<i64> = (0..1280).step_by(9).collect();
    let p = |n: &str| tmp.path().join(n);
    write_npy(&p("pred.npy"), &pred).unwrap();
    write_npy(&p("truth.npy"), &truth).unwrap();
    write_npy(&p("fix.npy"), &fixations).unwrap();
    write_npy(&p("mask.npy"), &mask).unwrap();
    write_npy(&p("neg.npy"), &negatives).unwrap();
    // One per-face run with the mask and negatives above; the JSON it writes to `out`.
    let run = |pred: &str, fix: &str, out: &Path| -> Value {
        let o = meshgaze(&[
            "eval",
            "--mesh",
            s(&mesh_path),
            "--per-face",
            "--pred",
            s(&p(pred)),
            "--truth",
            s(&p("truth.npy")),
            "--fixations",
            s(&p(fix)),
            "--mask",
            s(&p("mask.npy")),
            "--negatives",
            s(&p("neg.npy")),
            "--splits",
            "20",
            "--no-judd-jitter",
            "--out",
            s(out),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        read_json(out)
    };
    let j = run("pred.npy", "fix.npy", &p("face.json"));
    let inside: Vec<bool> = mask.iter().map(|&m| m != 0.0).collect();
    let neg: Vec<u32> = negatives.iter().map(|&i| i as u32).collect();
    let params = MetricsParams {
        splits: 20,
        judd_jitter: false,
        ..Default::default()
    };
    let want = evaluate(
        &pred,
        &truth,
        &fixations,
        Some(&neg),
        Some(&inside),
        &params,
    )
    .unwrap();
    let want = serde_json::to_value(&want).unwrap();
    for k in METRICS {
        let (a, b) = (j["metrics"][k].as_f64().unwrap(), want[k].as_f64().unwrap());
        assert!((a - b).abs() < 1e-12, "{k}: {a} vs {b}");
    }
    assert_eq!(j["domain"], "face");
    assert_eq!(j["length"], 1280);
    assert_eq!(j["fixations"]["format"], "indices");
    assert_eq!(j["fixations"]["count"], fixations.len());
    assert_eq!(j["negatives"]["format"], "indices");
    assert_eq!(j["mask"]["selected"], inside.iter().filter(|&&b| b).count());
    assert_eq!(j["metrics"]["evaluated"], j["mask"]["selected"]);
    assert_eq!(j["params"]["judd_jitter"], false);

    // A float fixation map of the map's length reads the same as the indices.
    let fmap: Vec<f32> = (0..1280)
        .map(|f| {
            if fixations.contains(&(f as u32)) {
                2.5
            } else {
                0.0
            }
        })
        .collect();
    write_npy(&p("fixmap.npy"), &fmap).unwrap();
    let j2 = run("pred.npy", "fixmap.npy", &p("face2.json"));
    assert_eq!(j2["metrics"], j["metrics"]);
    assert_eq!(j2["fixations"]["format"], "map (> 0)");

    // Values outside the mask are never read: a NaN there changes nothing.
    let outside = inside.iter().position(|&b| !b).unwrap();
    let mut holey = pred.clone();
    holey[outside] = f32::NAN;
    write_npy(&p("holey.npy"), &holey).unwrap();
    assert_eq!(
        run("holey.npy", "fix.npy", &p("face3.json"))["metrics"],
        j["metrics"]
    );
}

/// One value per line, as a published per-face ground truth (`saliency_per_face.csv`) comes:
/// a header, a comment, and each value written so that it reads back as exactly `v`.
fn write_text(path: &Path, header: &str, v: &[f32]) {
    let mut text = format!("# written by the eval tests\n{header}\n");
    for x in v {
        text.push_str(&format!("{}\n", f64::from(*x)));
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn eval_reads_text_maps_per_face() {
    let tmp = tempfile::tempdir().unwrap();
    let (mesh, mesh_path) = sphere(tmp.path());
    let norm = Normalization::of(&mesh);
    let centroids: Vec<glam::Vec3> = mesh
        .face_centroids()
        .into_iter()
        .map(|c| norm.apply(c))
        .collect();
    let truth = bump(&centroids, glam::Vec3::new(0.3, 0.0, 0.1));
    let pred = bump(&centroids, glam::Vec3::new(0.28, 0.05, 0.1));
    let mask: Vec<f32> = centroids
        .iter()
        .map(|c| if c.y > -0.3 { 1.0 } else { 0.0 })
        .collect();
    let fixmap: Vec<f32> = truth
        .iter()
        .map(|&t| if t > 0.7 { 1.0 } else { 0.0 })
        .collect();
    let p = |n: &str| tmp.path().join(n);
    write_npy(&p("pred.npy"), &pred).unwrap();
    write_npy(&p("truth.npy"), &truth).unwrap();
    write_npy(&p("mask.npy"), &mask).unwrap();
    write_npy(&p("fix.npy"), &fixmap).unwrap();
    write_text(&p("saliency_per_face.csv"), "saliency", &truth);
    write_text(&p("pred.txt"), "pred", &pred);
    write_text(&p("mask.txt"), "reachable", &mask);
    write_text(&p("fix.csv"), "fixated", &fixmap);
    // `meshgaze eval --per-face` on files of the temporary folder; `extra` are (flag, file).
    let eval = |pred: &str, truth: &str, extra: &[(&str, &str)], out: &Path| {
        let mut args: Vec<String> = [
            "eval",
            "--mesh",
            s(&mesh_path),
            "--per-face",
            "--splits",
            "20",
            "--pred",
            s(&p(pred)),
            "--truth",
            s(&p(truth)),
            "--out",
            s(out),
        ]
        .iter()
        .map(|x| x.to_string())
        .collect();
        for (flag, file) in extra {
            args.push(flag.to_string());
            args.push(s(&p(file)).to_string());
        }
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        meshgaze(&refs)
    };

    // A per-face truth as text reads exactly as the same truth as .npy.
    let (npy_out, csv_out) = (p("npy.json"), p("csv.json"));
    let o = eval("pred.npy", "truth.npy", &[], &npy_out);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = eval("pred.npy", "saliency_per_face.csv", &[], &csv_out);
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (read_json(&npy_out), read_json(&csv_out));
    assert_eq!(b["domain"], "face");
    assert_eq!(b["truth"]["path"], s(&p("saliency_per_face.csv")));
    assert_eq!(b["truth"]["length"], 1280);
    assert_eq!(b["fixations"], a["fixations"]);
    assert_eq!(b["metrics"], a["metrics"]);
    let fix = derive_fixations(&truth, None).unwrap();
    let want = evaluate(
        &pred,
        &truth,
        &fix.indices,
        None,
        None,
        &MetricsParams {
            splits: 20,
            ..Default::default()
        },
    )
    .unwrap();
    let want = serde_json::to_value(&want).unwrap();
    for k in METRICS {
        assert_eq!(b["metrics"][k], want[k], "{k}");
    }

    // Every map can be text: prediction, truth, float fixation map and mask.
    let (npy_all, text_all) = (p("npy_all.json"), p("text_all.json"));
    let o = eval(
        "pred.npy",
        "truth.npy",
        &[("--fixations", "fix.npy"), ("--mask", "mask.npy")],
        &npy_all,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = eval(
        "pred.txt",
        "saliency_per_face.csv",
        &[("--fixations", "fix.csv"), ("--mask", "mask.txt")],
        &text_all,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (read_json(&npy_all), read_json(&text_all));
    assert_eq!(b["metrics"], a["metrics"]);
    assert_eq!(b["fixations"]["format"], "map (> 0)");
    assert_eq!(b["fixations"]["count"], a["fixations"]["count"]);
    assert_eq!(b["mask"]["selected"], a["mask"]["selected"]);
    assert_eq!(b["mask"]["path"], s(&p("mask.txt")));

    // Text errors name the file, and the line.
    write_text(&p("short.csv"), "saliency", &truth[..1000]);
    std::fs::write(p("broken.csv"), "saliency\n0.5\n0.25\nn/a\n").unwrap();
    for (file, problem) in [
        (
            "short.csv",
            "truth has 1000 values, but the mesh has 1280 faces",
        ),
        ("broken.csv", "line 4: \"n/a\" is not a number"),
    ] {
        let out = p("bad.json");
        let o = eval("pred.npy", file, &[], &out);
        let e = stderr(&o);
        assert!(!o.status.success(), "{file} succeeded");
        assert!(e.contains(file) && e.contains(problem), "{file}: {e}");
        assert!(!out.exists());
    }
}

#[test]
fn bad_input_names_the_file_and_leaves_no_output() {
    let tmp = tempfile::tempdir().unwrap();
    let (mesh, mesh_path) = sphere(tmp.path());
    let n = mesh.positions.len();
    let p = |name: &str| tmp.path().join(name);
    let good: Vec<f32> = (0..n).map(|i| (i % 17) as f32 / 17.0).collect();
    let truth: Vec<f32> = (0..n).map(|i| (i % 5) as f32).collect();
    write_npy(&p("pred.npy"), &good).unwrap();
    write_npy(&p("truth.npy"), &truth).unwrap();
    write_npy(&p("short.npy"), &good[..100]).unwrap();
    let mut nan = good.clone();
    nan[7] = f32::NAN;
    write_npy(&p("nan.npy"), &nan).unwrap();
    write_npy(&p("flat.npy"), &vec![0.5f32; n]).unwrap();
    write_npy(&p("far.npy"), &[3u32, n as u32]).unwrap();
    let zero_one: Vec<u32> = (0..n as u32).map(|i| u32::from(i % 9 == 0)).collect();
    write_npy(&p("zero_one.npy"), &zero_one).unwrap();
    write_npy(&p("negflat.npy"), &[0.1f32, 0.2, 0.3]).unwrap();
    write_npy(&p("nofix.npy"), &vec![0.0f32; n]).unwrap();
    std::fs::write(p("garbage.npy"), b"definitely not numpy").unwrap();
    let out = p("out").join("metrics.json");
    std::fs::create_dir_all(out.parent().unwrap()).unwrap();

    let base = |pred: &str, truth: &str| -> Vec<String> {
        [
            "eval",
            "--mesh",
            s(&mesh_path),
            "--pred",
            s(&p(pred)),
            "--truth",
            s(&p(truth)),
            "--out",
            s(&out),
        ]
        .iter()
        .map(|x| x.to_string())
        .collect()
    };
    let cases: Vec<(Vec<String>, &str, &str)> = vec![
        (
            base("short.npy", "truth.npy"),
            "short.npy",
            "100 values, but the mesh has 642 vertices",
        ),
        (
            base("pred.npy", "short.npy"),
            "short.npy",
            "truth has 100 values",
        ),
        (
            [base("pred.npy", "truth.npy"), vec!["--per-face".into()]].concat(),
            "pred.npy",
            "1280 faces",
        ),
        (
            base("nan.npy", "truth.npy"),
            "nan.npy",
            "non-finite value (NaN) at index 7",
        ),
        (
            base("flat.npy", "truth.npy"),
            "flat.npy",
            "pred is constant",
        ),
        (
            base("pred.npy", "missing.npy"),
            "missing.npy",
            "cannot read",
        ),
        (
            base("garbage.npy", "truth.npy"),
            "garbage.npy",
            "not a readable .npy",
        ),
        (
            [
                base("pred.npy", "truth.npy"),
                vec!["--fixations".into(), s(&p("far.npy")).into()],
            ]
            .concat(),
            "far.npy",
            "out of range",
        ),
        (
            [
                base("pred.npy", "truth.npy"),
                vec!["--fixations".into(), s(&p("zero_one.npy")).into()],
            ]
            .concat(),
            "zero_one.npy",
            "looks like a 0/1 fixation map",
        ),
        (
            [
                base("pred.npy", "truth.npy"),
                vec!["--fixations".into(), s(&p("nofix.npy")).into()],
            ]
            .concat(),
            "nofix.npy",
            "no fixated location",
        ),
        (
            [
                base("pred.npy", "truth.npy"),
                vec!["--negatives".into(), s(&p("negflat.npy")).into()],
            ]
            .concat(),
            "negflat.npy",
            "(n, 3)",
        ),
        (
            [
                base("pred.npy", "truth.npy"),
                vec!["--mask".into(), s(&p("short.npy")).into()],
            ]
            .concat(),
            "short.npy",
            "mask has 100 values",
        ),
        (
            [
                base("pred.npy", "truth.npy"),
                vec!["--step".into(), "0".into()],
            ]
            .concat(),
            "step",
            "threshold step",
        ),
    ];
    for (args, file, problem) in cases {
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = meshgaze(&refs);
        let e = stderr(&o);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(
            e.contains(file) && e.contains(problem),
            "{args:?}: stderr lacks {file:?} / {problem:?}: {e}"
        );
        assert!(!e.contains("panicked"), "{e}");
        assert!(
            listing(out.parent().unwrap()).is_empty(),
            "{args:?} left output"
        );
    }
}

#[test]
fn eval_has_help() {
    let o = meshgaze(&["eval", "--help"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    for flag in [
        "--pred",
        "--truth",
        "--fixations",
        "--negatives",
        "--mask",
        "--per-face",
        "--seed",
        "--out",
    ] {
        assert!(text.contains(flag), "{flag}: {text}");
    }
}
