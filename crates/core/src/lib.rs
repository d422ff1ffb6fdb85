//! The bottom of the meshgaze crates: one of each building block that several stages share,
//! so that they agree bit for bit.
//!
//! - [`lanes`]: eight-lane `f32` arithmetic and the run-time choice of instruction set (AVX2,
//!   AVX-512), giving the same bits on every machine;
//! - [`seed`]: every random stream derived from a seed (samples, observers, metrics,
//!   resampling), the same numbers whatever the thread count;
//! - [`hash`]: the 64-bit content hash (FNV-1a) recorded in outputs and fingerprints;
//! - [`morton`]: the Morton curve (2-D and 3-D) that orders work spatially;
//! - [`process`]: the process's peak memory and CPU time, for reports.

pub mod hash;
pub mod lanes;
pub mod morton;
pub mod process;
pub mod seed;
