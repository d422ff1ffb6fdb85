//! The page's files, compiled into the binary from `crates/web/assets/`: nothing is fetched
//! from elsewhere at run time.

use axum::extract::Path;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;

/// Name, content type and contents of every asset.
const ASSETS: [(&str, &str, &str); 7] = [
    (
        "index.html",
        "text/html; charset=utf-8",
        include_str!("../assets/index.html"),
    ),
    (
        "viewer.css",
        "text/css; charset=utf-8",
        include_str!("../assets/viewer.css"),
    ),
    (
        "viewer.js",
        "text/javascript; charset=utf-8",
        include_str!("../assets/viewer.js"),
    ),
    (
        "gl.js",
        "text/javascript; charset=utf-8",
        include_str!("../assets/gl.js"),
    ),
    (
        "study.html",
        "text/html; charset=utf-8",
        include_str!("../assets/study.html"),
    ),
    (
        "study.css",
        "text/css; charset=utf-8",
        include_str!("../assets/study.css"),
    ),
    (
        "study.js",
        "text/javascript; charset=utf-8",
        include_str!("../assets/study.js"),
    ),
];

/// The asset `name`, or 404: names are looked up in the table, never on disk.
pub fn response(name: &str) -> Response {
    match ASSETS.iter().find(|(n, _, _)| *n == name) {
        Some((_, kind, body)) => ([(header::CONTENT_TYPE, *kind)], *body).into_response(),
        None => (StatusCode::NOT_FOUND, "not found: asset\n").into_response(),
    }
}

/// `/` (the page `page`) and `/assets/{name}`: the routes every page of the web side starts from.
pub fn routes<S: Clone + Send + Sync + 'static>(page: &'static str) -> Router<S> {
    Router::new()
        .route("/", get(move || async move { response(page) }))
        .route(
            "/assets/{name}",
            get(|Path(name): Path<String>| async move { response(&name) }),
        )
}
