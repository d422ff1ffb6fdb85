//! Helpers shared by the end-to-end tests: running the binary and writing procedural meshes.

#![allow(dead_code)] // each test file uses its own subset

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use meshgaze_export::write_mesh_ply;
use meshgaze_mesh::procedural;

/// Runs `meshgaze` with `args`.
pub fn meshgaze(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_meshgaze"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// The stderr of a run, as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The stdout of a run that must succeed (the test fails with both streams otherwise).
pub fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        stderr(o)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A path as a command-line argument.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("temporary paths are UTF-8")
}

/// An icosphere of radius 0.5 written as binary PLY `dir/sphere.ply`.
pub fn sphere_ply(dir: &Path, subdivisions: u32) -> PathBuf {
    let p = dir.join("sphere.ply");
    write_mesh_ply(
        &p,
        &procedural::icosphere(0.5, subdivisions),
        None,
        None,
        &[],
    )
    .expect("the sphere is written");
    p
}

/// `meshgaze simulate` of `observers` x `duration` s on `mesh` into `dir/sim`, with `extra`
/// flags: the paths of its recording, scene and truth.
pub fn simulate(
    dir: &Path,
    mesh: &Path,
    observers: &str,
    duration: &str,
    extra: &[&str],
) -> [PathBuf; 3] {
    let sim = dir.join("sim");
    let mut a = vec![
        "simulate",
        "--mesh",
        s(mesh),
        "--observers",
        observers,
        "--duration",
        duration,
    ];
    a.extend(extra);
    a.extend(["--out", s(&sim)]);
    ok(&meshgaze(&a));
    ["recording.csv", "scene.toml", "truth.npy"].map(|f| sim.join(f))
}

/// The names of the entries of `dir`, sorted.
pub fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("the directory is readable")
        .map(|e| {
            e.expect("the entry is readable")
                .file_name()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    v.sort();
    v
}

/// Starts `meshgaze` with `args` (a server: `view`, `rating serve`) and reads the address from
/// the line it prints first (`... on http://ADDR ...`).
pub fn spawn_server<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> (std::process::Child, String) {
    use std::io::BufRead;
    let mut child = Command::new(env!("CARGO_BIN_EXE_meshgaze"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().expect("piped stdout"))
        .read_line(&mut line)
        .expect("the first line");
    let addr = line
        .split("http://")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .unwrap_or_else(|| panic!("no address in {line:?}"))
        .to_string();
    (child, addr)
}

/// The files of `meshgaze sample` that must match byte for byte (summary.json holds the
/// command line and paths).
pub const SAMPLE_FILES: [&str; 6] = [
    "face_hits.npy",
    "face_hits_odd.npy",
    "face_hits_even.npy",
    "face_hits_by_subject.npz",
    "visible_faces.npy",
    "visible_vertices.npy",
];
