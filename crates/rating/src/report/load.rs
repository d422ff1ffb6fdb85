//! Reads a study database (the schema of `rating serve`, docs/formats.md) read-only: the
//! methods and default interval of the config, and every answer, each checked for a
//! polarity-corrected score that agrees with its raw value and sides.

use std::collections::BTreeMap;
use std::path::Path;

use rusqlite::{Connection, OpenFlags};

use super::ReportError;
use crate::config::check_interval;

pub use crate::db::{SCHEMA, SCHEMA_VERSION};

/// Which method a side showed: A (the config's first, favoured by positive scores) or B.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    A,
    B,
}

/// One stored answer.
#[derive(Debug, Clone, PartialEq)]
pub struct Answer {
    pub id: i64,
    pub rater: String,
    pub trial: String,
    pub mesh: String,
    pub left: Side,
    pub right: Side,
    /// The slider: -1 = left much better, +1 = right much better.
    pub raw: f64,
    /// Positive = method A better: `raw` if A was on the right, `-raw` if on the left.
    pub corrected: f64,
    pub response_ms: i64,
}

/// What the report reads from a study database.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyData {
    /// Methods A and B, from the config.
    pub methods: [String; 2],
    /// The config's interval for the share inside, where it has one.
    pub interval: Option<[f64; 2]>,
    /// Trials in the database: trial id -> mesh.
    pub trials: BTreeMap<String, String>,
    /// Answers in id order.
    pub answers: Vec<Answer>,
}

/// Largest disagreement tolerated between `corrected` and the value implied by `raw` and the
/// sides; the server stores one as the exact negation of the other, so any real difference is
/// a wrong polarity.
const POLARITY_TOLERANCE: f64 = 1e-9;

/// Opens `path` read-only (never creating it) and reads the study.
pub fn load(path: &Path) -> Result<StudyData, ReportError> {
    let db = |e: rusqlite::Error| ReportError::Db {
        path: path.to_path_buf(),
        source: e,
    };
    if !path.is_file() {
        return Err(ReportError::Input(format!(
            "{}: no such study database (make one with `meshgaze rating init`)",
            path.display()
        )));
    }
    let conn = Connection::open_with_flags(
        path,
        OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
    )
    .map_err(db)?;
    let schema = |what: String| ReportError::Schema {
        path: path.to_path_buf(),
        message: what,
    };
    let value = |key: &str| -> Result<Option<String>, ReportError> {
        let mut stmt = conn
            .prepare("SELECT value FROM study WHERE key = ?1")
            .map_err(|e| schema(format!("no study table ({e})")))?;
        let mut rows = stmt.query([key]).map_err(db)?;
        match rows.next().map_err(db)? {
            Some(row) => Ok(Some(row.get(0).map_err(db)?)),
            None => Ok(None),
        }
    };
    match value("schema_version")? {
        Some(v) if v == SCHEMA_VERSION => {}
        Some(v) => {
            return Err(schema(format!(
                "schema_version {v}, this meshgaze reads {SCHEMA_VERSION}"
            )))
        }
        None => return Err(schema("no schema_version in the study table".into())),
    }
    let config = value("config")?.ok_or_else(|| schema("no config in the study table".into()))?;
    let (methods, interval) = parse_config(&config).map_err(|m| schema(format!("config: {m}")))?;
    let trials = read_trials(&conn).map_err(|e| schema(format!("trials: {e}")))?;
    let answers = read_answers(&conn).map_err(|e| schema(format!("answers: {e}")))?;
    for a in &answers {
        check_answer(a, &trials).map_err(|m| ReportError::Inconsistent {
            path: path.to_path_buf(),
            message: format!(
                "answer id {} (rater '{}', trial '{}'): {m}",
                a.id, a.rater, a.trial
            ),
        })?;
    }
    Ok(StudyData {
        methods,
        interval,
        trials,
        answers,
    })
}

/// The methods (exactly two distinct names) and optional interval of the config JSON.
pub fn parse_config(text: &str) -> Result<([String; 2], Option<[f64; 2]>), String> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
    let methods = v
        .get("methods")
        .and_then(|m| m.as_array())
        .ok_or("no \"methods\" array")?;
    let names: Vec<&str> = methods.iter().filter_map(|m| m.as_str()).collect();
    let [a, b] = names[..] else {
        return Err(format!(
            "\"methods\" must be two names, found {}",
            methods.len()
        ));
    };
    if a == b {
        return Err(format!("\"methods\" names '{a}' twice"));
    }
    let interval = match v.get("interval") {
        None | Some(serde_json::Value::Null) => None,
        Some(i) => {
            let bounds: Vec<f64> = i
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|x| x.as_f64())
                .collect();
            let [lo, hi] = bounds[..] else {
                return Err(format!("\"interval\" must be two numbers, found {i}"));
            };
            Some(check_interval([lo, hi])?)
        }
    };
    Ok(([a.to_string(), b.to_string()], interval))
}

fn read_trials(conn: &Connection) -> rusqlite::Result<BTreeMap<String, String>> {
    let mut stmt = conn.prepare("SELECT trial, mesh FROM trials")?;
    let rows = stmt.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?;
    rows.collect()
}

/// Every row of `answers`, in id order (the one reader of that table).
pub(crate) fn read_answers(conn: &Connection) -> rusqlite::Result<Vec<Answer>> {
    let mut stmt = conn.prepare(
        "SELECT id, rater, trial, mesh, left_method, right_method, raw, corrected, response_ms \
         FROM answers ORDER BY id",
    )?;
    let side = |r: &rusqlite::Row, i: usize| -> rusqlite::Result<Side> {
        match r.get::<_, String>(i)?.as_str() {
            "A" => Ok(Side::A),
            "B" => Ok(Side::B),
            other => Err(rusqlite::Error::FromSqlConversionFailure(
                i,
                rusqlite::types::Type::Text,
                format!("side '{other}' is neither 'A' nor 'B'").into(),
            )),
        }
    };
    let rows = stmt.query_map([], |r| {
        Ok(Answer {
            id: r.get(0)?,
            rater: r.get(1)?,
            trial: r.get(2)?,
            mesh: r.get(3)?,
            left: side(r, 4)?,
            right: side(r, 5)?,
            raw: r.get(6)?,
            corrected: r.get(7)?,
            response_ms: r.get(8)?,
        })
    })?;
    rows.collect()
}

/// The polarity-corrected score implied by `raw` and the sides, or why there is none.
pub fn expected_corrected(left: Side, right: Side, raw: f64) -> Result<f64, String> {
    match (left, right) {
        (Side::A, Side::B) => Ok(-raw),
        (Side::B, Side::A) => Ok(raw),
        _ => Err(format!("both sides show method {left:?}")),
    }
}

/// Checks one answer: finite values in [-1, 1], two different sides, `corrected` agreeing with
/// `raw` and the sides, and a mesh that matches its trial's.
fn check_answer(a: &Answer, trials: &BTreeMap<String, String>) -> Result<(), String> {
    for (name, v) in [("raw", a.raw), ("corrected", a.corrected)] {
        if !(-1.0..=1.0).contains(&v) {
            return Err(format!("{name} = {v} is outside [-1, 1]"));
        }
    }
    let expected = expected_corrected(a.left, a.right, a.raw)?;
    if (a.corrected - expected).abs() > POLARITY_TOLERANCE {
        return Err(format!(
            "corrected = {} disagrees with raw = {} and sides left {:?} / right {:?}, which give {expected}",
            a.corrected, a.raw, a.left, a.right
        ));
    }
    match trials.get(&a.trial) {
        Some(mesh) if *mesh != a.mesh => Err(format!(
            "mesh '{}' but the trial's mesh is '{mesh}'",
            a.mesh
        )),
        Some(_) => Ok(()),
        None => Err("the trial is not in the trials table".into()),
    }
}
