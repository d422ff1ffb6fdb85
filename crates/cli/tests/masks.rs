//! Visibility masks, eval's warnings on unreachable truth, fixations and float hits, end to end.

use std::path::{Path, PathBuf};

use meshgaze_export::{read_array, write_mesh_ply, write_npy, write_npz, Values};
use meshgaze_mesh::procedural;
use serde_json::Value;

mod common;
use common::{meshgaze, ok, s, stderr};

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn values(path: &Path) -> Values {
    read_array(path).unwrap().values
}

fn floats(path: &Path) -> Vec<f64> {
    values(path).into_f64()
}

/// An icosphere of radius 0.5 (642 vertices, 1280 faces) with `extra` isolated vertices
/// appended, as `dir/sphere.ply`.
fn sphere_with_isolated(dir: &Path, extra: usize) -> PathBuf {
    let mut m = procedural::icosphere(0.5, 3);
    for k in 0..extra {
        m.positions.push(glam::Vec3::new(0.01 * k as f32, 0.0, 0.0));
    }
    let p = dir.join("sphere.ply");
    write_mesh_ply(&p, &m, None, None, &[]).unwrap();
    p
}

#[test]
fn sample_writes_masks_that_hold_every_hit_and_no_isolated_vertex() {
    let tmp = tempfile::tempdir().unwrap();
    let mesh = sphere_with_isolated(tmp.path(), 5);
    let [gaze, scene, _] = common::simulate(tmp.path(), &mesh, "2", "2", &[]);
    let out = tmp.path().join("hits");
    #[rustfmt::skip]
    ok(&meshgaze(&["sample", "--mesh", s(&mesh), "--gaze", s(&gaze), "--scene", s(&scene), "--out", s(&out)]));
    let Values::Int(faces) = values(&out.join("visible_faces.npy")) else {
        panic!("visible_faces.npy is an integer array");
    };
    let Values::Int(vertices) = values(&out.join("visible_vertices.npy")) else {
        panic!("visible_vertices.npy is an integer array");
    };
    assert_eq!((faces.len(), vertices.len()), (1280, 647));
    assert!(faces.iter().chain(&vertices).all(|&x| x == 0 || x == 1));
    let hits = floats(&out.join("face_hits.npy"));
    for (f, &h) in hits.iter().enumerate() {
        assert!(
            h == 0.0 || faces[f] == 1,
            "hit face {f} is outside the mask"
        );
    }
    assert!(vertices[642..].iter().all(|&x| x == 0), "isolated vertices");
    // A turntable shows all but the poles, which face away from eyes at head height.
    let visible = faces.iter().filter(|&&x| x == 1).count();
    assert!(visible > 1280 / 2 && visible > hits.iter().filter(|&&h| h > 0.0).count());
    let v = json(&out.join("summary.json"));
    let vis = &v["visibility"];
    assert_eq!(vis["faces_visible"], visible);
    assert_eq!(
        vis["vertices_visible"],
        vertices.iter().filter(|&&x| x == 1).count()
    );
    assert_eq!(vis["vertices_isolated"], 5);
    assert!(vis["eye_positions"].as_u64().unwrap() >= 2);
    assert!(v.get("fixations").is_none(), "raw samples by default");
}

#[test]
fn eval_warns_about_truth_on_isolated_vertices_and_takes_the_mask() {
    let tmp = tempfile::tempdir().unwrap();
    let mesh = sphere_with_isolated(tmp.path(), 40);
    let n = 682;
    // Truth: 1 on the sphere's first 100 vertices and 0.9 on the isolated ones; the prediction
    // (as any map built from hits) is zero on the isolated ones.
    let mut truth = vec![0.0f32; n];
    let mut pred = vec![0.0f32; n];
    for i in 0..100 {
        truth[i] = 1.0;
        pred[i] = 1.0;
    }
    for t in &mut truth[642..] {
        *t = 0.9;
    }
    let (tp, pp) = (tmp.path().join("truth.npy"), tmp.path().join("pred.npy"));
    write_npy(&tp, &truth).unwrap();
    write_npy(&pp, &pred).unwrap();
    let out = tmp.path().join("m.json");
    #[rustfmt::skip]
    let o = meshgaze(&["eval", "--mesh", s(&mesh), "--pred", s(&pp), "--truth", s(&tp), "--out", s(&out)]);
    ok(&o);
    // 36 of 136 units of mass.
    let msg = "40 vertices that no ray can reach (isolated) carry 26.5% of the truth mass (max 0.90): pass --mask visible_vertices.npy or clean the mesh";
    assert!(stderr(&o).contains(msg), "{}", stderr(&o));
    let v = json(&out);
    let w = v["warnings"].as_array().unwrap();
    assert_eq!(w.len(), 1);
    assert_eq!(w[0]["kind"], "isolated");
    assert_eq!(w[0]["count"], 40);
    assert_eq!(w[0]["message"], msg);
    let kl = v["metrics"]["kl"].as_f64().unwrap();
    // The mask of visible vertices, as `sample` writes it (uint8), leaves them out.
    let mask: Vec<u8> = (0..n).map(|i| u8::from(i < 642)).collect();
    let mp = tmp.path().join("visible_vertices.npy");
    write_npy(&mp, &mask).unwrap();
    #[rustfmt::skip]
    let o = meshgaze(&["eval", "--mesh", s(&mesh), "--pred", s(&pp), "--truth", s(&tp), "--mask", s(&mp), "--out", s(&out)]);
    ok(&o);
    let v = json(&out);
    assert_eq!(v["mask"]["selected"], 642);
    assert_eq!(v["warnings"][0]["kind"], "isolated");
    assert!(v["warnings"][0]["message"]
        .as_str()
        .unwrap()
        .ends_with("the mask leaves them out"));
    assert_eq!(v["warnings"][1]["kind"], "outside_mask");
    assert!(v["metrics"]["kl"].as_f64().unwrap() < kl);
    // A face mask in the vertex domain is a length error.
    let fp = tmp.path().join("visible_faces.npy");
    write_npy(&fp, &vec![1u8; 1280]).unwrap();
    #[rustfmt::skip]
    let o = meshgaze(&["eval", "--mesh", s(&mesh), "--pred", s(&pp), "--truth", s(&tp), "--mask", s(&fp), "--out", s(&out)]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("1280 values"), "{}", stderr(&o));
    // A clean mesh warns about nothing.
    let clean = tmp.path().join("clean");
    std::fs::create_dir_all(&clean).unwrap();
    let cm = sphere_with_isolated(&clean, 0);
    let (ct, cp) = (clean.join("t.npy"), clean.join("p.npy"));
    write_npy(&ct, &truth[..642]).unwrap();
    write_npy(&cp, &pred[..642]).unwrap();
    #[rustfmt::skip]
    let o = meshgaze(&["eval", "--mesh", s(&cm), "--pred", s(&cp), "--truth", s(&ct), "--out", s(&out)]);
    ok(&o);
    assert!(!stderr(&o).contains("warning"));
    assert_eq!(json(&out)["warnings"], Value::Array(vec![]));
}

/// The observed case: stanford_bunny's 1,113 isolated vertices carry simulated truth.
#[test]
fn bunny_isolated_vertices_are_reported() {
    let bunny = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/meshes/lt100k/stanford_bunny.ply");
    if !bunny.exists() {
        eprintln!("skipped: {} is absent", bunny.display());
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let [gaze, scene, truth] = common::simulate(tmp.path(), &bunny, "4", "6", &[]);
    let run = tmp.path().join("run");
    #[rustfmt::skip]
    ok(&meshgaze(&["run", "--mesh", s(&bunny), "--gaze", s(&gaze), "--scene", s(&scene), "--method", "euclidean", "--out", s(&run)]));
    let pred = run.join("vertex_saliency.npy");
    let out = tmp.path().join("m.json");
    #[rustfmt::skip]
    let o = meshgaze(&["eval", "--mesh", s(&bunny), "--pred", s(&pred), "--truth", s(&truth), "--out", s(&out)]);
    ok(&o);
    assert!(
        stderr(&o).contains("1113 vertices that no ray can reach (isolated) carry"),
        "{}",
        stderr(&o)
    );
    let v = json(&out);
    assert_eq!(v["warnings"][0]["count"], 1113);
    let kl = v["metrics"]["kl"].as_f64().unwrap();
    let mask = run.join("hits_vcs/visible_vertices.npy");
    #[rustfmt::skip]
    ok(&meshgaze(&["eval", "--mesh", s(&bunny), "--pred", s(&pred), "--truth", s(&truth), "--mask", s(&mask), "--out", s(&out)]));
    let masked = json(&out)["metrics"]["kl"].as_f64().unwrap();
    assert!(masked < kl, "KL {masked} with the mask, {kl} without");
}

#[test]
fn fixations_are_cast_recorded_and_duration_weighted() {
    let tmp = tempfile::tempdir().unwrap();
    let mesh = sphere_with_isolated(tmp.path(), 0);
    // Tracker noise well below the detectors' thresholds (0.05 deg per axis).
    let [gaze, scene, _] = common::simulate(tmp.path(), &mesh, "2", "4", &["--noise-deg", "0.05"]);
    let base = ["--mesh", s(&mesh), "--gaze", s(&gaze), "--scene", s(&scene)];
    let run = |extra: &[&str], out: &Path| {
        let mut a = vec!["sample"];
        a.extend(base);
        a.extend(extra);
        a.extend(["--out", s(out)]);
        meshgaze(&a)
    };
    let (fix, weighted) = (tmp.path().join("fix"), tmp.path().join("weighted"));
    let o = run(
        &["--samples", "fixations", "--fixation-detector", "idt"],
        &fix,
    );
    ok(&o);
    assert!(!stderr(&o).contains("fall in fixations"), "{}", stderr(&o));
    let v = json(&fix.join("summary.json"));
    let f = &v["fixations"];
    assert_eq!(f["params"]["detector"], "idt");
    assert_eq!(f["params"]["min_duration_s"], 0.1);
    assert_eq!(f["duration_weighting"], false);
    let count = f["fixations"].as_u64().unwrap();
    assert!(
        count > 4 && count < f["samples_raw"].as_u64().unwrap() / 5,
        "{f}"
    );
    assert_eq!(v["samples_total"].as_u64(), Some(count));
    assert!(matches!(values(&fix.join("face_hits.npy")), Values::Int(_)));
    #[rustfmt::skip]
    ok(&run(&["--samples", "fixations", "--fixation-detector", "idt", "--duration-weighting"], &weighted));
    let a = read_array(&weighted.join("face_hits.npy")).unwrap();
    assert_eq!(a.descr, "<f8");
    // Each fixation's hits weigh its duration: the total is the kept hits times a mean
    // duration between the shortest allowed (0.1 s) and the trial (4 s).
    let (counts, sums) = (floats(&fix.join("face_hits.npy")), a.values.into_f64());
    let (n, w): (f64, f64) = (counts.iter().sum(), sums.iter().sum());
    assert!(n > 0.0 && w > 0.1 * n && w < 4.0 * n, "{w} vs {n}");
    for (c, s) in counts.iter().zip(&sums) {
        assert_eq!(*c == 0.0, *s == 0.0);
    }
    // The weighted hits diffuse.
    let gt = tmp.path().join("gt");
    #[rustfmt::skip]
    ok(&meshgaze(&["diffuse", "--mesh", s(&mesh), "--hits", s(&weighted.join("face_hits.npy")), "--out", s(&gt)]));
    // `run --compare` builds all six pipelines from weighted hits.
    let cmp = tmp.path().join("compare");
    let mut a = vec!["run"];
    a.extend(base);
    #[rustfmt::skip]
    a.extend(["--samples", "fixations", "--duration-weighting", "--compare", "--splits", "1", "--out", s(&cmp)]);
    ok(&meshgaze(&a));
    assert_eq!(
        read_array(&cmp.join("hits_srs/face_hits.npy"))
            .unwrap()
            .descr,
        "<f8"
    );
    assert!(cmp.join("hits_vcs/visible_faces.npy").exists());
    let rows = json(&cmp.join("compare.json"))["pipelines"]
        .as_array()
        .unwrap()
        .len();
    assert_eq!(rows, 6);
    // Fixation flags need --samples fixations.
    let o = run(&["--velocity-threshold", "40"], &tmp.path().join("bad"));
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--velocity-threshold applies to fixations"),
        "{}",
        stderr(&o)
    );
    let o = run(&["--duration-weighting"], &tmp.path().join("bad"));
    assert!(
        stderr(&o).contains("add --samples fixations"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn fixations_lost_in_tracker_noise_are_warned_about() {
    let tmp = tempfile::tempdir().unwrap();
    let mesh = sphere_with_isolated(tmp.path(), 0);
    // The simulator's default noise, 0.5 deg per axis: about 80 deg/s between samples at 90 Hz.
    let [gaze, scene, _] = common::simulate(tmp.path(), &mesh, "2", "4", &[]);
    #[rustfmt::skip]
    let o = meshgaze(&["sample", "--mesh", s(&mesh), "--gaze", s(&gaze), "--scene", s(&scene),
        "--samples", "fixations", "--out", s(&tmp.path().join("fix"))]);
    ok(&o);
    let err = stderr(&o);
    assert!(
        err.contains("fall in fixations") && err.contains("--velocity-threshold (now 30 deg/s)"),
        "{err}"
    );
}

#[test]
fn diffuse_takes_hits_of_every_numeric_dtype_and_one_subject_of_an_npz() {
    let tmp = tempfile::tempdir().unwrap();
    let mesh = sphere_with_isolated(tmp.path(), 0);
    let faces = 1280;
    let counts: Vec<u32> = (0..faces)
        .map(|f| if f % 97 == 0 { 3 } else { 0 })
        .collect();
    let diffuse = |hits: &Path, extra: &[&str], out: &str| {
        let out = tmp.path().join(out);
        let mut a = vec!["diffuse", "--mesh", s(&mesh), "--hits", s(hits)];
        a.extend(extra);
        a.extend(["--method", "euclidean", "--out", s(&out)]);
        (meshgaze(&a), out.join("vertex_saliency.npy"))
    };
    let u32p = tmp.path().join("u32.npy");
    write_npy(&u32p, &counts).unwrap();
    let (o, reference) = diffuse(&u32p, &[], "ref");
    ok(&o);
    let reference = std::fs::read(reference).unwrap();
    let as_f64: Vec<f64> = counts.iter().map(|&c| f64::from(c)).collect();
    let write = |name: &str, f: &dyn Fn(&Path)| {
        let p = tmp.path().join(name);
        f(&p);
        p
    };
    let files = [
        write("i32.npy", &|p| {
            write_npy(p, &counts.iter().map(|&c| c as i32).collect::<Vec<_>>()).unwrap()
        }),
        write("i64.npy", &|p| {
            write_npy(p, &counts.iter().map(|&c| c as i64).collect::<Vec<_>>()).unwrap()
        }),
        write("u64.npy", &|p| {
            write_npy(p, &counts.iter().map(|&c| c as u64).collect::<Vec<_>>()).unwrap()
        }),
        write("f32.npy", &|p| {
            write_npy(p, &counts.iter().map(|&c| c as f32).collect::<Vec<_>>()).unwrap()
        }),
        write("f64.npy", &|p| write_npy(p, &as_f64).unwrap()),
    ];
    for (k, p) in files.iter().enumerate() {
        let (o, v) = diffuse(p, &[], &format!("d{k}"));
        ok(&o);
        assert_eq!(std::fs::read(v).unwrap(), reference, "{}", p.display());
    }
    // Negative and NaN values name the file and the index.
    let mut bad = as_f64.clone();
    bad[7] = -0.5;
    let neg = write("neg.npy", &|p| write_npy(p, &bad).unwrap());
    let (o, _) = diffuse(&neg, &[], "neg");
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("neg.npy") && stderr(&o).contains("index 7 is -0.5"),
        "{}",
        stderr(&o)
    );
    bad[7] = f64::NAN;
    let nan = write("nan.npy", &|p| write_npy(p, &bad).unwrap());
    assert!(stderr(&diffuse(&nan, &[], "nan").0).contains("index 7 is NaN"));
    let ineg = write("ineg.npy", &|p| write_npy(p, &[0i64, -2]).unwrap());
    assert!(stderr(&diffuse(&ineg, &[], "ineg").0).contains("index 1 is -2"));
    // One subject of an npz, or a clear error listing the subjects.
    let zero = vec![0u32; faces];
    let npz = tmp.path().join("face_hits_by_subject.npz");
    write_npz(
        &npz,
        &[
            ("P01".to_string(), &counts[..]),
            ("P02".to_string(), &zero[..]),
        ],
    )
    .unwrap();
    let (o, v) = diffuse(&npz, &["--subject", "P01"], "p01");
    ok(&o);
    assert_eq!(std::fs::read(v).unwrap(), reference);
    let (o, _) = diffuse(&npz, &["--subject", "P7"], "p7");
    assert!(
        stderr(&o).contains("no subject \"P7\"; the subjects are P01, P02"),
        "{}",
        stderr(&o)
    );
    let (o, _) = diffuse(&npz, &[], "none");
    assert!(
        stderr(&o).contains("pick one with --subject"),
        "{}",
        stderr(&o)
    );
    let (o, _) = diffuse(&u32p, &["--subject", "P01"], "notnpz");
    assert!(stderr(&o).contains("is not an .npz"), "{}", stderr(&o));
}
