//! The pipeline steps that several commands run, with the CLI's progress bars and reports.

use std::path::Path;

use anyhow::Result;
use meshgaze_pipeline::{Inputs, Sampled, SamplingSources};
use meshgaze_sampling::Strategy;

use crate::args::{GtArgs, SamplingArgs};
use crate::progress::Bars;

/// Samples `strategies` into `dir/hits_<strategy>/` (printing each cast's report; with
/// `strict` an alignment warning is an error).
pub fn sample_strategies(
    dir: &Path,
    inputs: &Inputs,
    sampling: &SamplingArgs,
    strategies: &[Strategy],
    sources: &SamplingSources,
    strict: bool,
) -> Result<Vec<Sampled>> {
    let params = strategies
        .iter()
        .map(|&s| sampling.params(s))
        .collect::<Result<Vec<_>>>()?;
    let visibility = sampling.params(Strategy::default())?;
    meshgaze_pipeline::sample_strategies(
        dir,
        inputs,
        params,
        &visibility,
        sources,
        &Bars::default(),
        &mut |s| crate::print::cast(s, strict),
    )
}

/// The six pipelines of `sampled` into `dir` with `compare.json` (see
/// [`meshgaze_pipeline::compare`]).
pub fn compare(
    dir: &Path,
    inputs: &Inputs,
    sampled: &[Sampled],
    gt: &GtArgs,
    splits: usize,
    seed: u64,
) -> Result<Vec<meshgaze_pipeline::CompareRow>> {
    let map = gt.map()?;
    let diffusion = |m| gt.diffusion(m);
    let progress = Bars::default();
    let plan = meshgaze_pipeline::ComparePlan {
        diffusion: &diffusion,
        map: &map,
        splits,
        seed,
    };
    meshgaze_pipeline::compare(dir, &inputs.prepared, sampled, &plan, &progress)
}
