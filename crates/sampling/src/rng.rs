//! Per-sample random streams, so that results are bit-identical whatever the thread count.

use rand::{RngCore, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rand_xoshiro::SplitMix64;

/// SplitMix64 (Steele, Lea and Flood 2014) started at `z`, first output: a bijective mix of
/// 64 bits that derives independent stream keys from one seed.
#[inline]
pub fn mix64(z: u64) -> u64 {
    SplitMix64::seed_from_u64(z).next_u64()
}

/// The random stream of sample `index` of `subject` under `seed`.
pub fn sample_rng(seed: u64, subject: u32, index: u32) -> Pcg64Mcg {
    let key = mix64(mix64(mix64(seed) ^ subject as u64) ^ index as u64);
    Pcg64Mcg::seed_from_u64(key)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    /// The first outputs of the reference `splitmix64.c` from states 0 and 1.
    #[test]
    fn mix64_is_splitmix64() {
        assert_eq!(mix64(0), 0xe220_a839_7b1d_cdaf);
        assert_eq!(mix64(0x9e37_79b9_7f4a_7c15), 0x6e78_9e6a_a1b9_65f4);
    }

    #[test]
    fn streams_differ_by_every_key_part() {
        let draw = |s, j, i| sample_rng(s, j, i).random::<u64>();
        let a = draw(1, 2, 3);
        assert_eq!(a, draw(1, 2, 3));
        assert_ne!(a, draw(2, 2, 3));
        assert_ne!(a, draw(1, 3, 3));
        assert_ne!(a, draw(1, 2, 4));
        assert_ne!(draw(0, 1, 0), draw(0, 0, 1));
    }
}
