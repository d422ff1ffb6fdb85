//! Live acquisition: gaze samples received as they are recorded (UDP, WebSocket, LSL), cast on
//! arrival (those that queue up while the caster is busy as one batch, in a spatial order) by
//! the per-sample step of `meshgaze sample` ([`meshgaze_sampling::RunningHits`]), with the
//! same seeded streams, so a streamed recording gives the hits `sample` gives on the file;
//! atomic snapshots hold the recording and the files of `sample`.

pub mod protocol;
pub mod publish;
pub mod server;
pub mod session;
pub mod snapshot;
pub mod sources;
pub mod stimuli;

pub use protocol::{encode_binary, wire_samples, Malformed, Peer, WireSample};
pub use server::{start, Config, Running};
pub use session::{Part, Routes, Session, Status, StimulusMesh};
pub use snapshot::{SnapshotWriter, Snapshots};
