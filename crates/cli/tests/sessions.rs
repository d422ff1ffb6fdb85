//! Multi-stimulus sessions and XDF end to end: a two-stimulus session sampled in one go gives
//! the hits of one `sample` per stimulus on the split CSVs; `--stimulus` selects one; an XDF
//! file of a recording gives the hits of its canonical CSV bit for bit; bad sessions are errors
//! that write nothing.

mod common;
#[path = "../../gaze/tests/common/xdf_writer.rs"]
mod xdf_writer;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use common::{meshgaze, ok, s, simulate, sphere_ply, stderr};
use meshgaze_export::write_mesh_ply;
use meshgaze_gaze::{Recording, Scene, StimulusScene, TurntableOverride};
use meshgaze_mesh::procedural;

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// `meshgaze sample` with `args` into `out`; its stdout and stderr.
fn sample(args: &[&str], out: &Path) -> (String, String) {
    let mut a = vec!["sample"];
    a.extend(args);
    a.extend(["--out", s(out)]);
    let o = meshgaze(&a);
    (ok(&o), stderr(&o))
}

/// Asserts that a run failed, that its stderr says every one of `needles`, and that it left
/// no `out`.
fn refused(o: &std::process::Output, needles: &[&str], out: &Path) {
    assert!(!o.status.success(), "it should fail");
    let err = stderr(o);
    assert!(
        needles.iter().all(|n| err.contains(n)),
        "{needles:?}: {err}"
    );
    assert!(!out.exists(), "nothing written to {}", out.display());
}

/// A scene's values as a `[stimuli.NAME]` section with `mesh`.
fn section(scene: &Scene, mesh: &str) -> StimulusScene {
    StimulusScene {
        mesh: Some(PathBuf::from(mesh)),
        mesh_position: Some(scene.mesh_position),
        mesh_rotation: Some(scene.mesh_rotation),
        mesh_scale: Some(scene.mesh_scale),
        mesh_size: scene.mesh_size,
        up_axis: Some(scene.up_axis),
        turntable: Some(TurntableOverride {
            speed_deg_s: Some(scene.turntable.speed_deg_s),
            start_yaw_deg: Some(scene.turntable.start_yaw_deg),
            start_yaw_deg_by_subject: Some(scene.turntable.start_yaw_deg_by_subject.clone()),
        }),
    }
}

/// Two simulated recordings on two meshes, merged into one session CSV with a `stimulus`
/// column (plus one row that shows no stimulus) and a session scene with a section each, and
/// a third section that has no samples.
struct Session {
    dir: PathBuf,
    csv: PathBuf,
    scene: PathBuf,
    /// Per stimulus: mesh, split CSV, its own one-stimulus scene.
    single: Vec<(String, PathBuf, PathBuf, PathBuf)>,
}

impl Session {
    /// `--gaze CSV --scene TOML` and `extra`.
    fn args<'a>(&'a self, gaze: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
        let mut a = vec!["--gaze", s(gaze), "--scene", s(&self.scene)];
        a.extend(extra);
        a
    }
}

fn session(dir: &Path) -> Session {
    let meshes = [
        ("sphere", procedural::icosphere(0.5, 3)),
        ("pillar", procedural::cylinder(0.2, 0.8, 24, 8)),
    ];
    let mut text = String::new();
    let mut sections = BTreeMap::new();
    let mut single = Vec::new();
    let mut header = String::new();
    let mut first_scene = None;
    for (k, (name, mesh)) in meshes.iter().enumerate() {
        let mesh_path = dir.join(format!("{name}.ply"));
        write_mesh_ply(&mesh_path, mesh, None, None, &[]).unwrap();
        let sub = dir.join(name);
        std::fs::create_dir_all(&sub).unwrap();
        let seed = format!("{}", k + 1);
        let [rec, scene, _] = simulate(&sub, &mesh_path, "2", "1.5", &["--seed", &seed]);
        let csv = std::fs::read_to_string(&rec).unwrap();
        let mut lines = csv.lines();
        header = format!("{},stimulus\n", lines.next().unwrap());
        let mut split = header.clone();
        for l in lines {
            text += &format!("{l},{name}\n");
            split += &format!("{l},{name}\n");
        }
        let split_path = dir.join(format!("{name}.csv"));
        std::fs::write(&split_path, split).unwrap();
        let loaded = Scene::load(&scene).unwrap();
        sections.insert(name.to_string(), section(&loaded, &format!("{name}.ply")));
        first_scene.get_or_insert(loaded);
        single.push((name.to_string(), mesh_path, split_path, scene));
    }
    // A row between the trials that shows nothing.
    let extra = text
        .lines()
        .next()
        .unwrap()
        .rsplit_once(',')
        .unwrap()
        .0
        .to_string();
    text = format!("{header}{extra},\n{text}");
    sections.insert(
        "unused".into(),
        section(first_scene.as_ref().unwrap(), "none.ply"),
    );
    let scene = Scene {
        stimuli: sections,
        ..first_scene.unwrap()
    };
    let csv = dir.join("session.csv");
    std::fs::write(&csv, text).unwrap();
    let scene_path = dir.join("session.toml");
    std::fs::write(&scene_path, scene.to_toml()).unwrap();
    Session {
        dir: dir.to_path_buf(),
        csv,
        scene: scene_path,
        single,
    }
}

#[test]
fn a_session_gives_the_hits_of_one_sample_per_stimulus() {
    let tmp = tempfile::tempdir().unwrap();
    let ses = session(tmp.path());
    let out = ses.dir.join("out");
    let (stdout, err) = sample(&ses.args(&ses.csv, &[]), &out);
    assert!(err.contains("[stimuli.unused] has no samples"), "{err}");
    assert!(stdout.contains("1 samples show no stimulus"), "{stdout}");
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("session.json")).unwrap()).unwrap();
    let listed: Vec<&str> = record["stimuli"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["folder"].as_str().unwrap())
        .collect();
    assert_eq!(listed, vec!["sphere", "pillar"]);
    assert_eq!(record["samples_without_stimulus"], 1);
    for (name, mesh, split, scene) in &ses.single {
        let alone = ses.dir.join(format!("alone-{name}"));
        sample(
            &["--mesh", s(mesh), "--gaze", s(split), "--scene", s(scene)],
            &alone,
        );
        for f in [
            "face_hits.npy",
            "face_hits_odd.npy",
            "visible_faces.npy",
            "face_hits_by_subject.npz",
        ] {
            assert_eq!(
                bytes(&out.join(name).join(f)),
                bytes(&alone.join(f)),
                "{name}/{f}"
            );
        }
        let hits = bytes(&alone.join("face_hits.npy"));
        assert!(hits.len() > 200, "{name}: hits written");
        // --stimulus selects the same part, its mesh from the section.
        let picked = ses.dir.join(format!("picked-{name}"));
        sample(&ses.args(&ses.csv, &["--stimulus", name]), &picked);
        assert_eq!(
            bytes(&picked.join("face_hits.npy")),
            hits,
            "--stimulus {name}"
        );
    }
    // `run --stimulus` builds the ground truth of one; without it the session is refused.
    let run_out = ses.dir.join("run");
    let extra = [
        "--stimulus",
        "pillar",
        "--method",
        "direct",
        "--out",
        s(&run_out),
    ];
    let o = meshgaze(&[&["run"], &ses.args(&ses.csv, &extra)[..]].concat());
    ok(&o);
    assert!(run_out.join("vertex_saliency.npy").exists());
    let r2 = ses.dir.join("r2");
    let o = meshgaze(&[&["run"], &ses.args(&ses.csv, &["--out", s(&r2)])[..]].concat());
    refused(&o, &["pick one with --stimulus"], &r2);
}

#[test]
fn bad_sessions_name_the_stimulus_and_write_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let ses = session(tmp.path());
    let fails = |args: &[&str], needle: &str| {
        let out = ses.dir.join("bad-out");
        let mut a = vec!["sample"];
        a.extend(args);
        a.extend(["--out", s(&out)]);
        refused(&meshgaze(&a), &[needle], &out);
    };
    // A stimulus in the log without a section.
    let text = std::fs::read_to_string(&ses.csv).unwrap();
    let renamed = ses.dir.join("renamed.csv");
    std::fs::write(&renamed, text.replace(",pillar\n", ",dragon\n")).unwrap();
    fails(&ses.args(&renamed, &[]), "\"dragon\"");
    // A section without a mesh.
    let scene_text = std::fs::read_to_string(&ses.scene).unwrap();
    let no_mesh = ses.dir.join("no-mesh.toml");
    std::fs::write(&no_mesh, scene_text.replace("mesh = \"pillar.ply\"\n", "")).unwrap();
    fails(
        &["--gaze", s(&ses.csv), "--scene", s(&no_mesh)],
        "[stimuli.pillar] section has no `mesh`",
    );
    // One --mesh for two stimuli; an unknown --stimulus; a stimulus name that leaves the folder.
    let mesh = s(&ses.single[0].1);
    fails(
        &ses.args(&ses.csv, &["--mesh", mesh]),
        "pick one with --stimulus",
    );
    fails(
        &ses.args(&ses.csv, &["--stimulus", "cube"]),
        "--stimulus cube",
    );
    let evil = ses.dir.join("evil.csv");
    std::fs::write(&evil, text.replace(",pillar\n", ",../pillar\n")).unwrap();
    fails(&ses.args(&evil, &[]), "plain folder name");
    // No stimuli and no --mesh.
    fails(
        &[
            "--gaze",
            s(&ses.single[0].2.with_file_name("sphere/sim/recording.csv")),
        ],
        "pass --mesh",
    );
}

/// A sphere and a 3 s simulated recording of one subject: the mesh, the recording's path, its
/// scene's path and the recording.
fn one_subject(d: &Path) -> (PathBuf, PathBuf, PathBuf, Recording) {
    let mesh = sphere_ply(d, 3);
    let [rec_path, scene, _] = simulate(d, &mesh, "1", "3", &[]);
    let rec = Recording::load(&rec_path).unwrap();
    (mesh, rec_path, scene, rec)
}

#[test]
fn an_xdf_file_gives_the_hits_of_its_canonical_csv() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let (mesh, rec_path, scene, rec) = one_subject(d);
    let rows = xdf_writer::head_rows(&rec).unwrap().remove(0);
    let xdf = d.join("P01.xdf");
    std::fs::write(&xdf, xdf_writer::head_form_xdf(&rows, 90.0)).unwrap();
    let flags = ["--gaze-format", "xdf", "--source-frame", "openxr"];
    let base = ["--mesh", s(&mesh), "--scene", s(&scene)];
    let (a, b) = (d.join("csv"), d.join("xdf"));
    sample(&[&base[..], &["--gaze", s(&rec_path)]].concat(), &a);
    sample(&[&base[..], &["--gaze", s(&xdf)], &flags[..]].concat(), &b);
    let hits = bytes(&a.join("face_hits.npy"));
    assert_eq!(bytes(&b.join("face_hits.npy")), hits);
    assert_eq!(
        bytes(&b.join("face_hits_by_subject.npz")),
        bytes(&a.join("face_hits_by_subject.npz"))
    );
    // `convert --from xdf` writes the canonical rows.
    let out = d.join("converted.csv");
    ok(&meshgaze(&[
        "convert",
        "--from",
        "xdf",
        "--in",
        s(&xdf),
        "--source-frame",
        "openxr",
        "--out",
        s(&out),
    ]));
    let back = Recording::load(&out).unwrap();
    assert_eq!(back.subjects, vec!["P01"]);
    assert_eq!(back.samples.len(), rec.samples.len());
    // Not an XDF file: the error names it, and nothing is written.
    let bad = d.join("bad-out");
    let o = meshgaze(&[
        "sample",
        "--mesh",
        s(&mesh),
        "--gaze",
        s(&rec_path),
        "--gaze-format",
        "xdf",
        "--source-frame",
        "openxr",
        "--out",
        s(&bad),
    ]);
    refused(&o, &["not an XDF file", "recording.csv"], &bad);
}

#[test]
fn xdf_trial_markers_split_a_session_as_the_stimulus_column_does() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let (mesh, rec_path, scene, rec) = one_subject(d);
    let rows = xdf_writer::head_rows(&rec).unwrap().remove(0);
    // Trials "first" from 0 to 1.5 s and "second" from 1.5 s to the end of the file.
    let mut w = xdf_writer::XdfWriter {
        bytes: xdf_writer::head_form_xdf(&rows, 90.0),
        length_width: None,
    };
    let marker = [xdf_writer::ch("Marker", "", "")];
    w.stream_header(
        3,
        &xdf_writer::header_xml("trials", "Markers", "string", 0.0, &marker, None),
    );
    w.string_samples(
        3,
        &[
            (Some(0.0), vec!["start first"]),
            (Some(1.5), vec!["end first"]),
            (Some(1.5), vec!["start second"]),
        ],
    );
    let xdf = d.join("P01.xdf");
    std::fs::write(&xdf, &w.bytes).unwrap();
    let one = Scene::load(&scene).unwrap();
    let sections = ["first", "second"].map(|n| (n.to_string(), section(&one, "sphere.ply")));
    let session_scene = d.join("session.toml");
    let session = Scene {
        stimuli: sections.into_iter().collect(),
        ..one
    };
    std::fs::write(&session_scene, session.to_toml()).unwrap();
    let out = d.join("session");
    sample(
        &[
            "--gaze",
            s(&xdf),
            "--gaze-format",
            "xdf",
            "--source-frame",
            "openxr",
            "--scene",
            s(&session_scene),
        ],
        &out,
    );
    // The canonical CSV's rows split by time at 1.5 s, each cast alone.
    let text = std::fs::read_to_string(&rec_path).unwrap();
    let (header, body) = text.split_once('\n').unwrap();
    for (name, early) in [("first", true), ("second", false)] {
        let part: String = body
            .lines()
            .filter(|l| {
                let t: f64 = l.split(',').nth(1).unwrap().parse().unwrap();
                (t < 1.5) == early
            })
            .map(|l| format!("{l}\n"))
            .collect();
        let csv = d.join(format!("{name}.csv"));
        std::fs::write(&csv, format!("{header}\n{part}")).unwrap();
        let alone = d.join(format!("alone-{name}"));
        sample(
            &["--mesh", s(&mesh), "--gaze", s(&csv), "--scene", s(&scene)],
            &alone,
        );
        let hits = bytes(&alone.join("face_hits.npy"));
        assert_eq!(bytes(&out.join(name).join("face_hits.npy")), hits, "{name}");
    }
}
