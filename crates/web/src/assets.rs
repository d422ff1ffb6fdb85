//! The page's files, compiled into the binary from `crates/web/assets/`: nothing is fetched
//! from elsewhere at run time. Other pages built on this server (the rater study of
//! meshgaze-rating) add their own files with [`routes_with`] and share these (`gl.js`).

use axum::extract::Path;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;

/// One compiled-in file: name, content type and contents.
pub type Asset = (&'static str, &'static str, &'static str);

/// Name, content type and contents of every asset of the viewer.
const ASSETS: [Asset; 4] = [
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
];

/// The asset `name` from `extra` or else from the viewer's own, or 404: names are looked up in
/// the tables, never on disk.
pub fn response_with(extra: &[Asset], name: &str) -> Response {
    match extra.iter().chain(&ASSETS).find(|(n, _, _)| *n == name) {
        Some((_, kind, body)) => ([(header::CONTENT_TYPE, *kind)], *body).into_response(),
        None => (StatusCode::NOT_FOUND, "not found: asset\n").into_response(),
    }
}

/// The viewer's asset `name`, or 404.
pub fn response(name: &str) -> Response {
    response_with(&[], name)
}

/// `/` (the page `page`) and `/assets/{name}` over the viewer's assets: the routes every page
/// of the web side starts from.
pub fn routes<S: Clone + Send + Sync + 'static>(page: &'static str) -> Router<S> {
    routes_with(page, &[])
}

/// [`routes`] for a page with files of its own in `extra` (looked up first), which may also
/// use the viewer's (`gl.js`).
pub fn routes_with<S: Clone + Send + Sync + 'static>(
    page: &'static str,
    extra: &'static [Asset],
) -> Router<S> {
    Router::new()
        .route("/", get(move || async move { response_with(extra, page) }))
        .route(
            "/assets/{name}",
            get(move |Path(name): Path<String>| async move { response_with(extra, &name) }),
        )
}
