//! `meshgaze simulate`: realistic seeded observers looking at a mesh, for testing the pipeline
//! against a known truth.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use meshgaze_pipeline::records::{MeshRecord, SimulationSource};
use meshgaze_pipeline::simulation::{run_simulation, truth_per_vertex, write_simulation};

use crate::args::{secs, MeshArgs, OutArgs, SimulatorArgs};
use crate::progress::Bars;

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
    let sim = run_simulation(&prepared.mesh, truth.as_deref(), &params, &Bars::default())?;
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
