//! Per-sample random streams, so that results are bit-identical whatever the thread count.

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;

/// SplitMix64 finalizer: a bijective mix of 64 bits.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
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
