//! The HTTP side of the live server: `GET /status`, `POST /snapshot`, `POST /stop`, the
//! WebSocket source `GET /ws` (text messages are CSV rows, binary ones binary records; a CSV
//! header per connection), and the viewer of meshgaze-web at `/` over the live maps.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};

use crate::protocol::{Malformed, Peer, MAX_MESSAGE};
use crate::sources::{Event, Events};

/// What the handlers share.
#[derive(Clone)]
pub struct State {
    pub events: Events,
    /// The viewer's page and API (meshgaze-web), over the session's live maps.
    pub viewer: Arc<meshgaze_web::Viewer>,
}

/// Binds `addr` and serves on a runtime of its own (one thread) until `stop`, which Ctrl-C and
/// SIGTERM also set (after asking the session to stop).
pub fn start(
    addr: SocketAddr,
    state: State,
    stop: Arc<AtomicBool>,
) -> Result<(SocketAddr, JoinHandle<()>)> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the HTTP runtime")?;
    let listener = runtime
        .block_on(tokio::net::TcpListener::bind(addr))
        .with_context(|| format!("binding {addr}"))?;
    let bound = listener.local_addr()?;
    let events = state.events.clone();
    let app = router(state);
    let handle = std::thread::Builder::new()
        .name("meshgaze-live-http".into())
        .spawn(move || {
            runtime.block_on(async move {
                let shutdown = async move {
                    while !stop.load(Ordering::Relaxed) {
                        tokio::time::sleep(Duration::from_millis(100)).await;
                    }
                };
                let signals = async move {
                    wait_for_signal().await;
                    let _ = events.send(Event::Stop);
                };
                tokio::spawn(signals);
                let _ = axum::serve(listener, app)
                    .with_graceful_shutdown(shutdown)
                    .await;
            })
        })?;
    Ok((bound, handle))
}

/// Ctrl-C or SIGTERM.
async fn wait_for_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {}
                    _ = term.recv() => {}
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

/// The routes of the live server.
pub fn router(state: State) -> Router {
    meshgaze_web::viewer::routes(state.viewer.clone()).merge(router_of_commands(state))
}

/// The commands and the WebSocket source.
fn router_of_commands(state: State) -> Router {
    Router::new()
        .route("/status", get(status))
        .route("/snapshot", post(snapshot))
        .route("/stop", post(stop))
        .route("/ws", get(ws))
        .with_state(state)
}

/// A reply from the casting thread, or 503 when it has stopped.
async fn ask<T>(
    state: &State,
    make: impl FnOnce(tokio::sync::oneshot::Sender<T>) -> Event,
) -> Result<T, Response> {
    let (tx, rx) = tokio::sync::oneshot::channel();
    let gone = || (StatusCode::SERVICE_UNAVAILABLE, "the session has stopped").into_response();
    state.events.send(make(tx)).map_err(|_| gone())?;
    rx.await.map_err(|_| gone())
}

async fn status(axum::extract::State(state): axum::extract::State<State>) -> Response {
    match ask(&state, Event::Status).await {
        Ok(s) => Json(s).into_response(),
        Err(r) => r,
    }
}

async fn snapshot(axum::extract::State(state): axum::extract::State<State>) -> Response {
    match ask(&state, Event::Snapshot).await {
        Ok(Ok(path)) => Json(serde_json::json!({ "snapshot": path })).into_response(),
        Ok(Err(e)) => (StatusCode::INTERNAL_SERVER_ERROR, e).into_response(),
        Err(r) => r,
    }
}

async fn stop(axum::extract::State(state): axum::extract::State<State>) -> Response {
    match state.events.send(Event::Stop) {
        Ok(()) => (StatusCode::OK, "stopping").into_response(),
        Err(_) => (StatusCode::SERVICE_UNAVAILABLE, "the session has stopped").into_response(),
    }
}

async fn ws(
    upgrade: WebSocketUpgrade,
    axum::extract::State(state): axum::extract::State<State>,
) -> Response {
    // Larger messages than the protocol allows still arrive, to be counted and dropped.
    upgrade
        .max_message_size(4 * MAX_MESSAGE)
        .on_upgrade(move |socket| receive(socket, state.events))
}

/// One WebSocket connection: every message decoded and queued; a connection that breaks off
/// (a half frame, a dropped client) is counted and loses nothing received before.
async fn receive(mut socket: WebSocket, events: Events) {
    let mut peer = Peer::default();
    while let Some(msg) = socket.recv().await {
        let received = Instant::now();
        let bytes: &[u8] = match &msg {
            Ok(Message::Text(t)) => t.as_str().as_bytes(),
            Ok(Message::Binary(b)) => b,
            Ok(Message::Close(_)) => break,
            Ok(_) => continue,
            Err(e) => {
                let why = if e.to_string().contains("too long") || e.to_string().contains("size") {
                    Malformed::Oversized(4 * MAX_MESSAGE)
                } else {
                    Malformed::Connection(e.to_string())
                };
                let _ = events.send(Event::Malformed(why, "websocket"));
                break;
            }
        };
        let event = match peer.decode(bytes) {
            Ok(samples) if samples.is_empty() => continue,
            Ok(samples) => Event::Samples(samples, received),
            Err(why) => Event::Malformed(why, "websocket"),
        };
        if events.send(event).is_err() {
            break;
        }
    }
}
