//! Misaligned inputs warn (and fail with `--strict`), aligned ones do not: each case a
//! researcher met with a real recording, rebuilt from the procedural demo scene and the
//! simulator.

use std::path::{Path, PathBuf};

use meshgaze_export::write_mesh_ply;
use meshgaze_mesh::procedural;
use serde_json::Value;

mod common;
use common::{listing, meshgaze, ok, s, stderr};

/// The demo scene (z up, in metres) as `dir/name`, its coordinates times `scale`.
fn demo_mesh(dir: &Path, name: &str, scale: f32) -> PathBuf {
    let p = dir.join(name);
    let mesh = procedural::demo_scene().transformed(scale, glam::Quat::IDENTITY, glam::Vec3::ZERO);
    write_mesh_ply(&p, &mesh, None, None, &[]).expect("the mesh is written");
    p
}

/// A short simulated recording of the demo scene, shown 0.8 m across: (mesh, recording, scene).
fn fixture(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let mesh = demo_mesh(dir, "demo.ply", 1.0);
    let [gaze, scene, _] = common::simulate(dir, &mesh, "3", "4", &["--up-axis", "z"]);
    (mesh, gaze, scene)
}

/// `scene` with its `key = ...` line replaced by `line` (or dropped when `line` is empty),
/// written as `dir/name`.
fn edit_scene(scene: &Path, dir: &Path, name: &str, key: &str, line: &str) -> PathBuf {
    let text = std::fs::read_to_string(scene).expect("the scene is readable");
    let edited: Vec<&str> = text
        .lines()
        .filter_map(|l| {
            if l.starts_with(&format!("{key} =")) {
                (!line.is_empty()).then_some(line)
            } else {
                Some(l)
            }
        })
        .collect();
    let p = dir.join(name);
    std::fs::write(&p, edited.join("\n")).expect("the scene is written");
    p
}

fn summary(dir: &Path) -> Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

/// The warnings of a run's stderr, without the `warning: ` prefix.
fn warnings(o: &std::process::Output) -> Vec<String> {
    stderr(o)
        .lines()
        .filter_map(|l| l.strip_prefix("warning: ").map(str::to_string))
        .collect()
}

/// `alignment.warnings` of a summary.
fn recorded(v: &Value) -> Vec<String> {
    v["alignment"]["warnings"]
        .as_array()
        .expect("alignment.warnings")
        .iter()
        .map(|w| w.as_str().expect("a string").to_string())
        .collect()
}

#[test]
fn sample_without_its_scene_warns_and_strict_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let (mesh, gaze, _) = fixture(tmp.path());
    let out = tmp.path().join("hits");
    #[rustfmt::skip]
    let o = meshgaze(&["sample", "--mesh", s(&mesh), "--gaze", s(&gaze), "--out", s(&out)]);
    ok(&o);
    let w = warnings(&o);
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(
        w[0].contains("% of rays miss the mesh: is the mesh in mm? try --scene"),
        "{w:?}"
    );
    assert!(
        w[1].starts_with("no --scene: the mesh sits in world space as stored"),
        "{w:?}"
    );
    let v = summary(&out);
    assert_eq!(recorded(&v), w);
    assert!(v["alignment"]["hit_rate"].as_f64().unwrap() < 0.2);

    for command in ["sample", "run"] {
        let strict = tmp.path().join(format!("strict-{command}"));
        #[rustfmt::skip]
        let o = meshgaze(&[command, "--mesh", s(&mesh), "--gaze", s(&gaze), "--strict", "--out", s(&strict)]);
        assert!(!o.status.success(), "{command} --strict must fail");
        assert!(
            stderr(&o).contains("error: --strict: 2 alignment warning(s) for VCS; nothing written"),
            "{}",
            stderr(&o)
        );
        assert!(
            !strict.exists(),
            "{command} --strict wrote {}",
            strict.display()
        );
    }
    let strict = tmp.path().join("strict-align");
    #[rustfmt::skip]
    let o = meshgaze(&["align", "--mesh", s(&mesh), "--gaze", s(&gaze), "--strict", "--out", s(&strict)]);
    assert!(!o.status.success() && !strict.exists(), "align --strict");
    // Nothing but the inputs and the first output folder.
    assert_eq!(listing(tmp.path()), ["demo.ply", "hits", "sim"]);
}

#[test]
fn a_mesh_in_mm_without_mesh_size_puts_the_observers_inside_it() {
    let tmp = tempfile::tempdir().unwrap();
    let (_, gaze, scene) = fixture(tmp.path());
    let mm = demo_mesh(tmp.path(), "demo_mm.ply", 1000.0);
    let no_size = edit_scene(&scene, tmp.path(), "no_size.toml", "mesh_size", "");
    let out = tmp.path().join("hits");
    #[rustfmt::skip]
    let o = meshgaze(&["sample", "--mesh", s(&mm), "--gaze", s(&gaze), "--scene", s(&no_size), "--out", s(&out)]);
    ok(&o);
    let w = warnings(&o);
    assert!(
        w.iter().any(|m| m.starts_with("100% of ray origins are inside the mesh's bounding box: the observers are inside the mesh")
            && m.ends_with("is it in mm or cm? set units or mesh_size in the scene")),
        "{w:?}"
    );
    assert!(
        w.iter()
            .any(|m| m.contains("m across in the world: is it in mm or cm?")),
        "{w:?}"
    );
    assert!(!w.iter().any(|m| m.starts_with("no --scene")), "{w:?}");
    let v = summary(&out);
    assert_eq!(recorded(&v), w);
    assert_eq!(v["alignment"]["eyes_inside_box"].as_f64(), Some(1.0));
    // With mesh_size the same mm mesh is aligned.
    let fixed = tmp.path().join("fixed");
    #[rustfmt::skip]
    let o = meshgaze(&["sample", "--mesh", s(&mm), "--gaze", s(&gaze), "--scene", s(&scene), "--strict", "--out", s(&fixed)]);
    ok(&o);
    assert!(warnings(&o).is_empty(), "{}", stderr(&o));
}

#[test]
fn a_wrong_up_axis_keeps_few_rays_and_warns() {
    let tmp = tempfile::tempdir().unwrap();
    let (mesh, gaze, scene) = fixture(tmp.path());
    let y_up = edit_scene(
        &scene,
        tmp.path(),
        "y_up.toml",
        "up_axis",
        "up_axis = \"y\"",
    );
    let out = tmp.path().join("run");
    #[rustfmt::skip]
    let o = meshgaze(&["run", "--mesh", s(&mesh), "--gaze", s(&gaze), "--scene", s(&y_up), "--method", "direct", "--out", s(&out)]);
    ok(&o);
    let w = warnings(&o);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].starts_with("only "), "{w:?}");
    assert!(
        w[0].ends_with("wrong up_axis or handedness in the scene?"),
        "{w:?}"
    );
    assert_eq!(recorded(&summary(&out.join("hits_vcs"))), w);
}

#[test]
fn an_aligned_run_raises_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let (mesh, gaze, scene) = fixture(tmp.path());
    let out = tmp.path().join("run");
    #[rustfmt::skip]
    let o = meshgaze(&["run", "--mesh", s(&mesh), "--gaze", s(&gaze), "--scene", s(&scene), "--compare", "--splits", "1", "--strict", "--out", s(&out)]);
    let stdout = ok(&o);
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    assert_eq!(stdout.matches("alignment: ").count(), 2, "{stdout}");
    for strategy in ["vcs", "srs"] {
        let v = summary(&out.join(format!("hits_{strategy}")));
        assert!(recorded(&v).is_empty());
        let a = &v["alignment"];
        assert!(a["hit_rate"].as_f64().unwrap() > 0.5, "{a}");
        assert_eq!(a["eyes_inside_box"].as_f64(), Some(0.0));
        let d = a["eye_distance_median_m"].as_f64().unwrap();
        // The simulator's observers stand 1-2 m from the turntable axis.
        assert!((1.0..2.5).contains(&d), "{a}");
        let size = a["mesh_size_m"].as_f64().unwrap();
        assert!((size - 0.8).abs() < 1e-6, "{a}");
        let diagonals = a["eye_distance_median_diagonals"].as_f64().unwrap();
        assert!((diagonals - d / size).abs() < 1e-6, "{a}");
    }
}

#[test]
fn align_writes_the_set_up_as_ply_png_and_json() {
    let tmp = tempfile::tempdir().unwrap();
    let (mesh, gaze, scene) = fixture(tmp.path());
    let out = tmp.path().join("align");
    #[rustfmt::skip]
    let o = meshgaze(&["align", "--mesh", s(&mesh), "--gaze", s(&gaze), "--scene", s(&scene), "--rays", "50", "--size", "128", "--out", s(&out)]);
    let stdout = ok(&o);
    assert!(stdout.contains("alignment: "), "{stdout}");
    assert_eq!(
        listing(&out),
        [
            "alignment.json",
            "eyes.ply",
            "hits.ply",
            "mesh_world.ply",
            "rays.ply",
            "setup.png"
        ]
    );
    let text = std::fs::read_to_string(out.join("alignment.json")).unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["rays_drawn"], 50);
    assert!(v["alignment"]["warnings"].as_array().unwrap().is_empty());
    assert!(
        (v["metres_per_mesh_unit"].as_f64().unwrap()
            - 0.8 / procedural::demo_scene().aabb_diagonal() as f64)
            .abs()
            < 1e-6
    );
    let rays = std::fs::read(out.join("rays.ply")).unwrap();
    let header = String::from_utf8_lossy(&rays[..600]).into_owned();
    assert!(header.contains("element vertex 100\n"), "{header}");
    assert!(header.contains("element edge 50\n"), "{header}");
    // The mesh in the world: 0.8 m across, its origin at the scene's mesh_position.
    let (world, _) =
        meshgaze_mesh::io::load(&out.join("mesh_world.ply"), &Default::default()).unwrap();
    assert!(
        (world.aabb_diagonal() - 0.8).abs() < 1e-4,
        "{}",
        world.aabb_diagonal()
    );
    let png = std::fs::read(out.join("setup.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}
