//! `meshgaze live` end to end: a simulated recording streamed over UDP (CSV rows and binary
//! records) and WebSocket gives the files of `meshgaze sample` on the same recording bit for
//! bit, for one mesh and for a two-stimulus session streamed interleaved; malformed input is
//! counted and dropped while the server stays up; SIGTERM writes a last snapshot; and kill -9
//! leaves a complete snapshot whose recording gives its own hits.

mod common;
mod live_support;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use common::{meshgaze, ok, s, simulate, sphere_ply};
use live_support::{
    assert_same_as_sample, binary_records, csv_lines, http, live_on, recorded, sample, send_udp,
    spawn_live, Live,
};
use meshgaze_export::write_mesh_ply;
use meshgaze_gaze::{Scene, StimulusScene};
use meshgaze_mesh::procedural;

/// A sphere, a 3-observer recording of 2 s, its scene, and `sample`'s output on it.
struct Fixture {
    _dir: tempfile::TempDir,
    root: PathBuf,
    mesh: PathBuf,
    rec: PathBuf,
    scene: PathBuf,
    sampled: PathBuf,
}

fn fixture() -> Fixture {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let root = dir.path().to_path_buf();
    let [mesh, rec, scene] = recorded(&root, 3, "3", "2", "5");
    let sampled = root.join("sampled");
    sample(&mesh, &rec, &scene, "9", &sampled);
    Fixture {
        _dir: dir,
        root,
        mesh,
        rec,
        scene,
        sampled,
    }
}

impl Fixture {
    /// `meshgaze live` on the sphere into `out`, snapshots only on request and on exit.
    fn live(&self, out: &str) -> (Live, PathBuf) {
        let out = self.root.join(out);
        (self.live_at(&out, "0"), out)
    }

    /// `meshgaze live` on the sphere into `out` with `--snapshot-every every`.
    fn live_at(&self, out: &Path, every: &str) -> Live {
        live_on(
            &self.mesh,
            &self.scene,
            out,
            &["--seed", "9", "--snapshot-every", every],
        )
    }

    /// `meshgaze sample` of `recording` as the fixture's was sampled, into `again/`.
    fn resample(&self, recording: &Path) -> PathBuf {
        let again = self.root.join("again");
        sample(&self.mesh, recording, &self.scene, "9", &again);
        again
    }

    /// The number of rows of the recording.
    fn rows(&self) -> u64 {
        csv_lines(&self.rec).1.len() as u64
    }
}

/// CSV over UDP: a header datagram, then one row per datagram.
#[test]
fn udp_csv_rows_give_the_hits_of_sample() {
    let f = fixture();
    let (live, out) = f.live("live");
    let (header, rows) = csv_lines(&f.rec);
    let mut messages = vec![header.into_bytes()];
    messages.extend(rows.into_iter().map(String::into_bytes));
    send_udp(live.udp, &messages);
    live.wait_accepted(f.rows());
    let said = live.stop();
    assert!(
        said.contains(&format!("stopped: {} samples accepted", f.rows())),
        "{said}"
    );
    assert_same_as_sample(&out.join("latest"), &f.sampled);
    // The snapshot's recording is the streamed one: `sample` on it gives the same hits.
    let again = f.resample(&out.join("latest/recording.csv"));
    assert_same_as_sample(&again, &f.sampled);
}

/// Binary records over UDP.
#[test]
fn udp_binary_records_give_the_hits_of_sample() {
    let f = fixture();
    let (live, out) = f.live("live");
    send_udp(live.udp, &binary_records(&f.rec));
    let status = live.wait_accepted(f.rows());
    assert_eq!(status["sequence_gaps"], 0);
    live.stop();
    assert_same_as_sample(&out.join("latest"), &f.sampled);
}

/// WebSocket: the first half as CSV text messages (header first), the second as binary
/// records on a second connection, still open when the server is stopped.
#[test]
fn websocket_gives_the_hits_of_sample() {
    let f = fixture();
    let (live, out) = f.live("live");
    let url = format!("ws://{}/ws", live.http);
    let (header, rows) = csv_lines(&f.rec);
    let half = rows.len() / 2;
    let (mut ws, _) = tungstenite::connect(&url).expect("connects");
    ws.send(tungstenite::Message::text(header)).expect("sent");
    for r in &rows[..half] {
        ws.send(tungstenite::Message::text(r.clone()))
            .expect("sent");
    }
    ws.close(None).expect("closed");
    live.wait_accepted(half as u64);
    let (mut ws, _) = tungstenite::connect(&url).expect("connects");
    for b in &binary_records(&f.rec)[half..] {
        ws.send(tungstenite::Message::binary(b.clone()))
            .expect("sent");
    }
    live.wait_accepted(f.rows());
    // A client still connected does not hold up the stop.
    live.stop();
    drop(ws);
    assert_same_as_sample(&out.join("latest"), &f.sampled);
}

/// Two stimuli on two meshes, their rows interleaved on one stream: each stimulus's folder
/// holds what `sample` writes for it from the session file.
#[test]
fn a_session_streamed_interleaved_gives_each_stimulus_its_hits() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let d = dir.path();
    let meshes = [
        ("ball", procedural::icosphere(0.5, 3)),
        ("post", procedural::cylinder(0.2, 0.8, 24, 8)),
    ];
    let mut rows: Vec<Vec<String>> = Vec::new();
    let mut sections = BTreeMap::new();
    let mut base = None;
    let mut header = String::new();
    for (k, (name, mesh)) in meshes.iter().enumerate() {
        let path = d.join(format!("{name}.ply"));
        write_mesh_ply(&path, mesh, None, None, &[]).expect("written");
        let sub = d.join(name);
        std::fs::create_dir_all(&sub).expect("a folder");
        let seed = format!("{}", k + 1);
        let [rec, scene, _] = simulate(&sub, &path, "2", "1", &["--seed", &seed]);
        let (h, lines) = csv_lines(&rec);
        header = format!("{h},stimulus");
        rows.push(lines.iter().map(|l| format!("{l},{name}")).collect());
        let sc = Scene::load(&scene).expect("the scene");
        sections.insert(
            name.to_string(),
            StimulusScene {
                mesh: Some(PathBuf::from(format!("{name}.ply"))),
                mesh_position: Some(sc.mesh_position),
                mesh_scale: Some(sc.mesh_scale),
                mesh_size: sc.mesh_size,
                ..StimulusScene::default()
            },
        );
        base.get_or_insert(sc);
    }
    let scene = Scene {
        stimuli: sections,
        ..base.expect("a scene")
    };
    let scene_path = d.join("session.toml");
    std::fs::write(&scene_path, scene.to_toml()).expect("written");
    // Interleaved: one row of each in turn.
    let n = rows[0].len().max(rows[1].len());
    let mixed: Vec<String> = (0..n)
        .flat_map(|i| rows.iter().filter_map(move |r| r.get(i).cloned()))
        .collect();
    let session = d.join("session.csv");
    std::fs::write(&session, format!("{header}\n{}\n", mixed.join("\n"))).expect("written");
    let sampled = d.join("sampled");
    ok(&meshgaze(&[
        "sample",
        "--gaze",
        s(&session),
        "--scene",
        s(&scene_path),
        "--out",
        s(&sampled),
    ]));
    let out = d.join("live");
    let live = spawn_live(&[
        "--scene",
        s(&scene_path),
        "--snapshot-every",
        "0",
        "--out",
        s(&out),
    ]);
    let mut messages = vec![header.into_bytes()];
    messages.extend(mixed.iter().map(|r| r.clone().into_bytes()));
    send_udp(live.udp, &messages);
    let status = live.wait_accepted(mixed.len() as u64);
    assert_eq!(status["parts"].as_array().map(Vec::len), Some(2));
    live.stop();
    for (name, _) in meshes {
        assert_same_as_sample(&out.join("latest").join(name), &sampled.join(name));
    }
}

/// Garbage, a huge datagram, half a binary record, a NaN time, another version, a bad CSV
/// row, a WebSocket that breaks off mid-frame: each counted by kind and dropped; the server
/// stays up, takes the valid samples around them, and reports the counts on exit.
#[test]
fn malformed_input_is_counted_and_dropped() {
    let f = fixture();
    let (live, out) = f.live("live");
    let good = binary_records(&f.rec);
    let mut bad_version = good[1].clone();
    bad_version[4] = 9;
    let mut nan_time = good[1].clone();
    nan_time[14..22].copy_from_slice(&f64::NAN.to_le_bytes());
    let messages = vec![
        good[0].clone(),
        vec![0xde, 0xad, 0xbe, 0xef, 0xff],
        vec![b'x'; 20_000],
        good[1][..good[1].len() / 2].to_vec(),
        nan_time,
        bad_version,
        b"P01,not-a-number,1,2".to_vec(),
        good[1].clone(),
    ];
    send_udp(live.udp, &messages);
    // A WebSocket client that sends the first bytes of a frame and vanishes.
    {
        let (ws, _) = tungstenite::connect(format!("ws://{}/ws", live.http)).expect("connects");
        let mut stream = match ws.into_inner() {
            tungstenite::stream::MaybeTlsStream::Plain(s) => s,
            _ => panic!("a plain stream"),
        };
        use std::io::Write;
        // FIN + binary, masked, 126 = a 16-bit length follows; then nothing more.
        stream.write_all(&[0x82, 0xfe, 0x01]).expect("sent");
        stream.shutdown(std::net::Shutdown::Both).expect("closed");
    }
    live.wait_accepted(2);
    let start = std::time::Instant::now();
    let status = loop {
        let s = live.status();
        if s["malformed"]["connection"].as_u64() == Some(1)
            || start.elapsed() > Duration::from_secs(10)
        {
            break s;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let m = &status["malformed"];
    assert_eq!(m["garbage"], 1, "{status}");
    assert_eq!(m["oversized"], 1, "{status}");
    assert_eq!(m["truncated"], 1, "{status}");
    assert_eq!(m["bad_field"], 1, "{status}");
    assert_eq!(m["bad_version"], 1, "{status}");
    assert_eq!(m["csv"], 1, "{status}");
    assert_eq!(m["connection"], 1, "{status}");
    assert!(status["last_malformed"].is_string());
    // Still up: more valid samples are taken.
    send_udp(live.udp, &good[2..4]);
    live.wait_accepted(4);
    let said = live.stop();
    assert!(
        said.contains("4 samples accepted") && said.contains("7 malformed"),
        "{said}"
    );
    let rec = std::fs::read_to_string(out.join("latest/recording.csv")).expect("recording");
    assert_eq!(rec.lines().count(), 5, "a header and four samples");
}

/// SIGTERM stops the server with a last snapshot holding every accepted sample.
#[test]
fn sigterm_writes_a_last_snapshot() {
    let f = fixture();
    let (live, out) = f.live("live");
    let records = binary_records(&f.rec);
    send_udp(live.udp, &records[..100]);
    live.wait_accepted(100);
    let pid = live.child.id().to_string();
    let killed = std::process::Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .expect("kill runs");
    assert!(killed.success());
    let said = live.finish();
    assert!(said.contains("100 samples accepted"), "{said}");
    let rec = std::fs::read_to_string(out.join("latest/recording.csv")).expect("recording");
    assert_eq!(rec.lines().count(), 101);
}

/// kill -9 mid-stream, with snapshots every 0.1 s: `latest` is a complete snapshot whose
/// recording gives exactly its hits, the samples it lacks are only those after it, and a
/// new session on the same folder starts cleanly after the last one.
#[test]
fn kill_9_leaves_a_complete_snapshot() {
    let f = fixture();
    let out = f.root.join("live");
    let live = f.live_at(&out, "0.1");
    let records = binary_records(&f.rec);
    let socket = std::net::UdpSocket::bind("127.0.0.1:0").expect("a socket");
    let mut sent = 0;
    let start = std::time::Instant::now();
    // Stream at about 2 kHz until a few snapshots exist, then kill mid-stream.
    while sent < records.len() {
        socket.send_to(&records[sent], live.udp).expect("sent");
        sent += 1;
        std::thread::sleep(Duration::from_micros(500));
        if start.elapsed() > Duration::from_millis(700) {
            break;
        }
    }
    let mut child = live.child;
    child.kill().expect("SIGKILL");
    child.wait().expect("reaped");
    let latest = out.join("latest");
    let target = std::fs::read_link(&latest).expect("latest is a link");
    assert!(target.to_string_lossy().starts_with("snapshot-"));
    let status: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(latest.join("live.json")).expect("live.json"),
    )
    .expect("JSON");
    let accepted = status["accepted"].as_u64().expect("a count");
    assert!(
        accepted > 0 && accepted <= sent as u64,
        "{accepted} of {sent}"
    );
    let (_, rows) = csv_lines(&latest.join("recording.csv"));
    assert_eq!(rows.len() as u64, accepted);
    // The snapshot's hits are exactly those of its recording.
    let again = f.resample(&latest.join("recording.csv"));
    assert_same_as_sample(&latest, &again);
    // A new session on the same folder removes any staging folder (a killed one's, planted
    // here) and numbers on.
    std::fs::create_dir(out.join(".meshgaze-staging-snapshot-Kill3d")).unwrap();
    std::fs::write(out.join(".meshgaze-staging-snapshot-Kill3d/live.json"), "{").unwrap();
    let before = common::listing(&out);
    let live = f.live_at(&out, "0");
    let (code, body) = http(live.http, "POST", "/snapshot");
    assert_eq!(code, 200, "{body}");
    live.stop();
    let after = common::listing(&out);
    assert!(after.iter().all(|n| !n.contains("staging")), "{after:?}");
    let last = |v: &[String]| {
        v.iter()
            .filter(|n| n.starts_with("snapshot-"))
            .max()
            .cloned()
    };
    assert!(last(&after) > last(&before), "{before:?} then {after:?}");
}

/// A folder that holds something else is refused before anything listens.
#[test]
fn a_foreign_output_folder_is_refused() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let mesh = sphere_ply(dir.path(), 1);
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).expect("a folder");
    std::fs::write(out.join("notes.txt"), "mine").expect("written");
    let o = meshgaze(&[
        "live",
        "--mesh",
        s(&mesh),
        "--listen",
        "0",
        "--ws-port",
        "0",
        "--out",
        s(&out),
    ]);
    assert!(!o.status.success());
    assert!(
        common::stderr(&o).contains("no live snapshot"),
        "{}",
        common::stderr(&o)
    );
    assert_eq!(common::listing(&out), vec!["notes.txt".to_string()]);
}
