//! Gaze rays shared by the integration tests.

use glam::DVec3;
use meshgaze_gaze::{MeshRay, Ray};

/// `n` gaze rays of three interleaved subjects from an orbit of radius 3 about the origin,
/// `step` radians apart, each aimed at the origin offset by `aim(angle)`.
pub fn orbit_rays(n: u32, step: f64, aim: impl Fn(f64) -> DVec3) -> Vec<MeshRay> {
    (0..n)
        .map(|i| {
            let a = i as f64 * step;
            let origin = DVec3::new(3.0 * a.cos(), 0.5 * a.sin(), 3.0 * a.sin());
            MeshRay {
                subject: i % 3,
                index: i / 3,
                ray: Ray {
                    origin,
                    direction: (aim(a) - origin).normalize(),
                },
            }
        })
        .collect()
}
