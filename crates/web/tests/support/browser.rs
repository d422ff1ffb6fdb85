//! The headless Chromium of the browser tests, driven over WebDriver (`chromedriver`), one at a
//! time per test process: a session, page scripts, pixels, screenshots and drags.

use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{json, Value};

use super::{request, try_request};

pub const CHROMIUM: &str = "/usr/bin/chromium";
pub const CHROMEDRIVER: &str = "/usr/bin/chromedriver";

/// One Chromium at a time: the tests of this file run in parallel threads, and several
/// software-rendering browsers starting at once on a small machine made chromedriver drop
/// connections.
static ONE_BROWSER: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A chromedriver process and one headless session; both end when dropped.
pub struct Browser {
    driver: Child,
    addr: SocketAddr,
    session: String,
    _turn: std::sync::MutexGuard<'static, ()>,
}

impl Browser {
    /// None (with a note) where Chromium or its driver is not installed.
    pub fn start() -> Option<Browser> {
        if !Path::new(CHROMIUM).exists() || !Path::new(CHROMEDRIVER).exists() {
            eprintln!(
                "skipping the browser test: {CHROMIUM} or {CHROMEDRIVER} is absent \
                 (apt-get install -y chromium chromium-driver)"
            );
            return None;
        }
        let turn = ONE_BROWSER.lock().unwrap_or_else(|e| e.into_inner());
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {"binary": CHROMIUM, "args": [
                "--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
                "--window-size=1200,800", "--force-device-scale-factor=1",
                "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
            ]},
        }}})
        .to_string();
        // A driver that drops the session request (it happens while it is still starting
        // Chromium) is replaced by a fresh one, twice at most.
        let mut attempt = 0;
        let (mut driver, addr, reply) = loop {
            attempt += 1;
            let (mut driver, addr) = spawn_driver();
            match try_request(addr, "POST", "/session", Some(&caps)) {
                Ok(reply) => break (driver, addr, reply),
                Err(e) if attempt < 3 => {
                    eprintln!("chromedriver dropped the session request ({e}); starting another");
                    let _ = driver.kill();
                    let _ = driver.wait();
                }
                Err(e) => {
                    let _ = driver.kill();
                    panic!("chromedriver dropped the session request {attempt} times: {e}");
                }
            }
        };
        let v = reply.json();
        let Some(session) = v["value"]["sessionId"].as_str() else {
            let _ = driver.kill();
            panic!("no session: {v}");
        };
        let b = Browser {
            driver,
            addr,
            session: session.to_string(),
            _turn: turn,
        };
        // Software WebGL on a busy machine: a million-face frame can take seconds.
        b.cmd(
            "POST",
            "timeouts",
            json!({"script": 600_000, "pageLoad": 600_000}),
        );
        Some(b)
    }

    /// One WebDriver command; the reply's `value`, or a panic with the driver's error.
    pub fn call(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        let body = body.map(|b| b.to_string());
        let r = request(self.addr, method, path, body.as_deref());
        let v = r.json();
        assert_eq!(r.status, 200, "{method} {path}: {v}");
        v["value"].clone()
    }

    pub fn cmd(&self, method: &str, what: &str, body: Value) -> Value {
        self.call(
            method,
            &format!("/session/{}/{what}", self.session),
            Some(body),
        )
    }

    pub fn open(&self, url: &str) {
        self.cmd("POST", "url", json!({ "url": url }));
    }

    /// Runs `script` in the page (a returned promise is awaited) and gives its value.
    pub fn js(&self, script: &str) -> Value {
        self.cmd(
            "POST",
            "execute/sync",
            json!({"script": script, "args": []}),
        )
    }

    pub fn pixel(&self, x: f64, y: f64) -> [i64; 3] {
        let v = self.js(&format!("return meshgaze.pixel({x}, {y});"));
        let c = |i: usize| v[i].as_i64().unwrap_or(-1);
        [c(0), c(1), c(2)]
    }

    /// The page as a PNG under target/web-screenshots/.
    pub fn screenshot(&self, name: &str) -> PathBuf {
        let v = self.call(
            "GET",
            &format!("/session/{}/screenshot", self.session),
            None,
        );
        let png = base64(v.as_str().expect("screenshot"));
        let dir = target_dir().join("web-screenshots");
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("{name}.png"));
        std::fs::write(&path, png).unwrap();
        path
    }

    /// A left-button drag of `dx` pixels from (x, y) of the page, in ten steps.
    pub fn drag(&self, x: i64, y: i64, dx: i64) {
        let mut actions = vec![
            json!({"type": "pointerMove", "duration": 0, "x": x, "y": y}),
            json!({"type": "pointerDown", "button": 0}),
        ];
        for k in 1..=10 {
            actions
                .push(json!({"type": "pointerMove", "duration": 20, "x": x + dx * k / 10, "y": y}));
        }
        actions.push(json!({"type": "pointerUp", "button": 0}));
        self.cmd(
            "POST",
            "actions",
            json!({"actions": [{"type": "pointer", "id": "mouse",
                "parameters": {"pointerType": "mouse"}, "actions": actions}]}),
        );
    }
}

/// Starts chromedriver on a free port and waits until it accepts connections.
fn spawn_driver() -> (Child, SocketAddr) {
    let port = TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let driver = Command::new(CHROMEDRIVER)
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start chromedriver");
    let addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let t0 = Instant::now();
    while std::net::TcpStream::connect(addr).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "chromedriver did not start"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    (driver, addr)
}

impl Drop for Browser {
    fn drop(&mut self) {
        if !self.session.is_empty() {
            let _ = request(
                self.addr,
                "DELETE",
                &format!("/session/{}", self.session),
                None,
            );
        }
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target"))
}

/// Standard base64 (the screenshot's encoding).
fn base64(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        _ => 63,
    };
    let digits: Vec<u8> = s
        .bytes()
        .filter(|c| c.is_ascii_alphanumeric() || *c == b'+' || *c == b'/')
        .map(val)
        .collect();
    digits
        .chunks(4)
        .flat_map(|q| {
            let n = q.iter().fold(0u32, |a, &d| (a << 6) | d as u32) << (6 * (4 - q.len()));
            let bytes = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
            bytes.into_iter().take(q.len() - 1)
        })
        .collect()
}
