//! The software rasterizer: z-buffered triangles into a visibility buffer, then a resolve pass
//! that colours each sample from a map and averages supersamples into pixels.
//!
//! A view is rasterized once into a buffer of samples (nearest face, its perspective-correct
//! barycentric coordinates and the interpolated shading), so that a figure with several maps
//! on the same mesh pays for the geometry once per view and only for a cheap lookup per map.
//! The image is cut into bands of rows; faces are binned by the bands their pixels fall in and
//! the bands are filled in parallel, each by one thread, in face order, so the result does not
//! depend on the number of threads.

use glam::Vec3;
use image::RgbImage;
use meshgaze_map::Colormap;
use meshgaze_mesh::Mesh;
use rayon::prelude::*;

use crate::camera::Camera;

/// The face of a sample that no triangle covers.
pub(crate) const NO_FACE: u32 = u32::MAX;

/// Rows per band: small enough to balance two to dozens of threads at 512 px views.
const BAND: usize = 16;
/// Faces per binning task.
const CHUNK: usize = 1 << 15;

/// Shading: ambient plus Lambert terms from a head-light (at the eye) and a key light above and
/// to the left of it. A surface facing the eye is shown with its map colour unchanged (the sum
/// is capped at 1); surfaces seen edge-on keep a third to two thirds of it, so colours stay
/// readable while the shape shows.
const AMBIENT: f32 = 0.3;
const HEAD: f32 = 0.55;
const KEY: f32 = 0.35;

/// How a face corner is shaded: by the vertex normal, by its opposite (the face is wound
/// against its neighbours), or by the face normal (a crease sharper than 60 degrees, or a
/// vertex whose normals cancel).
const BY_VERTEX: u8 = 0;
const BY_FLIPPED_VERTEX: u8 = 1;
const BY_FACE: u8 = 2;

/// What every view of a mesh needs, computed once: normals and the shading rule of each face
/// corner.
pub(crate) struct Geometry<'a> {
    pub mesh: &'a Mesh,
    face_normals: Vec<Vec3>,
    vertex_normals: Vec<Vec3>,
    corners: Vec<[u8; 3]>,
}

impl<'a> Geometry<'a> {
    /// Normals of a mesh whose indices are in range (checked by the caller).
    pub fn new(mesh: &'a Mesh) -> Geometry<'a> {
        let p = &mesh.positions;
        let area_vectors: Vec<Vec3> = mesh
            .faces
            .par_iter()
            .map(|&[a, b, c]| {
                let (a, b, c) = (p[a as usize], p[b as usize], p[c as usize]);
                (b - a).cross(c - a)
            })
            .collect();
        // Area-weighted vertex normals.
        let mut vertex_normals = vec![Vec3::ZERO; p.len()];
        for (f, n) in mesh.faces.iter().zip(&area_vectors) {
            for &i in f {
                vertex_normals[i as usize] += *n;
            }
        }
        vertex_normals
            .par_iter_mut()
            .for_each(|n| *n = n.normalize_or_zero());
        let face_normals: Vec<Vec3> = area_vectors
            .par_iter()
            .map(|n| n.normalize_or_zero())
            .collect();
        let corners = mesh
            .faces
            .par_iter()
            .zip(&face_normals)
            .map(|(f, n)| {
                f.map(|i| {
                    let d = vertex_normals[i as usize].dot(*n);
                    if d >= 0.5 {
                        BY_VERTEX
                    } else if d <= -0.5 {
                        BY_FLIPPED_VERTEX
                    } else {
                        BY_FACE
                    }
                })
            })
            .collect();
        Geometry {
            mesh,
            face_normals,
            vertex_normals,
            corners,
        }
    }
}

/// One sample of the visibility buffer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Sample {
    /// 1 / depth of the nearest surface so far (0: nothing).
    inv_depth: f32,
    pub face: u32,
    /// Perspective-correct barycentric weights of the face's first two corners.
    pub b0: f32,
    pub b1: f32,
    /// Interpolated light in [0, 1].
    pub shade: f32,
}

impl Sample {
    const EMPTY: Sample = Sample {
        inv_depth: 0.0,
        face: NO_FACE,
        b0: 0.0,
        b1: 0.0,
        shade: 0.0,
    };
}

/// The samples of one view, row-major.
pub(crate) struct VisBuffer {
    pub width: usize,
    pub height: usize,
    pub samples: Vec<Sample>,
}

impl VisBuffer {
    /// 1 / depth of the nearest surface at sample `(x, y)` (0: nothing there).
    #[inline]
    pub fn inv_depth(&self, x: usize, y: usize) -> f32 {
        self.samples[y * self.width + x].inv_depth
    }
}

/// A vertex seen from the camera: image position, 1 / depth and the Lambert cosines of its
/// normal with both lights.
#[derive(Clone, Copy)]
struct Projected {
    x: f32,
    y: f32,
    inv_z: f32,
    head: f32,
    key: f32,
}

#[inline]
fn light(head: f32, key: f32) -> f32 {
    (AMBIENT + HEAD * head.max(0.0) + KEY * key.max(0.0)).min(1.0)
}

/// The pixels `i` of `0..n` whose centres `i + 0.5` lie in `[lo, hi]`.
#[inline]
fn pixel_span(lo: f32, hi: f32, n: usize) -> Option<(usize, usize)> {
    let a = (lo - 0.5).ceil().max(0.0);
    let b = (hi - 0.5).floor().min(n as f32 - 1.0);
    (a <= b).then_some((a as usize, b as usize))
}

/// Rasterizes every face of `geometry` seen by `camera` (both sides of every face: open meshes
/// and faces wound inward are shaded as if they faced the eye).
pub(crate) fn rasterize(geometry: &Geometry, camera: &Camera) -> VisBuffer {
    let (width, height) = (camera.width as usize, camera.height as usize);
    let head_dir = -camera.forward;
    let key_dir = (-camera.forward + 0.7 * camera.up - 0.6 * camera.right).normalize();
    let mesh = geometry.mesh;
    let projected: Vec<Projected> = mesh
        .positions
        .par_iter()
        .zip(&geometry.vertex_normals)
        .map(|(&p, &n)| {
            let (x, y, z) = camera.project(p);
            Projected {
                x,
                y,
                inv_z: 1.0 / z,
                head: n.dot(head_dir),
                key: n.dot(key_dir),
            }
        })
        .collect();
    let bands = height.div_ceil(BAND);
    // bins[chunk][band]: the faces of that chunk with a pixel centre in that band, in order.
    let bins: Vec<Vec<Vec<u32>>> = mesh
        .faces
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(chunk, faces)| {
            let mut bins = vec![Vec::new(); bands];
            for (k, &[i0, i1, i2]) in faces.iter().enumerate() {
                let (a, b, c) = (
                    projected[i0 as usize],
                    projected[i1 as usize],
                    projected[i2 as usize],
                );
                let xs = pixel_span(a.x.min(b.x).min(c.x), a.x.max(b.x).max(c.x), width);
                let ys = pixel_span(a.y.min(b.y).min(c.y), a.y.max(b.y).max(c.y), height);
                if let (Some(_), Some((y0, y1))) = (xs, ys) {
                    let f = (chunk * CHUNK + k) as u32;
                    for band in &mut bins[y0 / BAND..=y1 / BAND] {
                        band.push(f);
                    }
                }
            }
            bins
        })
        .collect();
    let mut samples = vec![Sample::EMPTY; width * height];
    samples
        .par_chunks_mut(BAND * width)
        .enumerate()
        .for_each(|(band, rows)| {
            let y0 = band * BAND;
            let y1 = (y0 + BAND).min(height) - 1;
            for chunk in &bins {
                for &f in &chunk[band] {
                    let [i0, i1, i2] = mesh.faces[f as usize];
                    let tri = [
                        projected[i0 as usize],
                        projected[i1 as usize],
                        projected[i2 as usize],
                    ];
                    let face_light = {
                        let n = geometry.face_normals[f as usize];
                        (n.dot(head_dir), n.dot(key_dir))
                    };
                    triangle(
                        f,
                        &tri,
                        geometry.corners[f as usize],
                        face_light,
                        rows,
                        (width, y0, y1),
                    );
                }
            }
        });
    VisBuffer {
        width,
        height,
        samples,
    }
}

/// Fills the samples of one face in the rows `y0..=y1` held by `rows`, keeping the nearest.
#[inline]
fn triangle(
    f: u32,
    tri: &[Projected; 3],
    corners: [u8; 3],
    face_light: (f32, f32),
    rows: &mut [Sample],
    (width, y0, y1): (usize, usize, usize),
) {
    let [a, b, c] = *tri;
    let area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    // Zero area (or NaN from a degenerate projection): nothing to fill.
    if area == 0.0 || area.is_nan() {
        return;
    }
    // With y down, a face wound counter-clockwise towards the eye has a negative area here.
    let side = if area < 0.0 { 1.0 } else { -1.0 };
    let shade = |p: &Projected, code: u8| {
        let (h, k) = match code {
            BY_VERTEX => (p.head, p.key),
            BY_FLIPPED_VERTEX => (-p.head, -p.key),
            _ => face_light,
        };
        light(side * h, side * k)
    };
    let s = [
        shade(&a, corners[0]),
        shade(&b, corners[1]),
        shade(&c, corners[2]),
    ];
    let sign = area.signum();
    let inv_area = 1.0 / area.abs();
    let (Some((xs, xe)), Some((ys, ye))) = (
        pixel_span(a.x.min(b.x).min(c.x), a.x.max(b.x).max(c.x), width),
        pixel_span(a.y.min(b.y).min(c.y), a.y.max(b.y).max(c.y), y1 + 1),
    ) else {
        return;
    };
    if ye < y0 {
        return;
    }
    for y in ys.max(y0)..=ye {
        let py = y as f32 + 0.5;
        let row = &mut rows[(y - y0) * width..][..width];
        for (x, sample) in row.iter_mut().enumerate().take(xe + 1).skip(xs) {
            let px = x as f32 + 0.5;
            // Edge functions, each the (signed) area opposite one corner.
            let w0 = ((c.x - b.x) * (py - b.y) - (c.y - b.y) * (px - b.x)) * sign;
            let w1 = ((a.x - c.x) * (py - c.y) - (a.y - c.y) * (px - c.x)) * sign;
            let w2 = ((b.x - a.x) * (py - a.y) - (b.y - a.y) * (px - a.x)) * sign;
            if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                continue;
            }
            let (l0, l1, l2) = (w0 * a.inv_z, w1 * b.inv_z, w2 * c.inv_z);
            let sum = l0 + l1 + l2;
            let inv_depth = sum * inv_area;
            if inv_depth > sample.inv_depth {
                let r = 1.0 / sum;
                *sample = Sample {
                    inv_depth,
                    face: f,
                    b0: l0 * r,
                    b1: l1 * r,
                    shade: (l0 * s[0] + l1 * s[1] + l2 * s[2]) * r,
                };
            }
        }
    }
}

/// A map checked against the mesh and clamped to [0, 1].
pub(crate) enum Values {
    Vertex(Vec<f32>),
    Face(Vec<f32>),
}

impl Values {
    /// The map's value at a covered sample (barycentric for per-vertex maps, flat per face).
    #[inline]
    fn at(&self, mesh: &Mesh, s: &Sample) -> f32 {
        match self {
            Values::Vertex(v) => {
                let [i0, i1, i2] = mesh.faces[s.face as usize];
                s.b0 * v[i0 as usize] + s.b1 * v[i1 as usize] + (1.0 - s.b0 - s.b1) * v[i2 as usize]
            }
            Values::Face(v) => v[s.face as usize],
        }
    }
}

/// `colormap(v ^ gamma)` tabulated for fast lookup, in 0..=255 per channel. The map value is
/// interpolated across a face and then coloured, so that the colours between two vertices are
/// colours of the colormap (interpolating jet's RGB would give muddy greys).
pub(crate) struct Palette {
    table: Vec<[f32; 3]>,
}

const PALETTE_SIZE: usize = 1024;

impl Palette {
    pub fn new(colormap: Colormap, gamma: f64) -> Palette {
        let table = (0..PALETTE_SIZE)
            .map(|i| {
                let v = i as f64 / (PALETTE_SIZE - 1) as f64;
                colormap.rgb(v.powf(gamma)).map(|c| (c * 255.0) as f32)
            })
            .collect();
        Palette { table }
    }

    #[inline]
    fn at(&self, v: f32) -> [f32; 3] {
        let i = (v.clamp(0.0, 1.0) * (PALETTE_SIZE - 1) as f32 + 0.5) as usize;
        self.table[i.min(PALETTE_SIZE - 1)]
    }
}

/// Colours `vis` with `values` and averages each `ss x ss` block of samples into one pixel.
pub(crate) fn resolve(
    vis: &VisBuffer,
    mesh: &Mesh,
    values: &Values,
    palette: &Palette,
    background: [u8; 3],
    ss: usize,
) -> RgbImage {
    let (ow, oh) = (vis.width / ss, vis.height / ss);
    let bg = background.map(f32::from);
    let norm = 1.0 / (ss * ss) as f32;
    let mut buf = vec![0u8; ow * oh * 3];
    buf.par_chunks_mut(ow * 3)
        .enumerate()
        .for_each(|(oy, row)| {
            for (ox, px) in row.chunks_exact_mut(3).enumerate() {
                let mut acc = [0.0f32; 3];
                for sy in 0..ss {
                    let line = &vis.samples[(oy * ss + sy) * vis.width + ox * ss..][..ss];
                    for s in line {
                        let c = if s.face == NO_FACE {
                            bg
                        } else {
                            palette.at(values.at(mesh, s)).map(|c| c * s.shade)
                        };
                        for k in 0..3 {
                            acc[k] += c[k];
                        }
                    }
                }
                for k in 0..3 {
                    px[k] = (acc[k] * norm).round().clamp(0.0, 255.0) as u8;
                }
            }
        });
    RgbImage::from_raw(ow as u32, oh as u32, buf).expect("buffer sized to the image")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{BoundingSphere, Orbit};
    use meshgaze_gaze::UpAxis;
    use meshgaze_mesh::procedural;

    fn front_camera(mesh: &Mesh, size: u32) -> Camera {
        Camera::orbit(
            BoundingSphere::of(&mesh.positions),
            Orbit {
                up: UpAxis::Y,
                azimuth_deg: 0.0,
                elevation_deg: 0.0,
                fov_deg: 30.0,
            },
            size,
            size,
        )
    }

    #[test]
    fn a_sphere_faces_the_eye_at_its_centre_and_covers_a_disc() {
        let m = procedural::icosphere(1.0, 4);
        let g = Geometry::new(&m);
        let vis = rasterize(&g, &front_camera(&m, 64));
        let centre = vis.samples[32 * 64 + 32];
        assert_ne!(centre.face, NO_FACE);
        // Facing the head-light: full light.
        assert!(centre.shade > 0.99, "{}", centre.shade);
        // The face found is on the near side (+z).
        assert!(m.face_centroids()[centre.face as usize].z > 0.9);
        assert_eq!(vis.samples[0].face, NO_FACE);
        // Covered fraction near the disc's share of the image (about pi/4 * 0.95^2).
        let covered = vis.samples.iter().filter(|s| s.face != NO_FACE).count() as f64;
        let share = covered / (64.0 * 64.0);
        assert!((share - 0.709).abs() < 0.05, "{share}");
    }

    #[test]
    fn inward_faces_are_lit_like_outward_ones() {
        let m = procedural::icosphere(1.0, 3);
        let mut inside_out = m.clone();
        for f in 0..inside_out.faces.len() {
            inside_out.flip_face(f);
        }
        let cam = front_camera(&m, 48);
        let a = rasterize(&Geometry::new(&m), &cam);
        let b = rasterize(&Geometry::new(&inside_out), &cam);
        for (s, t) in a.samples.iter().zip(&b.samples) {
            assert_eq!(s.face, t.face);
            assert!((s.shade - t.shade).abs() < 1e-5);
        }
    }

    #[test]
    fn shared_edges_leave_no_cracks() {
        // A finely split plane seen face-on covers every pixel inside its outline.
        let m = procedural::grid_plane(1.0, 37);
        let cam = front_camera(&m, 97);
        let vis = rasterize(&Geometry::new(&m), &cam);
        let (x0, y0, _) = cam.project(Vec3::new(-0.5, 0.5, 0.0));
        let (x1, y1, _) = cam.project(Vec3::new(0.5, -0.5, 0.0));
        for y in (y0.ceil() as usize + 1)..(y1.floor() as usize - 1) {
            for x in (x0.ceil() as usize + 1)..(x1.floor() as usize - 1) {
                assert_ne!(vis.samples[y * 97 + x].face, NO_FACE, "hole at {x} {y}");
            }
        }
    }

    #[test]
    fn palette_ends_are_the_colormap_ends() {
        let p = Palette::new(Colormap::Jet, 0.5);
        assert_eq!(
            p.at(1.0),
            Colormap::Jet.rgb(1.0).map(|c| (c * 255.0) as f32)
        );
        assert_eq!(
            p.at(0.0),
            Colormap::Jet.rgb(0.0).map(|c| (c * 255.0) as f32)
        );
        assert_eq!(p.at(f32::INFINITY), p.at(1.0));
    }
}
