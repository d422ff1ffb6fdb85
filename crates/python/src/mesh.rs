//! `Mesh`: a loaded, oriented mesh with its topology (`meshgaze_mesh::PreparedMesh`), its BVH
//! built on first use and kept for every later `sample` on it.

use std::path::PathBuf;
use std::sync::{Arc, OnceLock};

use glam::Vec3;
use meshgaze_mesh::{io::LoadOptions, LoadReport, Mesh, PreparedMesh};
use meshgaze_sampling::Caster;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::arrays;
use crate::errors;
use crate::prepared::Kernels;

/// A triangle mesh ready for the pipeline: faces in file order with their winding made
/// consistent per component (unless `keep_orientation`), topology built.
#[pyclass(module = "meshgaze._meshgaze", name = "Mesh", frozen)]
pub struct PyMesh {
    pub prepared: Arc<PreparedMesh>,
    caster: OnceLock<Arc<Caster>>,
    pub kernels: Kernels,
    /// `(V, 3)` float32 positions in the file's units (read-only).
    #[pyo3(get)]
    vertices: Py<PyArray2<f32>>,
    /// `(F, 3)` uint32 vertex indices, winding made consistent (read-only).
    #[pyo3(get)]
    faces: Py<PyArray2<u32>>,
    report: String,
}

impl PyMesh {
    fn new(py: Python<'_>, prepared: PreparedMesh) -> PyResult<PyMesh> {
        let vertices = arrays::rows(
            py,
            prepared
                .mesh
                .positions
                .iter()
                .map(|p| p.to_array())
                .collect(),
        );
        let faces = arrays::rows(py, prepared.mesh.faces.clone());
        arrays::frozen(py, &vertices)?;
        arrays::frozen(py, &faces)?;
        let report = serde_json::to_string(&prepared.report)
            .map_err(|e| errors::MeshgazeError::new_err(e.to_string()))?;
        Ok(PyMesh {
            prepared: Arc::new(prepared),
            caster: OnceLock::new(),
            kernels: Kernels::default(),
            vertices,
            faces,
            report,
        })
    }

    /// The BVH of the mesh's faces, built once (`Caster::new`, as `meshgaze sample` builds it).
    pub fn caster(&self) -> Arc<Caster> {
        self.caster
            .get_or_init(|| Arc::new(Caster::new(&self.prepared.mesh)))
            .clone()
    }
}

#[pymethods]
impl PyMesh {
    /// A mesh from a `(V, 3)` float array of positions and a `(F, 3)` integer array of vertex
    /// indices (checked: finite positions, indices below V, at least one face).
    #[staticmethod]
    #[pyo3(signature = (vertices, faces, keep_orientation = false))]
    fn from_arrays(
        py: Python<'_>,
        vertices: &Bound<'_, PyAny>,
        faces: &Bound<'_, PyAny>,
        keep_orientation: bool,
    ) -> PyResult<PyMesh> {
        let v = arrays::floats32(vertices, "vertices", Some(3))?;
        let f = arrays::indices(faces, "faces", Some(3))?;
        let mesh = Mesh {
            positions: v.chunks_exact(3).map(Vec3::from_slice).collect(),
            faces: f.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
            ..Mesh::default()
        };
        mesh.validate(&PathBuf::from("<arrays>"))
            .map_err(errors::mesh)?;
        let report = LoadReport {
            path: PathBuf::from("<arrays>"),
            format: "arrays".into(),
            vertices: mesh.positions.len(),
            faces: mesh.faces.len(),
            source_faces: mesh.faces.len(),
            degenerate_faces: mesh.degenerate_faces().len(),
            ..LoadReport::default()
        };
        let prepared = py.detach(|| PreparedMesh::new(mesh, report, keep_orientation));
        PyMesh::new(py, prepared)
    }

    /// `(F, 3)` float32 unit face normals of that winding: the n_f of the grazing filter
    /// (Eq. 5). Degenerate faces have a zero normal.
    #[getter]
    fn normals(&self, py: Python<'_>) -> Py<PyArray2<f32>> {
        let n = self.prepared.mesh.face_normals();
        arrays::rows(py, n.iter().map(|v| v.to_array()).collect())
    }

    /// `(F,)` float64 face areas.
    #[getter]
    fn face_areas(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        arrays::vec1(py, self.prepared.mesh.face_areas())
    }

    #[getter]
    fn vertex_count(&self) -> usize {
        self.prepared.mesh.positions.len()
    }

    #[getter]
    fn face_count(&self) -> usize {
        self.prepared.mesh.faces.len()
    }

    /// The length of the AABB diagonal: the unit of `sigma` (step 1 of the method).
    #[getter]
    fn aabb_diagonal(&self) -> f32 {
        self.prepared.report.aabb_diagonal
    }

    /// The FNV-1a hash of positions and faces recorded in every output's `summary.json`.
    #[getter]
    fn hash(&self) -> String {
        self.prepared.report.hash.clone()
    }

    /// The load, topology and orientation report as a dict (the `mesh` record of
    /// `summary.json`).
    #[getter]
    fn report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::json_to_py(py, &self.report)
    }

    /// How many prepared diffusion kernels (one per parameter set, at most four) the mesh
    /// keeps for later `diffuse` calls.
    #[getter]
    fn prepared_kernels(&self) -> usize {
        self.kernels.len()
    }

    fn __len__(&self) -> usize {
        self.prepared.mesh.faces.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Mesh({} vertices, {} faces, hash {})",
            self.prepared.mesh.positions.len(),
            self.prepared.mesh.faces.len(),
            self.prepared.report.hash
        )
    }
}

/// Loads and prepares a mesh file as `meshgaze --mesh PATH [--weld F] [--keep-orientation]`.
#[pyfunction]
#[pyo3(signature = (path, weld = None, keep_orientation = false))]
pub fn load_mesh(
    py: Python<'_>,
    path: PathBuf,
    weld: Option<f32>,
    keep_orientation: bool,
) -> PyResult<PyMesh> {
    if let Some(w) = weld {
        if !(w.is_finite() && w >= 0.0) {
            return Err(errors::param(format!(
                "weld must be a non-negative fraction, got {w}"
            )));
        }
    }
    let options = LoadOptions {
        weld_tolerance: weld,
        keep_orientation,
    };
    let prepared = py
        .detach(|| PreparedMesh::open(&path, &options))
        .map_err(errors::mesh)?;
    PyMesh::new(py, prepared)
}
