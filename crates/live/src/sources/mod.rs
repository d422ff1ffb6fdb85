//! The sources of a live session (UDP, WebSocket over HTTP, LSL): each decodes messages on a
//! thread of its own and queues what it decoded as [`Event`]s to the casting thread; the event
//! type lives here, beside its senders, so no source depends on the server that starts it.

use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Instant;

use crate::protocol::{Malformed, WireSample};
use crate::session::Status;

pub mod http;
pub mod lsl;
pub mod udp;

/// What the casting thread is sent.
pub enum Event {
    /// Samples decoded from one message, with the time it was received.
    Samples(Vec<WireSample>, Instant),
    /// A dropped message and its source.
    Malformed(Malformed, &'static str),
    Status(tokio::sync::oneshot::Sender<Status>),
    Snapshot(tokio::sync::oneshot::Sender<Result<PathBuf, String>>),
    Stop,
}

/// The queue into the casting thread.
pub type Events = mpsc::Sender<Event>;
