//! Study databases made from a list of answers, with the schema `rating serve` uses: for the
//! report's tests and for trying the report without running a study.

use std::path::Path;

use rusqlite::params;
pub use rusqlite::Connection;

use super::load::{expected_corrected, Side, SCHEMA, SCHEMA_VERSION};

/// One answer to store: rater, trial (its mesh is the trial id before any `#`), the side that
/// showed method A, and the raw slider value.
#[derive(Debug, Clone)]
pub struct RawAnswer<'a> {
    pub rater: &'a str,
    pub trial: &'a str,
    pub a_on_left: bool,
    pub raw: f64,
}

/// Creates `path` with `config` (JSON) and `answers`, the corrected value of each computed from
/// its sides as the server does; raters and trials are created as the answers name them.
pub fn write_db(path: &Path, config: &str, answers: &[RawAnswer]) -> rusqlite::Result<Connection> {
    let conn = Connection::open(path)?;
    conn.execute_batch(SCHEMA)?;
    conn.execute(
        "INSERT INTO study (key, value) VALUES ('schema_version', ?1), ('config', ?2)",
        params![SCHEMA_VERSION, config],
    )?;
    for (i, a) in answers.iter().enumerate() {
        let mesh = a.trial.split('#').next().unwrap_or(a.trial);
        conn.execute(
            "INSERT OR IGNORE INTO raters VALUES (?1, 'x', ?2, '2026-01-01T00:00:00Z')",
            params![a.rater, i as i64],
        )?;
        conn.execute(
            "INSERT OR IGNORE INTO trials VALUES (?1, ?2, 'ref.npy', 'a.npy', 'b.npy', 'mesh.ply')",
            params![a.trial, mesh],
        )?;
        let (left, right) = if a.a_on_left {
            (Side::A, Side::B)
        } else {
            (Side::B, Side::A)
        };
        let corrected = expected_corrected(left, right, a.raw).unwrap_or(f64::NAN);
        conn.execute(
            "INSERT INTO answers (rater, trial, mesh, left_method, right_method, raw, corrected, \
             response_ms, answered_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, 1500, '2026-01-01T00:00:00Z')",
            params![a.rater, a.trial, mesh, format!("{left:?}"), format!("{right:?}"), a.raw, corrected],
        )?;
    }
    Ok(conn)
}
