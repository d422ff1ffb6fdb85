//! Seeded random streams: one independent PCG stream per (seed, observer, purpose), so the
//! output does not depend on the order or number of threads that run observers. Derived in
//! [`meshgaze_core::seed`], the one place for every stream.

use meshgaze_core::seed::StreamRng;

/// The random stream for `purpose` of observer `observer` under `seed`
/// ([`meshgaze_core::seed::stream`] of the three).
pub(crate) fn stream(seed: u64, observer: u64, purpose: u64) -> StreamRng {
    meshgaze_core::seed::stream(&[seed, observer, purpose])
}
