//! The live server: sources (UDP, WebSocket, LSL) decode messages on their own threads and
//! queue them to one casting thread, which owns the [`Session`]: samples are taken in arrival
//! order, those queued together cast as one batch, and commands (status, snapshot, stop) run
//! between two batches, so a snapshot holds every sample accepted before it.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError, TryRecvError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use meshgaze_sampling::SamplingParams;

use crate::protocol::WireSample;
use crate::publish::{Published, PUBLISH_EVERY};
use crate::session::{Routes, Session, Status};
use crate::snapshot::{SnapshotWriter, Snapshots};
use crate::sources::{http, lsl, udp, Event, Events};

/// How to run a live session.
pub struct Config {
    pub params: SamplingParams,
    pub routes: Routes,
    /// The UDP socket to bind (none: no UDP source).
    pub udp: Option<SocketAddr>,
    /// The HTTP server (status, commands, WebSocket source, live viewer).
    pub http: Option<SocketAddr>,
    /// The name of an LSL stream to pull from.
    pub lsl: Option<String>,
    pub out: PathBuf,
    pub snapshot_every: Option<Duration>,
    pub writer: Box<dyn SnapshotWriter>,
}

/// A started session.
pub struct Running {
    pub udp: Option<SocketAddr>,
    pub http: Option<SocketAddr>,
    pub events: Events,
    caster: JoinHandle<Result<Status>>,
    stop: Arc<AtomicBool>,
    sources: Vec<JoinHandle<()>>,
}

/// Binds every source, opens the output folder and starts casting.
pub fn start(config: Config) -> Result<Running> {
    let Config {
        params,
        routes,
        udp,
        http,
        lsl,
        out,
        snapshot_every,
        writer,
    } = config;
    let mut snapshots = Snapshots::open(&out, writer)?;
    let (events, rx) = mpsc::channel::<Event>();
    let stop = Arc::new(AtomicBool::new(false));
    let published = Arc::new(Mutex::new(Published::default()));
    let mut sources = Vec::new();
    let udp = match udp {
        Some(addr) => {
            let (bound, handle) = udp::start(addr, events.clone(), stop.clone())?;
            sources.push(handle);
            Some(bound)
        }
        None => None,
    };
    let http = match http {
        Some(addr) => {
            let state = http::State {
                events: events.clone(),
                viewer: Arc::new(crate::publish::viewer(&routes, published.clone())),
            };
            // Not joined on exit: a graceful shutdown would wait for every open WebSocket to
            // close; the process ends with the last snapshot written.
            let (bound, _detached) = http::start(addr, state, stop.clone())?;
            Some(bound)
        }
        None => None,
    };
    if let Some(name) = lsl {
        sources.push(lsl::start(&name, events.clone(), stop.clone())?);
    }
    let mut session = Session::new(params, routes);
    let caster = std::thread::Builder::new()
        .name("meshgaze-live-cast".into())
        .spawn(move || {
            let mut last_snapshot = Instant::now();
            let mut last_publish = Instant::now();
            // An event taken from the queue while gathering a batch, handled next.
            let mut next = None;
            loop {
                match next
                    .take()
                    .unwrap_or_else(|| rx.recv_timeout(PUBLISH_EVERY))
                {
                    Ok(Event::Samples(samples, received)) => {
                        let mut batch = vec![(samples, received)];
                        next = gather(&rx, &mut batch);
                        session.accept_all(&batch);
                    }
                    Ok(Event::Malformed(why, source)) => session.reject(&why, source),
                    Ok(Event::Status(reply)) => {
                        let _ = reply.send(session.refresh_status().clone());
                    }
                    Ok(Event::Snapshot(reply)) => {
                        let r = snapshots.write(&mut session).map_err(|e| format!("{e:#}"));
                        last_snapshot = Instant::now();
                        let _ = reply.send(r);
                    }
                    Ok(Event::Stop) | Err(RecvTimeoutError::Disconnected) => break,
                    Err(RecvTimeoutError::Timeout) => {}
                }
                if last_publish.elapsed() >= PUBLISH_EVERY {
                    last_publish = Instant::now();
                    let status = session.refresh_status().clone();
                    if let Ok(mut p) = published.lock() {
                        p.publish(&session, status);
                    }
                }
                if snapshot_every.is_some_and(|every| last_snapshot.elapsed() >= every) {
                    last_snapshot = Instant::now();
                    if let Err(e) = snapshots.write(&mut session) {
                        eprintln!("warning: snapshot failed: {e:#}");
                    }
                }
            }
            snapshots.write(&mut session)?;
            Ok(session.refresh_status().clone())
        })
        .context("starting the casting thread")?;
    Ok(Running {
        udp,
        http,
        events,
        caster,
        stop,
        sources,
    })
}

/// Most samples cast as one batch: what has queued up by the time a batch starts joins it (up
/// to this many), so that under load the samples of many participants are cast in a spatial
/// order; a lone sample is cast at once.
const MAX_BATCH: usize = 512;

/// Appends the sample messages already queued to `batch`, up to [`MAX_BATCH`] samples; returns
/// the first other event met (a command, or the queue's end), to be handled after the batch.
fn gather(
    rx: &mpsc::Receiver<Event>,
    batch: &mut Vec<(Vec<WireSample>, Instant)>,
) -> Option<Result<Event, RecvTimeoutError>> {
    let mut n: usize = batch.iter().map(|(s, _)| s.len()).sum();
    while n < MAX_BATCH {
        match rx.try_recv() {
            Ok(Event::Samples(s, received)) => {
                n += s.len();
                batch.push((s, received));
            }
            Ok(other) => return Some(Ok(other)),
            Err(TryRecvError::Empty) => return None,
            Err(TryRecvError::Disconnected) => return Some(Err(RecvTimeoutError::Disconnected)),
        }
    }
    None
}

impl Running {
    /// Waits until the session stops (a stop command, Ctrl-C or SIGTERM), after its last
    /// snapshot; returns the final status.
    pub fn wait(self) -> Result<Status> {
        let status = self
            .caster
            .join()
            .map_err(|_| anyhow::anyhow!("the casting thread panicked"))?;
        self.stop.store(true, Ordering::SeqCst);
        // The UDP and LSL threads look at the stop flag at least every 0.2 s.
        for s in self.sources {
            let _ = s.join();
        }
        status
    }
}
