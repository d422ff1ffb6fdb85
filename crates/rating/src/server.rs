//! `meshgaze rating serve`: the double-stimulus continuous preference protocol (ITU-R BT.500
//! style) over HTTP. Per trial the page shows the reference in the centre and the two methods
//! left and right, in the rater's seeded order and sides ([`trials`]); it sees only opaque
//! random tokens for the trial, the mesh and the three maps, never which method is where.
//! Geometry and maps come from the viewer's loaders and binary endpoints.
//!
//! Raters: an id and a random secret in a persistent cookie, whose SHA-256 the database keeps;
//! the same id from a browser without the secret is refused. Answers: a JSON body of at most
//! [`MAX_BODY`] bytes, checked (a finite value in [-1, 1], a token of this rater's shown and
//! unanswered trial, a sane response time), committed, and only then acknowledged.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use axum::body::Body;
use axum::extract::{Path as UrlPath, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use rand::RngCore;
use serde_json::{json, Value};
use sha2::{Digest, Sha256};

use crate::assets::ASSETS;
use crate::config::StudyConfig;
use crate::db::{Answer, Rater, Stored, StudyDb};
use crate::trials::{check_rater_id, presentations, rater_seed};
use meshgaze_web::catalog::{Catalog, MapEntry, MeshEntry, RunEntry};
use meshgaze_web::viewer::{self, Viewer};
use meshgaze_web::{assets, Server, WebError};

/// The largest request body accepted.
pub const MAX_BODY: usize = 4096;
/// The longest response time accepted: an hour.
pub const MAX_RESPONSE_MS: i64 = 3_600_000;
/// How much longer than the server saw a reported response time may be (clock and network).
const RESPONSE_SLACK_MS: i64 = 5_000;
/// The rater's cookie: `<rater>~<secret>`.
pub const COOKIE: &str = "meshgaze_study";

/// Which side a map token shows.
const SIDES: [&str; 3] = ["left", "centre", "right"];

/// A trial as served: its id, mesh name, and catalog ids of its mesh and of the reference, A's
/// and B's maps.
struct Trial {
    id: String,
    mesh_name: String,
    mesh: usize,
    reference: usize,
    a: usize,
    b: usize,
}

/// One trial in a rater's sequence, with the tokens the page sees for it.
struct Item {
    trial: usize,
    a_left: bool,
    token: String,
    /// Left, centre (the reference) and right map tokens.
    maps: [String; 3],
}

/// A signed-in rater: the sequence, and what has been shown and answered so far.
struct Session {
    secret_hash: String,
    items: Vec<Item>,
    progress: Mutex<Progress>,
}

#[derive(Default)]
struct Progress {
    answered: std::collections::HashSet<usize>,
    /// When each item (by position) was first shown, for the response-time check.
    shown: HashMap<usize, Instant>,
}

/// The running study.
pub struct Study {
    config: StudyConfig,
    trials: Vec<Trial>,
    db: StudyDb,
    viewer: Arc<Viewer>,
    sessions: Mutex<HashMap<String, Arc<Session>>>,
}

type Reply = Result<Response, Response>;

fn error(status: StatusCode, message: impl Into<String>) -> Response {
    (status, Json(json!({ "error": message.into() }))).into_response()
}

fn internal(e: impl std::fmt::Display) -> Response {
    error(StatusCode::INTERNAL_SERVER_ERROR, format!("database: {e}"))
}

fn sha256_hex(s: &str) -> String {
    Sha256::digest(s.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// 128 random bits from the operating system's CSPRNG (through `rand::rng`), as hex.
fn random_token() -> String {
    let mut b = [0u8; 16];
    rand::rng().fill_bytes(&mut b);
    b.iter().map(|b| format!("{b:02x}")).collect()
}

/// Equal strings, compared in time that does not depend on where they differ.
fn same(a: &str, b: &str) -> bool {
    a.len() == b.len() && a.bytes().zip(b.bytes()).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
}

impl Study {
    /// Checks every file of `config`, opens (or creates) the database and prepares the maps.
    pub fn open(config: StudyConfig, db_path: &Path) -> Result<Study, WebError> {
        config.validate().map_err(WebError::Input)?;
        let missing: Vec<String> = config
            .trials
            .iter()
            .flat_map(|t| [&t.mesh_path, &t.reference, &t.map_a, &t.map_b])
            .filter(|p| !p.is_file())
            .map(|p| p.display().to_string())
            .collect();
        if !missing.is_empty() {
            return Err(WebError::Input(format!(
                "files of the study not found: {}",
                missing.join(", ")
            )));
        }
        let db = StudyDb::open(db_path, &config)?;
        let mut catalog = Catalog::default();
        let mut specs = Vec::new();
        for (i, t) in config.trials.iter().enumerate() {
            let known = catalog.meshes.iter().find(|m| {
                m.path == t.mesh_path
                    && m.weld == t.weld
                    && m.keep_orientation == t.keep_orientation
            });
            let mesh = match known {
                Some(m) => m.id,
                None => {
                    let id = catalog.meshes.len();
                    catalog.meshes.push(MeshEntry {
                        id,
                        name: t.mesh.clone(),
                        path: t.mesh_path.clone(),
                        weld: t.weld,
                        keep_orientation: t.keep_orientation,
                        up: t.up.chars().next().unwrap_or('y'),
                        vertices: None,
                        faces: None,
                        hash: None,
                        texture: None,
                    });
                    id
                }
            };
            let first = catalog.maps.len();
            for (k, path) in [&t.reference, &t.map_a, &t.map_b].into_iter().enumerate() {
                catalog.maps.push(MapEntry {
                    id: first + k,
                    run: i,
                    name: ["reference", "a", "b"][k].into(),
                    path: path.clone(),
                });
            }
            catalog.runs.push(RunEntry {
                id: i,
                name: t.mesh.clone(),
                folder: None,
                mesh,
                params: Default::default(),
                maps: (first..first + 3).collect(),
            });
            specs.push((mesh, first));
        }
        let trials = config
            .trial_ids()
            .into_iter()
            .map(|(id, i)| {
                let (mesh, first) = specs[i];
                Trial {
                    id,
                    mesh_name: config.trials[i].mesh.clone(),
                    mesh,
                    reference: first,
                    a: first + 1,
                    b: first + 2,
                }
            })
            .collect();
        Ok(Study {
            config,
            trials,
            db,
            viewer: Arc::new(Viewer::new(catalog)),
            sessions: Mutex::new(HashMap::new()),
        })
    }

    fn sessions(&self) -> std::sync::MutexGuard<'_, HashMap<String, Arc<Session>>> {
        self.sessions.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The rater's session, built from the database on first use in this process.
    fn session(&self, rater: &str, stored: &Rater) -> Result<Arc<Session>, rusqlite::Error> {
        if let Some(s) = self.sessions().get(rater) {
            return Ok(s.clone());
        }
        let answered = self.db.answered(rater)?;
        let items: Vec<Item> = presentations(stored.seed, self.trials.len())
            .into_iter()
            .map(|p| Item {
                trial: p.trial,
                a_left: p.a_left,
                token: random_token(),
                maps: [random_token(), random_token(), random_token()],
            })
            .collect();
        let progress = Progress {
            answered: items
                .iter()
                .enumerate()
                .filter(|(_, it)| answered.contains(&self.trials[it.trial].id))
                .map(|(pos, _)| pos)
                .collect(),
            shown: HashMap::new(),
        };
        let s = Arc::new(Session {
            secret_hash: stored.secret_hash.clone(),
            items,
            progress: Mutex::new(progress),
        });
        // Two first requests at once: the first session made wins, so tokens stay one set.
        Ok(self
            .sessions()
            .entry(rater.to_string())
            .or_insert(s)
            .clone())
    }

    /// The session of the rater whose cookie this request carries, or 401/403.
    fn signed_in(&self, headers: &HeaderMap) -> Result<(String, Arc<Session>), Response> {
        let Some((rater, secret)) = cookie(headers) else {
            return Err(error(
                StatusCode::UNAUTHORIZED,
                "not signed in: enter your rater id",
            ));
        };
        let refused = || {
            error(
                StatusCode::FORBIDDEN,
                "this browser's study cookie does not match a rater: enter your rater id again",
            )
        };
        let hash = sha256_hex(&secret);
        let cached = self.sessions().get(&rater).cloned();
        if let Some(s) = cached {
            return if same(&s.secret_hash, &hash) {
                Ok((rater, s))
            } else {
                Err(refused())
            };
        }
        let stored = self.db.rater(&rater).map_err(internal)?;
        let Some(stored) = stored.filter(|r| same(&r.secret_hash, &hash)) else {
            return Err(refused());
        };
        let s = self.session(&rater, &stored).map_err(internal)?;
        Ok((rater, s))
    }
}

/// `(rater, secret)` from the request's study cookie.
fn cookie(headers: &HeaderMap) -> Option<(String, String)> {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|c| c.trim().strip_prefix(COOKIE)?.strip_prefix('='))
        .filter_map(|v| v.split_once('~'))
        .find(|(r, s)| check_rater_id(r).is_ok() && !s.is_empty())
        .map(|(r, s)| (r.to_string(), s.to_string()))
}

/// The body as a JSON object, or a JSON 413/400 saying why not.
async fn json_body(body: Body) -> Result<serde_json::Map<String, Value>, Response> {
    let bytes = axum::body::to_bytes(body, MAX_BODY).await.map_err(|_| {
        error(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!("request body over {MAX_BODY} bytes"),
        )
    })?;
    match serde_json::from_slice::<Value>(&bytes) {
        Ok(Value::Object(m)) => Ok(m),
        Ok(_) => Err(error(
            StatusCode::BAD_REQUEST,
            "the body must be a JSON object",
        )),
        Err(e) => Err(error(
            StatusCode::BAD_REQUEST,
            format!("the body is not JSON: {e}"),
        )),
    }
}

/// Blocking database work off the async workers.
async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<T, Response> {
    tokio::task::spawn_blocking(f).await.map_err(internal)
}

async fn login(State(s): State<Arc<Study>>, headers: HeaderMap, body: Body) -> Reply {
    let body = json_body(body).await?;
    let rater = match body.get("rater") {
        Some(Value::String(r)) => r.clone(),
        _ => {
            return Err(error(
                StatusCode::BAD_REQUEST,
                "give {\"rater\": \"<your id>\"}",
            ))
        }
    };
    check_rater_id(&rater).map_err(|e| error(StatusCode::BAD_REQUEST, e))?;
    if cookie(&headers).is_some_and(|(r, _)| r == rater) && s.signed_in(&headers).is_ok() {
        return Ok(Json(json!({ "rater": rater, "resumed": true })).into_response());
    }
    let secret = format!("{}{}", random_token(), random_token());
    let stored = Rater {
        secret_hash: sha256_hex(&secret),
        seed: rater_seed(s.config.seed, &rater),
    };
    let study = s.clone();
    let (id, r) = (rater.clone(), stored);
    let created = blocking(move || study.db.add_rater(&id, &r))
        .await?
        .map_err(internal)?;
    if !created {
        return Err(error(
            StatusCode::FORBIDDEN,
            format!(
                "the rater id {rater:?} is already in use, and only the browser that started \
                 it can continue it: go back to that browser, or choose another id"
            ),
        ));
    }
    let mut r = Json(json!({ "rater": rater, "resumed": false })).into_response();
    let c =
        format!("{COOKIE}={rater}~{secret}; Path=/; Max-Age=31536000; HttpOnly; SameSite=Strict");
    let c = HeaderValue::from_str(&c).map_err(internal)?;
    r.headers_mut().insert(header::SET_COOKIE, c);
    Ok(r)
}

/// The rater's next unanswered trial: tokens, position and display settings; or `done`.
async fn next_trial(State(s): State<Arc<Study>>, headers: HeaderMap) -> Reply {
    let (rater, session) = s.signed_in(&headers)?;
    let mut p = session.progress.lock().unwrap_or_else(|e| e.into_inner());
    let total = session.items.len();
    let Some(pos) = (0..total).find(|i| !p.answered.contains(i)) else {
        return Ok(Json(json!({ "rater": rater, "done": true, "total": total })).into_response());
    };
    p.shown.entry(pos).or_insert_with(Instant::now);
    let it = &session.items[pos];
    let t = &s.trials[it.trial];
    let up = s.viewer.catalog().meshes[t.mesh].up.to_string();
    let maps: serde_json::Map<String, Value> = SIDES
        .iter()
        .zip(&it.maps)
        .map(|(side, token)| (side.to_string(), Value::String(token.clone())))
        .collect();
    Ok(Json(json!({
        "rater": rater,
        "done": false,
        "position": p.answered.len() + 1,
        "total": total,
        "token": it.token,
        "up": up,
        "maps": maps,
        "colormap": s.config.colormap,
        "gamma": s.config.gamma,
    }))
    .into_response())
}

/// Position of the item whose trial token is `token`, in this rater's sequence.
fn item_of(session: &Session, token: &str) -> Option<usize> {
    session.items.iter().position(|it| same(&it.token, token))
}

async fn trial_mesh(
    State(s): State<Arc<Study>>,
    headers: HeaderMap,
    UrlPath((token, part)): UrlPath<(String, String)>,
) -> Reply {
    let (_, session) = s.signed_in(&headers)?;
    let Some(pos) = item_of(&session, &token) else {
        return Err(error(StatusCode::NOT_FOUND, "unknown trial token"));
    };
    let mesh = s.trials[session.items[pos].trial].mesh;
    let v = s.viewer.clone();
    Ok(match part.as_str() {
        "info" => viewer::mesh_info_of(v, mesh).await,
        "positions" | "faces" => viewer::mesh_part_of(v, mesh, &part).await,
        _ => error(StatusCode::NOT_FOUND, "unknown mesh part"),
    })
}

async fn map(
    State(s): State<Arc<Study>>,
    headers: HeaderMap,
    UrlPath(token): UrlPath<String>,
) -> Reply {
    let (_, session) = s.signed_in(&headers)?;
    let found = session.items.iter().find_map(|it| {
        let side = it.maps.iter().position(|m| same(m, &token))?;
        Some((it, side))
    });
    let Some((it, side)) = found else {
        return Err(error(StatusCode::NOT_FOUND, "unknown map token"));
    };
    let t = &s.trials[it.trial];
    let (left, right) = if it.a_left { (t.a, t.b) } else { (t.b, t.a) };
    let id = [left, t.reference, right][side];
    Ok(viewer::map_values_of(s.viewer.clone(), id).await)
}

/// A checked answer: the item's position, the slider value and the response time.
fn parse_answer(
    body: &serde_json::Map<String, Value>,
    session: &Session,
) -> Result<(usize, f64, i64), Response> {
    let bad = |m: &str| error(StatusCode::BAD_REQUEST, m);
    if let Some(k) = body
        .keys()
        .find(|k| !["token", "value", "response_ms"].contains(&k.as_str()))
    {
        return Err(bad(&format!(
            "unknown field {k:?}: give token, value and response_ms"
        )));
    }
    let Some(Value::String(token)) = body.get("token") else {
        return Err(bad("token must be the trial's token (a string)"));
    };
    let value = match body.get("value") {
        Some(Value::Number(n)) => n.as_f64().filter(|v| v.is_finite()),
        _ => None,
    };
    let Some(value) = value.filter(|v| (-1.0..=1.0).contains(v)) else {
        return Err(bad(
            "value must be a number from -1 (left much better) to 1 (right much better)",
        ));
    };
    let ms = body.get("response_ms").and_then(Value::as_i64);
    let Some(ms) = ms.filter(|ms| (0..=MAX_RESPONSE_MS).contains(ms)) else {
        return Err(bad(&format!(
            "response_ms must be a whole number of milliseconds from 0 to {MAX_RESPONSE_MS}"
        )));
    };
    let Some(pos) = item_of(session, token) else {
        return Err(error(
            StatusCode::FORBIDDEN,
            "unknown trial token for this rater (reload the page after a server restart)",
        ));
    };
    let p = session.progress.lock().unwrap_or_else(|e| e.into_inner());
    if p.answered.contains(&pos) {
        return Err(error(
            StatusCode::CONFLICT,
            "this trial is answered already; answers cannot be changed",
        ));
    }
    let Some(shown) = p.shown.get(&pos) else {
        return Err(error(
            StatusCode::CONFLICT,
            "this trial has not been shown yet",
        ));
    };
    if ms > shown.elapsed().as_millis() as i64 + RESPONSE_SLACK_MS {
        return Err(bad("response_ms is longer than the trial has been shown"));
    }
    Ok((pos, value, ms))
}

async fn answer(State(s): State<Arc<Study>>, headers: HeaderMap, body: Body) -> Reply {
    let (rater, session) = s.signed_in(&headers)?;
    let body = json_body(body).await?;
    let (pos, raw, response_ms) = parse_answer(&body, &session)?;
    let (study, sess) = (s.clone(), session.clone());
    let stored = blocking(move || {
        let it = &sess.items[pos];
        let t = &study.trials[it.trial];
        study.db.store(&Answer {
            rater: &rater,
            trial: &t.id,
            mesh: &t.mesh_name,
            a_left: it.a_left,
            raw,
            response_ms,
        })
    })
    .await?
    .map_err(internal)?;
    let mut p = session.progress.lock().unwrap_or_else(|e| e.into_inner());
    p.answered.insert(pos);
    match stored {
        Stored::Yes => Ok(Json(json!({
            "stored": true,
            "answered": p.answered.len(),
            "total": session.items.len(),
        }))
        .into_response()),
        Stored::AlreadyAnswered => Err(error(
            StatusCode::CONFLICT,
            "this trial is answered already; answers cannot be changed",
        )),
    }
}

/// The study's routes: the page, its assets, and the API under `/api/`. Nothing else is
/// served: no request path names a file.
pub fn routes(study: Arc<Study>) -> Router {
    assets::routes_with("study.html", &ASSETS)
        .route("/api/colormaps", get(viewer::colormaps))
        .route("/api/login", post(login))
        .route("/api/trial", get(next_trial))
        .route("/api/answer", post(answer))
        .route("/api/trials/{token}/{part}", get(trial_mesh))
        .route("/api/maps/{token}", get(map))
        .with_state(study)
}

/// Serves `config` with answers in `db` on `addr` until the server is dropped.
pub fn start(config: StudyConfig, db: &Path, addr: SocketAddr) -> Result<Server, WebError> {
    let study = Arc::new(Study::open(config, db)?);
    Server::start(routes(study), addr)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cookie_is_found_among_others_and_bad_ones_are_ignored() {
        let mut h = HeaderMap::new();
        h.insert(
            header::COOKIE,
            HeaderValue::from_static("a=1; meshgaze_study=P01~abc; b=2"),
        );
        assert_eq!(cookie(&h), Some(("P01".into(), "abc".into())));
        h.insert(
            header::COOKIE,
            HeaderValue::from_static("meshgaze_study=a b~x"),
        );
        assert_eq!(cookie(&h), None);
        h.insert(
            header::COOKIE,
            HeaderValue::from_static("meshgaze_study=P01~"),
        );
        assert_eq!(cookie(&h), None);
    }

    #[test]
    fn secrets_are_compared_whole() {
        assert!(same("abc", "abc"));
        assert!(!same("abc", "abd") && !same("abc", "ab"));
        assert_eq!(
            sha256_hex("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(random_token().len(), 32);
        assert_ne!(random_token(), random_token());
    }
}
