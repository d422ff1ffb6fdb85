//! `meshgaze rating report` end to end: a study database made with the schema `rating serve`
//! writes, the report's numbers checked against values worked out by hand, the figures
//! checked as PNG and SVG, and the refusals (no answers, a row whose polarity disagrees, a
//! non-empty `--out`).

use std::path::Path;

use meshgaze_rating::report::fixture::{write_db, Connection, RawAnswer};

mod common;
use common::{meshgaze, ok, s, stderr};

/// Polarity-corrected scores of two raters, 7 trials each: 9 positive, 3 negative, 2 zeros.
const SCORES: [f64; 14] = [
    0.5, 0.4, 0.35, 0.6, 0.45, 0.3, 0.7, 0.55, 0.2, -0.2, -0.4, -0.1, 0.0, 0.0,
];
const TRIALS: [&str; 7] = [
    "bunny", "bunny#2", "apple", "igea", "igea#2", "igea#3", "cow",
];
const CONFIG: &str = r#"{"methods": ["VCS + HCD", "SRS + Euclidean"], "seed": 7}"#;

/// The database and an open connection to it: A alternates sides, so half the raw values are
/// the negated scores.
fn study_db(dir: &Path) -> (std::path::PathBuf, Connection) {
    let answers: Vec<RawAnswer> = SCORES
        .iter()
        .enumerate()
        .map(|(i, &c)| RawAnswer {
            rater: if i < 7 { "P01" } else { "P02" },
            trial: TRIALS[i % 7],
            a_on_left: i % 2 == 0,
            raw: if i % 2 == 0 { -c } else { c },
        })
        .collect();
    let path = dir.join("study.sqlite");
    let conn = write_db(&path, CONFIG, &answers).expect("the test database is written");
    (path, conn)
}

/// Checks that `text` is a sequence of balanced XML tags with the root `svg`.
fn balanced_svg(text: &str) -> Vec<String> {
    let mut stack: Vec<String> = Vec::new();
    let mut seen = Vec::new();
    let mut rest = text;
    while let Some(start) = rest.find('<') {
        let end = rest[start..].find('>').expect("every tag closes") + start;
        let tag = &rest[start + 1..end];
        rest = &rest[end + 1..];
        if tag.starts_with('?') {
            continue;
        }
        let name: String = tag
            .trim_start_matches('/')
            .chars()
            .take_while(|c| c.is_alphanumeric())
            .collect();
        if tag.starts_with('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.as_str()),
                "unbalanced </{name}>"
            );
        } else if !tag.ends_with('/') {
            stack.push(name.clone());
        }
        seen.push(name);
    }
    assert!(stack.is_empty(), "unclosed {stack:?}");
    assert_eq!(seen.first().map(String::as_str), Some("svg"));
    seen
}

/// The width and height of a PNG, after checking its signature, IHDR and IEND chunks.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&bytes[12..16], b"IHDR");
    assert_eq!(&bytes[bytes.len() - 8..bytes.len() - 4], b"IEND");
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    (be(16), be(20))
}

/// Runs `rating report --db db --out out extra...`.
fn report(db: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["rating", "report", "--db", s(db), "--out", s(out)];
    args.extend(extra);
    meshgaze(&args)
}

/// The stderr of a report run that must fail.
fn refused(db: &Path, out: &Path, extra: &[&str]) -> String {
    let o = report(db, out, extra);
    assert!(!o.status.success(), "{extra:?} succeeded");
    stderr(&o)
}

#[test]
fn report_end_to_end() {
    let tmp = tempfile::tempdir().unwrap();
    let (db, _) = study_db(tmp.path());
    let out = tmp.path().join("report");
    let stdout = ok(&report(&db, &out, &["--bootstrap", "300"]));
    assert!(
        stdout.contains("VCS + HCD vs SRS + Euclidean: 14 answers from 2 raters"),
        "{stdout}"
    );
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["methods"]["a"], "VCS + HCD");
    assert_eq!(
        (
            json["answers"].as_u64(),
            json["raters"].as_u64(),
            json["meshes"].as_u64()
        ),
        (Some(14), Some(2), Some(4))
    );
    let sum = json["summary"].clone();
    // Mean: (4.05 - 0.7) / 14; in the paper's [0.30, 0.65] (no interval in the config):
    // 0.3 0.35 0.4 0.45 0.5 0.55 0.6, 7 of 14.
    assert!((sum["mean"].as_f64().unwrap() - 3.35 / 14.0).abs() < 1e-12);
    assert_eq!(sum["share_interval"], 0.5);
    assert_eq!(sum["share_positive"].as_f64(), Some(9.0 / 14.0));
    assert_eq!(
        json["parameters"]["interval"],
        serde_json::json!([0.3, 0.65])
    );
    assert_eq!(json["parameters"]["interval_source"], "default");
    // Sign test: 9 of 12 non-zero positive, p = 2 * 299 / 4096.
    assert_eq!(json["sign_test"]["p"], 0.14599609375);
    assert_eq!(json["sign_test"]["zeros"], 2);
    // Wilcoxon: |scores| 0.1 0.2 0.2 0.3 0.35 0.4 0.4 0.45 0.5 0.55 0.6 0.7 have ties, so the
    // normal approximation; W- = rank(0.1) + rank(0.2) + rank(0.4) = 1 + 2.5 + 6.5 = 10.
    assert_eq!(json["wilcoxon"]["method"], "normal");
    assert_eq!(json["wilcoxon"]["w_minus"], 10.0);
    assert_eq!(json["wilcoxon"]["w_plus"], 68.0);
    let meshes: Vec<&str> = json["per_mesh"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|g| g["name"].as_str())
        .collect();
    assert_eq!(meshes, ["apple", "bunny", "cow", "igea"]);
    let ci = &json["bootstrap"]["over_raters"]["mean"];
    assert!(ci[0].as_f64().unwrap() <= ci[1].as_f64().unwrap());
    assert_eq!(
        png_size(&std::fs::read(out.join("scores.png")).unwrap()),
        (960, 600)
    );
    let tags = balanced_svg(&std::fs::read_to_string(out.join("scores.svg")).unwrap());
    for t in ["rect", "polyline", "text"] {
        assert!(tags.iter().any(|x| x == t), "no <{t}> in the SVG");
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("![scores](scores.png)") && md.contains("| share > 0 | 64.3% |"),
        "{md}"
    );

    // A non-empty --out is refused, replaced whole with --force; --interval overrides.
    assert!(refused(&db, &out, &[]).contains("--force"));
    ok(&report(&db, &out, &["--force", "--interval", "-0.5,0.25"]));
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["parameters"]["interval_source"], "flag");
    // In [-0.5, 0.25]: -0.4 -0.2 -0.1 0 0 0.2.
    assert_eq!(json["summary"]["share_interval"].as_f64(), Some(6.0 / 14.0));
}

#[test]
fn report_refuses_what_it_cannot_trust() {
    let tmp = tempfile::tempdir().unwrap();
    let (db, conn) = study_db(tmp.path());
    let out = tmp.path().join("report");
    let empty = tmp.path().join("empty.sqlite");
    write_db(&empty, CONFIG, &[]).unwrap();
    // Answer 4 with its corrected score flipped, as a server with the polarity wrong would store.
    conn.execute("UPDATE answers SET corrected = -corrected WHERE id = 4", ())
        .expect("the update runs");
    let e = refused(&db, &out, &[]);
    assert!(
        e.contains("answer id 4 (rater 'P01', trial 'igea')") && e.contains("disagrees"),
        "{e}"
    );
    conn.execute("UPDATE answers SET corrected = -corrected WHERE id = 4", ())
        .expect("the update runs");
    let none = tmp.path().join("none.sqlite");
    for (db, extra, why) in [
        (&none, &[][..], "no such study database"),
        (&empty, &[], "no answers yet"),
        (&db, &["--interval", "0.7,0.2"], "low < high"),
        (&db, &["--interval", "0.3"], "LOW,HIGH"),
        (&db, &["--interval", "0.3,x"], "LOW,HIGH"),
        (&db, &["--interval", "0.1,0.2,0.3"], "LOW,HIGH"),
        (&db, &["--confidence", "1.5"], "confidence in (0, 1)"),
    ] {
        let e = refused(db, &out, extra);
        assert!(e.contains(why), "{extra:?}: {e}");
    }
    assert!(!out.exists(), "nothing is written");
    assert!(!none.exists(), "the database is never created");
}
