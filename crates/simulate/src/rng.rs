//! Seeded random streams: one independent PCG stream per (seed, observer, purpose), so the
//! output does not depend on the order or number of threads that run observers.

use rand_pcg::Pcg64Mcg;

/// SplitMix64's output function: a strong 64-bit mix, used to decorrelate nearby seeds.
pub(crate) fn splitmix64(z: u64) -> u64 {
    let mut x = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// The random stream for `purpose` of observer `observer` under `seed`.
pub(crate) fn stream(seed: u64, observer: u64, purpose: u64) -> Pcg64Mcg {
    let hi = splitmix64(seed ^ splitmix64(observer ^ splitmix64(purpose)));
    let lo = splitmix64(hi ^ 0xD1B5_4A32_D192_ED03);
    Pcg64Mcg::new(((hi as u128) << 64) | lo as u128)
}
