//! A study on disk for the HTTP and browser tests, and a rater: a client that keeps the
//! study cookie the server sets, as a browser does.

#![allow(dead_code)] // each test file uses its own subset

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use meshgaze_mesh::procedural::icosphere;
use meshgaze_rating::config::{StudyConfig, TrialSpec};
use serde_json::{json, Value};

use crate::support::{half_maps, try_request_with, write_obj, Reply};

/// Method names as the folders write them: A and B.
pub const METHODS: [&str; 2] = ["vcs_hcd", "srs_euclidean"];

/// A study of `meshes` trials on one icosphere (each trial its own name), `repeats` each. The
/// reference is 1 on x > 0, method A equals it, method B is its mirror image (1 on x < 0).
pub fn write_study(dir: &Path, meshes: usize, repeats: usize) -> StudyConfig {
    let mesh = icosphere(1.0, 3);
    let mesh_path = dir.join("sphere.obj");
    write_obj(&mesh_path, &mesh);
    let (right, left, _) = half_maps(&mesh);
    let npy = |name: &str, v: &[f32]| -> PathBuf {
        let p = dir.join(format!("{name}.npy"));
        meshgaze_export::write_npy(&p, v).unwrap();
        p
    };
    let (reference, a, b) = (
        npy("truth", &right),
        npy(METHODS[0], &right),
        npy(METHODS[1], &left),
    );
    let trials = (0..meshes)
        .map(|i| TrialSpec {
            mesh: format!("ball{i}"),
            mesh_path: mesh_path.clone(),
            reference: reference.clone(),
            map_a: a.clone(),
            map_b: b.clone(),
            weld: None,
            keep_orientation: false,
            up: "y".into(),
        })
        .collect();
    let mut c = StudyConfig::new(METHODS.map(String::from), trials);
    c.repeats = repeats;
    c.colormap = "jet".into();
    c.gamma = 1.0;
    c
}

/// A rater's client: the cookie from its login goes with every request.
pub struct Client {
    pub addr: SocketAddr,
    pub cookie: String,
}

impl Client {
    /// A client without a cookie (a fresh browser).
    pub fn new(addr: SocketAddr) -> Client {
        Client {
            addr,
            cookie: String::new(),
        }
    }

    pub fn send(&self, method: &str, path: &str, body: Option<&str>) -> std::io::Result<Reply> {
        let extra = if self.cookie.is_empty() {
            String::new()
        } else {
            format!("Cookie: {}\r\n", self.cookie)
        };
        try_request_with(self.addr, method, path, body, &extra)
    }

    pub fn get(&self, path: &str) -> Reply {
        self.send("GET", path, None)
            .unwrap_or_else(|e| panic!("GET {path}: {e}"))
    }

    pub fn post(&self, path: &str, body: &str) -> Reply {
        self.send("POST", path, Some(body))
            .unwrap_or_else(|e| panic!("POST {path}: {e}"))
    }

    /// Logs in as `rater`, keeping the cookie the server sets; the reply as it came.
    pub fn login(&mut self, rater: &str) -> Reply {
        let r = self.post("/api/login", &json!({ "rater": rater }).to_string());
        if let Some(c) = r.header("set-cookie") {
            self.cookie = c.split(';').next().unwrap_or("").to_string();
        }
        r
    }

    /// A new rater's client, logged in.
    pub fn rater(addr: SocketAddr, rater: &str) -> Client {
        let mut c = Client::new(addr);
        let r = c.login(rater);
        assert_eq!(r.status, 200, "login {rater}: {}", r.text());
        c
    }

    /// The next trial (`/api/trial`) as JSON.
    pub fn trial(&self) -> Value {
        let r = self.get("/api/trial");
        assert_eq!(r.status, 200, "{}", r.text());
        r.json()
    }

    /// Answers the trial of `token` with `value`.
    pub fn answer(&self, token: &str, value: f64) -> Reply {
        let body = json!({ "token": token, "value": value, "response_ms": 10 });
        self.post("/api/answer", &body.to_string())
    }
}
