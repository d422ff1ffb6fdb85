//! The rater study of meshgaze (`meshgaze rating`): human raters compare two methods' saliency
//! maps against a reference in the browser, double-blind. `rating init` builds the trial set
//! from output folders ([`init`], [`config`]), `rating serve` runs the double-stimulus protocol
//! ([`server`], [`trials`]) and stores every answer at once in SQLite ([`db`]); `rating report`
//! computes the statistics of the answers ([`report`]).
//!
//! The server is built on meshgaze-web: its [`Server`], its compiled-in assets (the study page
//! adds its own three files to them, `crates/rating/assets/`) and the viewer's mesh and map
//! endpoints, so geometry and maps reach the page exactly as they reach the viewer.

pub mod config;
pub mod db;
pub mod init;
pub mod report;
pub mod server;
pub mod trials;

mod assets;

pub use meshgaze_web::{Server, WebError};
