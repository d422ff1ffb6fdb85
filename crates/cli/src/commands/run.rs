//! `meshgaze run`: recording to finished ground truth in one go (sample + diffuse), and
//! `--compare` for the paper's six pipelines side by side with their internal consistency.

use std::time::Instant;

use anyhow::Result;
use meshgaze_pipeline::compare::compare_table;
use meshgaze_pipeline::run::file_hash;
use meshgaze_pipeline::{compare, pipeline_name, ComparePlan};
use meshgaze_sampling::Strategy;

use crate::args::{secs, GtArgs, MethodArg, SampleArgs};
use crate::progress::{Bars, Stages};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    sample: SampleArgs,
    /// HCD (geodesic diffusion), the Euclidean baseline, or Direct.
    #[arg(long, value_enum, default_value = "hcd")]
    method: MethodArg,
    #[command(flatten)]
    gt: GtArgs,
    /// Build all six pipelines (SRS/VCS x Direct/Euclidean/HCD) with their internal consistency.
    #[arg(long, conflicts_with_all = ["method", "strategy"])]
    compare: bool,
    /// Random subject halves for the split-half consistency.
    #[arg(long, default_value_t = 5)]
    splits: usize,
}

pub fn run(args: Args) -> Result<()> {
    // === Parse
    let mut stages = Stages::start();
    let a = &args.sample;
    if !args.compare {
        a.sampling.check_for(a.strategy.into())?;
        args.gt.check_for(args.method.into())?;
    }
    let (inputs, mesh_path) = a.inputs()?;
    let out = a.out.open()?;
    let sources = a.sources(&mesh_path, &file_hash(&a.gaze));
    // === Sample
    let strategies: Vec<Strategy> = if args.compare {
        vec![Strategy::Srs, Strategy::Vcs]
    } else {
        vec![a.strategy.into()]
    };
    let strict = a.gaze_format.strict;
    let params = strategies
        .iter()
        .map(|&s| a.sampling.params(s))
        .collect::<Result<Vec<_>>>()?;
    let visibility = a.sampling.params(Strategy::default())?;
    let sampled = meshgaze_pipeline::sample_strategies(
        out.path(),
        &inputs,
        params,
        &visibility,
        &sources,
        &Bars::default(),
        &mut |s| crate::print::cast(s, strict),
    )?;
    stages.add("load", inputs.load_s);
    stages.add("BVH", sampled[0].bvh_s);
    for s in &sampled {
        stages.add("casting", s.cast_s);
    }
    // === Ground truth
    if args.compare {
        let t = Instant::now();
        let (map, diffusion) = (args.gt.map()?, |m| args.gt.diffusion(m));
        let plan = ComparePlan {
            diffusion: &diffusion,
            map: &map,
            splits: args.splits,
            seed: a.sampling.seed.unwrap_or(0),
        };
        let rows = compare(
            out.path(),
            &inputs.prepared,
            &sampled,
            &plan,
            &Bars::default(),
        )?;
        stages.add("ground truths and consistency", secs(t));
        let dir = out.commit()?;
        println!("\n{}", compare_table(&rows));
        println!("wrote {}; {}", dir.display(), stages.summary());
        return Ok(());
    }
    let s = &sampled[0];
    let diffusion = args.gt.diffusion(args.method.into())?;
    let map = args.gt.map()?;
    let (gt, timings) = meshgaze_pipeline::run::write_run_map(
        out.path(),
        &inputs,
        s,
        &mesh_path,
        &diffusion,
        &map,
        &Bars::default(),
    )?;
    if gt.empty {
        eprintln!("warning: no kept hits: the map is all zeros");
    }
    let dir = out.commit()?;
    timings.add_to(&mut stages);
    println!(
        "{}: wrote {}; {}",
        pipeline_name(s.strategy, diffusion.method)
            .to_uppercase()
            .replace('_', " + "),
        dir.display(),
        stages.summary()
    );
    Ok(())
}
