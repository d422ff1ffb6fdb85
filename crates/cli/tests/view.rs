//! `meshgaze view` listens on 127.0.0.1 unless `--host` says otherwise, on the port asked for.

use std::io::{Read, Write};
use std::net::TcpStream;

mod common;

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
    let (mut child, addr) = common::spawn_server(&[
        "view".as_ref(),
        "--port".as_ref(),
        "0".as_ref(),
        "--mesh".as_ref(),
        mesh.as_os_str(),
        "--map".as_ref(),
        map.as_os_str(),
    ]);
    assert!(addr.starts_with("127.0.0.1:"), "{addr}");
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
