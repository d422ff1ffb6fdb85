//! The paper's subjective study: `study init` builds the trial set from output folders
//! ([`init`], [`config`]), `study serve` runs the double-blind double-stimulus protocol
//! ([`server`], [`trials`]) and stores every answer at once in SQLite ([`db`]); `study report`
//! computes the statistics of the answers ([`report`]).

pub mod config;
pub mod db;
pub mod init;
pub mod report;
pub mod server;
pub mod trials;
