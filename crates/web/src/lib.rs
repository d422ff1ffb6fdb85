//! The web side of meshgaze, served by the `meshgaze` binary itself: the map viewer
//! ([`viewer`], `meshgaze view`). Its routes run over the shared [`Server`], which the rater
//! study (meshgaze-rating, `meshgaze rating serve`) reuses with its viewer endpoints and
//! [`assets`]. The page's HTML, CSS and JavaScript live in `crates/web/assets/` and are
//! compiled in, so the binary needs no network and no files at run time.

pub mod assets;
pub mod catalog;
pub mod files;
pub mod viewer;

use std::net::SocketAddr;
use std::sync::Arc;

pub use catalog::Catalog;
pub use viewer::{LiveMaps, Viewer};

/// Errors of the web side, for the CLI to print.
#[derive(Debug, thiserror::Error)]
pub enum WebError {
    #[error("{0}")]
    Input(String),
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        #[source]
        source: std::io::Error,
    },
    #[error("server: {0}")]
    Server(#[from] std::io::Error),
}

/// A server running on its own thread and runtime; dropping it shuts it down.
pub struct Server {
    addr: SocketAddr,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<Result<(), std::io::Error>>>,
}

impl Server {
    /// Binds `addr` (port 0: any free port) and serves `router` there until dropped.
    pub fn start(router: axum::Router, addr: SocketAddr) -> Result<Server, WebError> {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()?;
        let listener = runtime
            .block_on(tokio::net::TcpListener::bind(addr))
            .map_err(|source| WebError::Bind { addr, source })?;
        let addr = listener.local_addr()?;
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let thread = std::thread::spawn(move || {
            runtime.block_on(async move {
                axum::serve(listener, router)
                    .with_graceful_shutdown(async {
                        let _ = rx.await;
                    })
                    .await
            })
        });
        Ok(Server {
            addr,
            shutdown: Some(tx),
            thread: Some(thread),
        })
    }

    /// The address it listens on (with the port chosen, where 0 was asked for).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Blocks until the server stops (it stops on its own only on an I/O error).
    pub fn wait(mut self) -> Result<(), WebError> {
        match self.thread.take().map(std::thread::JoinHandle::join) {
            Some(Ok(r)) => r.map_err(WebError::Server),
            Some(Err(_)) => Err(WebError::Input("the server thread panicked".into())),
            None => Ok(()),
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Starts the viewer for `catalog` on `addr`.
pub fn start_viewer(catalog: Catalog, addr: SocketAddr) -> Result<Server, WebError> {
    Server::start(viewer::routes(Arc::new(Viewer::new(catalog))), addr)
}
