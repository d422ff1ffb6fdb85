//! Shared helpers of the unit tests.

use glam::Vec3;
use meshgaze_mesh::Mesh;

/// Small deterministic generator (SplitMix64, Steele, Lea and Flood 2014) for test inputs.
pub(crate) struct Rng(pub(crate) u64);

impl Rng {
    pub(crate) fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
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
