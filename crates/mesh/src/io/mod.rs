//! Mesh file readers. [`load`] picks the reader from the extension, then validates the result.
//!
//! Each format module has a `read(path)` that returns the mesh exactly as stored (faces
//! triangulated, nothing validated) together with a partly filled [`LoadReport`]; [`load`]
//! adds optional welding (`weld::weld`), `Mesh::validate` and the final counts.
//!
//! Readers keep the file's vertex order (vertex `i` of the [`Mesh`] is the `i`-th vertex of the
//! file, for OBJ the `i`-th `v` line) and its face order, so per-vertex and per-face data that
//! researchers keep beside a mesh stay aligned with it. STL (no shared vertices in the file)
//! and glTF (vertices of all primitives concatenated) are the exceptions, see their modules.
//!
//! [`LoadReport::source_face`] is filled whenever the triangle -> file polygon map is not the
//! identity, i.e. when a polygon was fan-triangulated or a polygon with fewer than three corners
//! was skipped (even if the two happen to leave the face count unchanged).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{LoadReport, Mesh, MeshError};

mod gltf;
mod obj;
mod off;
mod ply;
mod ply_body;
mod ply_bulk;
mod stl;
mod weld;

/// Options for [`load`].
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct LoadOptions {
    /// Merge vertices closer than this fraction of the AABB diagonal (e.g. `1e-6`); `None` keeps
    /// the file's vertices as they are.
    pub weld_tolerance: Option<f32>,
    /// Keep the file's face winding instead of orienting each component consistently (see
    /// the crate docs); only for meshes whose winding is known to be right.
    #[serde(default)]
    pub keep_orientation: bool,
}

/// Loads an OBJ, PLY, OFF, STL or glTF/GLB file, triangulating polygons (see [`Mesh`] for the
/// face order), and rejects empty meshes, non-finite coordinates and out-of-range indices.
pub fn load(path: &Path, options: &LoadOptions) -> Result<(Mesh, LoadReport), MeshError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let reader: fn(&Path) -> Result<(Mesh, LoadReport), MeshError> = match ext.as_str() {
        "obj" => obj::read,
        "ply" => ply::read,
        "off" => off::read,
        "stl" => stl::read,
        "gltf" | "glb" => gltf::read,
        _ => {
            return Err(MeshError::UnknownExtension {
                path: path.to_path_buf(),
                ext,
            })
        }
    };
    // The third-party parsers (ply-rs-bw, stl_io, gltf) are not guaranteed panic-free on
    // hostile input; a panic there must surface as a load error, not abort the pipeline.
    let (mut mesh, mut report) =
        catch_unwind(AssertUnwindSafe(|| reader(path))).map_err(|panic| {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            parse_error(
                path,
                "file",
                format!("the {ext} reader failed on malformed data: {what}"),
            )
        })??;
    // Validate before welding so that errors name the file's own vertex and face numbers and
    // welding can index safely.
    mesh.validate(path)?;
    if let Some(tolerance) = options.weld_tolerance {
        report.vertices_welded = weld::weld(&mut mesh, tolerance);
    }
    report.path = path.to_path_buf();
    report.vertices = mesh.vertex_count();
    report.faces = mesh.face_count();
    report.degenerate_faces = mesh.degenerate_faces().len();
    Ok((mesh, report))
}

/// A [`MeshError::Parse`] for `path` at `location` ("line 12", "face 3041", "header").
pub(crate) fn parse_error(
    path: &Path,
    location: impl Into<String>,
    message: impl Into<String>,
) -> MeshError {
    MeshError::Parse {
        path: path.to_path_buf(),
        location: location.into(),
        message: message.into(),
    }
}

/// A [`MeshError::Io`] for `path`.
pub(crate) fn io_error(path: &Path, source: std::io::Error) -> MeshError {
    MeshError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Collects triangles from the file's polygons in file order, fan-triangulating polygons with
/// more than three corners and skipping those with fewer, and remembers which polygon each
/// triangle came from once that mapping stops being the identity.
#[derive(Debug, Default)]
pub(crate) struct FaceBuilder {
    faces: Vec<[u32; 3]>,
    source_face: Option<Vec<u32>>,
    source_faces: usize,
    triangulated: usize,
    skipped: usize,
}

impl FaceBuilder {
    /// A builder expecting about `polygons` polygons (the capacity is only a hint).
    pub(crate) fn with_capacity(polygons: usize) -> Self {
        Self {
            faces: Vec::with_capacity(polygons),
            ..Self::default()
        }
    }

    /// Adds the polygon `corners` (vertex indices in the mesh) as `n - 2` fan triangles
    /// `(c0, ci, ci+1)`; a polygon with fewer than three corners is counted and skipped.
    pub(crate) fn push_polygon(&mut self, corners: &[u32]) {
        let source = u32::try_from(self.source_faces).unwrap_or(u32::MAX);
        self.source_faces += 1;
        match corners {
            [a, b, c] => self.push_triangle([*a, *b, *c], source),
            [c0, rest @ ..] if rest.len() >= 3 => {
                self.triangulated += 1;
                self.mark_irregular();
                for pair in rest.windows(2) {
                    self.push_triangle([*c0, pair[0], pair[1]], source);
                }
            }
            _ => {
                self.skipped += 1;
                self.mark_irregular();
            }
        }
    }

    /// Starts the triangle -> polygon map (identity so far) the first time a polygon does not
    /// become exactly one triangle.
    fn mark_irregular(&mut self) {
        if self.source_face.is_none() {
            let mut map = Vec::with_capacity(self.faces.capacity());
            map.extend(0..self.faces.len() as u32);
            self.source_face = Some(map);
        }
    }

    fn push_triangle(&mut self, tri: [u32; 3], source: u32) {
        self.faces.push(tri);
        if let Some(map) = &mut self.source_face {
            map.push(source);
        }
    }

    /// Number of triangles so far.
    pub(crate) fn len(&self) -> usize {
        self.faces.len()
    }

    /// Reverses the winding of the triangles from index `from` on (mirroring transforms).
    pub(crate) fn flip_from(&mut self, from: usize) {
        for f in self.faces.iter_mut().skip(from) {
            f.swap(1, 2);
        }
    }

    /// The triangles, with the polygon statistics written into `report`.
    pub(crate) fn finish(self, report: &mut LoadReport) -> Vec<[u32; 3]> {
        report.source_faces = self.source_faces;
        report.polygons_triangulated = self.triangulated;
        report.polygons_skipped = self.skipped;
        report.source_face = self.source_face;
        self.faces
    }
}

/// Brings colours read as numbers into [0, 1]: a file whose components exceed 1 is taken to
/// store 0..255 and divided by 255; non-finite components become 0.
pub(crate) fn normalize_colors(colors: &mut [[f32; 3]]) {
    let max = colors
        .iter()
        .flatten()
        .copied()
        .filter(|c| c.is_finite())
        .fold(0.0f32, f32::max);
    let divisor = if max > 1.0 { 255.0 } else { 1.0 };
    for c in colors.iter_mut().flatten() {
        *c = if c.is_finite() {
            (*c / divisor).clamp(0.0, 1.0)
        } else {
            0.0
        };
    }
}

/// A fresh report for `format` read from `path`.
pub(crate) fn report_for(path: &Path, format: &str) -> LoadReport {
    LoadReport {
        path: path.to_path_buf(),
        format: format.to_string(),
        ..LoadReport::default()
    }
}

#[cfg(test)]
pub(crate) mod test_util {
    use std::path::PathBuf;

    /// Writes `contents` to `name` inside `dir` and returns the path.
    pub(crate) fn write(dir: &tempfile::TempDir, name: &str, contents: &[u8]) -> PathBuf {
        let path = dir.path().join(name);
        std::fs::write(&path, contents).expect("write test file");
        path
    }
}

#[cfg(test)]
mod tests {
    use super::test_util::write;
    use super::*;
    use std::path::PathBuf;
    use std::time::Instant;

    #[test]
    fn face_builder_fans_and_skips() {
        let mut b = FaceBuilder::default();
        b.push_polygon(&[0, 1, 2]);
        b.push_polygon(&[0, 1, 2, 3, 4]);
        b.push_polygon(&[7, 8]);
        b.push_polygon(&[4, 5, 6]);
        let mut r = LoadReport::default();
        let faces = b.finish(&mut r);
        assert_eq!(
            faces,
            vec![[0, 1, 2], [0, 1, 2], [0, 2, 3], [0, 3, 4], [4, 5, 6]]
        );
        assert_eq!(r.source_faces, 4);
        assert_eq!(r.polygons_triangulated, 1);
        assert_eq!(r.polygons_skipped, 1);
        assert_eq!(r.source_face, Some(vec![0, 1, 1, 1, 3]));
    }

    #[test]
    fn face_builder_all_triangles_has_no_map() {
        let mut b = FaceBuilder::default();
        b.push_polygon(&[0, 1, 2]);
        b.push_polygon(&[2, 1, 3]);
        let mut r = LoadReport::default();
        assert_eq!(b.finish(&mut r).len(), 2);
        assert_eq!(r.source_face, None);
        assert_eq!(r.source_faces, 2);
    }

    #[test]
    fn colors_in_0_255_are_scaled() {
        let mut c = vec![[255.0, 0.0, 127.5], [f32::NAN, 300.0, 1.0]];
        normalize_colors(&mut c);
        assert_eq!(c[0], [1.0, 0.0, 0.5]);
        assert_eq!(c[1], [0.0, 1.0, 1.0 / 255.0]);
        let mut c = vec![[0.25, 0.5, 1.0]];
        normalize_colors(&mut c);
        assert_eq!(c[0], [0.25, 0.5, 1.0]);
    }

    #[test]
    fn unknown_extension_is_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(&dir, "mesh.xyz", b"1 2 3\n");
        match load(&p, &LoadOptions::default()) {
            Err(MeshError::UnknownExtension { ext, .. }) => assert_eq!(ext, "xyz"),
            other => panic!("expected UnknownExtension, got {other:?}"),
        }
        let p = write(&dir, "noext", b"");
        assert!(matches!(
            load(&p, &LoadOptions::default()),
            Err(MeshError::UnknownExtension { .. })
        ));
    }

    #[test]
    fn extension_is_case_insensitive_and_missing_file_is_io() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(&dir, "TRI.OBJ", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
        let (m, r) = load(&p, &LoadOptions::default()).unwrap();
        assert_eq!((m.vertex_count(), m.face_count()), (3, 1));
        assert_eq!(r.format, "obj");
        assert_eq!(r.path, p);
        let missing = dir.path().join("missing.ply");
        assert!(matches!(
            load(&missing, &LoadOptions::default()),
            Err(MeshError::Io { .. })
        ));
    }

    #[test]
    fn load_fills_report_and_welds() {
        // Two triangles sharing the edge (1,0,0)-(0,1,0), stored with duplicated vertices.
        let dir = tempfile::tempdir().unwrap();
        let obj =
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 0 0\nv 1 1 0\nv 0 1 0.0000001\nf 1 2 3\nf 4 5 6\n";
        let p = write(&dir, "two.obj", obj);
        let (m, r) = load(&p, &LoadOptions::default()).unwrap();
        assert_eq!(m.vertex_count(), 6);
        assert_eq!(r.vertices_welded, 0);
        let opts = LoadOptions {
            weld_tolerance: Some(1e-6),
            ..Default::default()
        };
        let (m, r) = load(&p, &opts).unwrap();
        assert_eq!(r.vertices_welded, 2);
        assert_eq!(r.vertices, 4);
        assert_eq!(m.vertex_count(), 4);
        assert_eq!(m.faces, vec![[0, 1, 2], [1, 3, 2]]);
        assert_eq!(m.positions[3], glam::Vec3::new(1.0, 1.0, 0.0));
        assert_eq!(r.degenerate_faces, 0);
    }

    #[test]
    fn degenerate_faces_are_counted() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(
            &dir,
            "d.off",
            b"OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n2 0 0\n3 0 1 2\n3 0 1 3\n",
        );
        let (_, r) = load(&p, &LoadOptions::default()).unwrap();
        assert_eq!(r.degenerate_faces, 1);
        assert_eq!(r.faces, 2);
        assert_eq!(r.format, "off");
    }

    fn shared_meshes() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/meshes")
    }

    /// Loads the shared real meshes (skipped when the folder is absent) and checks the counts
    /// listed in its README.
    #[test]
    fn real_meshes_load() {
        let root = shared_meshes();
        if !root.is_dir() {
            eprintln!("real_meshes_load: {} absent, skipped", root.display());
            return;
        }
        let expected: &[(&str, usize, usize)] = &[
            ("lt100k/spot/spot.obj", 2930, 5856),
            ("lt100k/bunny10k_textured/bunny10k_textured.obj", 5051, 9999),
            ("lt100k/lilium.ply", 3389, 6590),
            ("lt100k/armadillo_29k.ply", 14587, 29170),
            ("lt100k/stanford_bunny.ply", 35947, 69451),
            ("100k_200k/ogre.ply", 62194, 124008),
            ("200k_300k/igea.ply", 134345, 268686),
            ("200k_300k/dragon_res2.ply", 100250, 202520),
            ("300k_600k/S1_pial_lh.ply", 152893, 305782),
            ("600k_900k/dragon_vrip.ply", 437645, 871414),
            ("gt900k/igea_loop1.ply", 537374, 1074744),
        ];
        for &(rel, v, f) in expected {
            let path = root.join(rel);
            let start = Instant::now();
            let (mesh, report) =
                load(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{rel}: {e}"));
            eprintln!(
                "{rel}: {} V, {} F, {} degenerate, {:.3} s",
                report.vertices,
                report.faces,
                report.degenerate_faces,
                start.elapsed().as_secs_f64()
            );
            assert_eq!((mesh.vertex_count(), mesh.face_count()), (v, f), "{rel}");
            assert_eq!((report.vertices, report.faces), (v, f), "{rel}");
            assert_eq!(report.source_faces, f, "{rel}: all triangles");
            assert!(report.source_face.is_none(), "{rel}");
            if rel.ends_with(".obj") {
                assert!(mesh.uvs.is_some(), "{rel}: UVs expected");
            }
            if rel == "600k_900k/dragon_vrip.ply" {
                // 108 faces have two corners at the same position (duplicated vertices, zero
                // area, as the README says); `degenerate_faces` also counts slivers below its
                // area tolerance (274 in total when this was written).
                let zero_area = mesh.face_areas().iter().filter(|&&a| a == 0.0).count();
                assert_eq!(zero_area, 108, "{rel}");
                assert!(report.degenerate_faces >= 108, "{rel}");
            }
        }

        let apple = root.join("../realdata/textured-gt/apple/Apple_v01_l3.obj");
        if apple.is_file() {
            let (mesh, report) = load(&apple, &LoadOptions::default()).unwrap();
            assert_eq!((report.vertices, report.faces), (16436, 32868));
            let colors = mesh
                .vertex_colors
                .as_ref()
                .expect("apple has vertex colours");
            assert_eq!(colors.len(), 16436);
            // First `v` line: 0.364706 0.047059 0.031373.
            assert!((colors[0][0] - 0.364706).abs() < 1e-6);
            assert!((colors[0][2] - 0.031373).abs() < 1e-6);
            assert!(mesh.uvs.is_some());
        } else {
            eprintln!("real_meshes_load: {} absent, skipped", apple.display());
        }
    }
}
