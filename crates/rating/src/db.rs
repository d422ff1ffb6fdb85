//! The study database (SQLite through rusqlite, the schema of docs/formats.md, "Study
//! database"): one writer connection behind a mutex, WAL journal and `synchronous = FULL`, so
//! an answer acknowledged to the page is on disk and survives `kill -9` of the server.

use std::path::Path;
use std::sync::Mutex;

use rusqlite::{params, Connection, OptionalExtension};

use crate::config::StudyConfig;
/// An answer as stored, as the report reads it.
pub use crate::report::load::{Answer as StoredAnswer, Side};
use crate::WebError;

/// The tables `rating serve` creates and `rating report` reads (docs/formats.md, "Study
/// database").
pub const SCHEMA: &str = "
CREATE TABLE IF NOT EXISTS study (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS trials (
  trial TEXT PRIMARY KEY,
  mesh TEXT NOT NULL,
  reference TEXT NOT NULL,
  map_a TEXT NOT NULL, map_b TEXT NOT NULL,
  mesh_path TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS raters (
  rater TEXT PRIMARY KEY, secret_hash TEXT NOT NULL, seed INTEGER NOT NULL, created_at TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS answers (
  id INTEGER PRIMARY KEY,
  rater TEXT NOT NULL REFERENCES raters(rater),
  trial TEXT NOT NULL REFERENCES trials(trial),
  mesh TEXT NOT NULL,
  left_method TEXT NOT NULL,
  right_method TEXT NOT NULL,
  raw REAL NOT NULL CHECK (raw >= -1 AND raw <= 1),
  corrected REAL NOT NULL CHECK (corrected >= -1 AND corrected <= 1),
  response_ms INTEGER NOT NULL,
  answered_at TEXT NOT NULL,
  UNIQUE (rater, trial)
);";

/// The schema version, stored as `study.schema_version`.
pub const SCHEMA_VERSION: &str = "1";

/// A rater as stored.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rater {
    pub secret_hash: String,
    pub seed: u64,
}

/// One answer to store; `corrected` is derived from `raw` and the sides.
#[derive(Debug, Clone)]
pub struct Answer<'a> {
    pub rater: &'a str,
    pub trial: &'a str,
    pub mesh: &'a str,
    pub a_left: bool,
    pub raw: f64,
    pub response_ms: i64,
}

impl Answer<'_> {
    /// Positive = method A better: the slider's -1 is "left much better", so the raw value
    /// flips sign when A was on the left.
    pub fn corrected(&self) -> f64 {
        if self.a_left {
            -self.raw
        } else {
            self.raw
        }
    }
}

/// What happened to an answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stored {
    /// Committed.
    Yes,
    /// This rater has answered this trial already; nothing changed.
    AlreadyAnswered,
}

/// The open database.
pub struct StudyDb {
    conn: Mutex<Connection>,
}

fn db_err(path: &Path) -> impl Fn(rusqlite::Error) -> WebError + '_ {
    move |e| WebError::Input(format!("{}: {e}", path.display()))
}

/// Now, as RFC 3339 UTC with milliseconds.
pub fn now_rfc3339() -> String {
    let d = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    let secs = d.as_secs() as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant, "chrono-Compatible Low-Level Date
    // Algorithms", days_from_civil inverted).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{:03}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60,
        d.subsec_millis()
    )
}

impl StudyDb {
    /// Opens (or creates) `path` for `config`: the schema, the config and the trials are
    /// written on first open; a database made for another config is refused.
    pub fn open(path: &Path, config: &StudyConfig) -> Result<StudyDb, WebError> {
        let err = db_err(path);
        let conn = Connection::open(path).map_err(&err)?;
        conn.busy_timeout(std::time::Duration::from_secs(10))
            .map_err(&err)?;
        let mode: String = conn
            .query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0))
            .map_err(&err)?;
        if !mode.eq_ignore_ascii_case("wal") {
            return Err(WebError::Input(format!(
                "{}: the journal cannot be WAL here (got {mode})",
                path.display()
            )));
        }
        conn.execute_batch("PRAGMA synchronous = FULL; PRAGMA foreign_keys = ON;")
            .map_err(&err)?;
        conn.execute_batch(SCHEMA).map_err(&err)?;
        let config_json = serde_json::to_string(config)
            .map_err(|e| WebError::Input(format!("study config: {e}")))?;
        let db = StudyDb {
            conn: Mutex::new(conn),
        };
        db.claim(path, &config_json, config)?;
        Ok(db)
    }

    /// Writes the config and trials into a new database, or checks an old one holds the same.
    fn claim(&self, path: &Path, config_json: &str, config: &StudyConfig) -> Result<(), WebError> {
        let err = db_err(path);
        let mut conn = self.lock();
        let tx = conn.transaction().map_err(&err)?;
        let stored: Option<String> = tx
            .query_row("SELECT value FROM study WHERE key = 'config'", [], |r| {
                r.get(0)
            })
            .optional()
            .map_err(&err)?;
        match stored {
            Some(s) if s == config_json => return Ok(()),
            Some(_) => {
                return Err(WebError::Input(format!(
                    "{} holds a study with another config (methods, trials, seed or display \
                     differ): give this config a new --db",
                    path.display()
                )))
            }
            None => {}
        }
        tx.execute(
            "INSERT INTO study (key, value) VALUES ('schema_version', ?1), ('config', ?2)",
            params![SCHEMA_VERSION, config_json],
        )
        .map_err(&err)?;
        for (id, i) in config.trial_ids() {
            let t = &config.trials[i];
            let s = |p: &Path| p.display().to_string();
            tx.execute(
                "INSERT INTO trials (trial, mesh, reference, map_a, map_b, mesh_path) \
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
                params![
                    id,
                    t.mesh,
                    s(&t.reference),
                    s(&t.map_a),
                    s(&t.map_b),
                    s(&t.mesh_path)
                ],
            )
            .map_err(&err)?;
        }
        tx.commit().map_err(&err)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Connection> {
        // A panic while holding the lock leaves no half-done transaction (SQLite rolls it back).
        self.conn.lock().unwrap_or_else(|e| e.into_inner())
    }

    pub fn rater(&self, rater: &str) -> Result<Option<Rater>, rusqlite::Error> {
        self.lock()
            .query_row(
                "SELECT secret_hash, seed FROM raters WHERE rater = ?1",
                [rater],
                |r| {
                    Ok(Rater {
                        secret_hash: r.get(0)?,
                        seed: r.get::<_, i64>(1)? as u64,
                    })
                },
            )
            .optional()
    }

    /// Adds a rater; false (and nothing changed) where the id is taken.
    pub fn add_rater(&self, rater: &str, r: &Rater) -> Result<bool, rusqlite::Error> {
        let done = self.lock().execute(
            "INSERT INTO raters (rater, secret_hash, seed, created_at) VALUES (?1, ?2, ?3, ?4)",
            params![rater, r.secret_hash, r.seed as i64, now_rfc3339()],
        );
        not_if_taken(done)
    }

    /// The trials `rater` has answered.
    pub fn answered(&self, rater: &str) -> Result<Vec<String>, rusqlite::Error> {
        let conn = self.lock();
        let mut q = conn.prepare("SELECT trial FROM answers WHERE rater = ?1")?;
        let rows = q.query_map([rater], |r| r.get(0))?;
        rows.collect()
    }

    /// Commits one answer (returns only once it is on disk), or leaves an earlier one alone.
    pub fn store(&self, a: &Answer) -> Result<Stored, rusqlite::Error> {
        let (left, right) = if a.a_left { ("A", "B") } else { ("B", "A") };
        let done = self.lock().execute(
            "INSERT INTO answers (rater, trial, mesh, left_method, right_method, raw, \
             corrected, response_ms, answered_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
            params![
                a.rater,
                a.trial,
                a.mesh,
                left,
                right,
                a.raw,
                a.corrected(),
                a.response_ms,
                now_rfc3339()
            ],
        );
        Ok(if not_if_taken(done)? {
            Stored::Yes
        } else {
            Stored::AlreadyAnswered
        })
    }
}

/// Every answer in the database at `path`, by id, read on a connection of its own, with the
/// result of SQLite's `PRAGMA integrity_check` (`ok` for an intact file).
pub fn read_answers(path: &Path) -> Result<(Vec<StoredAnswer>, String), WebError> {
    let err = db_err(path);
    let c = Connection::open_with_flags(path, rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY)
        .map_err(&err)?;
    let check: String = c
        .query_row("PRAGMA integrity_check", [], |r| r.get(0))
        .map_err(&err)?;
    let rows = crate::report::load::read_answers(&c).map_err(&err)?;
    Ok((rows, check))
}

/// True for one row inserted, false where a primary key or UNIQUE constraint held an earlier
/// row (not `INSERT OR IGNORE`: that would also pass over a failed CHECK in silence).
fn not_if_taken(done: Result<usize, rusqlite::Error>) -> Result<bool, rusqlite::Error> {
    use rusqlite::ffi;
    match done {
        Ok(n) => Ok(n == 1),
        Err(rusqlite::Error::SqliteFailure(e, _))
            if e.extended_code == ffi::SQLITE_CONSTRAINT_UNIQUE
                || e.extended_code == ffi::SQLITE_CONSTRAINT_PRIMARYKEY =>
        {
            Ok(false)
        }
        Err(e) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::TrialSpec;

    fn config(seed: u64) -> StudyConfig {
        let t = TrialSpec {
            mesh: "ball".into(),
            mesh_path: "m.ply".into(),
            reference: "t.npy".into(),
            map_a: "a.npy".into(),
            map_b: "b.npy".into(),
            weld: None,
            keep_orientation: false,
            up: "y".into(),
        };
        let mut c = StudyConfig::new(["vcs_hcd".into(), "srs_euclidean".into()], vec![t]);
        c.seed = seed;
        c.repeats = 2;
        c
    }

    #[test]
    fn answers_are_stored_once_with_the_corrected_polarity() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.sqlite");
        let db = StudyDb::open(&path, &config(1)).unwrap();
        let r = Rater {
            secret_hash: "h".into(),
            seed: u64::MAX,
        };
        assert!(db.add_rater("ann", &r).unwrap());
        assert!(!db.add_rater("ann", &r).unwrap(), "the id is taken");
        assert_eq!(db.rater("ann").unwrap(), Some(r));
        let mut a = Answer {
            rater: "ann",
            trial: "ball",
            mesh: "ball",
            a_left: true,
            raw: -0.5,
            response_ms: 1200,
        };
        assert_eq!(db.store(&a).unwrap(), Stored::Yes);
        a.raw = 1.0;
        assert_eq!(db.store(&a).unwrap(), Stored::AlreadyAnswered);
        a.trial = "ball#2";
        a.a_left = false;
        assert_eq!(db.store(&a).unwrap(), Stored::Yes);
        drop(db);
        // Reopened with the same config: the rows as stored; with another: refused.
        let db = StudyDb::open(&path, &config(1)).unwrap();
        assert_eq!(db.answered("ann").unwrap().len(), 2);
        let (stored, check) = read_answers(&path).unwrap();
        assert_eq!(check, "ok");
        let rows: Vec<(&str, Side, f64, f64)> = stored
            .iter()
            .map(|a| (a.trial.as_str(), a.left, a.raw, a.corrected))
            .collect();
        assert_eq!(
            rows,
            [("ball", Side::A, -0.5, 0.5), ("ball#2", Side::B, 1.0, 1.0)]
        );
        let mode: String = Connection::open(&path)
            .unwrap()
            .query_row("PRAGMA journal_mode", [], |r| r.get(0))
            .unwrap();
        assert_eq!(mode, "wal");
        let e = StudyDb::open(&path, &config(2)).err().unwrap().to_string();
        assert!(e.contains("another config"), "{e}");
    }

    #[test]
    fn the_database_refuses_values_outside_the_scale_and_unknown_raters() {
        let dir = tempfile::tempdir().unwrap();
        let db = StudyDb::open(&dir.path().join("s.sqlite"), &config(1)).unwrap();
        let r = Rater {
            secret_hash: "h".into(),
            seed: 3,
        };
        db.add_rater("ann", &r).unwrap();
        let mut a = Answer {
            rater: "ann",
            trial: "ball",
            mesh: "ball",
            a_left: false,
            raw: 1.5,
            response_ms: 1,
        };
        assert!(db.store(&a).is_err(), "CHECK (raw <= 1)");
        a.raw = 0.0;
        a.rater = "nobody";
        assert!(db.store(&a).is_err(), "REFERENCES raters");
        a.rater = "ann";
        a.trial = "nothing";
        assert!(db.store(&a).is_err(), "REFERENCES trials");
        assert!(db.answered("ann").unwrap().is_empty());
    }

    #[test]
    fn timestamps_are_rfc3339_utc() {
        let t = now_rfc3339();
        assert_eq!(t.len(), 24, "{t}");
        assert!(
            t.starts_with("20") && t.ends_with('Z') && &t[10..11] == "T",
            "{t}"
        );
    }
}
