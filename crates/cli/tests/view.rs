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

/// GET `path` from the server at `addr`; the body.
fn get(addr: &str, path: &str) -> String {
    let mut s = TcpStream::connect(addr).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut reply = String::new();
    s.read_to_string(&mut reply).unwrap();
    assert!(reply.starts_with("HTTP/1.1 200"), "{reply}");
    reply
        .split_once("\r\n\r\n")
        .map(|(_, b)| b.to_string())
        .unwrap_or_default()
}

/// The demo in the viewer: each pipeline's sampling label is that of the hits its
/// `summary.json` says it was built from (VCS maps say VCS with their cone, SRS maps SRS), not
/// of whichever hits folder comes first.
#[test]
fn each_demo_pipeline_is_labelled_with_its_own_hits() {
    let dir = tempfile::tempdir().unwrap();
    let demo = dir.path().join("demo");
    let out = common::meshgaze(&[
        "demo",
        "--observers",
        "3",
        "--duration",
        "4",
        "--out",
        common::s(&demo),
    ]);
    common::ok(&out);
    let (mut child, addr) = common::spawn_server(&[
        "view".as_ref(),
        "--port".as_ref(),
        "0".as_ref(),
        demo.as_os_str(),
    ]);
    let body = get(&addr, "/api/catalog");
    let _ = child.kill();
    let _ = child.wait();
    let catalog: serde_json::Value =
        serde_json::from_str(&body).unwrap_or_else(|e| panic!("{e}: {body}"));
    let runs = catalog["runs"].as_array().expect("runs");
    let mut seen = 0;
    for run in runs {
        let name = run["name"].as_str().unwrap_or_default();
        let name = name.rsplit('/').next().unwrap_or(name);
        let Some(strategy) = ["vcs", "srs"]
            .into_iter()
            .find(|s| name.starts_with(&format!("{s}_")))
        else {
            continue;
        };
        let hits: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(demo.join(format!("hits_{strategy}/summary.json"))).unwrap(),
        )
        .unwrap();
        let sampling = &run["params"]["sampling"];
        assert_eq!(sampling["strategy"], strategy, "{name}: {run}");
        assert_eq!(sampling, &hits["params"], "{name}");
        seen += 1;
    }
    assert_eq!(seen, 6, "the six pipelines: {catalog}");
}
