//! Rendered figures of saliency maps: shaded views of a mesh coloured by a per-vertex (or
//! per-face) map, in a row around the mesh's up axis, with a colour bar; several maps of one
//! mesh make a figure with one row per map and the same cameras, like the qualitative figures
//! of mesh-saliency papers ("truth | SRS + Euclidean | VCS + HCD").
//!
//! Everything is drawn on the CPU by a small z-buffered rasterizer ([`Renderer`]): perspective
//! camera framing the mesh's bounding sphere, map values interpolated across faces and coloured
//! by [`Colormap`] with the map stage's gamma, two-sided ambient + Lambert shading from a
//! head-light and a key light, and 2x2 supersampling. Output is PNG ([`save_png`], written
//! atomically). Labels use a built-in bitmap font, so figures are identical on every machine.
//!
//! ```no_run
//! # fn main() -> Result<(), meshgaze_render::RenderError> {
//! use meshgaze_render::{figure, save_png, RenderParams};
//! let mesh = meshgaze_mesh::procedural::icosphere(1.0, 4);
//! let truth: Vec<f32> = mesh.positions.iter().map(|p| p.x.max(0.0)).collect();
//! let ours: Vec<f32> = mesh.positions.iter().map(|p| p.y.max(0.0)).collect();
//! let image = figure(&mesh, &[("truth", &truth), ("VCS + HCD", &ours)], &RenderParams::default())?;
//! save_png(std::path::Path::new("figure.png"), &image)?;
//! # Ok(())
//! # }
//! ```

mod camera;
pub mod figure;
pub mod files;
mod layout;
mod overlay;
mod params;
mod raster;
mod text;

use std::path::{Path, PathBuf};

use image::ImageEncoder;
use meshgaze_mesh::Mesh;
use rayon::prelude::*;

pub use camera::{orbit_axes, BoundingSphere, Camera, Orbit};
pub use image::{Rgb, RgbImage};
pub use layout::{short_number, Layout, Rect};
pub use meshgaze_gaze::UpAxis;
pub use meshgaze_map::{Colormap, MapParams};
pub use overlay::{render_overlay, Overlay};
pub use params::RenderParams;
pub use text::{draw_text, text_width, GLYPH};

use raster::{Geometry, Palette, Values};

/// Limits on one figure, so that a typo cannot ask for gigabytes: rows (maps) and pixels
/// (2^28, 768 MiB of RGB).
const MAX_ROWS: u32 = 256;
const MAX_PIXELS: u64 = 1 << 28;

/// A rendering problem. Map errors name the map (`map`, `map 'truth'`, or whatever name the
/// caller passed to [`check_map`], such as a file path).
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(
        "{map}: {len} values match neither the mesh's {vertices} vertices nor its {faces} faces"
    )]
    MapLength {
        map: String,
        len: usize,
        vertices: usize,
        faces: usize,
    },
    #[error("{map}: value {index} is NaN")]
    MapNan { map: String, index: usize },
    #[error("cannot render the mesh: {0}")]
    Mesh(String),
    #[error("render parameters: {0}")]
    Params(String),
    #[error("a figure needs at least one map")]
    NoMaps,
    #[error("{path}: cannot encode PNG: {message}")]
    Encode { path: PathBuf, message: String },
    #[error(transparent)]
    Write(#[from] meshgaze_export::ExportError),
}

/// What a map's length says it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapKind {
    /// One value per vertex, interpolated across faces (also chosen when the mesh has as many
    /// vertices as faces).
    PerVertex,
    /// One value per face, shown flat.
    PerFace,
}

/// Checks that `values` fit `mesh` (one per vertex or one per face, no NaN). Values outside
/// [0, 1], infinities included, are accepted and will be clamped. `name` starts any error
/// message.
pub fn check_map(mesh: &Mesh, values: &[f32], name: &str) -> Result<MapKind, RenderError> {
    let kind = if values.len() == mesh.vertex_count() {
        MapKind::PerVertex
    } else if values.len() == mesh.face_count() {
        MapKind::PerFace
    } else {
        return Err(RenderError::MapLength {
            map: name.to_string(),
            len: values.len(),
            vertices: mesh.vertex_count(),
            faces: mesh.face_count(),
        });
    };
    if let Some(index) = values.iter().position(|v| v.is_nan()) {
        return Err(RenderError::MapNan {
            map: name.to_string(),
            index,
        });
    }
    Ok(kind)
}

fn prepare_map(mesh: &Mesh, values: &[f32], name: &str) -> Result<Values, RenderError> {
    let clamped = values.iter().map(|v| v.clamp(0.0, 1.0)).collect();
    Ok(match check_map(mesh, values, name)? {
        MapKind::PerVertex => Values::Vertex(clamped),
        MapKind::PerFace => Values::Face(clamped),
    })
}

/// A mesh ready to be drawn many times: normals and framing are computed once, so the study
/// runner can render every map of a mesh without repeating them.
pub struct Renderer<'a> {
    geometry: Geometry<'a>,
    sphere: BoundingSphere,
}

impl std::fmt::Debug for Renderer<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer")
            .field("vertices", &self.mesh().vertex_count())
            .field("faces", &self.mesh().face_count())
            .field("sphere", &self.sphere)
            .finish()
    }
}

impl<'a> Renderer<'a> {
    /// Checks `mesh` (faces, finite positions, indices in range) and prepares it.
    pub fn new(mesh: &'a Mesh) -> Result<Renderer<'a>, RenderError> {
        if mesh.faces.is_empty() || mesh.positions.is_empty() {
            return Err(RenderError::Mesh(format!(
                "it is empty ({} vertices, {} faces)",
                mesh.vertex_count(),
                mesh.face_count()
            )));
        }
        if let Some(i) = mesh.positions.iter().position(|p| !p.is_finite()) {
            return Err(RenderError::Mesh(format!(
                "vertex {i} is not finite: {}",
                mesh.positions[i]
            )));
        }
        let n = mesh.vertex_count();
        if let Some(f) = mesh
            .faces
            .iter()
            .position(|f| f.iter().any(|&i| i as usize >= n))
        {
            return Err(RenderError::Mesh(format!(
                "face {f} refers to a vertex out of range ({:?}, {n} vertices)",
                mesh.faces[f]
            )));
        }
        if mesh.faces.len() >= raster::NO_FACE as usize {
            return Err(RenderError::Mesh(format!(
                "{} faces is more than the renderer can index",
                mesh.faces.len()
            )));
        }
        Ok(Renderer {
            geometry: Geometry::new(mesh),
            sphere: BoundingSphere::of(&mesh.positions),
        })
    }

    pub fn mesh(&self) -> &Mesh {
        self.geometry.mesh
    }

    /// The sphere every camera frames.
    pub fn bounding_sphere(&self) -> BoundingSphere {
        self.sphere
    }

    /// The camera of view `view` (0-based) for a `width x height` image.
    pub fn camera(&self, params: &RenderParams, view: u32, width: u32, height: u32) -> Camera {
        Camera::orbit(
            self.sphere,
            Orbit {
                up: params.up,
                azimuth_deg: params.azimuth_of(view),
                elevation_deg: params.elevation_deg,
                fov_deg: params.fov_deg,
            },
            width,
            height,
        )
    }

    /// Renders each map in every view: `emit(map, view, image)` receives `size x size` images.
    /// Each view is rasterized once for all maps.
    fn draw(
        &self,
        maps: &[Values],
        params: &RenderParams,
        mut emit: impl FnMut(usize, u32, RgbImage),
    ) {
        let ss = params.supersample as usize;
        let side = params.size * params.supersample;
        let palette = Palette::new(params.colormap, params.gamma);
        for view in 0..params.views {
            let camera = self.camera(params, view, side, side);
            let vis = raster::rasterize(&self.geometry, &camera);
            let images: Vec<RgbImage> = maps
                .par_iter()
                .map(|m| raster::resolve(&vis, self.mesh(), m, &palette, params.background, ss))
                .collect();
            for (k, image) in images.into_iter().enumerate() {
                emit(k, view, image);
            }
        }
    }

    /// The views of one map, one `size x size` image each, without colour bar.
    pub fn views(
        &self,
        values: &[f32],
        params: &RenderParams,
    ) -> Result<Vec<RgbImage>, RenderError> {
        params.check()?;
        let map = prepare_map(self.mesh(), values, "map")?;
        let mut out = Vec::with_capacity(params.views as usize);
        self.draw(std::slice::from_ref(&map), params, |_, _, image| {
            out.push(image)
        });
        Ok(out)
    }

    /// One row of views of one map, with the colour bar at the right ([`Layout::new`] with one
    /// row and no title gives the geometry).
    pub fn render_map(
        &self,
        values: &[f32],
        params: &RenderParams,
    ) -> Result<RgbImage, RenderError> {
        params.check()?;
        let map = prepare_map(self.mesh(), values, "map")?;
        self.compose(&[map], None, params)
    }

    /// One row per `(title, map)`, title above its row, the same cameras for all rows, one
    /// shared colour bar. Maps must be in [0, 1] (values outside are clamped).
    pub fn figure(
        &self,
        panels: &[(&str, &[f32])],
        params: &RenderParams,
    ) -> Result<RgbImage, RenderError> {
        params.check()?;
        if panels.is_empty() {
            return Err(RenderError::NoMaps);
        }
        let maps = panels
            .iter()
            .enumerate()
            .map(|(i, (title, values))| {
                let name = if title.is_empty() {
                    format!("map {}", i + 1)
                } else {
                    format!("map '{title}'")
                };
                prepare_map(self.mesh(), values, &name)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let titles: Vec<&str> = panels.iter().map(|(t, _)| *t).collect();
        self.compose(&maps, Some(&titles), params)
    }

    fn compose(
        &self,
        maps: &[Values],
        titles: Option<&[&str]>,
        params: &RenderParams,
    ) -> Result<RgbImage, RenderError> {
        let rows = u32::try_from(maps.len()).unwrap_or(u32::MAX);
        let layout = Layout::new(params, rows.min(MAX_ROWS), titles.is_some());
        let pixels = layout.width as u64 * layout.height as u64;
        if rows > MAX_ROWS || pixels > MAX_PIXELS {
            return Err(RenderError::Params(format!(
                "a figure of {} maps x {} views of {} px is too large (at most {MAX_ROWS} maps and {MAX_PIXELS} pixels)",
                maps.len(),
                params.views,
                params.size
            )));
        }
        let mut canvas = RgbImage::from_pixel(layout.width, layout.height, Rgb(params.background));
        self.draw(maps, params, |row, view, image| {
            let r = layout.view(row as u32, view);
            image::imageops::replace(&mut canvas, &image, r.x as i64, r.y as i64);
        });
        let ink = layout::ink(params.background);
        for (row, title) in titles.unwrap_or_default().iter().enumerate() {
            layout::draw_title(&mut canvas, &layout, row as u32, title, ink);
        }
        layout::draw_colorbar(&mut canvas, &layout, params);
        Ok(canvas)
    }
}

/// One row of `params.views` views of `values` (per vertex or per face, in [0, 1]) on `mesh`,
/// with the colour bar: `views * size` plus the bar's column wide, `size` high.
pub fn render_map(
    mesh: &Mesh,
    values: &[f32],
    params: &RenderParams,
) -> Result<RgbImage, RenderError> {
    Renderer::new(mesh)?.render_map(values, params)
}

/// The multi-map figure: one titled row per `(title, map)`, the same cameras, one colour bar.
pub fn figure(
    mesh: &Mesh,
    panels: &[(&str, &[f32])],
    params: &RenderParams,
) -> Result<RgbImage, RenderError> {
    Renderer::new(mesh)?.figure(panels, params)
}

/// Writes `image` as PNG to `path` through a temporary file and a rename, so that a failed
/// write never leaves a partial file; creates the parent folder if needed.
pub fn save_png(path: &Path, image: &RgbImage) -> Result<(), RenderError> {
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(
            image.as_raw(),
            image.width(),
            image.height(),
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|e| RenderError::Encode {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| meshgaze_export::ExportError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    meshgaze_export::write_atomic(path, &bytes)?;
    Ok(())
}
