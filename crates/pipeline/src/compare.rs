//! The six-pipeline comparison of the paper: {SRS, VCS} x {Direct, Euclidean, HCD}, each with
//! its ground truth and internal consistency, into one folder per pipeline and `compare.json`.

use std::path::Path;

use anyhow::Result;
use meshgaze_diffusion::{DiffusionParams, Method, PreparedDiffusion};
use meshgaze_export::write_json;
use meshgaze_map::MapParams;
use meshgaze_mesh::PreparedMesh;
use meshgaze_sampling::{SamplingSummary, Strategy};

use crate::consistency::consistency;
use crate::ground_truth::{ground_truth, gt_record, write_map};
use crate::progress::Progress;
use crate::records::{CompareRecord, CompareRow, Provenance};
use crate::run::Sampled;

/// The six pipelines, in the paper's order.
pub const PIPELINES: [(Strategy, Method); 6] = [
    (Strategy::Srs, Method::Direct),
    (Strategy::Srs, Method::Euclidean),
    (Strategy::Srs, Method::Hcd),
    (Strategy::Vcs, Method::Direct),
    (Strategy::Vcs, Method::Euclidean),
    (Strategy::Vcs, Method::Hcd),
];

/// A pipeline's short name, e.g. `vcs_hcd`.
pub fn pipeline_name(strategy: Strategy, method: Method) -> String {
    format!("{strategy:?}_{method:?}").to_lowercase()
}

/// A pipeline's display name, e.g. `VCS + HCD`.
pub fn pipeline_label(strategy: Strategy, method: Method) -> String {
    let m = match method {
        Method::Hcd => "HCD",
        Method::Euclidean => "Euclidean",
        Method::Direct => "Direct",
    };
    format!("{} + {m}", format!("{strategy:?}").to_uppercase())
}

/// What every pipeline of the comparison is built with.
pub struct ComparePlan<'a> {
    /// The diffusion parameters of each method.
    pub diffusion: &'a dyn Fn(Method) -> Result<DiffusionParams>,
    pub map: &'a MapParams,
    /// Random subject halves for the split-half consistency, and their seed.
    pub splits: usize,
    pub seed: u64,
}

/// Builds the ground truth of every (strategy, method) pair into `dir/<strategy>_<method>/`
/// with `plan`'s parameters, with consistencies, and writes `compare.json` and
/// `compare.md`.
pub fn compare(
    dir: &Path,
    prepared: &PreparedMesh,
    sampled: &[Sampled],
    plan: &ComparePlan,
    progress: &dyn Progress,
) -> Result<Vec<CompareRow>> {
    let (map, splits, seed) = (plan.map, plan.splits, plan.seed);
    let mut rows = Vec::new();
    progress.start("pipelines", 3 * sampled.len() as u64);
    for s in sampled {
        for method in [Method::Direct, Method::Euclidean, Method::Hcd] {
            let params = (plan.diffusion)(method)?;
            let name = pipeline_name(s.strategy, method);
            progress.phase(&name);
            let kernel = PreparedDiffusion::new(&prepared.mesh, &prepared.topology, &params);
            let (gt, timings) =
                ground_truth(prepared, &kernel, &s.hits.face_hits(), map, progress)?;
            let sub = dir.join(&name);
            std::fs::create_dir_all(&sub)?;
            let record = gt_record(prepared, &params, map, &s.source, &gt, timings);
            write_map(&sub, &prepared.mesh, &gt, &record)?;
            let consistency = consistency(prepared, &kernel, &s.hits, map, splits, seed);
            rows.push(CompareRow {
                pipeline: name,
                strategy: s.strategy,
                method,
                coverage: s.summary.coverage,
                rays_kept: s.summary.rays_kept,
                diffusion_s: timings.diffusion_s,
                consistency,
            });
            progress.add(1);
        }
    }
    progress.finish();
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

/// The sampling runs compared, as a Markdown table: samples, rays and coverage per strategy.
pub fn sampling_table(summaries: &[&SamplingSummary]) -> String {
    let mut s = String::from(
        "| strategy | samples | valid | rays cast | rays kept | faces hit | coverage |\n|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in summaries {
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {:.2}% |\n",
            format!("{:?}", r.strategy).to_uppercase(),
            r.samples_total,
            r.samples_valid,
            r.rays_cast,
            r.rays_kept,
            (r.coverage * r.faces as f64).round() as u64,
            100.0 * r.coverage,
        );
    }
    s
}
