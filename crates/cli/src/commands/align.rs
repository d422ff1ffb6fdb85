//! `meshgaze align`: the set-up of a recording as files one can look at: the mesh in the
//! world, the eyes, a subsample of the gaze rays and where they land, as PLY and as a PNG, with
//! the alignment report of a full sampling run.

use anyhow::Result;
use meshgaze_pipeline::acquisition::cast;
use meshgaze_pipeline::setup::{write_setup, SetupView};
use meshgaze_sampling::Caster;

use crate::args::SampleArgs;
use crate::progress::Bars;

#[derive(clap::Args)]
pub struct Args {
    /// The inputs and flags of `sample`; `--strict` fails on alignment warnings, writing
    /// nothing.
    #[command(flatten)]
    sample: SampleArgs,
    /// Gaze rays drawn in rays.ply and the picture, evenly spread over the recording.
    #[arg(long, default_value_t = 150)]
    rays: usize,
    /// Side of each view of setup.png in pixels.
    #[arg(long, default_value_t = 512)]
    size: u32,
}

pub fn run(args: Args) -> Result<()> {
    // === Parse
    let a = &args.sample;
    let params = a.sampling.params(a.strategy.into())?;
    let (inputs, mesh_path) = a.inputs()?;
    let out = a.out.open()?;
    // === Sample (for the report), then draw
    let caster = Caster::new(&inputs.prepared.mesh);
    let (_, summary, _) = cast(&inputs, &caster, &params, &Bars::default());
    crate::print::cast(&summary, a.gaze_format.strict)?;
    let view = SetupView {
        rays: args.rays,
        size: args.size,
    };
    let sources = a.sources(&mesh_path, &None);
    write_setup(
        out.path(),
        &inputs,
        &caster,
        &params,
        &summary,
        &sources,
        &view,
    )?;
    let dir = out.commit()?;
    println!(
        "wrote {} (mesh_world.ply, eyes.ply, rays.ply, hits.ply, setup.png, alignment.json)",
        dir.display()
    );
    Ok(())
}
