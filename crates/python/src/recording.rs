//! `Recording` and `Scene`: a gaze recording (canonical CSV or a headset log through
//! `meshgaze_gaze::formats`) and how the mesh was shown.

use std::path::PathBuf;
use std::sync::Arc;

use meshgaze_gaze::formats::{
    ConvertOptions, Eye, EyeFrame, Format, LogSource, PoseJoin, SourceFrame,
};
use meshgaze_gaze::{Frame, Recording, Scene, Units};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::arrays;
use crate::errors;

/// Gaze samples of one or more subjects, in the canonical form (docs/formats.md).
#[pyclass(module = "meshgaze._meshgaze", name = "Recording", frozen)]
pub struct PyRecording {
    pub recording: Arc<Recording>,
    /// The world frame of a converted headset log, which the scene must share; `None` for
    /// canonical CSV, whose frame the scene declares.
    pub handedness: Option<Frame>,
    /// The self-check of a converted log, as JSON (docs/formats.md, "The self-check").
    pub self_check: Option<String>,
}

impl PyRecording {
    pub fn new(recording: Recording, handedness: Option<Frame>) -> PyRecording {
        PyRecording {
            recording: Arc::new(recording),
            handedness,
            self_check: None,
        }
    }
}

#[pymethods]
impl PyRecording {
    /// The self-check of a converted headset log as JSON (samples, usable share, invalid
    /// reasons, rate, gaze-to-head angle, eye-to-head distance, warnings); `None` for canonical
    /// CSV and simulations.
    #[getter]
    fn self_check_json(&self) -> Option<String> {
        self.self_check.clone()
    }

    /// Subject names in subject order (the order of `Hits.by_subject`).
    #[getter]
    fn subjects(&self) -> Vec<String> {
        self.recording.subjects.clone()
    }

    /// Stimulus names in order of first appearance (empty for a one-stimulus log).
    #[getter]
    fn stimuli(&self) -> Vec<String> {
        self.recording.stimuli.clone()
    }

    /// `(N,)` uint32 subject index of each sample.
    #[getter]
    fn subject_index(&self, py: Python<'_>) -> Py<PyArray1<u32>> {
        arrays::vec1(
            py,
            self.recording.samples.iter().map(|s| s.subject).collect(),
        )
    }

    /// `(N,)` float64 time of each sample in seconds from its subject's start.
    #[getter]
    fn t(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        arrays::vec1(py, self.recording.samples.iter().map(|s| s.t).collect())
    }

    /// `(N,)` bool: the tracker's validity flag of each sample.
    #[getter]
    fn valid(&self, py: Python<'_>) -> Py<PyArray1<bool>> {
        arrays::vec1(py, self.recording.samples.iter().map(|s| s.valid).collect())
    }

    /// `(N, 6)` float64 world ray of each sample (origin x, y, z, direction x, y, z), NaN
    /// where the sample is unusable (flagged invalid, NaN, zero direction).
    #[getter]
    fn world_rays(&self, py: Python<'_>) -> Py<PyArray2<f64>> {
        let rays = self
            .recording
            .samples
            .iter()
            .map(|s| match s.usable_ray() {
                Some(r) => [
                    r.origin.x,
                    r.origin.y,
                    r.origin.z,
                    r.direction.x,
                    r.direction.y,
                    r.direction.z,
                ],
                None => [f64::NAN; 6],
            })
            .collect();
        arrays::rows(py, rays)
    }

    /// The samples of one stimulus, as `sample --stimulus NAME` casts them.
    fn select_stimulus(&self, name: &str) -> PyResult<PyRecording> {
        if !self.recording.stimuli.iter().any(|s| s == name) {
            return Err(errors::RecordingError::new_err(format!(
                "no sample shows stimulus {name:?}; the recording shows: {}",
                self.recording.stimuli.join(", ")
            )));
        }
        Ok(PyRecording::new(
            self.recording.select_stimulus(name),
            self.handedness,
        ))
    }

    /// Writes the canonical CSV that `meshgaze sample --gaze` reads.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let rec = self.recording.clone();
        py.detach(move || {
            let mut csv = Vec::new();
            rec.write_csv(&mut csv)?;
            std::fs::write(&path, csv)
        })
        .map_err(|e| errors::RecordingError::new_err(e.to_string()))
    }

    fn __len__(&self) -> usize {
        self.recording.samples.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Recording({} samples, {} subjects, {} stimuli)",
            self.recording.samples.len(),
            self.recording.subjects.len(),
            self.recording.stimuli.len()
        )
    }
}

/// How the mesh was shown: position, orientation, size, up axis, turntable, units, handedness
/// (docs/formats.md, "Scene").
#[pyclass(module = "meshgaze._meshgaze", name = "Scene", frozen)]
pub struct PyScene {
    pub scene: Scene,
}

#[pymethods]
impl PyScene {
    /// The default scene: the mesh in world space as stored, unrotated (no `--scene`).
    #[new]
    fn new() -> PyScene {
        PyScene {
            scene: Scene::default(),
        }
    }

    /// Reads and checks a scene file (TOML), as `--scene PATH`.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<PyScene> {
        Ok(PyScene {
            scene: Scene::load(&path).map_err(|e| errors::SceneError::new_err(e.to_string()))?,
        })
    }

    /// The scene as TOML, the form `--scene` reads.
    fn to_toml(&self) -> String {
        self.scene.to_toml()
    }

    fn save(&self, path: PathBuf) -> PyResult<()> {
        std::fs::write(&path, self.scene.to_toml())
            .map_err(|e| errors::SceneError::new_err(format!("{}: {e}", path.display())))
    }

    /// Names of the `[stimuli.NAME]` sections.
    #[getter]
    fn stimuli(&self) -> Vec<String> {
        self.scene.stimuli.keys().cloned().collect()
    }

    fn __repr__(&self) -> String {
        format!("Scene({:?})", self.scene.to_toml())
    }
}

/// `name` as one of `choices` (the CLI's value names), or a parameter error.
fn choice<T: Copy>(what: &str, name: Option<&str>, choices: &[(&str, T)]) -> PyResult<Option<T>> {
    let Some(name) = name else {
        return Ok(None);
    };
    match choices.iter().find(|(n, _)| *n == name) {
        Some((_, v)) => Ok(Some(*v)),
        None => Err(errors::param(format!(
            "{what} must be one of {}, got {name:?}",
            choices.iter().map(|c| c.0).collect::<Vec<_>>().join(", ")
        ))),
    }
}

/// Reads a recording as `meshgaze sample --gaze PATH --gaze-format FORMAT` (or
/// `--gaze-profile PROFILE`) does: canonical CSV, or a headset log converted with the `convert`
/// options or a log profile (docs/formats.md). A conversion's self-check warnings become Python
/// warnings (errors with `strict`).
#[pyfunction]
#[pyo3(signature = (path, format = "canonical", *, profile = None, strict = false, subject = None,
    pose = None, eye = None, eye_frame = None, source_frame = None, mirror_x = false, units = "m",
    pose_join = "interpolate", pose_tolerance_ms = 20.0, min_confidence = None,
    combine_eyes = false, gaze_stream = None, pose_stream = None, marker_start = "start".to_string(),
    marker_end = "end".to_string()))]
#[allow(clippy::too_many_arguments)]
pub fn read_recording(
    py: Python<'_>,
    path: PathBuf,
    format: &str,
    profile: Option<String>,
    strict: bool,
    subject: Option<String>,
    pose: Option<PathBuf>,
    eye: Option<&str>,
    eye_frame: Option<&str>,
    source_frame: Option<&str>,
    mirror_x: bool,
    units: &str,
    pose_join: &str,
    pose_tolerance_ms: f64,
    min_confidence: Option<f64>,
    combine_eyes: bool,
    gaze_stream: Option<String>,
    pose_stream: Option<String>,
    marker_start: String,
    marker_end: String,
) -> PyResult<PyRecording> {
    let format: Format = format.parse().map_err(errors::param)?;
    let source = match (format, profile.as_deref()) {
        (Format::Canonical, None) => LogSource::Format(Format::Canonical),
        (Format::Canonical, Some(p)) => LogSource::choose(None, Some(p)).map_err(errors::gaze)?,
        (f, Some(_)) => {
            return Err(errors::param(format!(
                "give format ({f}) or profile, not both"
            )))
        }
        (f, None) => LogSource::Format(f),
    };
    if !(pose_tolerance_ms.is_finite() && pose_tolerance_ms >= 0.0) {
        return Err(errors::param(format!(
            "pose_tolerance_ms must be a non-negative number, not {pose_tolerance_ms}"
        )));
    }
    let options = ConvertOptions {
        subject,
        pose,
        eye: choice(
            "eye",
            eye,
            &[
                ("combined", Eye::Combined),
                ("left", Eye::Left),
                ("right", Eye::Right),
            ],
        )?,
        eye_frame: choice(
            "eye_frame",
            eye_frame,
            &[("head", EyeFrame::Head), ("world", EyeFrame::World)],
        )?,
        source_frame: choice(
            "source_frame",
            source_frame,
            &[
                ("openxr", SourceFrame::OpenXr),
                ("unity", SourceFrame::Unity),
            ],
        )?,
        mirror_x,
        units: choice("units", Some(units), &[("m", Units::M), ("mm", Units::Mm)])?
            .unwrap_or_default(),
        pose_join: choice(
            "pose_join",
            Some(pose_join),
            &[
                ("nearest", PoseJoin::Nearest),
                ("interpolate", PoseJoin::Interpolate),
            ],
        )?
        .unwrap_or(PoseJoin::Interpolate),
        pose_tolerance_ms,
        min_confidence,
        combine_eyes,
        gaze_stream,
        pose_stream,
        marker_start,
        marker_end,
        xdf: None,
    };
    let (converted, check) = py
        .detach(|| source.read_checked(&path, &options, strict))
        .map_err(errors::gaze)?;
    if format != Format::Canonical || profile.is_some() {
        for w in &check.warnings {
            let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
            PyErr::warn(
                py,
                &category,
                &std::ffi::CString::new(w.as_str()).unwrap_or_default(),
                1,
            )?;
        }
    }
    let mut recording = PyRecording::new(converted.recording, converted.handedness);
    if format != Format::Canonical || profile.is_some() {
        recording.self_check = serde_json::to_string(&check).ok();
    }
    Ok(recording)
}

/// A converted log's frame against the scene's, as `--gaze-format` checks them: they must
/// agree, or every ray is mirrored.
pub fn check_frame(recording: &PyRecording, scene: &Scene) -> PyResult<()> {
    meshgaze_gaze::formats::check_frame(recording.handedness, scene, "the log")
        .map_err(errors::RecordingError::new_err)
}
