//! `meshgaze live --lsl`: a simulated recording pushed row by row through a pylsl outlet (a
//! string stream) gives the files of `meshgaze sample` bit for bit. Needs Python with pylsl
//! (`MESHGAZE_PYTHON`, else `python3`; .ci/run makes a venv with it); skipped with the reason
//! otherwise. Without liblsl, `--lsl` fails with how to get it.

mod common;
mod live_support;

use std::process::Command;

use common::{s, sphere_ply};
use live_support::{assert_same_as_sample, csv_lines, live_on, recorded, sample};

/// The Python that has pylsl, or why there is none.
fn python() -> Result<String, String> {
    let py = std::env::var("MESHGAZE_PYTHON").unwrap_or_else(|_| "python3".into());
    let o = Command::new(&py)
        .args(["-c", "import pylsl; print(pylsl.library_version())"])
        .output()
        .map_err(|e| format!("{py}: {e}"))?;
    if o.status.success() {
        Ok(py)
    } else {
        Err(format!(
            "{py} cannot import pylsl: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        ))
    }
}

/// Pushes the header and every row of a recording through an LSL string outlet named `name`,
/// once the server's inlet is connected.
const PUSH: &str = r#"
import sys, time, pylsl
name, path = sys.argv[1], sys.argv[2]
lines = [l for l in open(path).read().splitlines() if l.strip() and not l.startswith('#')]
info = pylsl.StreamInfo(name, 'Gaze', 1, 0, 'string', name + '-source')
outlet = pylsl.StreamOutlet(info)
if not outlet.wait_for_consumers(30):
    sys.exit('no inlet connected')
for l in lines:
    outlet.push_sample([l])
time.sleep(2)
"#;

#[test]
fn lsl_stream_gives_the_hits_of_sample() {
    let py = match python() {
        Ok(p) => p,
        Err(why) => {
            eprintln!("skipped: {why} (pip install pylsl, or set MESHGAZE_PYTHON)");
            return;
        }
    };
    let dir = tempfile::tempdir().expect("a temporary folder");
    let d = dir.path();
    let [mesh, rec, scene] = recorded(d, 3, "2", "1.5", "3");
    let sampled = d.join("sampled");
    sample(&mesh, &rec, &scene, "0", &sampled);
    let name = format!("meshgaze-test-{}", std::process::id());
    let out = d.join("live");
    let live = live_on(
        &mesh,
        &scene,
        &out,
        &["--lsl", &name, "--snapshot-every", "0"],
    );
    let push = Command::new(&py)
        .args(["-c", PUSH, &name, s(&rec)])
        .status()
        .expect("python runs");
    assert!(push.success(), "the pylsl outlet failed");
    live.wait_accepted(csv_lines(&rec).1.len() as u64);
    live.stop();
    assert_same_as_sample(&out.join("latest"), &sampled);
}

/// Without liblsl anywhere, `--lsl` is an error that says how to get it, and nothing listens.
#[test]
fn lsl_without_liblsl_says_how_to_get_it() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let mesh = sphere_ply(dir.path(), 1);
    let out = dir.path().join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_meshgaze"))
        .args(["live", "--mesh", s(&mesh), "--lsl", "none"])
        .args(["--listen", "0", "--ws-port", "0", "--out", s(&out)])
        .env("MESHGAZE_LSL_LIB", dir.path().join("missing.so"))
        .env("MESHGAZE_PYTHON", dir.path().join("no-python"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let start = std::time::Instant::now();
    while child.try_wait().expect("waits").is_none() {
        if start.elapsed() > std::time::Duration::from_secs(20) {
            // It found a liblsl on the loader's own path and is waiting for the stream.
            child.kill().expect("killed");
            child.wait().expect("reaped");
            eprintln!("skipped: a system liblsl is installed, so its absence cannot be tested");
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let o = child.wait_with_output().expect("its output");
    assert!(!o.status.success(), "--lsl without liblsl should fail");
    let err = common::stderr(&o);
    assert!(
        err.contains("liblsl")
            && err.contains("pip install pylsl")
            && err.contains("MESHGAZE_LSL_LIB"),
        "{err}"
    );
}
