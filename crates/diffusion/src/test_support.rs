//! Shared helpers of the unit tests.

use glam::Vec3;
use meshgaze_mesh::Mesh;
use rand::{RngCore, SeedableRng};

/// Small deterministic generator for test inputs: SplitMix64 (Steele, Lea and Flood 2014),
/// as every seeded stream of the project.
pub(crate) struct Rng(rand_xoshiro::SplitMix64);

impl Rng {
    pub(crate) fn new(seed: u64) -> Rng {
        Rng(rand_xoshiro::SplitMix64::seed_from_u64(seed))
    }

    pub(crate) fn next(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in `0..n` (up to a bias of `n / 2^64`).
    pub(crate) fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// The face whose centroid is nearest to `p`.
pub(crate) fn nearest_face(mesh: &Mesh, p: Vec3) -> usize {
    let c = mesh.face_centroids();
    (0..c.len())
        .min_by(|&a, &b| c[a].distance(p).total_cmp(&c[b].distance(p)))
        .unwrap_or(0)
}

/// The largest `|a_i - b_i|`.
pub(crate) fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}
