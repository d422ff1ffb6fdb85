//! `meshgaze view` listens on 127.0.0.1 unless `--host` says otherwise, on the port asked for.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Command, Stdio};

#[test]
fn view_listens_on_loopback_by_default_and_serves_the_catalog() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("tet.obj");
    std::fs::write(
        &mesh,
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    )
    .unwrap();
    let map = dir.path().join("m.npy");
    meshgaze_export::write_npy(&map, &[0.0f32, 0.25, 0.5, 1.0]).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_meshgaze"))
        .args(["view", "--port", "0", "--mesh"])
        .arg(&mesh)
        .arg("--map")
        .arg(&map)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line
        .split("http://")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .unwrap_or_else(|| panic!("no address in {line:?}"))
        .to_string();
    assert!(addr.starts_with("127.0.0.1:"), "{line}");
    let mut s = TcpStream::connect(&addr).unwrap();
    write!(
        s,
        "GET /api/catalog HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut reply = String::new();
    s.read_to_string(&mut reply).unwrap();
    let _ = child.kill();
    let _ = child.wait();
    assert!(reply.starts_with("HTTP/1.1 200"), "{reply}");
    assert!(reply.contains("\"name\":\"m\""), "{reply}");
}
