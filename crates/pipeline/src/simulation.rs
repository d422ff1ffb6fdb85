//! A simulation written as the files of a recording with known truth: `recording.csv`,
//! `scene.toml`, `truth.npy`, `fixations.csv` and `simulation.json`.

use std::path::Path;

use anyhow::{bail, Result};
use meshgaze_export::{read_values, write_atomic, write_json, write_npy};
use meshgaze_map::face_to_vertex;
use meshgaze_mesh::{Mesh, PreparedMesh};
use meshgaze_simulate::{simulate, Simulation, SimulatorParams};

use crate::progress::Progress;
use crate::records::{Provenance, SimulationRecord, SimulationSource};

/// Runs the simulator on `mesh` (with `truth` per vertex, else the built-in hotspots).
pub fn run_simulation(
    mesh: &Mesh,
    truth: Option<&[f32]>,
    params: &SimulatorParams,
    progress: &dyn Progress,
) -> Result<Simulation> {
    progress.start(
        "simulating",
        (params.observers * params.samples_per_observer()) as u64,
    );
    let sim = simulate(mesh, truth, params, &|n| progress.add(n))?;
    progress.finish();
    Ok(sim)
}

/// Writes a simulation's files into `dir`; `source` is none for the demo's built-in scene.
pub fn write_simulation(
    dir: &Path,
    sim: &Simulation,
    params: &SimulatorParams,
    source: Option<SimulationSource>,
) -> Result<()> {
    let mut csv = Vec::new();
    sim.recording.write_csv(&mut csv)?;
    write_atomic(&dir.join("recording.csv"), &csv)?;
    write_atomic(&dir.join("scene.toml"), sim.scene.to_toml().as_bytes())?;
    write_npy(&dir.join("truth.npy"), &sim.truth)?;
    let mut fx = String::from(
        "subject,start_t,duration_s,saccade_s,target_x,target_y,target_z,face,source\n",
    );
    for f in &sim.fixations {
        let name = sim
            .recording
            .subjects
            .get(f.subject as usize)
            .map_or("", String::as_str);
        fx += &format!(
            "{name},{:.6},{:.6},{:.6},{:.7},{:.7},{:.7},{},{:?}\n",
            f.start_t,
            f.duration_s,
            f.saccade_s,
            f.target.x,
            f.target.y,
            f.target.z,
            f.face,
            f.source
        );
    }
    write_atomic(&dir.join("fixations.csv"), fx.as_bytes())?;
    let record = SimulationRecord {
        provenance: Provenance::now(),
        observers: sim.recording.subjects.len(),
        samples: sim.recording.samples.len(),
        samples_invalid: sim.recording.skip_counts().total(),
        fixations: sim.fixations.len(),
        params,
        source,
    };
    write_json(&dir.join("simulation.json"), &record)?;
    Ok(())
}

/// Reads a truth field (`.npy`, or text with one value per line) for `prepared`: one value per
/// vertex, or one per face, which is brought to the vertices by the face-to-vertex mean of
/// Eq. 10 (e.g. a published per-face ground truth).
pub fn truth_per_vertex(
    prepared: &PreparedMesh,
    path: &Path,
    mesh_path: &Path,
) -> Result<Vec<f32>> {
    let t = read_values(path)?;
    let (nv, nf) = (prepared.mesh.positions.len(), prepared.mesh.faces.len());
    if t.len() == nv {
        return Ok(t);
    }
    if t.len() == nf {
        let faces: Vec<f64> = t.iter().map(|&v| v as f64).collect();
        return Ok(face_to_vertex(&prepared.topology, &faces)
            .into_iter()
            .map(|v| v as f32)
            .collect());
    }
    bail!(
        "{}: truth has {} values but {} has {nv} vertices and {nf} faces",
        path.display(),
        t.len(),
        mesh_path.display()
    )
}
