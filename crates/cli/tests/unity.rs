//! The Unity recorder (`integrations/unity`) end to end, without Unity: its C# compiled with
//! Mono's `mcs` against the UnityEngine stub in `Tests~`, a scripted two-trial session run with
//! `mono`, the CSV it writes read back with `Recording` and every world ray and mesh-frame ray
//! checked against what the script implies (computed here), and `meshgaze sample` of each trial
//! on the mesh placed by the trial's scene file, face by face against a brute-force cast.
//! Skipped, saying why, where `mcs` or `mono` is absent.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{meshgaze, ok, s, sphere_ply};
use glam::{DQuat, DVec3};
use meshgaze_export::read_npy_u32;
use meshgaze_gaze::{Recording, Scene};
use meshgaze_mesh::io::{load, LoadOptions};
use meshgaze_mesh::Mesh;

// The scenario of integrations/unity/Tests~/SessionTest.cs, in Unity's frame and conventions.
const FRAME_RATE: f64 = 90.0;
const TRACKER_RATE: f64 = 120.0;
const TRIAL_A: (u32, u32) = (9, 99); // first and last frame
const TRIAL_B: (u32, u32) = (120, 200);
const INVALID_SAMPLE: u32 = 60;
const CENTRE_A: [f64; 3] = [0.1, 1.45, 1.2];
const CENTRE_B: [f64; 3] = [-0.25, 1.3, 0.9];
const EYE_A: [f64; 3] = [0.031, -0.012, 0.02];
const EYE_B: [f64; 3] = [-0.03, 0.004, 0.015];
/// The box of stimulus B in Unity's mesh-local axes: half extents and centre.
const BOX: ([f64; 3], [f64; 3]) = ([0.1, 0.08, 0.06], [0.01, 0.0, -0.02]);

/// How the mesh file given to meshgaze relates to the Unity mesh's local axes.
#[derive(Clone, Copy)]
enum FileAxes {
    /// Unity imported the file and negated x: file = (-x, y, z) of local.
    Imported,
    /// The recorder exported the mesh with z mirrored: file = (x, y, -z) of local.
    Exported,
}

/// One trial as the script shows it.
struct Trial {
    stimulus: &'static str,
    start_frame: u32,
    centre: DVec3,
    base: DQuat,
    scale: f64,
    speed_deg_s: f64,
    start_yaw_deg: f64,
    eye: DVec3,
    axes: FileAxes,
}

fn v(a: [f64; 3]) -> DVec3 {
    DVec3::from(a)
}

/// Unity's `Quaternion.AngleAxis` (same formula in either handedness).
fn angle_axis(deg: f64, axis: DVec3) -> DQuat {
    DQuat::from_axis_angle(axis, deg.to_radians())
}

/// Unity's `Quaternion.Euler(x, y, z)`: z about z, then x, then y.
fn euler(x: f64, y: f64, z: f64) -> DQuat {
    angle_axis(y, DVec3::Y) * angle_axis(x, DVec3::X) * angle_axis(z, DVec3::Z)
}

fn trials() -> [Trial; 2] {
    [
        Trial {
            stimulus: "sphere_a",
            start_frame: TRIAL_A.0,
            centre: v(CENTRE_A),
            base: euler(0.0, 30.0, 0.0),
            scale: 0.6,
            speed_deg_s: 15.0,
            start_yaw_deg: 10.0,
            eye: v(EYE_A),
            axes: FileAxes::Imported,
        },
        Trial {
            stimulus: "box_b",
            start_frame: TRIAL_B.0,
            centre: v(CENTRE_B),
            base: euler(5.0, -40.0, 12.0),
            scale: 1.5,
            speed_deg_s: -20.0,
            start_yaw_deg: 45.0,
            eye: v(EYE_B),
            axes: FileAxes::Exported,
        },
    ]
}

fn head_position(t: f64) -> DVec3 {
    DVec3::new(0.05 + 0.1 * t, 1.6 + 0.02 * t, -0.3 + 0.05 * t)
}

fn head_rotation(t: f64) -> DQuat {
    angle_axis(20.0 + 8.0 * t, DVec3::Y) * angle_axis(-10.0, DVec3::X)
}

/// The world point the script looks at during trial `k` at session time `t`.
fn target(k: usize, t: f64) -> DVec3 {
    if k == 0 {
        v(CENTRE_A) + DVec3::new(0.1 * (3.0 * t).cos(), 0.1 * (3.0 * t).sin(), 0.0)
    } else {
        v(CENTRE_B) + DVec3::new(0.05 * (2.0 * t).sin(), 0.04 * (2.0 * t).cos(), 0.0)
    }
}

/// A row the script implies: its trial, session time and validity.
struct Expected {
    trial: usize,
    time: f64,
    valid: bool,
}

/// Trial A: the 120 Hz stream from its first frame to its last; trial B: one sample a frame.
fn expected_rows() -> Vec<Expected> {
    let (a0, a1) = (
        f64::from(TRIAL_A.0) / FRAME_RATE,
        f64::from(TRIAL_A.1) / FRAME_RATE,
    );
    let a = (0..)
        .map(|i: u32| (i, f64::from(i) / TRACKER_RATE))
        .take_while(|&(_, t)| t <= a1)
        .filter(|&(_, t)| t >= a0)
        .map(|(i, time)| Expected {
            trial: 0,
            time,
            valid: i != INVALID_SAMPLE,
        });
    let b = (TRIAL_B.0..=TRIAL_B.1).map(|k| Expected {
        trial: 1,
        time: f64::from(k) / FRAME_RATE,
        valid: true,
    });
    a.chain(b).collect()
}

/// The world gaze ray (Unity's frame) of a scripted sample.
fn world_ray(trial: &Trial, k: usize, t: f64) -> (DVec3, DVec3) {
    let origin = head_position(t) + head_rotation(t) * trial.eye;
    (origin, (target(k, t) - origin).normalize())
}

/// The model's yaw (Unity's sense) at session time `t`.
fn yaw(trial: &Trial, t: f64) -> f64 {
    trial.start_yaw_deg + trial.speed_deg_s * (t - f64::from(trial.start_frame) / FRAME_RATE)
}

/// A Unity mesh-local point or direction in the mesh file's axes.
fn to_file(axes: FileAxes, l: DVec3) -> DVec3 {
    match axes {
        FileAxes::Imported => DVec3::new(-l.x, l.y, l.z),
        FileAxes::Exported => DVec3::new(l.x, l.y, -l.z),
    }
}

/// The world ray in the mesh file's frame, the Unity way: into the model's local axes by the
/// inverse of its transform (`AngleAxis(yaw, up) * base`, uniform scale), then the file's axes.
fn file_ray(trial: &Trial, (o, d): (DVec3, DVec3), t: f64) -> (DVec3, DVec3) {
    let inv = (angle_axis(yaw(trial, t), DVec3::Y) * trial.base).inverse();
    (
        to_file(trial.axes, inv * (o - trial.centre) / trial.scale),
        to_file(trial.axes, inv * d),
    )
}

fn have(tool: &str) -> bool {
    Command::new(tool)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Builds and runs the C# session test into `dir`; the session folder, or `None` (skipped).
fn run_session(dir: &Path) -> Option<PathBuf> {
    if !(have("mcs") && have("mono")) {
        eprintln!("skipped: Mono's mcs and mono are not installed (apt-get install mono-mcs mono-runtime)");
        return None;
    }
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../integrations/unity/Tests~/run.sh");
    let o = Command::new("bash")
        .arg(&script)
        .arg(dir)
        .output()
        .expect("bash runs");
    let text = ok(&o);
    assert_eq!(text.trim(), "ok", "{text}");
    Some(dir.join("session"))
}

/// A mesh file with its faces wound as written (as `--keep-orientation` casts it).
fn load_as_written(path: &Path) -> Mesh {
    let options = LoadOptions {
        keep_orientation: true,
        ..Default::default()
    };
    load(path, &options).unwrap().0
}

fn near(a: DVec3, b: DVec3, tol: f64, what: &str) {
    assert!((a - b).length() < tol, "{what}: {a} vs {b}");
}

/// The nearest face that a ray hits, if the grazing filter (Eq. 5, one-sided) keeps it, by
/// Möller-Trumbore over every face.
fn brute_force_hit(
    positions: &[DVec3],
    faces: &[[u32; 3]],
    (o, d): (DVec3, DVec3),
) -> Option<usize> {
    let mut best: Option<(f64, usize)> = None;
    for (f, tri) in faces.iter().enumerate() {
        let [a, b, c] = tri.map(|i| positions[i as usize]);
        let (e1, e2) = (b - a, c - a);
        let p = d.cross(e2);
        let det = e1.dot(p);
        if det.abs() < 1e-15 {
            continue;
        }
        let s = o - a;
        let u = s.dot(p) / det;
        let q = s.cross(e1);
        let w = d.dot(q) / det;
        let t = e2.dot(q) / det;
        if u >= 0.0 && w >= 0.0 && u + w <= 1.0 && t > 0.0 && best.is_none_or(|(bt, _)| t < bt) {
            best = Some((t, f));
        }
    }
    let (_, f) = best?;
    let [a, b, c] = faces[f].map(|i| positions[i as usize]);
    let n = (b - a).cross(c - a).normalize();
    (-n.dot(d) > 0.1).then_some(f)
}

#[test]
fn the_unity_recorder_writes_rows_and_scenes_that_meshgaze_casts_as_scripted() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let Some(session) = run_session(d) else {
        return;
    };
    let csv = session.join("recording.csv");
    let rec = Recording::load(&csv).unwrap();
    let expected = expected_rows();
    let trials = trials();
    assert_eq!(rec.subjects, ["P07"]);
    assert_eq!(rec.samples.len(), expected.len());
    assert_eq!(rec.skip_counts().flagged_invalid, 1);
    let scenes = trials
        .each_ref()
        .map(|tr| Scene::load(&session.join(format!("scenes/{}.toml", tr.stimulus))).unwrap());
    for (i, (sample, e)) in rec.samples.iter().zip(&expected).enumerate() {
        let trial = &trials[e.trial];
        let start = f64::from(trial.start_frame) / FRAME_RATE;
        let stimulus = sample.stimulus.map(|k| rec.stimuli[k as usize].as_str());
        assert_eq!(stimulus, Some(trial.stimulus), "row {i}");
        assert_eq!(sample.valid, e.valid, "row {i}");
        assert!((sample.t - (e.time - start)).abs() < 1e-12, "row {i}: t");
        let recorded = sample.model_yaw_deg.unwrap();
        assert!((recorded - yaw(trial, e.time)).abs() < 1e-9, "row {i}: yaw");
        if !e.valid {
            continue;
        }
        // The world ray in Unity's frame: head + R * eye, R * gaze.
        let ray = sample.gaze.world_ray().unwrap();
        let (o, dir) = world_ray(trial, e.trial, e.time);
        near(ray.origin, o, 1e-6, &format!("row {i}: world origin"));
        near(
            ray.direction,
            dir,
            1e-6,
            &format!("row {i}: world direction"),
        );
        // Through meshgaze's scene (handedness, yaw, scale) into the mesh file's frame.
        let one = Recording {
            subjects: rec.subjects.clone(),
            stimuli: rec.stimuli.clone(),
            samples: vec![sample.clone()],
        };
        let got = one.mesh_rays(&scenes[e.trial], 1.0)[0].ray;
        let (fo, fd) = file_ray(trial, (o, dir), e.time);
        near(got.origin, fo, 1e-6, &format!("row {i}: mesh-frame origin"));
        near(
            got.direction,
            fd,
            1e-6,
            &format!("row {i}: mesh-frame direction"),
        );
    }

    // The model as rendered at each frame of its trial (Unity's transform) is where the scene
    // file puts the mesh at the recorded yaw: mirror(P + Q * (s * local)) = pose(file point).
    let rendered = std::fs::read_to_string(session.join("rendered.csv")).unwrap();
    let mut frames = [0; 2];
    for line in rendered.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let k = trials.iter().position(|tr| tr.stimulus == f[0]).unwrap();
        let n: Vec<f64> = f[1..].iter().map(|x| x.parse().unwrap()).collect();
        let (trial, t) = (&trials[k], n[0]);
        let (p, q) = (
            DVec3::new(n[1], n[2], n[3]),
            DQuat::from_xyzw(n[4], n[5], n[6], n[7]),
        );
        let start = f64::from(trial.start_frame) / FRAME_RATE;
        let scene = &scenes[k];
        let pose = scene.pose(scene.yaw_deg("P07", t - start, Some(yaw(trial, t))), 1.0);
        for local in [
            DVec3::X * 0.3,
            DVec3::Y * 0.2,
            DVec3::Z * 0.25,
            DVec3::new(0.1, -0.2, 0.3),
        ] {
            let w = p + q * (trial.scale * local);
            near(
                pose.mesh_to_world(to_file(trial.axes, local)),
                DVec3::new(w.x, w.y, -w.z),
                1e-6,
                &format!("{} rendered at {t}", trial.stimulus),
            );
        }
        frames[k] += 1;
    }
    assert_eq!(
        frames,
        [TRIAL_A.1 - TRIAL_A.0 + 1, TRIAL_B.1 - TRIAL_B.0 + 1]
    );

    // The exported box: the file's vertices are the Unity ones with z mirrored, faces facing out.
    let (half, centre) = (v(BOX.0), v(BOX.1));
    let boxed = load_as_written(&session.join("scenes/box_b.obj"));
    assert_eq!((boxed.positions.len(), boxed.faces.len()), (8, 12));
    for (j, p) in boxed.positions.iter().enumerate() {
        let sign = |bit: usize| if j & bit != 0 { 1.0 } else { -1.0 };
        let local = centre + half * DVec3::new(sign(1), sign(2), sign(4));
        near(
            p.as_dvec3(),
            to_file(FileAxes::Exported, local),
            1e-7,
            &format!("box vertex {j}"),
        );
    }

    // `meshgaze sample --stimulus` of each trial on its mesh and scene: every valid ray hits, on the
    // faces a brute-force cast of the scripted rays finds.
    let meshes = [sphere_ply(d, 3), session.join("scenes/box_b.obj")];
    for (k, trial) in trials.iter().enumerate() {
        let out = d.join(format!("out_{}", trial.stimulus));
        let scene = session.join(format!("scenes/{}.toml", trial.stimulus));
        ok(&meshgaze(&[
            "sample",
            "--mesh",
            s(&meshes[k]),
            "--gaze",
            s(&csv),
            "--stimulus",
            trial.stimulus,
            "--scene",
            s(&scene),
            "--strategy",
            "srs",
            "--keep-orientation",
            "--out",
            s(&out),
        ]));
        let mesh = load_as_written(&meshes[k]);
        let positions: Vec<DVec3> = mesh.positions.iter().map(|p| p.as_dvec3()).collect();
        let mut want = vec![0u32; mesh.faces.len()];
        let mut valid = 0;
        for e in expected.iter().filter(|e| e.trial == k && e.valid) {
            valid += 1;
            let ray = file_ray(trial, world_ray(trial, k, e.time), e.time);
            let f = brute_force_hit(&positions, &mesh.faces, ray).unwrap_or_else(|| {
                panic!("{}: the scripted ray at {} misses", trial.stimulus, e.time)
            });
            want[f] += 1;
        }
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["samples_valid"], valid, "{summary}");
        assert_eq!(
            summary["rays_hit"], valid,
            "every valid ray hits: {summary}"
        );
        assert_eq!(summary["rays_kept"], valid, "{summary}");
        let hits = read_npy_u32(&out.join("face_hits.npy")).unwrap();
        assert_eq!(hits, want, "{}: the faces hit", trial.stimulus);
    }
}
