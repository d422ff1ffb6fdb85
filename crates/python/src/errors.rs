//! The exception classes: one per library error type, all `MeshgazeError`s, each carrying the
//! library's message (which names the file, line, parameter or index at fault).

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(
    _meshgaze,
    MeshgazeError,
    PyException,
    "Base class of every error meshgaze raises."
);
create_exception!(
    _meshgaze,
    MeshError,
    MeshgazeError,
    "A mesh could not be read or is invalid (empty, non-finite, a face index out of range)."
);
create_exception!(
    _meshgaze,
    RecordingError,
    MeshgazeError,
    "A gaze recording or eye-tracker log could not be read, or does not fit its scene."
);
create_exception!(
    _meshgaze,
    SceneError,
    MeshgazeError,
    "A scene file could not be read or holds values out of range."
);
create_exception!(
    _meshgaze,
    ParameterError,
    MeshgazeError,
    "A parameter is unknown or out of its range."
);
create_exception!(
    _meshgaze,
    InputError,
    MeshgazeError,
    "An array passed in has the wrong dtype, shape or length, is not contiguous, or holds NaN or out-of-range values."
);
create_exception!(
    _meshgaze,
    SimulationError,
    MeshgazeError,
    "The observer simulator cannot run on this mesh and truth."
);
create_exception!(
    _meshgaze,
    BatchError,
    MeshgazeError,
    "A dataset manifest could not be read or checked, or a batch output folder could not be written."
);
create_exception!(
    _meshgaze,
    MetricsError,
    MeshgazeError,
    "A saliency metric is undefined for these maps (constant, empty, no fixations, ...)."
);

/// Adds the exception classes to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("MeshgazeError", py.get_type::<MeshgazeError>())?;
    m.add("MeshError", py.get_type::<MeshError>())?;
    m.add("RecordingError", py.get_type::<RecordingError>())?;
    m.add("SceneError", py.get_type::<SceneError>())?;
    m.add("ParameterError", py.get_type::<ParameterError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add("MetricsError", py.get_type::<MetricsError>())?;
    m.add("BatchError", py.get_type::<BatchError>())?;
    Ok(())
}

/// A library error as the Python exception of its kind.
pub fn mesh(e: meshgaze_mesh::MeshError) -> PyErr {
    MeshError::new_err(e.to_string())
}

pub fn gaze(e: meshgaze_gaze::GazeError) -> PyErr {
    match e {
        meshgaze_gaze::GazeError::Scene { .. } => SceneError::new_err(e.to_string()),
        e => RecordingError::new_err(e.to_string()),
    }
}

pub fn simulate(e: meshgaze_simulate::SimulateError) -> PyErr {
    use meshgaze_simulate::SimulateError as E;
    match e {
        E::BadParam { .. } => ParameterError::new_err(e.to_string()),
        e => SimulationError::new_err(e.to_string()),
    }
}

pub fn metrics(e: meshgaze_metrics::MetricsError) -> PyErr {
    match e {
        meshgaze_metrics::MetricsError::InvalidParam { .. } => {
            ParameterError::new_err(e.to_string())
        }
        e => MetricsError::new_err(e.to_string()),
    }
}

pub fn input(message: impl Into<String>) -> PyErr {
    InputError::new_err(message.into())
}

pub fn param(message: impl Into<String>) -> PyErr {
    ParameterError::new_err(message.into())
}
