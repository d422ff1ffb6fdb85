//! Helpers of the `meshgaze live` tests: a server started as a child process, its ports, a
//! bare HTTP client, senders for every source, and the comparison with `meshgaze sample`.

#![allow(dead_code)] // each test file uses its own subset

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use meshgaze_gaze::Recording;

use crate::common::{self, meshgaze, ok, s};

/// A sphere of `subdivisions` in `dir` and `meshgaze simulate` of `observers` x `duration` s
/// on it with `seed`: the mesh, the recording and the scene.
pub fn recorded(
    dir: &Path,
    subdivisions: u32,
    observers: &str,
    duration: &str,
    seed: &str,
) -> [PathBuf; 3] {
    let mesh = common::sphere_ply(dir, subdivisions);
    let [rec, scene, _] = common::simulate(dir, &mesh, observers, duration, &["--seed", seed]);
    [mesh, rec, scene]
}

/// `meshgaze sample` of `gaze` on `mesh` in `scene` with `seed` into `out`.
pub fn sample(mesh: &Path, gaze: &Path, scene: &Path, seed: &str, out: &Path) {
    ok(&meshgaze(&[
        "sample",
        "--mesh",
        s(mesh),
        "--gaze",
        s(gaze),
        "--scene",
        s(scene),
        "--seed",
        seed,
        "--out",
        s(out),
    ]));
}

/// A `meshgaze live` child and its addresses.
pub struct Live {
    pub child: Child,
    pub udp: SocketAddr,
    pub http: SocketAddr,
    /// What it printed after the addresses, read on exit.
    stdout: BufReader<std::process::ChildStdout>,
}

/// Starts `meshgaze live` with `args` plus any free ports, and reads its addresses.
pub fn spawn_live(args: &[&str]) -> Live {
    let mut child = Command::new(env!("CARGO_BIN_EXE_meshgaze"))
        .arg("live")
        .args(args)
        .args(["--listen", "0", "--ws-port", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("the binary runs");
    let mut stdout = BufReader::new(child.stdout.take().expect("piped stdout"));
    let mut udp = None;
    let mut http = None;
    while udp.is_none() || http.is_none() {
        let mut line = String::new();
        if stdout.read_line(&mut line).expect("a line") == 0 {
            panic!("meshgaze live exited before printing its ports");
        }
        if let Some(a) = line.strip_prefix("udp on ") {
            udp = a.trim().parse().ok();
        }
        if let Some(a) = line.strip_prefix("http on http://") {
            http = a.split_whitespace().next().and_then(|a| a.parse().ok());
        }
    }
    Live {
        child,
        udp: udp.expect("udp address"),
        http: http.expect("http address"),
        stdout,
    }
}

/// `meshgaze live` on `mesh` in `scene` into `out`, with `extra` flags.
pub fn live_on(mesh: &Path, scene: &Path, out: &Path, extra: &[&str]) -> Live {
    let mut a = vec!["--mesh", s(mesh), "--scene", s(scene)];
    a.extend(extra);
    a.extend(["--out", s(out)]);
    spawn_live(&a)
}

impl Live {
    /// `GET /status` as JSON.
    pub fn status(&self) -> serde_json::Value {
        let (code, body) = http(self.http, "GET", "/status");
        assert_eq!(code, 200, "{body}");
        serde_json::from_str(&body).expect("status is JSON")
    }

    /// Waits until `accepted` reaches `n` (samples in flight are still being cast).
    pub fn wait_accepted(&self, n: u64) -> serde_json::Value {
        let start = Instant::now();
        loop {
            let s = self.status();
            if s["accepted"].as_u64() == Some(n) {
                return s;
            }
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "accepted {} of {n}",
                s["accepted"]
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// `POST /stop`, then the exit status and everything printed after the addresses.
    pub fn stop(self) -> String {
        let (code, _) = http(self.http, "POST", "/stop");
        assert_eq!(code, 200);
        self.finish()
    }

    /// Waits for the exit (which must be a success) and returns the rest of stdout.
    pub fn finish(mut self) -> String {
        let mut rest = String::new();
        self.stdout.read_to_string(&mut rest).expect("stdout");
        let status = self.child.wait().expect("the child exits");
        assert!(status.success(), "meshgaze live failed: {rest}");
        rest
    }
}

/// One HTTP/1.1 request without a body; the status code and the body.
pub fn http(addr: SocketAddr, method: &str, path: &str) -> (u16, String) {
    let mut s = TcpStream::connect(addr).expect("connects");
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"
    )
    .expect("sent");
    let mut text = String::new();
    s.read_to_string(&mut text).expect("a reply");
    let code = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = text.split("\r\n\r\n").nth(1).unwrap_or("").to_string();
    (code, body)
}

/// The header line and the data rows of a canonical CSV file, as a sender streams them.
pub fn csv_lines(path: &Path) -> (String, Vec<String>) {
    let text = std::fs::read_to_string(path).expect("the recording");
    let mut lines = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    let header = lines.next().expect("a header").to_string();
    (header, lines.map(str::to_string).collect())
}

/// The binary records of a recording, in file order.
pub fn binary_records(path: &Path) -> Vec<Vec<u8>> {
    let rec = Recording::load(path).expect("the recording loads");
    meshgaze_live::wire_samples(&rec)
        .iter()
        .map(meshgaze_live::encode_binary)
        .collect()
}

/// Sends each message as one datagram to `to`, pausing now and then so that the loopback
/// socket's buffer never overflows.
pub fn send_udp(to: SocketAddr, messages: &[Vec<u8>]) {
    let socket = UdpSocket::bind("127.0.0.1:0").expect("a socket");
    for (i, m) in messages.iter().enumerate() {
        socket.send_to(m, to).expect("sent");
        if i % 200 == 199 {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

/// Asserts that `live` holds the same files as `sample`, byte for byte, and the same counts.
pub fn assert_same_as_sample(live: &Path, sample: &Path) {
    for f in super::common::SAMPLE_FILES {
        let (a, b) = (live.join(f), sample.join(f));
        let read =
            |p: &PathBuf| std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert!(
            read(&a) == read(&b),
            "{f} differs: {} vs {}",
            a.display(),
            b.display()
        );
    }
    let json = |d: &Path| -> serde_json::Value {
        let text = std::fs::read_to_string(d.join("summary.json")).expect("summary.json");
        serde_json::from_str(&text).expect("JSON")
    };
    // Everything but how it was called, where the samples came from and how long it took.
    let (mut a, mut b) = (json(live), json(sample));
    for v in [&mut a, &mut b] {
        for k in ["command_line", "gaze", "timings_s"] {
            v.as_object_mut().map(|o| o.remove(k));
        }
        v["visibility"].as_object_mut().map(|o| o.remove("time_s"));
    }
    assert_eq!(a, b, "summary.json");
}
