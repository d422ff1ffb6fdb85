//! Seeded random streams: one independent PCG stream per (seed, observer, purpose), so the
//! output does not depend on the order or number of threads that run observers.

use rand_pcg::Pcg64Mcg;

pub(crate) use meshgaze_sampling::rng::mix64 as splitmix64;

/// The random stream for `purpose` of observer `observer` under `seed`.
pub(crate) fn stream(seed: u64, observer: u64, purpose: u64) -> Pcg64Mcg {
    let hi = splitmix64(seed ^ splitmix64(observer ^ splitmix64(purpose)));
    let lo = splitmix64(hi ^ 0xD1B5_4A32_D192_ED03);
    Pcg64Mcg::new(((hi as u128) << 64) | lo as u128)
}
