//! `meshgaze._meshgaze`: the Python bindings of meshgaze. They only convert between NumPy /
//! Python values and the library crates (`meshgaze-mesh`, `-gaze`, `-sampling`, `-diffusion`,
//! `-map`, `-metrics`, `-simulate`, `-batch`); every computation is theirs, so the arrays equal the
//! CLI's bit for bit. Heavy calls release the GIL. The Python package `meshgaze`
//! (`python/meshgaze/`) wraps this module with parameter dataclasses and docstrings.

mod arrays;
mod batch;
mod errors;
mod mesh;
mod pipeline;
mod prepared;
mod recording;

use pyo3::prelude::*;

/// A JSON document as Python values (dicts, lists, numbers), through the standard library.
fn json_to_py<'py>(py: Python<'py>, json: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (json,))
}

#[pymodule]
fn _meshgaze(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add_class::<mesh::PyMesh>()?;
    m.add_class::<recording::PyRecording>()?;
    m.add_class::<recording::PyScene>()?;
    m.add_class::<pipeline::PyHits>()?;
    m.add_class::<pipeline::PyGroundTruth>()?;
    m.add_class::<pipeline::PySimulation>()?;
    m.add_function(wrap_pyfunction!(mesh::load_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(recording::read_recording, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::sample, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::diffuse, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::predict, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::predict_model, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::defaults, m)?)?;
    m.add_function(wrap_pyfunction!(batch::batch_items, m)?)?;
    m.add_function(wrap_pyfunction!(batch::batch_run_item, m)?)?;
    m.add_function(wrap_pyfunction!(batch::batch_rebuild_index, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
