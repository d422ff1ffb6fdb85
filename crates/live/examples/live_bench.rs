//! Live acquisition benchmark: starts `meshgaze live` pinned to one core (`taskset -c CORE`,
//! `--threads 1`), streams a simulated recording to it from this process over loopback UDP or
//! WebSocket in real time at a chosen speed-up (all participants at once, in time order), and
//! reports, per speed-up, the sample rate sent and accepted, samples dropped, and the server's
//! receive-to-hits latency (p50, p99, max). Figures go to docs/performance.md.
//!
//! `cargo run --release -p meshgaze-live --example live_bench -- MESHGAZE MESH SIM_DIR
//! [--transport udp|ws] [--speeds 1,2,4] [--core 0] [--clocks shared|own]`, where SIM_DIR holds
//! `recording.csv` and `scene.toml` of `meshgaze simulate`.
//!
//! `--clocks shared` (the default) sends every participant's sample of a tick at the same
//! moment, as the simulation's common clock has them: a burst of one sample per participant
//! every tick, the worst case for latency. `--clocks own` gives each participant a headset
//! clock of its own: its samples are sent a fixed fraction of a sample period later, the
//! fraction drawn per participant (seeded, the same every run), as headsets that are not
//! synchronised tick at unrelated phases.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use meshgaze_gaze::formats::xdf::measured_rate;
use meshgaze_gaze::Recording;

/// A started server and its addresses.
struct Server {
    child: Child,
    udp: SocketAddr,
    http: SocketAddr,
}

fn start(bin: &Path, mesh: &Path, sim: &Path, out: &Path, core: &str) -> Result<Server> {
    let mut child = Command::new("taskset")
        .args(["-c", core])
        .arg(bin)
        .args(["--threads", "1", "live", "--mesh"])
        .arg(mesh)
        .arg("--scene")
        .arg(sim.join("scene.toml"))
        .args([
            "--listen",
            "0",
            "--ws-port",
            "0",
            "--snapshot-every",
            "0",
            "--out",
        ])
        .arg(out)
        .stdout(Stdio::piped())
        .spawn()
        .context("starting meshgaze live under taskset")?;
    let mut lines = BufReader::new(child.stdout.take().context("stdout")?).lines();
    let (mut udp, mut http) = (None, None);
    while udp.is_none() || http.is_none() {
        let Some(line) = lines.next() else {
            bail!("meshgaze live exited before printing its ports");
        };
        let line = line?;
        if let Some(a) = line.strip_prefix("udp on ") {
            udp = a.trim().parse().ok();
        }
        if let Some(a) = line.strip_prefix("http on http://") {
            http = a.split_whitespace().next().and_then(|a| a.parse().ok());
        }
    }
    // Keep draining stdout so the server never blocks on it.
    std::thread::spawn(move || for _ in lines {});
    Ok(Server {
        child,
        udp: udp.context("udp")?,
        http: http.context("http")?,
    })
}

fn request(addr: SocketAddr, method: &str, path: &str) -> Result<String> {
    let mut s = TcpStream::connect(addr)?;
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"
    )?;
    let mut text = String::new();
    s.read_to_string(&mut text)?;
    Ok(text.split("\r\n\r\n").nth(1).unwrap_or("").to_string())
}

/// User plus system CPU seconds of process `pid` so far (Linux `/proc/PID/stat`, 100 ticks/s).
fn cpu_seconds(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i)?.parse::<f64>().ok();
    Some((ticks(11)? + ticks(12)?) / 100.0)
}

fn status(addr: SocketAddr) -> Result<serde_json::Value> {
    Ok(serde_json::from_str(&request(addr, "GET", "/status")?)?)
}

/// Sends `records` (with their times) at `speed` x real time; returns the seconds it took.
fn stream(server: &Server, transport: &str, records: &[(f64, Vec<u8>)], speed: f64) -> Result<f64> {
    enum Out {
        Udp(UdpSocket),
        Ws(Box<tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>>),
    }
    let mut out = match transport {
        "udp" => Out::Udp(UdpSocket::bind("127.0.0.1:0")?),
        "ws" => {
            let (ws, _) = tungstenite::connect(format!("ws://{}/ws", server.http))?;
            Out::Ws(Box::new(ws))
        }
        t => bail!("--transport {t}: udp or ws"),
    };
    let t0 = records.first().map_or(0.0, |r| r.0);
    let start = Instant::now();
    for (t, b) in records {
        let due = Duration::from_secs_f64(((t - t0) / speed).max(0.0));
        if let Some(wait) = due.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
        match &mut out {
            Out::Udp(s) => {
                s.send_to(b, server.udp)?;
            }
            Out::Ws(ws) => ws.send(tungstenite::Message::binary(b.clone()))?,
        }
    }
    if let Out::Ws(mut ws) = out {
        ws.flush()?;
        ws.close(None)?;
    }
    Ok(start.elapsed().as_secs_f64())
}

/// Participant `subject`'s clock phase as a fraction of a sample period, in `[0, 1)`: the top
/// bits of a SplitMix64 step of its number.
fn phase(subject: u32) -> f64 {
    let mut z = u64::from(subject).wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        bail!("usage: live_bench MESHGAZE MESH SIM_DIR [--transport udp|ws] [--speeds 1,2,4] [--core 0] [--clocks shared|own]");
    }
    let (bin, mesh, sim) = (
        PathBuf::from(&args[0]),
        PathBuf::from(&args[1]),
        PathBuf::from(&args[2]),
    );
    let flag = |name: &str, default: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
            .unwrap_or_else(|| default.to_string())
    };
    let transport = flag("--transport", "udp");
    let core = flag("--core", "0");
    let speeds: Vec<f64> = flag("--speeds", "1")
        .split(',')
        .map(|s| s.parse().context("--speeds: numbers"))
        .collect::<Result<_>>()?;
    let own_clocks = match flag("--clocks", "shared").as_str() {
        "shared" => false,
        "own" => true,
        c => bail!("--clocks {c}: shared or own"),
    };
    let rec = Recording::load(&sim.join("recording.csv"))?;
    // The median step between consecutive samples (1 / 90 s for the simulator).
    let times: Vec<f64> = rec.samples.iter().map(|s| s.t).collect();
    let period = measured_rate(&times).map_or(0.0, |hz| 1.0 / hz);
    let mut records: Vec<(f64, Vec<u8>)> = meshgaze_live::wire_samples(&rec)
        .iter()
        .zip(&rec.samples)
        .map(|(s, r)| {
            let shift = if own_clocks {
                phase(r.subject) * period
            } else {
                0.0
            };
            (s.t + shift, meshgaze_live::encode_binary(s))
        })
        .collect();
    // All participants at once: the samples in time order.
    records.sort_by(|a, b| a.0.total_cmp(&b.0));
    let span = records.last().map_or(0.0, |r| r.0) - records.first().map_or(0.0, |r| r.0);
    println!(
        "{} samples of {} participants over {span:.1} s ({:.0} samples/s in real time), {transport}, {} clocks",
        records.len(),
        rec.subjects.len(),
        records.len() as f64 / span.max(1e-9),
        if own_clocks { "own" } else { "shared" }
    );
    println!(
        "| speed-up | sent (samples/s) | accepted | dropped | p50 (ms) | p99 (ms) | max (ms) | server CPU per sample (us) |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|");
    for speed in speeds {
        let out = std::env::temp_dir().join(format!("meshgaze-live-bench-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let mut server = start(&bin, &mesh, &sim, &out, &core)?;
        let cpu0 = cpu_seconds(server.child.id());
        let secs = stream(&server, &transport, &records, speed)?;
        // Wait until the queue drains (or nothing more arrives for two seconds).
        let mut last = (0, Instant::now());
        let s = loop {
            let s = status(server.http)?;
            let accepted = s["accepted"].as_u64().unwrap_or(0);
            if accepted as usize == records.len() || last.1.elapsed() > Duration::from_secs(2) {
                break s;
            }
            if accepted != last.0 {
                last = (accepted, Instant::now());
            }
            std::thread::sleep(Duration::from_millis(50));
        };
        let accepted = s["accepted"].as_u64().unwrap_or(0);
        let ms = |k: &str| s["latency"][k].as_f64().unwrap_or(f64::NAN) / 1e3;
        let cpu = match (cpu0, cpu_seconds(server.child.id())) {
            (Some(a), Some(b)) => format!("{:.0}", 1e6 * (b - a) / accepted.max(1) as f64),
            _ => "-".into(),
        };
        println!(
            "| {speed} | {:.0} | {accepted} | {} | {:.2} | {:.2} | {:.2} | {cpu} |",
            records.len() as f64 / secs,
            records.len() as u64 - accepted,
            ms("p50_us"),
            ms("p99_us"),
            ms("max_us")
        );
        let _ = request(server.http, "POST", "/stop");
        let _ = server.child.wait();
        let _ = std::fs::remove_dir_all(&out);
    }
    Ok(())
}
