//! `meshgaze rating init` on procedural `demo` and `study ablation` output, and `rating serve`
//! as a child process: loopback by default, and `kill -9` in the middle of a burst of answers
//! from several raters loses no acknowledged answer and leaves a database it restarts on.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::Child;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use meshgaze_rating::config::StudyConfig;
use meshgaze_rating::db::{read_answers, Side};

mod common;
use common::{meshgaze, ok, s, stderr};

/// A small demo (the six pipelines and `truth.npy` of a compare run) in `dir/demo`.
fn demo(dir: &Path) -> std::path::PathBuf {
    let out = dir.join("demo");
    ok(&meshgaze(&[
        "demo",
        "--observers",
        "2",
        "--duration",
        "2",
        "--out",
        s(&out),
    ]));
    out
}

#[test]
fn rating_init_takes_trials_from_compare_and_ablation_folders() {
    let tmp = tempfile::tempdir().unwrap();
    let demo = demo(tmp.path());
    // The demo's scene and truth as an ablation's input: one mesh with its fixation field.
    let data = tmp.path().join("data/scene");
    std::fs::create_dir_all(&data).unwrap();
    std::fs::copy(demo.join("demo_scene.ply"), data.join("mesh.ply")).unwrap();
    std::fs::copy(demo.join("truth.npy"), data.join("fixation_time.npy")).unwrap();
    let abl = tmp.path().join("abl");
    ok(&meshgaze(&[
        "study",
        "ablation",
        "--meshes",
        s(&tmp.path().join("data")),
        "--truth-widths",
        "0,0.05",
        "--observers",
        "2",
        "--duration",
        "2",
        "--bootstrap",
        "4",
        "--splits",
        "2",
        "--efficiency-sizes",
        "1,2",
        "--no-figures",
        "--out",
        s(&abl),
    ]));
    let toml = tmp.path().join("study.toml");
    let init = |extra: &[&str]| {
        let mut args = vec!["rating", "init", "--from", s(&demo), s(&abl)];
        args.extend(extra);
        meshgaze(&args)
    };
    // Two truth definitions: the raw one unless --truth names another.
    let out = ok(&init(&[
        "--methods",
        "vcs_hcd,srs_euclidean",
        "--out",
        s(&toml),
    ]));
    assert!(out.contains("2 trials"), "{out}");
    let c = StudyConfig::load(&toml).unwrap();
    assert_eq!(c.methods, ["vcs_hcd", "srs_euclidean"]);
    let names: Vec<&str> = c.trials.iter().map(|t| t.mesh.as_str()).collect();
    assert_eq!(names, ["demo_scene", "scene"]);
    let real = |p: &Path| p.canonicalize().unwrap();
    let (d, a) = (&c.trials[0], &c.trials[1]);
    assert_eq!(d.reference, real(&demo.join("truth.npy")));
    assert_eq!(d.map_a, real(&demo.join("vcs_hcd/vertex_saliency.npy")));
    assert_eq!(
        d.map_b,
        real(&demo.join("srs_euclidean/vertex_saliency.npy"))
    );
    assert_eq!(d.mesh_path, real(&demo.join("demo_scene.ply")));
    assert_eq!(d.up, "z", "the demo scene's up axis");
    assert_eq!(a.reference, real(&abl.join("maps/scene/raw/truth.npy")));
    assert_eq!(a.map_a, real(&abl.join("maps/scene/raw/vcs_hcd.npy")));
    assert_eq!(a.map_b, real(&abl.join("maps/scene/raw/srs_euclidean.npy")));
    assert_eq!(a.mesh_path, real(&data.join("mesh.ply")));
    let out = ok(&init(&[
        "--methods",
        "srs_hcd,vcs_direct",
        "--truth",
        "smooth_0.05",
        "--repeats",
        "3",
        "--out",
        s(&toml),
    ]));
    assert!(out.contains("6 trials"), "{out}");
    let c = StudyConfig::load(&toml).unwrap();
    assert_eq!(
        c.trials[1].map_a,
        real(&abl.join("maps/scene/smooth_0.05/srs_hcd.npy"))
    );
    // What is missing is named.
    for (extra, want) in [
        (&["--methods", "vcs_hcd,nope"][..], "no pipeline nope"),
        (&["--methods", "vcs_hcd"][..], "two names"),
        (
            &["--methods", "vcs_hcd,srs_hcd", "--reference", "gaze"][..],
            "no reference map gaze.npy",
        ),
        (
            &["--methods", "vcs_hcd,srs_hcd", "--truth", "smooth_9"][..],
            "truth definitions raw, smooth_0.05",
        ),
    ] {
        let mut args = extra.to_vec();
        args.extend(["--out", s(&toml)]);
        let o = init(&args);
        assert!(!o.status.success(), "{extra:?}");
        assert!(stderr(&o).contains(want), "{extra:?}: {}", stderr(&o));
    }
}

/// `rating serve` on `config` and `db` at any free port, and the address it prints.
fn serve(config: &Path, db: &Path) -> (Child, String) {
    let args = [
        "rating",
        "serve",
        "--port",
        "0",
        "--config",
        s(config),
        "--db",
        s(db),
    ];
    common::spawn_server(&args)
}

/// One HTTP/1.1 exchange: the status, the `Set-Cookie` value and the JSON body.
fn call(
    addr: &str,
    method: &str,
    path: &str,
    cookie: &str,
    body: &str,
) -> std::io::Result<(u16, String, serde_json::Value)> {
    let mut s = TcpStream::connect(addr)?;
    s.set_read_timeout(Some(Duration::from_secs(60)))?;
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nCookie: {cookie}\r\n\
         Content-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    )?;
    let mut raw = String::new();
    s.read_to_string(&mut raw)?;
    let (head, json) = raw
        .split_once("\r\n\r\n")
        .ok_or_else(|| std::io::Error::other("cut reply"))?;
    let status = head
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .ok_or_else(|| std::io::Error::other("no status"))?;
    let cookie = head
        .lines()
        .find(|l| l.to_ascii_lowercase().starts_with("set-cookie:"))
        .map_or("", |l| {
            l["set-cookie:".len()..]
                .split(';')
                .next()
                .unwrap_or("")
                .trim()
        })
        .to_string();
    let v = serde_json::from_str(json).map_err(std::io::Error::other)?;
    Ok((status, cookie, v))
}

#[test]
fn every_acknowledged_answer_survives_kill_9_and_the_server_restarts_on_the_database() {
    let tmp = tempfile::tempdir().unwrap();
    let demo = demo(tmp.path());
    let config = tmp.path().join("study.toml");
    let init = [
        "rating",
        "init",
        "--from",
        s(&demo),
        "--methods",
        "vcs_hcd,srs_euclidean",
        "--repeats",
        "20",
        "--out",
        s(&config),
    ];
    ok(&meshgaze(&init));
    let db = tmp.path().join("study.sqlite");
    let (mut child, addr) = serve(&config, &db);
    assert!(
        addr.starts_with("127.0.0.1:"),
        "loopback by default: {addr}"
    );
    let raters = 4;
    let cookies: Vec<String> = (0..raters)
        .map(|k| {
            let body = format!("{{\"rater\": \"r{k}\"}}");
            let (status, cookie, _) = call(&addr, "POST", "/api/login", "", &body).unwrap();
            assert_eq!(status, 200);
            cookie
        })
        .collect();
    // Each rater answers as fast as it can; every acknowledged value is noted. The server is
    // killed once 30 answers are acknowledged, with the others in flight.
    let acked: Mutex<Vec<(usize, f64)>> = Mutex::new(Vec::new());
    let count = AtomicUsize::new(0);
    let t0 = Instant::now();
    let killed_at = std::thread::scope(|sc| {
        for (k, cookie) in cookies.iter().enumerate() {
            let (acked, count, addr) = (&acked, &count, &addr);
            sc.spawn(move || {
                for i in 0..20 {
                    let Ok((200, _, t)) = call(addr, "GET", "/api/trial", cookie, "") else {
                        return;
                    };
                    let value = (k * 20 + i) as f64 / 100.0 - 0.8;
                    let body = serde_json::json!({
                        "token": t["token"], "value": value, "response_ms": 3
                    });
                    let r = call(addr, "POST", "/api/answer", cookie, &body.to_string());
                    match r {
                        Ok((200, _, v)) if v["stored"] == true => {
                            acked.lock().unwrap().push((k, value));
                            count.fetch_add(1, Ordering::SeqCst);
                        }
                        Ok((status, _, v)) => panic!("answer refused: {status} {v}"),
                        Err(_) => return,
                    }
                }
            });
        }
        while count.load(Ordering::SeqCst) < 30 && t0.elapsed() < Duration::from_secs(120) {
            std::thread::sleep(Duration::from_millis(1));
        }
        child.kill().unwrap(); // SIGKILL
        let at = t0.elapsed();
        child.wait().unwrap();
        at
    });
    let acked = acked.into_inner().unwrap();
    assert!(
        acked.len() >= 30,
        "acknowledged before the kill: {}",
        acked.len()
    );
    let (rows, check) = read_answers(&db).unwrap();
    eprintln!(
        "killed after {:.2} s: {} answers acknowledged, {} in the database",
        killed_at.as_secs_f64(),
        acked.len(),
        rows.len()
    );
    assert_eq!(check, "ok", "the database is intact");
    for (k, value) in &acked {
        let rater = format!("r{k}");
        assert!(
            rows.iter().any(|a| a.rater == rater && a.raw == *value),
            "acknowledged answer {rater} = {value} is in the database"
        );
    }
    // At most the one answer in flight per rater was committed without its acknowledgement.
    assert!(rows.len() <= acked.len() + raters, "{} rows", rows.len());
    assert!(rows.len() < raters * 20, "the kill came mid-burst");
    for a in &rows {
        let sign = if a.left == Side::A { -1.0 } else { 1.0 };
        assert_eq!(a.corrected, sign * a.raw, "whole rows only");
    }
    // The server restarts on the same database; a rater's cookie resumes at the next trial.
    let (mut child, addr) = serve(&config, &db);
    let mine = rows.iter().filter(|a| a.rater == "r0").count();
    let (status, _, t) = call(&addr, "GET", "/api/trial", &cookies[0], "").unwrap();
    assert_eq!(status, 200, "{t}");
    assert_eq!(t["position"].as_u64(), Some(mine as u64 + 1), "{t}");
    let body = serde_json::json!({"token": t["token"], "value": 0.77, "response_ms": 3});
    let (status, _, v) =
        call(&addr, "POST", "/api/answer", &cookies[0], &body.to_string()).unwrap();
    assert_eq!(
        (status, &v["stored"]),
        (200, &serde_json::json!(true)),
        "{v}"
    );
    child.kill().unwrap();
    child.wait().unwrap();
    let (after, _) = read_answers(&db).unwrap();
    assert_eq!(after.len(), rows.len() + 1);
    assert!(after.iter().any(|a| a.rater == "r0" && a.raw == 0.77));
}

#[test]
fn the_rater_study_is_meshgaze_rating_and_study_keeps_the_ablations() {
    let help = ok(&meshgaze(&["rating", "--help"]));
    for word in ["init", "serve", "report"] {
        assert!(help.contains(word), "{help}");
    }
    let help = ok(&meshgaze(&["study", "--help"]));
    assert!(
        help.contains("ablation") && help.contains("coverage"),
        "{help}"
    );
    for word in ["init", "serve", "report"] {
        let o = meshgaze(&["study", word, "--help"]);
        assert!(!o.status.success(), "`study {word}` is now `rating {word}`");
    }
}
