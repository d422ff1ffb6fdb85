//! The UDP source: one message per datagram (a binary record or CSV rows), a CSV header per
//! sender address.

use std::collections::HashMap;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

use crate::protocol::{Peer, MAX_MESSAGE};
use crate::sources::{Event, Events};

/// How often a blocked receive looks at the stop flag.
const POLL: Duration = Duration::from_millis(100);
/// The kernel's receive buffer asked for, so bursts queue rather than drop.
const RECV_BUFFER: usize = 8 << 20;

/// Binds `addr` and receives on a thread of its own until `stop`; returns the bound address.
pub fn start(
    addr: SocketAddr,
    events: Events,
    stop: Arc<AtomicBool>,
) -> Result<(SocketAddr, JoinHandle<()>)> {
    let socket = UdpSocket::bind(addr).with_context(|| format!("binding UDP {addr}"))?;
    socket.set_read_timeout(Some(POLL))?;
    set_recv_buffer(&socket);
    let bound = socket.local_addr()?;
    let handle = std::thread::Builder::new()
        .name("meshgaze-live-udp".into())
        .spawn(move || receive(socket, events, stop))?;
    Ok((bound, handle))
}

/// Asks for a larger receive buffer (best effort: the kernel caps it at `rmem_max`).
fn set_recv_buffer(socket: &UdpSocket) {
    let _ = socket2::SockRef::from(socket).set_recv_buffer_size(RECV_BUFFER);
}

fn receive(socket: UdpSocket, events: Events, stop: Arc<AtomicBool>) {
    // One byte over the largest message, to tell an oversized datagram from a full one.
    let mut buf = vec![0u8; 65536];
    let mut peers: HashMap<SocketAddr, Peer> = HashMap::new();
    while !stop.load(Ordering::Relaxed) {
        let (n, from) = match socket.recv_from(&mut buf) {
            Ok(r) => r,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                continue
            }
            Err(_) => continue,
        };
        let received = Instant::now();
        let msg = &buf[..n];
        let event = if n > MAX_MESSAGE {
            Event::Malformed(crate::protocol::Malformed::Oversized(n), "udp")
        } else {
            match peers.entry(from).or_default().decode(msg) {
                Ok(samples) if samples.is_empty() => continue,
                Ok(samples) => Event::Samples(samples, received),
                Err(why) => Event::Malformed(why, "udp"),
            }
        };
        if events.send(event).is_err() {
            return;
        }
    }
}
