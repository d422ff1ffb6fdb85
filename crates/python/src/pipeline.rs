//! The pipeline's stages from Python: `sample` (Eqs. 1-5, 8), `diffuse` (Eqs. 9-11),
//! `evaluate` (the saliency metrics) and `simulate` (seeded observers). Parameters arrive as
//! the JSON of the Python dataclasses and are read by the library's own serde types, so an
//! unknown or mistyped field is an error and a missing one takes the library's default.

use meshgaze_diffusion::DiffusionParams;
use meshgaze_map::{face_to_vertex, MapParams, SaliencyMap};
use meshgaze_metrics::{derive_fixations, MetricsParams};
use meshgaze_sampling::{FaceHits, SamplingParams, SamplingSummary};
use meshgaze_simulate::SimulatorParams;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::arrays;
use crate::errors;
use crate::mesh::PyMesh;
use crate::recording::{check_frame, PyRecording, PyScene};

/// Parameters of type `T` from JSON, checked by `check`.
fn params<T: DeserializeOwned>(json: &str, what: &str) -> PyResult<T> {
    serde_json::from_str(json).map_err(|e| errors::param(format!("{what} parameters: {e}")))
}

pub fn to_json<T: Serialize>(value: &T) -> PyResult<String> {
    serde_json::to_string(value).map_err(|e| errors::MeshgazeError::new_err(e.to_string()))
}

/// The paper's defaults of every parameter set, as the library defines them (JSON): the
/// Python dataclasses are checked against these.
#[pyfunction]
pub fn defaults() -> PyResult<String> {
    to_json(&serde_json::json!({
        "sampling": SamplingParams::default(),
        "diffusion": DiffusionParams::default(),
        "map": MapParams::default(),
        "metrics": MetricsParams::default(),
        "simulator": SimulatorParams::default(),
    }))
}

/// Per-face hits of one sampling run (Eq. 8): all samples, odd and even samples (Eq. 12), and
/// per subject; counts as uint32, the arrays `meshgaze sample` writes.
#[pyclass(module = "meshgaze._meshgaze", name = "Hits", frozen)]
pub struct PyHits {
    /// `(F,)` uint32 kept hits per face over every sample (`face_hits.npy`).
    #[pyo3(get)]
    face_hits: Py<PyArray1<u32>>,
    /// The same from odd-numbered samples of each subject (`face_hits_odd.npy`).
    #[pyo3(get)]
    odd: Py<PyArray1<u32>>,
    /// The same from even-numbered samples (`face_hits_even.npy`).
    #[pyo3(get)]
    even: Py<PyArray1<u32>>,
    by_subject: Vec<Py<PyArray1<u32>>>,
    subjects: Vec<String>,
    summary: String,
}

impl PyHits {
    fn new(
        py: Python<'_>,
        hits: FaceHits,
        subjects: Vec<String>,
        summary: &SamplingSummary,
    ) -> PyResult<PyHits> {
        let out = PyHits {
            face_hits: arrays::vec1(py, hits.face_hits),
            odd: arrays::vec1(py, hits.face_hits_odd),
            even: arrays::vec1(py, hits.face_hits_even),
            by_subject: hits
                .face_hits_by_subject
                .into_iter()
                .map(|h| arrays::vec1(py, h))
                .collect(),
            subjects,
            summary: to_json(summary)?,
        };
        for a in [&out.face_hits, &out.odd, &out.even]
            .into_iter()
            .chain(&out.by_subject)
        {
            arrays::frozen(py, a)?;
        }
        Ok(out)
    }
}

#[pymethods]
impl PyHits {
    /// Subject name to its `(F,)` hits, in subject order (`face_hits_by_subject.npz`).
    #[getter]
    fn by_subject<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, h) in self.subjects.iter().zip(&self.by_subject) {
            d.set_item(name, h.clone_ref(py))?;
        }
        Ok(d)
    }

    #[getter]
    fn subjects(&self) -> Vec<String> {
        self.subjects.clone()
    }

    /// The sampling summary as a dict: counts, coverage, parameters and the alignment
    /// report, as in `summary.json`.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::json_to_py(py, &self.summary)
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "Hits({} faces, {} subjects)",
            numpy::PyUntypedArrayMethods::len(self.face_hits.bind(py)),
            self.subjects.len()
        )
    }
}

/// Casts `recording` against `mesh` as `meshgaze sample` does (one stimulus, raw samples):
/// the mesh's BVH is built on its first cast and reused after.
#[pyfunction]
#[pyo3(signature = (mesh, recording, scene, params_json, stimulus = None))]
pub fn sample(
    py: Python<'_>,
    mesh: &PyMesh,
    recording: &PyRecording,
    scene: Option<&PyScene>,
    params_json: &str,
    stimulus: Option<&str>,
) -> PyResult<PyHits> {
    let params: SamplingParams = params(params_json, "sampling")?;
    params.check().map_err(errors::param)?;
    let scene = scene.map(|s| s.scene.clone()).unwrap_or_default();
    let whole = &recording.recording;
    let (rec, scene) = match stimulus {
        Some(name) => {
            if !whole.stimuli.iter().any(|s| s == name) {
                return Err(errors::RecordingError::new_err(format!(
                    "stimulus {name:?}: no sample shows it; the recording shows: {}",
                    whole.stimuli.join(", ")
                )));
            }
            let scene = if scene.stimuli.is_empty() {
                scene
            } else {
                scene.for_stimulus(name).map_err(errors::SceneError::new_err)?.0
            };
            (std::sync::Arc::new(whole.select_stimulus(name)), scene)
        }
        None if whole.stimuli.len() > 1 => {
            return Err(errors::RecordingError::new_err(format!(
                "the recording shows {} stimuli ({}), but the mesh is one mesh: pick one with stimulus=",
                whole.stimuli.len(),
                whole.stimuli.join(", ")
            )))
        }
        None => (whole.clone(), scene),
    };
    check_frame(recording, &scene)?;
    let (hits, summary) = py.detach(|| {
        let caster = mesh.caster();
        meshgaze_pipeline::acquisition::cast_recording(
            &mesh.prepared.mesh,
            &caster,
            &rec,
            &scene,
            None,
            &params,
            &meshgaze_pipeline::Quiet,
        )
    });
    let meshgaze_pipeline::Hits::Counts(hits) = hits else {
        return Err(errors::input("a cast without weights gave weighted hits"));
    };
    PyHits::new(py, hits, rec.subjects.clone(), &summary)
}

/// The ground truth of one set of per-face hits (steps 3-6): vertex and face saliency in
/// [0, 1] and display colours, as `meshgaze diffuse` writes them.
#[pyclass(module = "meshgaze._meshgaze", name = "GroundTruth", frozen)]
pub struct PyGroundTruth {
    /// `(V,)` float32 per-vertex saliency in [0, 1] before gamma (`vertex_saliency.npy`).
    #[pyo3(get)]
    vertex_saliency: Py<PyArray1<f32>>,
    /// `(F,)` float32 normalized diffused density per face (`face_saliency.npy`).
    #[pyo3(get)]
    face_saliency: Py<PyArray1<f32>>,
    /// `(V, 3)` uint8 colours: colormap(saliency ^ gamma), as in `saliency.ply`.
    #[pyo3(get)]
    colors: Py<PyArray2<u8>>,
    /// Whether the hits were all zero (the map is then all zeros).
    #[pyo3(get)]
    empty: bool,
    diffusion_s: f64,
    map_s: f64,
}

#[pymethods]
impl PyGroundTruth {
    /// Seconds spent in diffusion (Eq. 9) and in the map (Eqs. 10-11).
    #[getter]
    fn timings(&self) -> (f64, f64) {
        (self.diffusion_s, self.map_s)
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "GroundTruth({} vertices, {} faces{})",
            numpy::PyUntypedArrayMethods::len(self.vertex_saliency.bind(py)),
            numpy::PyUntypedArrayMethods::len(self.face_saliency.bind(py)),
            if self.empty { ", empty" } else { "" }
        )
    }
}

impl PyGroundTruth {
    fn new(py: Python<'_>, gt: SaliencyMap, diffusion_s: f64, map_s: f64) -> PyResult<Self> {
        let out = PyGroundTruth {
            vertex_saliency: arrays::vec1(py, gt.vertex_saliency),
            face_saliency: arrays::vec1(py, gt.face_saliency),
            colors: arrays::rows(py, gt.colors),
            empty: gt.empty,
            diffusion_s,
            map_s,
        };
        arrays::frozen(py, &out.vertex_saliency)?;
        arrays::frozen(py, &out.face_saliency)?;
        arrays::frozen(py, &out.colors)?;
        Ok(out)
    }
}

/// Builds the ground truth of `hits` (one value per face, any integer or float dtype, finite
/// and >= 0) on `mesh`: diffusion by `diffusion_json`'s method (Eq. 9) through the mesh's
/// prepared kernel for these parameters (built by the first call), then the map.
#[pyfunction]
pub fn diffuse(
    py: Python<'_>,
    mesh: &PyMesh,
    hits: &Bound<'_, PyAny>,
    diffusion_json: &str,
    map_json: &str,
) -> PyResult<PyGroundTruth> {
    let diffusion: DiffusionParams = params(diffusion_json, "diffusion")?;
    diffusion.check().map_err(errors::param)?;
    let map: MapParams = params(map_json, "map")?;
    map.check().map_err(errors::param)?;
    let face_hits = arrays::hits(hits, "hits")?;
    let faces = mesh.prepared.mesh.faces.len();
    if face_hits.len() != faces {
        return Err(errors::input(format!(
            "the hits have {} values but the mesh has {faces} faces (were they sampled on another mesh?)",
            face_hits.len()
        )));
    }
    let prepared = mesh.prepared.clone();
    let (gt, timings) = py
        .detach(|| {
            mesh.kernels
                .get(&prepared, &diffusion)
                .ground_truth(&face_hits, &map)
        })
        .map_err(|e| errors::input(e.to_string()))?;
    PyGroundTruth::new(py, gt, timings.diffusion_s, timings.map_s)
}

/// Every saliency metric of `pred` against `truth` (equal-length float maps) as
/// `meshgaze eval`: fixations derived from the truth when none are given. Returns the scores
/// and the fixation rule as JSON.
#[pyfunction]
#[pyo3(signature = (pred, truth, params_json, fixations = None, negatives = None, mask = None))]
pub fn evaluate(
    py: Python<'_>,
    pred: &Bound<'_, PyAny>,
    truth: &Bound<'_, PyAny>,
    params_json: &str,
    fixations: Option<&Bound<'_, PyAny>>,
    negatives: Option<&Bound<'_, PyAny>>,
    mask: Option<&Bound<'_, PyAny>>,
) -> PyResult<String> {
    let params: MetricsParams = params(params_json, "metrics")?;
    params.check().map_err(errors::metrics)?;
    let pred = arrays::floats(pred, "pred", None)?;
    let truth = arrays::floats(truth, "truth", None)?;
    let mask = mask.map(|m| arrays::mask(m, "mask")).transpose()?;
    let negatives = negatives
        .map(|n| arrays::indices(n, "negatives", None))
        .transpose()?;
    let given = fixations
        .map(|f| arrays::indices(f, "fixations", None))
        .transpose()?;
    let (scores, rule) = py
        .detach(|| {
            let (fixations, rule) = match given {
                Some(f) => (f, None),
                None => {
                    let d = derive_fixations(&truth, mask.as_deref())?;
                    (d.indices, Some(d.rule))
                }
            };
            meshgaze_metrics::evaluate(
                &pred,
                &truth,
                &fixations,
                negatives.as_deref(),
                mask.as_deref(),
                &params,
            )
            .map(|s| (s, rule))
        })
        .map_err(errors::metrics)?;
    to_json(&serde_json::json!({ "scores": scores, "fixation_rule": rule }))
}

/// A simulation: the recording and scene to cast, the truth that drove it and every fixation.
#[pyclass(module = "meshgaze._meshgaze", name = "Simulation", frozen)]
pub struct PySimulation {
    #[pyo3(get)]
    recording: Py<PyRecording>,
    #[pyo3(get)]
    scene: Py<PyScene>,
    /// `(V,)` float32 per-vertex truth that drove target selection (`truth.npy`).
    #[pyo3(get)]
    truth: Py<PyArray1<f32>>,
    fixation_subject: Py<PyArray1<u32>>,
    fixation_face: Py<PyArray1<u32>>,
    fixation_start_t: Py<PyArray1<f64>>,
    fixation_duration_s: Py<PyArray1<f64>>,
    fixation_target: Py<PyArray2<f64>>,
}

#[pymethods]
impl PySimulation {
    /// Every fixation as arrays: subject index, face, start time, duration (s) and target
    /// point in the mesh frame, `(K,)` each and `(K, 3)` for the target (`fixations.csv`).
    #[getter]
    fn fixations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("subject", self.fixation_subject.clone_ref(py))?;
        d.set_item("face", self.fixation_face.clone_ref(py))?;
        d.set_item("start_t", self.fixation_start_t.clone_ref(py))?;
        d.set_item("duration_s", self.fixation_duration_s.clone_ref(py))?;
        d.set_item("target", self.fixation_target.clone_ref(py))?;
        Ok(d)
    }
}

/// Simulates observers looking at `mesh` as `meshgaze simulate` does; `truth` is one value per
/// vertex or per face (mapped to vertices, Eq. 10), or `None` for the procedural hotspots.
#[pyfunction]
#[pyo3(signature = (mesh, params_json, truth = None))]
pub fn simulate(
    py: Python<'_>,
    mesh: &PyMesh,
    params_json: &str,
    truth: Option<&Bound<'_, PyAny>>,
) -> PyResult<PySimulation> {
    let params: SimulatorParams = params(params_json, "simulator")?;
    params.check().map_err(errors::simulate)?;
    let prepared = mesh.prepared.clone();
    let truth = match truth {
        None => None,
        Some(t) => {
            let t = arrays::floats32(t, "truth", None)?;
            let (nv, nf) = (prepared.mesh.positions.len(), prepared.mesh.faces.len());
            if t.len() == nv {
                Some(t)
            } else if t.len() == nf {
                let faces: Vec<f64> = t.iter().map(|&v| v as f64).collect();
                Some(
                    face_to_vertex(&prepared.topology, &faces)
                        .into_iter()
                        .map(|v| v as f32)
                        .collect(),
                )
            } else {
                return Err(errors::input(format!(
                    "truth has {} values but the mesh has {nv} vertices and {nf} faces",
                    t.len()
                )));
            }
        }
    };
    let sim = py
        .detach(|| meshgaze_simulate::simulate(&prepared.mesh, truth.as_deref(), &params, &|_| {}))
        .map_err(errors::simulate)?;
    let f = &sim.fixations;
    Ok(PySimulation {
        recording: Py::new(py, PyRecording::new(sim.recording, None))?,
        scene: Py::new(py, PyScene { scene: sim.scene })?,
        truth: arrays::vec1(py, sim.truth),
        fixation_subject: arrays::vec1(py, f.iter().map(|x| x.subject).collect()),
        fixation_face: arrays::vec1(py, f.iter().map(|x| x.face).collect()),
        fixation_start_t: arrays::vec1(py, f.iter().map(|x| x.start_t).collect()),
        fixation_duration_s: arrays::vec1(py, f.iter().map(|x| x.duration_s).collect()),
        fixation_target: arrays::rows(py, f.iter().map(|x| x.target.to_array()).collect()),
    })
}

/// A classic predictor's per-vertex saliency in [0, 1] (`meshgaze_predict`): `method` is
/// `lee2005`, `curvature` or `uniform`, `params_json` the scales of Lee 2005.
#[pyfunction]
pub fn predict(
    py: Python<'_>,
    mesh: &PyMesh,
    method: &str,
    params_json: &str,
) -> PyResult<Py<PyArray1<f32>>> {
    let method: meshgaze_predict::Method = method.parse().map_err(errors::param)?;
    let p: meshgaze_predict::Lee2005Params = params(params_json, "predictor")?;
    p.check().map_err(errors::param)?;
    let prepared = mesh.prepared.clone();
    let map = py.detach(|| meshgaze_predict::predict(&prepared, method, &p));
    let out = arrays::vec1(py, map);
    arrays::frozen(py, &out)?;
    Ok(out)
}

/// A trained model's per-vertex saliency in [0, 1]: the model file of `meshgaze study
/// downstream` (`models/*.safetensors`), its surface points drawn with `seed`.
#[pyfunction]
pub fn predict_model(
    py: Python<'_>,
    mesh: &PyMesh,
    path: std::path::PathBuf,
    seed: u64,
) -> PyResult<Py<PyArray1<f32>>> {
    let predictor = meshgaze_pipeline::prediction::Predictor::load(&path)
        .map_err(|e| errors::input(format!("{e:#}")))?;
    let prepared = mesh.prepared.clone();
    let map = py
        .detach(|| {
            meshgaze_pipeline::prediction::predict_map(
                &prepared,
                &predictor,
                &Default::default(),
                seed,
            )
        })
        .map_err(|e| errors::input(format!("{e:#}")))?;
    let out = arrays::vec1(py, map.vertex_saliency);
    arrays::frozen(py, &out)?;
    Ok(out)
}
