//! `meshgaze run`: recording to finished ground truth in one go (sample + diffuse), and
//! `--compare` for the paper's six pipelines side by side with their internal consistency.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use meshgaze_diffusion::Method;
use meshgaze_export::write_json;
use meshgaze_mesh::PreparedMesh;
use meshgaze_sampling::{SamplingSummary, Strategy};
use serde::Serialize;

use super::acquisition::{acquire_strategies, apply_fixations, write_visibility, Hits};
use super::common::{load_inputs, secs, write_hits, Inputs, SamplingArgs, SamplingSources};
use super::gt::{
    consistency, ground_truth, gt_record, pipeline_name, write_ground_truth, Consistency, GtArgs,
    MethodArg,
};
use super::records::{CompareRecord, GtRecord, MeshRecord, Provenance};
use super::sample;
use crate::progress::Stages;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    sample: sample::Args,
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

/// One row of the comparison.
#[derive(Debug, Clone, Serialize)]
pub struct CompareRow {
    pub pipeline: String,
    pub strategy: Strategy,
    pub method: Method,
    pub coverage: f64,
    pub rays_kept: u64,
    pub diffusion_s: f64,
    #[serde(flatten)]
    pub consistency: Consistency,
}

/// Hits of both strategies, sampled once each.
pub struct Sampled {
    pub strategy: Strategy,
    pub hits: Hits,
    pub summary: SamplingSummary,
    /// Seconds building the BVH (shared by all strategies) and casting this one.
    pub bvh_s: f64,
    pub cast_s: f64,
}

/// Builds the ground truth of every (strategy, method) pair into `dir/<strategy>_<method>/`,
/// with consistencies, and writes `compare.json` and `compare.md`.
pub fn compare(
    dir: &Path,
    prepared: &PreparedMesh,
    sampled: &[Sampled],
    gt_args: &GtArgs,
    splits: usize,
    seed: u64,
) -> Result<Vec<CompareRow>> {
    let map = gt_args.map()?;
    let mut rows = Vec::new();
    let bar = crate::progress::bar(3 * sampled.len() as u64, "pipelines");
    for s in sampled {
        for method in [Method::Direct, Method::Euclidean, Method::Hcd] {
            let diffusion = gt_args.diffusion(method)?;
            let name = pipeline_name(s.strategy, method);
            bar.set_message(name.clone());
            let (gt, timings) = ground_truth(prepared, &s.hits.face_hits(), &diffusion, &map)?;
            let sub = dir.join(&name);
            std::fs::create_dir_all(&sub)?;
            let record = gt_record(prepared, &diffusion, &map, &gt, timings);
            write_ground_truth(&sub, prepared, &gt, &record)?;
            let consistency = consistency(prepared, &s.hits, &diffusion, &map, splits, seed)?;
            rows.push(CompareRow {
                pipeline: name,
                strategy: s.strategy,
                method,
                coverage: s.summary.coverage,
                rays_kept: s.summary.rays_kept,
                diffusion_s: timings.diffusion_s,
                consistency,
            });
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    let record = CompareRecord {
        provenance: Provenance::now(),
        splits,
        seed,
        pipelines: &rows,
    };
    write_json(&dir.join("compare.json"), &record)?;
    meshgaze_export::write_atomic(&dir.join("compare.md"), compare_table(&rows).as_bytes())?;
    Ok(rows)
}

/// The comparison as a Markdown table.
pub fn compare_table(rows: &[CompareRow]) -> String {
    let f = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.4}"));
    let mut s = String::from(
        "| pipeline | coverage | IC (odd/even, Eq. 12) | IC (split-half by subject) | diffusion time |\n|---|---:|---:|---:|---:|\n",
    );
    for r in rows {
        s += &format!(
            "| {} | {:.2}% | {} | {} | {:.2} s |\n",
            r.pipeline.to_uppercase().replace('_', " + "),
            100.0 * r.coverage,
            f(r.consistency.ic_odd_even),
            f(r.consistency.ic_split_half),
            r.diffusion_s
        );
    }
    s
}

/// Samples `strategies` and writes each one's hits and visibility masks into
/// `dir/hits_<strategy>/`; with `strict`, an alignment warning is an error.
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
    let (bvh_s, acquired) = acquire_strategies(inputs, params, &visibility, strict)?;
    let mut out = Vec::new();
    for a in acquired {
        let strategy = a.params.strategy;
        let sub = dir.join(format!("hits_{strategy:?}").to_lowercase());
        std::fs::create_dir_all(&sub)?;
        let record = sources.record(inputs, &a.summary, bvh_s, a.cast_s, a.visibility_record);
        write_hits(&sub, &a.hits, &record)?;
        write_visibility(&sub, &a.visibility)?;
        out.push(Sampled {
            strategy,
            hits: a.hits,
            summary: a.summary,
            bvh_s,
            cast_s: a.cast_s,
        });
    }
    Ok(out)
}

pub fn run(args: Args) -> Result<()> {
    // === Parse
    let mut stages = Stages::start();
    let a = &args.sample;
    if !args.compare {
        a.sampling.check_for(a.strategy.into())?;
        args.gt.check_for(args.method.into())?;
    }
    let (mut inputs, mesh_path) =
        load_inputs(&a.mesh, &a.gaze, &a.gaze_format, a.scene.as_deref())?;
    apply_fixations(&mut inputs, &a.fixations)?;
    let out = a.out.open()?;
    let sources = SamplingSources {
        mesh: &mesh_path,
        gaze: &a.gaze,
        scene: a.scene.as_deref(),
    };
    // === Sample
    let strategies: Vec<Strategy> = if args.compare {
        vec![Strategy::Srs, Strategy::Vcs]
    } else {
        vec![a.strategy.into()]
    };
    let sampled = sample_strategies(
        out.path(),
        &inputs,
        &a.sampling,
        &strategies,
        &sources,
        a.gaze_format.strict,
    )?;
    stages.add("load", inputs.load_s);
    stages.add("BVH", sampled[0].bvh_s);
    for s in &sampled {
        stages.add("casting", s.cast_s);
    }
    // === Ground truth
    if args.compare {
        let t = Instant::now();
        let seed = a.sampling.seed.unwrap_or(0);
        let rows = compare(
            out.path(),
            &inputs.prepared,
            &sampled,
            &args.gt,
            args.splits,
            seed,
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
    let (gt, timings) = ground_truth(&inputs.prepared, &s.hits.face_hits(), &diffusion, &map)?;
    if gt.empty {
        eprintln!("warning: no kept hits: the map is all zeros");
    }
    // === Write
    let record = GtRecord {
        mesh: Some(MeshRecord::new(&mesh_path, &inputs.prepared)),
        sampling: Some(&s.summary),
        ..gt_record(&inputs.prepared, &diffusion, &map, &gt, timings)
    };
    write_ground_truth(out.path(), &inputs.prepared, &gt, &record)?;
    let dir: PathBuf = out.commit()?;
    stages.add("diffusion", timings.diffusion_s);
    stages.add("map", timings.map_s);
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
