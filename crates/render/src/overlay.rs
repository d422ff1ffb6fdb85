//! Points and line segments drawn over a shaded mesh, for pictures of a set-up (where the eyes
//! are, where their rays go and land): the camera frames the mesh and the marks together, and
//! each mark is hidden where the mesh is in front of it (the visibility buffer's depth).

use glam::Vec3;
use image::{Rgb, RgbImage};
use meshgaze_mesh::Mesh;

use crate::camera::{BoundingSphere, Camera, Orbit};
use crate::raster::{self, Geometry, Palette, Values, VisBuffer};
use crate::{Colormap, RenderError, RenderParams, Renderer};

/// What to draw over the mesh, in the mesh's coordinates, with 0-255 RGB colours.
#[derive(Debug, Clone, Copy, Default)]
pub struct Overlay<'a> {
    /// Points, drawn as squares of `point_px` pixels.
    pub points: &'a [(Vec3, [u8; 3])],
    /// Segments, one pixel wide.
    pub segments: &'a [(Vec3, Vec3, [u8; 3])],
    /// Side of a point's square in pixels.
    pub point_px: u32,
}

/// Relative slack of the depth test, so that a point on the surface is not hidden by the
/// surface itself.
const DEPTH_SLACK: f32 = 1e-3;

/// Grey level of the mesh in overlay views.
const MESH_GREY: f32 = 0.8;

/// `params.views` views of `mesh` in plain grey with `overlay` drawn over it, side by side in
/// one image (`views * size` by `size` pixels). The cameras orbit `params.up` like the map
/// views but frame the mesh and every mark.
pub fn render_overlay(
    mesh: &Mesh,
    overlay: &Overlay,
    params: &RenderParams,
) -> Result<RgbImage, RenderError> {
    params.check()?;
    Renderer::new(mesh)?;
    let mut all: Vec<Vec3> = mesh.positions.clone();
    all.extend(overlay.points.iter().map(|p| p.0));
    all.extend(overlay.segments.iter().flat_map(|s| [s.0, s.1]));
    if let Some(p) = all.iter().find(|p| !p.is_finite()) {
        return Err(RenderError::Mesh(format!(
            "an overlay mark is not finite: {p}"
        )));
    }
    let sphere = BoundingSphere::of(&all);
    let geometry = Geometry::new(mesh);
    let ss = params.supersample;
    let grey = Values::Face(vec![MESH_GREY; mesh.faces.len()]);
    let palette = Palette::new(Colormap::Gray, 1.0);
    let mut canvas = RgbImage::from_pixel(
        params.size * params.views,
        params.size,
        Rgb(params.background),
    );
    for view in 0..params.views {
        let orbit = Orbit {
            up: params.up,
            azimuth_deg: params.azimuth_of(view),
            elevation_deg: params.elevation_deg,
            fov_deg: params.fov_deg,
        };
        let side = params.size * ss;
        let camera = Camera::orbit(sphere, orbit, side, side);
        let vis = raster::rasterize(&geometry, &camera);
        let mut image =
            raster::resolve(&vis, mesh, &grey, &palette, params.background, ss as usize);
        let marks = Marks {
            camera: &camera,
            vis: &vis,
            ss: ss as f32,
        };
        for &(a, b, c) in overlay.segments {
            marks.segment(&mut image, a, b, c);
        }
        for &(p, c) in overlay.points {
            marks.point(&mut image, p, overlay.point_px.max(1), c);
        }
        image::imageops::replace(&mut canvas, &image, (view * params.size) as i64, 0);
    }
    Ok(canvas)
}

/// Draws marks seen by `camera` (of the supersampled buffer `vis`) into the resolved image.
struct Marks<'a> {
    camera: &'a Camera,
    vis: &'a VisBuffer,
    ss: f32,
}

impl Marks<'_> {
    /// Whether a mark at supersampled pixel `(x, y)` with inverse depth `inv_z` is in front of
    /// the mesh there.
    fn visible(&self, x: f32, y: f32, inv_z: f32) -> bool {
        let (xi, yi) = (x as usize, y as usize);
        if x < 0.0 || y < 0.0 || xi >= self.vis.width || yi >= self.vis.height {
            return false;
        }
        inv_z * (1.0 + DEPTH_SLACK) >= self.vis.inv_depth(xi, yi)
    }

    fn plot(&self, image: &mut RgbImage, x: f32, y: f32, c: [u8; 3]) {
        let (px, py) = ((x / self.ss) as u32, (y / self.ss) as u32);
        if px < image.width() && py < image.height() {
            image.put_pixel(px, py, Rgb(c));
        }
    }

    /// A segment, stepped one output pixel at a time; 1/z is linear in the image, so the depth
    /// test is exact along it.
    fn segment(&self, image: &mut RgbImage, a: Vec3, b: Vec3, c: [u8; 3]) {
        let (ax, ay, az) = self.camera.project(a);
        let (bx, by, bz) = self.camera.project(b);
        if az <= 0.0 || bz <= 0.0 {
            return;
        }
        let steps = ((bx - ax).abs().max((by - ay).abs()) / self.ss)
            .ceil()
            .max(1.0);
        let n = steps.min(1e5) as u32;
        for k in 0..=n {
            let s = k as f32 / n as f32;
            let (x, y) = (ax + (bx - ax) * s, ay + (by - ay) * s);
            let inv_z = (1.0 - s) / az + s / bz;
            if self.visible(x, y, inv_z) {
                self.plot(image, x, y, c);
            }
        }
    }

    /// A point as a square of `px` output pixels, shown when its centre is visible.
    fn point(&self, image: &mut RgbImage, p: Vec3, px: u32, c: [u8; 3]) {
        let (x, y, z) = self.camera.project(p);
        if z <= 0.0 || !self.visible(x, y, 1.0 / z) {
            return;
        }
        let half = px as f32 * 0.5 * self.ss;
        for dy in 0..px {
            for dx in 0..px {
                let (qx, qy) = (
                    x - half + (dx as f32 + 0.5) * self.ss,
                    y - half + (dy as f32 + 0.5) * self.ss,
                );
                if qx >= 0.0 && qy >= 0.0 {
                    self.plot(image, qx, qy, c);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_gaze::UpAxis;
    use meshgaze_mesh::procedural;

    fn params(views: u32) -> RenderParams {
        RenderParams {
            views,
            size: 128,
            elevation_deg: 0.0,
            up: UpAxis::Y,
            background: [255, 255, 255],
            ..RenderParams::default()
        }
    }

    fn count(image: &RgbImage, c: [u8; 3]) -> usize {
        image.pixels().filter(|p| p.0 == c).count()
    }

    #[test]
    fn marks_behind_the_mesh_are_hidden_and_marks_in_front_shown() {
        // A unit sphere at the origin; view 0 looks from +z (y up). A red point in front of
        // it at z = 2 and a blue one behind it at z = -2, both on the axis.
        let mesh = procedural::icosphere(1.0, 3);
        let (red, blue) = ([255, 0, 0], [0, 0, 255]);
        let points = [
            (Vec3::new(0.0, 0.0, 2.0), red),
            (Vec3::new(0.0, 0.0, -2.0), blue),
        ];
        let overlay = Overlay {
            points: &points,
            segments: &[],
            point_px: 3,
        };
        let image = render_overlay(&mesh, &overlay, &params(1)).unwrap();
        assert_eq!(image.dimensions(), (128, 128));
        assert_eq!(count(&image, red), 9);
        assert_eq!(count(&image, blue), 0);
        // From the other side (view 1 of 2 is 180 deg round), the other way round.
        let image = render_overlay(&mesh, &overlay, &params(2)).unwrap();
        let right = image::imageops::crop_imm(&image, 128, 0, 128, 128).to_image();
        assert_eq!((count(&right, red), count(&right, blue)), (0, 9));
    }

    #[test]
    fn a_segment_through_the_mesh_shows_only_outside_it() {
        // A green segment along x at the sphere's centre: seen from +z it runs on both sides
        // of the sphere's disc and is hidden inside it.
        let mesh = procedural::icosphere(1.0, 3);
        let green = [0, 255, 0];
        let segments = [(Vec3::new(-3.0, 0.0, 0.0), Vec3::new(3.0, 0.0, 0.0), green)];
        let overlay = Overlay {
            points: &[],
            segments: &segments,
            point_px: 1,
        };
        let image = render_overlay(&mesh, &overlay, &params(1)).unwrap();
        let row = 64;
        let xs: Vec<u32> = (0..128)
            .filter(|&x| {
                image.get_pixel(x, row).0 == green || image.get_pixel(x, row - 1).0 == green
            })
            .collect();
        assert!(!xs.is_empty());
        // Framing covers x in [-3, 3]: the sphere's disc is the middle third, near enough.
        let hidden = xs.iter().filter(|&&x| (52..76).contains(&x)).count();
        assert_eq!(hidden, 0, "{xs:?}");
        assert!(
            xs.iter().any(|&x| x < 40) && xs.iter().any(|&x| x > 88),
            "{xs:?}"
        );
    }

    #[test]
    fn non_finite_marks_are_an_error() {
        let mesh = procedural::icosphere(1.0, 1);
        let points = [(Vec3::new(f32::NAN, 0.0, 0.0), [0, 0, 0])];
        let overlay = Overlay {
            points: &points,
            ..Overlay::default()
        };
        assert!(render_overlay(&mesh, &overlay, &params(1)).is_err());
    }
}
