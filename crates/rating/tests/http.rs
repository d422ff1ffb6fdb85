//! `rating serve` over real HTTP on 127.0.0.1: raters and their cookies, every malformed answer
//! refused with a JSON message and nothing stored, no way to a file or to another rater's
//! answers, and several raters answering at once.

mod rater;
// The HTTP client of meshgaze-web's tests, shared rather than copied.
#[path = "../../web/tests/support/mod.rs"]
mod support;

use std::collections::HashSet;

use meshgaze_rating::db::{read_answers, Side};
use meshgaze_rating::server::{start, MAX_BODY};
use meshgaze_rating::trials::{presentations, rater_seed};
use meshgaze_rating::Server;
use rater::{write_study, Client, METHODS};
use serde_json::json;
use support::{get, request};

struct Fixture {
    dir: tempfile::TempDir,
    server: Server,
    trials: usize,
}

impl Fixture {
    fn new(meshes: usize, repeats: usize) -> Fixture {
        let dir = tempfile::tempdir().unwrap();
        let config = write_study(dir.path(), meshes, repeats);
        std::fs::write(dir.path().join("secret.txt"), "do not serve me").unwrap();
        let server = start(config, &self_db(&dir), "127.0.0.1:0".parse().unwrap()).unwrap();
        Fixture {
            dir,
            server,
            trials: meshes * repeats,
        }
    }
    fn answers(&self) -> Vec<meshgaze_rating::db::StoredAnswer> {
        let (rows, check) = read_answers(&self_db(&self.dir)).unwrap();
        assert_eq!(check, "ok");
        rows
    }
}

fn self_db(dir: &tempfile::TempDir) -> std::path::PathBuf {
    dir.path().join("study.sqlite")
}

fn error_of(r: &support::Reply) -> String {
    r.json()["error"].as_str().unwrap_or_default().to_string()
}

#[test]
fn answers_are_validated_and_stored_once_with_the_right_polarity() {
    let f = Fixture::new(3, 1);
    let addr = f.server.addr();
    // Not signed in: no trial.
    let r = Client::new(addr).get("/api/trial");
    assert_eq!(r.status, 401, "{}", r.text());
    let ann = Client::rater(addr, "ann");
    let t = ann.trial();
    assert_eq!(
        (t["position"].as_u64(), t["total"].as_u64()),
        (Some(1), Some(3))
    );
    let token = t["token"].as_str().unwrap().to_string();
    // The page never learns which method is where, nor where the files are.
    let text = ann.get("/api/trial").text();
    for leak in [METHODS[0], METHODS[1], "npy", "sphere"] {
        assert!(!text.contains(leak), "{leak} in {text}");
    }
    let post = |body: &str| ann.post("/api/answer", body);
    // Each line: the status, a word of the message, and the body (T: the trial's token).
    let bad = r#"
        400 not JSON     | {"token": "T", "value": NaN, "response_ms": 5}
        400 value        | {"token": "T", "value": 2.0, "response_ms": 5}
        400 value        | {"token": "T", "value": -1.0001, "response_ms": 5}
        400 value        | {"token": "T", "value": "0.5", "response_ms": 5}
        400 value        | {"token": "T", "value": null, "response_ms": 5}
        400 JSON         | {"token": "T", "value": 1e999, "response_ms": 5}
        400 response_ms  | {"token": "T", "value": 0.5, "response_ms": -1}
        400 response_ms  | {"token": "T", "value": 0.5, "response_ms": 1.5}
        400 response_ms  | {"token": "T", "value": 0.5, "response_ms": 99999999}
        400 longer       | {"token": "T", "value": 0.5, "response_ms": 60000}
        400 response_ms  | {"token": "T", "value": 0.5}
        400 token        | {"token": 7, "value": 0.5, "response_ms": 5}
        400 unknown      | {"token": "T", "value": 0.5, "response_ms": 5, "method": "A"}
        400 object       | [0.5]
        403 unknown      | {"token": "nope", "value": 0.5, "response_ms": 5}
    "#;
    for line in bad.lines().filter(|l| !l.trim().is_empty()) {
        let (head, body) = line.split_once('|').unwrap();
        let (status, word) = head.trim().split_once(' ').unwrap();
        let r = post(&body.replace("\"T\"", &format!("{token:?}")));
        assert_eq!(r.status.to_string(), status, "{body}: {}", r.text());
        let word = word.trim();
        assert!(error_of(&r).contains(word), "{body}: {}", r.text());
    }
    // A trial not shown yet cannot be answered ahead.
    assert!(f.answers().is_empty(), "nothing stored by bad answers");
    // A good answer, then a second one to the same trial.
    let r = ann.answer(&token, -0.4);
    assert_eq!(r.status, 200, "{}", r.text());
    assert_eq!(r.json()["stored"], json!(true));
    let r = ann.answer(&token, 0.9);
    assert_eq!(r.status, 409, "{}", r.text());
    assert!(error_of(&r).contains("answered already"));
    let rows = f.answers();
    assert_eq!(rows.len(), 1);
    // The side A was on comes from the seeded assignment on the server side.
    let first = presentations(rater_seed(1, "ann"), 3)[0];
    let a = &rows[0];
    let trial_ids = ["ball0", "ball1", "ball2"];
    assert_eq!(a.trial, trial_ids[first.trial]);
    assert_eq!(a.left, if first.a_left { Side::A } else { Side::B });
    assert_eq!(a.raw, -0.4);
    assert_eq!(a.corrected, if first.a_left { 0.4 } else { -0.4 });
    assert_eq!((a.rater.as_str(), a.response_ms), ("ann", 10));
    // The next trial is the second; its token is new.
    let t2 = ann.trial();
    assert_eq!(t2["position"].as_u64(), Some(2));
    assert_ne!(t2["token"], t["token"]);
}

#[test]
fn oversized_bodies_are_refused_before_they_are_read() {
    let f = Fixture::new(1, 1);
    let ann = Client::rater(f.server.addr(), "ann");
    let token = ann.trial()["token"].as_str().unwrap().to_string();
    let pad = "x".repeat(MAX_BODY);
    let body = json!({"token": token, "value": 0.5, "response_ms": 5, "pad": pad}).to_string();
    let r = ann.post("/api/answer", &body);
    assert_eq!(r.status, 413, "{}", r.text());
    assert!(error_of(&r).contains("over 4096 bytes"));
    let r = Client::new(f.server.addr()).post("/api/login", &format!("{{\"rater\": \"{pad}\"}}"));
    assert_eq!(r.status, 413, "{}", r.text());
    assert!(f.answers().is_empty());
    // A body just under the limit is read (and refused for its content, not its size).
    let r = ann.post(
        "/api/answer",
        &format!("{{\"pad\": \"{}\"}}", &pad[..MAX_BODY - 20]),
    );
    assert_eq!(r.status, 400, "{}", r.text());
}

#[test]
fn a_rater_id_is_held_by_its_browser_and_tokens_by_their_rater() {
    let f = Fixture::new(2, 1);
    let addr = f.server.addr();
    let ann = Client::rater(addr, "ann");
    let bob = Client::rater(addr, "bob");
    let t_ann = ann.trial();
    // Another browser cannot take over "ann", with no cookie or with a forged one.
    let mut thief = Client::new(addr);
    let r = thief.login("ann");
    assert_eq!(r.status, 403, "{}", r.text());
    assert!(error_of(&r).contains("already in use"));
    assert!(r.header("set-cookie").is_none());
    thief.cookie = "meshgaze_study=ann~00000000000000000000000000000000".into();
    let r = thief.get("/api/trial");
    assert_eq!(r.status, 403, "{}", r.text());
    thief.cookie = bob.cookie.replace("bob~", "ann~");
    assert_eq!(thief.get("/api/trial").status, 403);
    // Ann's own browser logs in again and resumes.
    let mut again = Client::new(addr);
    again.cookie = ann.cookie.clone();
    assert_eq!(again.login("ann").json()["resumed"], json!(true));
    // Bob cannot answer, nor load the maps of, Ann's trial.
    let token = t_ann["token"].as_str().unwrap();
    let r = bob.answer(token, 0.5);
    assert_eq!(r.status, 403, "{}", r.text());
    let map = t_ann["maps"]["left"].as_str().unwrap();
    assert_eq!(bob.get(&format!("/api/maps/{map}")).status, 404);
    assert_eq!(ann.get(&format!("/api/maps/{map}")).status, 200);
    assert_eq!(
        bob.get(&format!("/api/trials/{token}/positions")).status,
        404
    );
    // Nothing stored for Ann by Bob; no endpoint gives answers back.
    assert!(f.answers().is_empty());
    assert_eq!(ann.answer(token, 0.25).status, 200);
    for path in ["/api/answers", "/api/answer", "/api/raters", "/api/study"] {
        let r = ann.get(path);
        assert!(r.status == 404 || r.status == 405, "{path}: {}", r.status);
        assert!(!r.text().contains("0.25"), "{path}");
    }
    // Bad ids are refused with a reason.
    for bad in ["", "a b", "ann;x", "../x"] {
        let r = Client::new(addr).login(bad);
        assert_eq!(r.status, 400, "{bad:?}: {}", r.text());
    }
}

#[test]
fn no_request_path_reaches_a_file() {
    let f = Fixture::new(1, 1);
    let addr = f.server.addr();
    let ann = Client::rater(addr, "ann");
    let token = ann.trial()["token"].as_str().unwrap().to_string();
    for path in [
        "/../secret.txt",
        "/assets/../secret.txt",
        "/assets/..%2fsecret.txt",
        "/assets/%2e%2e%2fstudy.sqlite",
        "/files/0/secret.txt",
        "/api/maps/..%2f..%2fsecret.txt",
        &format!("/api/trials/{token}/..%2f..%2fsecret.txt"),
        &format!("/api/trials/{token}/texture"),
        "/api/meshes/0/positions",
        "/api/maps/0",
        "/secret.txt",
        "/study.sqlite",
    ] {
        let r = ann.get(path);
        assert!(
            r.status == 404 || r.status == 400,
            "{path}: {} {}",
            r.status,
            r.text()
        );
        assert!(!r.text().contains("do not serve me"), "{path}");
    }
    // The page and its scripts are served, from the binary.
    for (path, needle) in [
        ("/", "study.js"),
        ("/assets/study.js", "response_ms"),
        ("/assets/gl.js", "class Renderer"),
    ] {
        let r = get(addr, path);
        assert_eq!(r.status, 200, "{path}");
        assert!(r.text().contains(needle), "{path}");
    }
    assert_eq!(request(addr, "GET", "/api/colormaps", None).status, 200);
}

#[test]
fn several_raters_answer_at_once_and_a_race_on_one_trial_stores_one_answer() {
    let f = Fixture::new(4, 2);
    let addr = f.server.addr();
    let raters = 6;
    std::thread::scope(|s| {
        for k in 0..raters {
            let n = f.trials;
            s.spawn(move || {
                let c = Client::rater(addr, &format!("r{k}"));
                for i in 0..n {
                    let t = c.trial();
                    assert_eq!(t["position"].as_u64(), Some(i as u64 + 1));
                    let v = (k * 100 + i) as f64 / 1000.0;
                    let r = c.answer(t["token"].as_str().unwrap(), v);
                    assert_eq!(r.status, 200, "{}", r.text());
                }
                assert_eq!(c.trial()["done"], json!(true));
            });
        }
    });
    let rows = f.answers();
    assert_eq!(rows.len(), raters * f.trials);
    for k in 0..raters {
        let mine: Vec<_> = rows.iter().filter(|a| a.rater == format!("r{k}")).collect();
        let trials: HashSet<&str> = mine.iter().map(|a| a.trial.as_str()).collect();
        assert_eq!(trials.len(), f.trials, "r{k}: every trial once");
        let mut raws: Vec<f64> = mine.iter().map(|a| a.raw).collect();
        raws.sort_by(f64::total_cmp);
        let want: Vec<f64> = (0..f.trials)
            .map(|i| (k * 100 + i) as f64 / 1000.0)
            .collect();
        assert_eq!(raws, want, "r{k}: the values sent");
        for a in mine {
            let sign = if a.left == Side::A { -1.0 } else { 1.0 };
            assert_eq!(a.corrected, sign * a.raw);
        }
    }
    // Eight submissions of one trial at once: exactly one is stored.
    let c = Client::rater(addr, "racer");
    let token = c.trial()["token"].as_str().unwrap().to_string();
    let codes: Vec<u16> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..8)
            .map(|i| {
                let (c, token) = (&c, &token);
                s.spawn(move || c.answer(token, i as f64 / 10.0).status)
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(codes.iter().filter(|&&c| c == 200).count(), 1, "{codes:?}");
    assert_eq!(codes.iter().filter(|&&c| c == 409).count(), 7, "{codes:?}");
    let racer = f
        .answers()
        .into_iter()
        .filter(|a| a.rater == "racer")
        .count();
    assert_eq!(racer, 1);
}
