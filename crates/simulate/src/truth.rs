//! The saliency truth field: checking a given one, making a procedural one, and drawing surface
//! points in proportion to it.

use glam::{DVec3, Vec3};
use meshgaze_mesh::Mesh;
use rand::Rng;

use crate::rng::stream;
use crate::SimulateError;

/// Value added (after normalizing the hotspots to max 1, then rescaling) so that every region of
/// a procedural truth keeps some chance of being looked at.
pub const PROCEDURAL_FLOOR: f32 = 0.02;

/// A discrete distribution over faces by cumulative weights (binary search).
pub(crate) struct FaceSampler {
    cumulative: Vec<f64>,
}

impl FaceSampler {
    /// `None` when no weight is positive.
    pub(crate) fn new(weights: impl Iterator<Item = f64>) -> Option<FaceSampler> {
        let mut total = 0.0;
        let cumulative: Vec<f64> = weights
            .map(|w| {
                if w.is_finite() && w > 0.0 {
                    total += w;
                }
                total
            })
            .collect();
        (total > 0.0).then_some(FaceSampler { cumulative })
    }

    /// A face index, with probability proportional to its weight.
    pub(crate) fn draw<R: Rng>(&self, rng: &mut R) -> usize {
        let total = *self.cumulative.last().unwrap_or(&0.0);
        let x = rng.random::<f64>() * total;
        self.cumulative
            .partition_point(|&c| c <= x)
            .min(self.cumulative.len().saturating_sub(1))
    }
}

/// A uniform point in the triangle `[a, b, c]`.
pub(crate) fn point_in_triangle<R: Rng>(rng: &mut R, [a, b, c]: [Vec3; 3]) -> DVec3 {
    let s = rng.random::<f64>().sqrt();
    let r = rng.random::<f64>();
    let (a, b, c) = (a.as_dvec3(), b.as_dvec3(), c.as_dvec3());
    a * (1.0 - s) + b * (s * (1.0 - r)) + c * (s * r)
}

/// Checks a user truth field: one finite, non-negative value per vertex, not all zero.
pub(crate) fn check_truth(mesh: &Mesh, truth: &[f32]) -> Result<(), SimulateError> {
    if truth.len() != mesh.positions.len() {
        return Err(SimulateError::TruthLength {
            got: truth.len(),
            expected: mesh.positions.len(),
        });
    }
    if let Some((index, &value)) = truth
        .iter()
        .enumerate()
        .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
    {
        return Err(SimulateError::TruthValue { index, value });
    }
    if truth.iter().all(|&v| v == 0.0) {
        return Err(SimulateError::TruthAllZero);
    }
    Ok(())
}

/// Per-face target weight: mean vertex truth times face area; zero for degenerate faces.
pub(crate) fn face_weights(
    mesh: &Mesh,
    truth: &[f32],
    areas: &[f64],
    degenerate: &[bool],
) -> Vec<f64> {
    mesh.faces
        .iter()
        .enumerate()
        .map(|(f, &[a, b, c])| {
            if degenerate[f] {
                return 0.0;
            }
            let mean =
                (truth[a as usize] as f64 + truth[b as usize] as f64 + truth[c as usize] as f64)
                    / 3.0;
            mean * areas[f]
        })
        .collect()
}

/// A built-in per-vertex saliency field for meshes without one: 5 to 8 Gaussian hotspots centred
/// at area-weighted random surface points, widths 0.03 to 0.1 of the AABB diagonal (Euclidean
/// distance), amplitudes 0.5 to 1, normalized to max 1, then lifted to a floor of
/// [`PROCEDURAL_FLOOR`] so every region keeps some chance. Deterministic in `seed`.
pub fn procedural_truth(mesh: &Mesh, seed: u64) -> Vec<f32> {
    let n = mesh.positions.len();
    let diag = mesh.aabb_diagonal() as f64;
    if n == 0 {
        return Vec::new();
    }
    if !(diag.is_finite() && diag > 0.0) {
        return vec![1.0; n];
    }
    let mut rng = stream(seed, u64::MAX, 0x0074_7275_7468);
    let in_range = |f: &[u32; 3]| f.iter().all(|&i| (i as usize) < n);
    let areas: Vec<f64> = (0..mesh.faces.len())
        .map(|f| {
            if in_range(&mesh.faces[f]) {
                let [a, b, c] = mesh.triangle(f);
                0.5 * (b - a).as_dvec3().cross((c - a).as_dvec3()).length()
            } else {
                0.0
            }
        })
        .collect();
    let sampler = FaceSampler::new(areas.iter().copied());
    let count = rng.random_range(5..=8);
    let hotspots: Vec<(DVec3, f64, f64)> = (0..count)
        .map(|_| {
            let centre = match &sampler {
                Some(s) => {
                    let face = s.draw(&mut rng);
                    point_in_triangle(&mut rng, mesh.triangle(face))
                }
                None => mesh.positions[rng.random_range(0..n)].as_dvec3(),
            };
            let width = rng.random_range(0.03..=0.1) * diag;
            let amplitude = rng.random_range(0.5..=1.0);
            (centre, width, amplitude)
        })
        .collect();
    let raw: Vec<f64> = mesh
        .positions
        .iter()
        .map(|p| {
            let p = p.as_dvec3();
            hotspots
                .iter()
                .map(|&(c, w, a)| a * (-(p - c).length_squared() / (2.0 * w * w)).exp())
                .sum::<f64>()
        })
        .collect();
    let max = raw.iter().copied().fold(0.0, f64::max);
    let floor = PROCEDURAL_FLOOR as f64;
    raw.iter()
        .map(|&v| {
            let v = if max > 0.0 && v.is_finite() {
                v / max
            } else {
                0.0
            };
            (floor + (1.0 - floor) * v) as f32
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_mesh::procedural;

    #[test]
    fn procedural_truth_is_normalized_with_floor_and_seeded() {
        let m = procedural::icosphere(1.0, 3);
        let t = procedural_truth(&m, 7);
        assert_eq!(t.len(), m.positions.len());
        let max = t.iter().copied().fold(0.0f32, f32::max);
        let min = t.iter().copied().fold(f32::MAX, f32::min);
        assert!((max - 1.0).abs() < 1e-6, "{max}");
        assert!(min >= PROCEDURAL_FLOOR - 1e-6, "{min}");
        // Hotspots are local: most of the sphere is near the floor.
        let low = t.iter().filter(|&&v| v < 0.2).count();
        assert!(low > t.len() / 3, "{low} of {}", t.len());
        assert_eq!(t, procedural_truth(&m, 7));
        assert_ne!(t, procedural_truth(&m, 8));
    }

    #[test]
    fn face_sampler_follows_weights_and_skips_zeros() {
        let s = FaceSampler::new([0.0, 1.0, 0.0, 3.0].into_iter()).unwrap();
        let mut rng = stream(1, 2, 3);
        let mut counts = [0usize; 4];
        for _ in 0..40_000 {
            counts[s.draw(&mut rng)] += 1;
        }
        assert_eq!(counts[0] + counts[2], 0);
        let ratio = counts[3] as f64 / counts[1] as f64;
        assert!((ratio - 3.0).abs() < 0.2, "{ratio}");
        assert!(FaceSampler::new([0.0, 0.0].into_iter()).is_none());
    }
}
