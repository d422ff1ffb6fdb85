//! Eq. 5: the grazing-angle filter.

use glam::DVec3;

/// Keeps a hit on a face with unit normal `normal` by a ray of unit direction `direction` if
/// `n_f . (-d) > threshold` (Eq. 5): rays at grazing incidence and back faces are dropped. With
/// `two_sided`, `|n_f . d| > threshold` is tested instead. Degenerate faces (zero normal) fail.
#[inline]
pub fn keep_hit(normal: DVec3, direction: DVec3, threshold: f64, two_sided: bool) -> bool {
    let c = -normal.dot(direction);
    let c = if two_sided { c.abs() } else { c };
    c > threshold
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ray at `incidence_deg` from the normal of a face facing +z.
    fn ray_at(incidence_deg: f64) -> DVec3 {
        let a = incidence_deg.to_radians();
        DVec3::new(a.sin(), 0.0, -a.cos())
    }

    #[test]
    fn eighty_kept_eighty_six_dropped_back_face_dropped() {
        let n = DVec3::Z;
        assert!(keep_hit(n, ray_at(0.0), 0.1, false));
        assert!(keep_hit(n, ray_at(80.0), 0.1, false));
        assert!(!keep_hit(n, ray_at(86.0), 0.1, false));
        // Threshold 0.1 is incidence acos(0.1) = 84.26 deg.
        assert!(keep_hit(n, ray_at(84.2), 0.1, false));
        assert!(!keep_hit(n, ray_at(84.3), 0.1, false));
        // Back face: the ray travels along the normal.
        assert!(!keep_hit(n, -ray_at(10.0), 0.1, false));
        assert!(keep_hit(n, -ray_at(10.0), 0.1, true));
        assert!(!keep_hit(n, -ray_at(86.0), 0.1, true));
        assert!(!keep_hit(DVec3::ZERO, ray_at(0.0), 0.1, true));
    }
}
