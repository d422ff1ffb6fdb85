//! What the HTTP and browser tests share: a raw HTTP/1.1 client (request paths go out byte for
//! byte, so `..` and `%2e%2e` reach the server unnormalized) and run folders on disk. The
//! tests of meshgaze-rating include this module by path, so it names nothing of theirs.

#![allow(dead_code)]

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::Path;
use std::time::Duration;

use meshgaze_mesh::Mesh;

pub mod browser;

pub struct Reply {
    pub status: u16,
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl Reply {
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.text()))
    }
}

/// Sends one request with `path` exactly as given and reads the whole reply.
pub fn request(addr: SocketAddr, method: &str, path: &str, body: Option<&str>) -> Reply {
    try_request(addr, method, path, body).unwrap_or_else(|e| panic!("{method} {path}: {e}"))
}

/// [`request`], with a transport error (refused, reset) returned instead of a panic.
pub fn try_request(
    addr: SocketAddr,
    method: &str,
    path: &str,
    body: Option<&str>,
) -> std::io::Result<Reply> {
    try_request_with(addr, method, path, body, "")
}

/// [`try_request`] with extra header lines (each ending in `\r\n`), e.g. a `Cookie:`.
pub fn try_request_with(
    addr: SocketAddr,
    method: &str,
    path: &str,
    body: Option<&str>,
    extra: &str,
) -> std::io::Result<Reply> {
    let mut s = TcpStream::connect(addr)?;
    s.set_read_timeout(Some(Duration::from_secs(300)))?;
    let body = body.unwrap_or("");
    let head = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\
         Content-Type: application/json\r\nContent-Length: {}\r\n{extra}\r\n",
        body.len()
    );
    s.write_all(head.as_bytes())?;
    s.write_all(body.as_bytes())?;
    Ok(parse(&read_reply(&mut s)?))
}

/// The reply's bytes: up to its `Content-Length`, or to the closing chunk or the end of the
/// stream (some servers keep the connection open despite `Connection: close`).
fn read_reply(s: &mut TcpStream) -> std::io::Result<Vec<u8>> {
    let mut raw = Vec::new();
    let mut buf = [0u8; 65536];
    loop {
        let n = s.read(&mut buf)?;
        if n == 0 {
            return Ok(raw);
        }
        raw.extend_from_slice(&buf[..n]);
        let Some(split) = raw.windows(4).position(|w| w == b"\r\n\r\n") else {
            continue;
        };
        let head = String::from_utf8_lossy(&raw[..split]).to_ascii_lowercase();
        let length = head
            .lines()
            .find_map(|l| l.strip_prefix("content-length:"))
            .and_then(|v| v.trim().parse::<usize>().ok());
        match length {
            Some(len) if raw.len() >= split + 4 + len => return Ok(raw),
            None if head.contains("chunked") && raw.ends_with(b"0\r\n\r\n") => return Ok(raw),
            _ => {}
        }
    }
}

pub fn get(addr: SocketAddr, path: &str) -> Reply {
    request(addr, "GET", path, None)
}

fn parse(raw: &[u8]) -> Reply {
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("reply without a header end");
    let head = String::from_utf8_lossy(&raw[..split]).into_owned();
    let mut lines = head.split("\r\n");
    let status = lines
        .next()
        .and_then(|l| l.split(' ').nth(1))
        .and_then(|c| c.parse().ok())
        .expect("status line");
    let headers: Vec<(String, String)> = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .collect();
    let rest = &raw[split + 4..];
    let chunked = headers
        .iter()
        .any(|(k, v)| k.eq_ignore_ascii_case("transfer-encoding") && v.contains("chunked"));
    let body = if chunked {
        dechunk(rest)
    } else {
        rest.to_vec()
    };
    Reply {
        status,
        headers,
        body,
    }
}

fn dechunk(mut b: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let Some(eol) = b.windows(2).position(|w| w == b"\r\n") else {
            return out;
        };
        let size = usize::from_str_radix(String::from_utf8_lossy(&b[..eol]).trim(), 16)
            .expect("chunk size");
        if size == 0 {
            return out;
        }
        out.extend_from_slice(&b[eol + 2..eol + 2 + size]);
        b = &b[eol + 2 + size + 2..];
    }
}

/// Writes `mesh` as an OBJ whose numbers read back to the same f32 values.
pub fn write_obj(path: &Path, mesh: &Mesh) {
    let mut s = String::new();
    for p in &mesh.positions {
        s += &format!("v {} {} {}\n", p.x, p.y, p.z);
    }
    for f in &mesh.faces {
        s += &format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    std::fs::write(path, s).unwrap();
}

/// A ground-truth folder as `meshgaze diffuse` writes it: `summary.json` naming the mesh and
/// the per-vertex and per-face maps.
pub fn write_run(dir: &Path, mesh_path: &Path, mesh: &Mesh, vertex: &[f32], face: &[f32]) {
    std::fs::create_dir_all(dir).unwrap();
    let summary = serde_json::json!({
        "faces": mesh.faces.len(),
        "vertices": mesh.positions.len(),
        "mesh": {"path": mesh_path},
        "diffusion": {"method": "hcd", "hcd_mode": "geodesic", "sigma": 0.02},
        "map": {"smoothing_lambda": 0.5, "smoothing_iterations": 10, "gamma": 0.5, "colormap": "jet"},
    });
    std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
    meshgaze_export::write_npy(&dir.join("vertex_saliency.npy"), vertex).unwrap();
    meshgaze_export::write_npy(&dir.join("face_saliency.npy"), face).unwrap();
}

pub fn f32s(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

pub fn u32s(b: &[u8]) -> Vec<u32> {
    b.chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// Sphere maps: 1 where x > 0 and 0 elsewhere, and the reverse, per vertex and per face.
pub fn half_maps(mesh: &Mesh) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let right: Vec<f32> = mesh
        .positions
        .iter()
        .map(|p| if p.x > 0.0 { 1.0 } else { 0.0 })
        .collect();
    let left: Vec<f32> = right.iter().map(|v| 1.0 - v).collect();
    let face: Vec<f32> = mesh
        .face_centroids()
        .iter()
        .map(|c| if c.x > 0.0 { 1.0 } else { 0.0 })
        .collect();
    (right, left, face)
}
