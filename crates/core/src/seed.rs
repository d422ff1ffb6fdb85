//! Every random stream derived from a seed: each sample, observer, metric and resample draws
//! from its own stream, keyed by what it is, so results are bit-identical whatever the thread
//! count or the order of the work.
//!
//! Keys are chains of SplitMix64 ([`key`]). Three derivations from a key are kept, each with
//! the exact values it had when it lived in its crate (changing one would change outputs):
//! [`stream`] (the simulator's and the metrics' streams), [`sample_rng`] (sampling's
//! per-sample stream, a 64-bit seed expanded by PCG32) and [`resample_stream`] /
//! [`shuffle_rng`] (the study's resampling and the web study's trials, on another generator).

use rand::{RngCore, SeedableRng};
use rand_xoshiro::SplitMix64;

/// The generator of the sampling, simulator and metrics streams (PCG 128-bit MCG, XSL RR
/// output).
pub type StreamRng = rand_pcg::Pcg64Mcg;

/// The generator of the study's participant resampling and the web study's trials (PCG
/// 128-bit LCG, XSL RR output): not [`StreamRng`], because switching would change their draws.
pub type ShuffleRng = rand_pcg::Pcg64;

/// SplitMix64 (Steele, Lea and Flood 2014) started at `z`, first output: a bijective mix of
/// 64 bits that derives independent stream keys from one seed.
#[inline]
pub fn mix64(z: u64) -> u64 {
    SplitMix64::seed_from_u64(z).next_u64()
}

/// The key of `parts`: `mix64(p0 ^ mix64(p1 ^ ... mix64(pn)))` (0 for none), so that every
/// part changes it.
pub fn key(parts: &[u64]) -> u64 {
    parts.iter().rev().fold(0, |k, &p| mix64(p ^ k))
}

/// The stream keyed by `parts`: its 128-bit state is the key and the key's [`mix64`] after a
/// constant. The simulator's streams are `stream(&[seed, observer, purpose])` and the metrics'
/// `stream(&[seed, purpose])`; kept exactly (they decide simulated recordings and scores).
pub fn stream(parts: &[u64]) -> StreamRng {
    let hi = key(parts);
    let lo = mix64(hi ^ 0xd1b5_4a32_d192_ed03);
    StreamRng::new(((hi as u128) << 64) | lo as u128)
}

/// Sampling's per-sample stream: sample `index` of `subject` under `seed`, seeded from the
/// 64-bit key `mix64(mix64(mix64(seed) ^ subject) ^ index)`. Kept exactly, and apart from
/// [`stream`]: it decides every ray of View Cone Sampling, hence every hit count.
pub fn sample_rng(seed: u64, subject: u32, index: u32) -> StreamRng {
    StreamRng::seed_from_u64(key(&[index as u64, subject as u64, seed]))
}

/// The study's resampling stream for (`seed`, `stream`, `index`) (split halves, bootstrap
/// samples, subsets): [`shuffle_rng`] of their [`key`]. Kept exactly (it decides the tables).
pub fn resample_stream(seed: u64, stream: u64, index: u64) -> ShuffleRng {
    shuffle_rng(key(&[seed, stream, index]))
}

/// The [`ShuffleRng`] seeded from 64 bits (`Pcg64::seed_from_u64`), as the web study's trials
/// draw their order.
pub fn shuffle_rng(seed: u64) -> ShuffleRng {
    ShuffleRng::seed_from_u64(seed)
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
        let draw = |parts: &[u64]| stream(parts).random::<u64>();
        assert_eq!(draw(&[3, 2]), draw(&[3, 2]));
        assert_ne!(draw(&[3, 2]), draw(&[4, 2]));
        assert_ne!(draw(&[3, 2]), draw(&[3, 3]));
    }

    /// The first draws of each stream as the code they replace gave them (sampling's
    /// `sample_rng`, the simulator's and the metrics' `stream`, the study's `stream`).
    #[test]
    fn streams_keep_their_values() {
        let first = |mut r: StreamRng| r.random::<u64>();
        assert_eq!(first(sample_rng(1, 2, 3)), 0x453a_63db_a7d1_27b7);
        assert_eq!(first(sample_rng(0, 0, 0)), 0x22d6_9f51_4daa_6df9);
        assert_eq!(first(stream(&[1, 2, 3])), 0x61e1_5d13_bbc3_150f);
        assert_eq!(
            first(stream(&[7, u64::MAX, 0x0074_7275_7468])),
            0xd3ba_a7d9_32dc_a93e
        );
        // The metrics' AUC-Borji stream under seed 3.
        assert_eq!(first(stream(&[3, 2])), 0x5e4e_0abb_9e1e_c700);
        assert_eq!(
            resample_stream(7, 1, 2).random::<u64>(),
            0x1dcc_a7e3_361d_a33c
        );
        assert_eq!(shuffle_rng(42).random::<u64>(), 0x39fc_b970_a300_1809);
        assert_eq!(key(&[]), 0);
        assert_eq!(key(&[5]), mix64(5));
    }
}
