//! Per-sample random streams, so that results are bit-identical whatever the thread count.
//! They are derived in [`meshgaze_core::seed`] (the one place for every stream); these are its
//! functions under their sampling names, for the callers that know them here.

pub use meshgaze_core::seed::{mix64, sample_rng};
