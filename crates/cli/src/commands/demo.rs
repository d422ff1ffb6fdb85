//! `meshgaze demo`: the whole acquisition on a built-in procedural scene, no input needed.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use meshgaze_diffusion::Method;
use meshgaze_sampling::Strategy;
use meshgaze_study::demo::{run_demo, scene, DemoParams};

use crate::args::{output_dir, GtArgs, SamplingArgs, SimulatorArgs};
use crate::progress::{Bars, Stages};

#[derive(clap::Args)]
pub struct Args {
    /// Output folder; an existing one must be empty or hold a previous demo (which is replaced).
    #[arg(long, default_value = "meshgaze-demo")]
    out: PathBuf,
    /// Replace an existing output folder whole.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    sim: SimulatorArgs,
    /// Sampling flags; `--seed` seeds the simulation too.
    #[command(flatten)]
    sampling: SamplingArgs,
    #[command(flatten)]
    gt: GtArgs,
    /// Random subject halves for the split-half consistency.
    #[arg(long, default_value_t = 3)]
    splits: usize,
}

pub fn run(args: Args) -> Result<()> {
    let start = Instant::now();
    let mut simulator = args.sim.params(args.sampling.seed)?;
    if args.sim.up_axis.is_none() {
        // The procedural scene is built z up.
        simulator.up_axis = meshgaze_gaze::UpAxis::Z;
    }
    let params = DemoParams {
        simulator,
        sampling: args.sampling.params(Strategy::default())?,
        diffusion: args.gt.diffusion(Method::Hcd)?,
        map: args.gt.map()?,
        splits: args.splits,
        seed: args.sampling.seed.unwrap_or(0),
    };
    let prepared = scene();
    let mesh = &prepared.mesh;
    println!(
        "demo scene: {} vertices, {} faces, {} components (bumpy sphere, 4 thin towers, base, two plates 0.01 apart)",
        mesh.positions.len(),
        mesh.faces.len(),
        prepared.report.topology.components
    );
    // A rerun of the demo replaces its own previous output; any other folder needs --force.
    let previous_demo = args.out.join("demo_scene.ply").is_file();
    let out = output_dir(&args.out, args.force || previous_demo)?;
    let demo = run_demo(&out, prepared, &params, &Bars::default(), &mut |s| {
        crate::print::cast(s, false)
    })?;
    let dir = out.commit()?;
    print!("{}", demo.describe(&params.simulator, &dir));
    let mut stages = Stages::since(start);
    for (name, s) in ["simulation", "sampling", "ground truths", "figure"]
        .into_iter()
        .zip(demo.times)
    {
        stages.add(name, s);
    }
    println!("\nwrote {}; {}", dir.display(), stages.summary());
    Ok(())
}
