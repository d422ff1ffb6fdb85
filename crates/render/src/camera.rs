//! The camera: a pinhole on a circle around the mesh's up axis, looking at the centre of its
//! bounding sphere from a small elevation, far enough away that the whole sphere is in view.

use glam::Vec3;
use meshgaze_gaze::UpAxis;

/// A sphere that holds every vertex: the AABB centre and the largest distance from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundingSphere {
    pub center: Vec3,
    pub radius: f32,
}

impl BoundingSphere {
    /// The sphere around `positions`; radius 1 when they are all one point (or there are none),
    /// so that a camera can still be placed.
    pub fn of(positions: &[Vec3]) -> BoundingSphere {
        let (lo, hi) = positions.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        );
        let center = if positions.is_empty() {
            Vec3::ZERO
        } else {
            (lo + hi) * 0.5
        };
        let radius = positions
            .iter()
            .map(|p| p.distance_squared(center))
            .fold(0.0f32, f32::max)
            .sqrt();
        BoundingSphere {
            center,
            radius: if radius > 0.0 && radius.is_finite() {
                radius
            } else {
                1.0
            },
        }
    }
}

/// The mesh-frame axes of the orbit: `(up, front, right)`. View 0 looks from `front` towards the
/// centre and sees `right` on the right of the image: `+z` for a y-up mesh and `-y` for a z-up
/// one, the side a viewer faces when the mesh is shown upright in a y-up world (see
/// `meshgaze_gaze::Scene`), with `+x` to the right in both.
pub fn orbit_axes(up: UpAxis) -> (Vec3, Vec3, Vec3) {
    match up {
        UpAxis::Y => (Vec3::Y, Vec3::Z, Vec3::X),
        UpAxis::Z => (Vec3::Z, Vec3::NEG_Y, Vec3::X),
    }
}

/// A pinhole camera. Image coordinates are in pixels, `x` to the right and `y` down, with pixel
/// `(i, j)` covering `[i, i + 1] x [j, j + 1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    /// Unit vectors of the camera frame in mesh coordinates.
    pub right: Vec3,
    pub up: Vec3,
    pub forward: Vec3,
    /// Pixels per unit of `x / depth` on the image plane.
    pub focal: f32,
    pub width: u32,
    pub height: u32,
}

/// Where a camera of the orbit sits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Orbit {
    pub up: UpAxis,
    /// Degrees about the up axis from the front (right-handed: counter-clockwise seen from
    /// above, so 90 looks from `+x`).
    pub azimuth_deg: f32,
    /// Degrees above the equator (negative: from below).
    pub elevation_deg: f32,
    /// Full field of view across the shorter image side, degrees.
    pub fov_deg: f32,
}

/// Distance of the eye from the sphere's silhouette edge to the image border, as a factor on
/// the distance at which the sphere would touch the border: 5% of room.
const MARGIN: f32 = 1.05;

impl Camera {
    /// The camera of `orbit` framing `sphere` in a `width x height` image.
    pub fn orbit(sphere: BoundingSphere, orbit: Orbit, width: u32, height: u32) -> Camera {
        let (up_axis, front, right0) = orbit_axes(orbit.up);
        let (az, el) = (
            orbit.azimuth_deg.to_radians(),
            orbit.elevation_deg.to_radians(),
        );
        let dir = (front * az.cos() + right0 * az.sin()) * el.cos() + up_axis * el.sin();
        let half = (orbit.fov_deg.to_radians() * 0.5).clamp(1e-3, 1.5);
        let distance = sphere.radius / half.sin() * MARGIN;
        let eye = sphere.center + dir * distance;
        let forward = -dir;
        let right = forward.cross(up_axis).normalize_or(right0);
        let up = right.cross(forward);
        Camera {
            eye,
            right,
            up,
            forward,
            focal: 0.5 * width.min(height) as f32 / half.tan(),
            width,
            height,
        }
    }

    /// Image position (pixels) and depth along `forward` of `p`. Every vertex of the framed
    /// mesh has a depth of at least the eye's distance minus the radius, so it is never behind
    /// the eye.
    #[inline]
    pub fn project(&self, p: Vec3) -> (f32, f32, f32) {
        let d = p - self.eye;
        let z = d.dot(self.forward);
        let inv = 1.0 / z;
        (
            0.5 * self.width as f32 + d.dot(self.right) * self.focal * inv,
            0.5 * self.height as f32 - d.dot(self.up) * self.focal * inv,
            z,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam(up: UpAxis, azimuth_deg: f32, elevation_deg: f32) -> Camera {
        Camera::orbit(
            BoundingSphere {
                center: Vec3::ZERO,
                radius: 1.0,
            },
            Orbit {
                up,
                azimuth_deg,
                elevation_deg,
                fov_deg: 30.0,
            },
            100,
            100,
        )
    }

    #[test]
    fn front_view_sees_plus_x_on_the_right_and_up_at_the_top() {
        for up in [UpAxis::Y, UpAxis::Z] {
            let c = cam(up, 0.0, 0.0);
            let (u, _, _) = orbit_axes(up);
            let (x, y, _) = c.project(Vec3::new(0.5, 0.0, 0.0));
            assert!(x > 50.0 && (y - 50.0).abs() < 1e-3, "{up:?}: {x} {y}");
            let (x, y, _) = c.project(u * 0.5);
            assert!(y < 50.0 && (x - 50.0).abs() < 1e-3, "{up:?}: {x} {y}");
        }
        // y up: view 0 is from +z; z up: from -y.
        assert!(cam(UpAxis::Y, 0.0, 0.0).eye.z > 3.0);
        assert!(cam(UpAxis::Z, 0.0, 0.0).eye.y < -3.0);
    }

    #[test]
    fn azimuth_turns_right_handed_and_elevation_raises_the_eye() {
        let c = cam(UpAxis::Y, 90.0, 0.0);
        assert!(c.eye.x > 3.0 && c.eye.z.abs() < 1e-4, "{:?}", c.eye);
        let c = cam(UpAxis::Y, 0.0, 20.0);
        let dir = c.eye.normalize();
        assert!((dir.y - 20f32.to_radians().sin()).abs() < 1e-5);
        // The centre still projects to the image centre.
        let (x, y, z) = c.project(Vec3::ZERO);
        assert!((x - 50.0).abs() < 1e-3 && (y - 50.0).abs() < 1e-3 && z > 0.0);
    }

    #[test]
    fn the_whole_sphere_is_in_view() {
        let c = cam(UpAxis::Y, 33.0, 20.0);
        for i in 0..500 {
            // Points on the unit sphere (golden spiral).
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / 500.0;
            let a = i as f32 * 2.399_963;
            let r = (1.0 - z * z).sqrt();
            let (x, y, d) = c.project(Vec3::new(r * a.cos(), r * a.sin(), z));
            assert!(d > 0.0);
            assert!(
                (1.0..99.0).contains(&x) && (1.0..99.0).contains(&y),
                "{x} {y}"
            );
        }
    }

    #[test]
    fn bounding_sphere_holds_every_point() {
        let pts = [Vec3::new(1.0, 2.0, 3.0), Vec3::new(-1.0, 0.0, 3.0)];
        let s = BoundingSphere::of(&pts);
        assert_eq!(s.center, Vec3::new(0.0, 1.0, 3.0));
        assert!((s.radius - 2f32.sqrt()).abs() < 1e-6);
        assert_eq!(BoundingSphere::of(&[Vec3::ONE]).radius, 1.0);
    }
}
