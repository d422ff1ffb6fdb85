//! `meshgaze simulate`: realistic seeded observers looking at a mesh, for testing the pipeline
//! against a known truth.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use meshgaze_export::{read_values, write_atomic, write_json, write_npy};
use meshgaze_gaze::UpAxis;
use meshgaze_map::face_to_vertex;
use meshgaze_mesh::{Mesh, PreparedMesh};
use meshgaze_simulate::{simulate, Simulation, SimulatorParams};

use super::common::{secs, MeshArgs, OutArgs};
use super::records::{MeshRecord, Provenance, SimulationRecord, SimulationSource};
use crate::progress;

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum UpAxisArg {
    Y,
    Z,
}

impl From<UpAxisArg> for UpAxis {
    fn from(u: UpAxisArg) -> UpAxis {
        match u {
            UpAxisArg::Y => UpAxis::Y,
            UpAxisArg::Z => UpAxis::Z,
        }
    }
}

/// Observer model flags; unset flags keep the defaults of [`SimulatorParams`] (docs/simulator.md).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SimulatorArgs {
    /// Simulator parameters as TOML (any field of docs/simulator.md); flags override it.
    #[arg(long, value_name = "TOML")]
    pub sim_params: Option<PathBuf>,
    /// Number of observers [default: 22].
    #[arg(long)]
    pub observers: Option<usize>,
    /// Trial length per observer in seconds [default: 25].
    #[arg(long)]
    pub duration: Option<f64>,
    /// Tracker rate in Hz [default: 90].
    #[arg(long)]
    pub rate: Option<f64>,
    /// Turntable speed in deg/s [default: 15].
    #[arg(long)]
    pub turntable: Option<f64>,
    /// Angular tracker noise, degrees per axis [default: 0.5].
    #[arg(long)]
    pub noise_deg: Option<f64>,
    /// World size (AABB diagonal) of the shown mesh in metres.
    #[arg(long)]
    pub mesh_size: Option<f64>,
    /// The mesh file's up axis [default: y].
    #[arg(long, value_enum)]
    pub up_axis: Option<UpAxisArg>,
}

impl SimulatorArgs {
    /// The parameters: file, then flags, then `seed` if given, over the defaults.
    pub fn params(&self, seed: Option<u64>) -> Result<SimulatorParams> {
        let mut p = match &self.sim_params {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("cannot read {}", path.display()))?;
                toml_params(&text).with_context(|| format!("{}", path.display()))?
            }
            None => SimulatorParams::default(),
        };
        if let Some(v) = self.observers {
            p.observers = v;
        }
        if let Some(v) = self.duration {
            p.duration_s = v;
        }
        if let Some(v) = self.rate {
            p.rate_hz = v;
        }
        if let Some(v) = self.turntable {
            p.turntable_deg_s = v;
        }
        if let Some(v) = self.noise_deg {
            p.tracker_noise_deg = v;
        }
        if let Some(v) = self.mesh_size {
            p.mesh_size_m = v;
        }
        if let Some(v) = self.up_axis {
            p.up_axis = v.into();
        }
        if let Some(v) = seed {
            p.seed = v;
        }
        p.check()?;
        Ok(p)
    }
}

fn toml_params(text: &str) -> Result<SimulatorParams> {
    toml::from_str(text).map_err(|e| anyhow::anyhow!("{e}"))
}

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    mesh: MeshArgs,
    /// Truth field: .npy or text, one value per vertex or per face (faces are mapped to
    /// vertices by Eq. 10); default: built-in procedural hotspots.
    #[arg(long)]
    truth: Option<PathBuf>,
    #[command(flatten)]
    sim: SimulatorArgs,
    /// Seed of the simulation [default: 0].
    #[arg(long)]
    seed: Option<u64>,
    // The output folder: recording.csv, scene.toml, truth.npy, fixations.csv, simulation.json.
    #[command(flatten)]
    out: OutArgs,
}

/// Runs the simulator with a progress bar.
pub fn run_simulation(
    mesh: &Mesh,
    truth: Option<&[f32]>,
    params: &SimulatorParams,
) -> Result<Simulation> {
    let bar = progress::bar(
        (params.observers * params.samples_per_observer()) as u64,
        "simulating",
    );
    let sim = simulate(mesh, truth, params, &|n| bar.inc(n))?;
    bar.finish_and_clear();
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

pub fn run(args: Args) -> Result<()> {
    // === Parse
    let start = Instant::now();
    let params = args.sim.params(args.seed)?;
    let prepared = args.mesh.open()?;
    let truth = match &args.truth {
        Some(p) => Some(truth_per_vertex(&prepared, p, &args.mesh.mesh)?),
        None => None,
    };
    let out = args.out.open()?;
    // === Simulate
    let sim = run_simulation(&prepared.mesh, truth.as_deref(), &params)?;
    // === Write
    let source = SimulationSource {
        mesh: MeshRecord::new(&args.mesh.mesh, &prepared),
        truth: args.truth.as_deref(),
        elapsed_s: secs(start),
    };
    write_simulation(out.path(), &sim, &params, Some(source))?;
    let dir = out.commit()?;
    println!(
        "simulated {} observers x {} samples ({} fixations) in {:.2} s; wrote {}",
        sim.recording.subjects.len(),
        params.samples_per_observer(),
        sim.fixations.len(),
        secs(start),
        dir.display()
    );
    Ok(())
}
