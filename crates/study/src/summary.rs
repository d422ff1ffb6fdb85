//! The grid's summary: for each (level, sigma, noise, truth) the best pipeline by CC and by KL
//! with the paired bootstrap interval of its lead over the runner-up; the paired differences
//! between subdivision levels; HCD's heat/geodesic agreement where heat stood in; and the time
//! per stage. Written as `summary.md|json` and `levels.md|json`.

use std::path::Path;

use meshgaze_export::{write_atomic, write_json};
use serde::Serialize;
use serde_json::json;

use crate::ablation::{pipeline_name, PipelineResult, PIPELINES};
use crate::cell::{points, CellResult, Stages};
use crate::report::{
    label_of, left_out, paired_mean, signed_ci, truth_label, Point, Reps, STATISTICS,
};
use crate::resample::mean;
use crate::{AblationParams, StudyError};

/// A grid point's file stem, e.g. `L1_sigma0.02_noise0.5`.
pub fn point_name((level, sigma, noise): (u32, f64, f64)) -> String {
    format!("L{level}_sigma{sigma}_noise{noise}")
}

/// The best pipeline of one statistic at one (point, truth), and its lead over the runner-up.
#[derive(Debug, Clone, Serialize)]
pub struct Best {
    pub pipeline: String,
    pub value: Option<f64>,
    pub runner_up: String,
    pub runner_up_value: Option<f64>,
    /// Mean over meshes of the winner's advantage (CC: best - runner-up; KL: runner-up -
    /// best), positive by construction of the means.
    pub lead: Option<f64>,
    pub lead_ci: Option<[f64; 2]>,
}

/// One row of the summary.
#[derive(Debug, Clone, Serialize)]
pub struct SummaryRow {
    pub level: u32,
    /// Mean faces over the meshes.
    pub faces: f64,
    pub sigma: f64,
    pub noise_deg: f64,
    pub truth_width: f64,
    pub meshes: usize,
    pub by_cc: Option<Best>,
    pub by_kl: Option<Best>,
}

/// The cells of one (point, truth), one per mesh.
fn at<'a>(cells: &[&'a CellResult], point: (u32, f64, f64), width: f64) -> Vec<&'a CellResult> {
    let (level, sigma, noise) = point;
    cells
        .iter()
        .copied()
        .filter(|c| {
            c.key.level == level
                && c.key.sigma == sigma
                && c.key.noise_deg == noise
                && c.key.truth_width == width
        })
        .collect()
}

fn pipeline<'a>(c: &'a CellResult, name: &str) -> Option<&'a PipelineResult> {
    c.truth.pipelines.iter().find(|p| p.pipeline == name)
}

/// The best of the six pipelines by the mean over meshes of `point` (highest, or lowest with
/// `lower_is_better`), and its paired lead over the runner-up.
fn best(
    here: &[&CellResult],
    stat: (Point, Reps),
    lower_is_better: bool,
    confidence: f64,
) -> Option<Best> {
    let (point, reps) = stat;
    let mut means: Vec<(String, f64)> = PIPELINES
        .iter()
        .filter_map(|&(s, m)| {
            let name = pipeline_name(s, m);
            let v = mean(
                &here
                    .iter()
                    .filter_map(|c| pipeline(c, &name).and_then(point))
                    .collect::<Vec<_>>(),
            )?;
            Some((name, v))
        })
        .collect();
    means.sort_by(|a, b| {
        if lower_is_better {
            a.1.total_cmp(&b.1)
        } else {
            b.1.total_cmp(&a.1)
        }
    });
    let (first, second) = (means.first()?, means.get(1)?);
    let pairs: Vec<(&PipelineResult, &PipelineResult)> = here
        .iter()
        .filter_map(|c| {
            let (w, r) = (pipeline(c, &first.0)?, pipeline(c, &second.0)?);
            Some(if lower_is_better { (r, w) } else { (w, r) })
        })
        .collect();
    let (lead, lead_ci) = paired_mean(&pairs, point, reps, confidence);
    Some(Best {
        pipeline: first.0.clone(),
        value: Some(first.1),
        runner_up: second.0.clone(),
        runner_up_value: Some(second.1),
        lead,
        lead_ci,
    })
}

fn statistic(name: &str) -> (Point, Reps) {
    STATISTICS
        .iter()
        .find(|s| s.0 == name)
        .map(|s| (s.1, s.2))
        .unwrap_or((|_| None, |r| &r.cc))
}

/// The summary rows, in grid order.
pub fn summary_rows(cells: &[&CellResult], params: &AblationParams) -> Vec<SummaryRow> {
    let mut rows = Vec::new();
    for point in points(params) {
        for &width in &params.truth_widths {
            let here = at(cells, point, width);
            if here.is_empty() {
                continue;
            }
            rows.push(SummaryRow {
                level: point.0,
                faces: here.iter().map(|c| c.faces as f64).sum::<f64>() / here.len() as f64,
                sigma: point.1,
                noise_deg: point.2,
                truth_width: width,
                meshes: here.len(),
                by_cc: best(&here, statistic("cc"), false, params.confidence),
                by_kl: best(&here, statistic("kl"), true, params.confidence),
            });
        }
    }
    rows
}

/// One pipeline's paired difference between a level and the grid's first level.
#[derive(Debug, Clone, Serialize)]
pub struct LevelDifference {
    pub level: u32,
    pub base_level: u32,
    pub sigma: f64,
    pub noise_deg: f64,
    pub truth_width: f64,
    pub pipeline: String,
    pub meshes: usize,
    pub coverage: Option<f64>,
    pub coverage_base: Option<f64>,
    pub cc: Option<f64>,
    pub cc_ci: Option<[f64; 2]>,
    pub kl: Option<f64>,
    pub kl_ci: Option<[f64; 2]>,
}

/// Level minus first level, per pipeline, for every (sigma, noise, truth).
pub fn level_differences(cells: &[&CellResult], params: &AblationParams) -> Vec<LevelDifference> {
    let levels = params.levels();
    let Some(&base) = levels.first() else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for &level in levels.iter().skip(1) {
        for &sigma in &params.sigma_grid() {
            for &noise in &params.noise_grid() {
                for &width in &params.truth_widths {
                    let top = at(cells, (level, sigma, noise), width);
                    let bottom = at(cells, (base, sigma, noise), width);
                    for &(s, m) in &PIPELINES {
                        let name = pipeline_name(s, m);
                        let pairs: Vec<(&PipelineResult, &PipelineResult)> = top
                            .iter()
                            .filter_map(|c| {
                                let b = bottom.iter().find(|b| b.mesh == c.mesh)?;
                                Some((pipeline(c, &name)?, pipeline(b, &name)?))
                            })
                            .collect();
                        if pairs.is_empty() {
                            continue;
                        }
                        let (cc, cc_ci) = paired_mean(
                            &pairs,
                            statistic("cc").0,
                            statistic("cc").1,
                            params.confidence,
                        );
                        let (kl, kl_ci) = paired_mean(
                            &pairs,
                            statistic("kl").0,
                            statistic("kl").1,
                            params.confidence,
                        );
                        let coverage = |f: fn(&(&PipelineResult, &PipelineResult)) -> f64| {
                            mean(&pairs.iter().map(f).collect::<Vec<_>>())
                        };
                        out.push(LevelDifference {
                            level,
                            base_level: base,
                            sigma,
                            noise_deg: noise,
                            truth_width: width,
                            pipeline: name,
                            meshes: pairs.len(),
                            coverage: coverage(|p| p.0.coverage),
                            coverage_base: coverage(|p| p.1.coverage),
                            cc,
                            cc_ci,
                            kl,
                            kl_ci,
                        });
                    }
                }
            }
        }
    }
    out
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("n/a".into(), |v| format!("{v:.digits$}"))
}

fn truth_short(width: f64) -> String {
    if width <= 0.0 {
        "raw".into()
    } else {
        format!("{width}")
    }
}

/// Writes `summary.md|json` and `levels.md|json` into `out`.
pub fn write(
    out: &Path,
    cells: &[&CellResult],
    params: &AblationParams,
    skipped: &[serde_json::Value],
) -> Result<(), StudyError> {
    let rows = summary_rows(cells, params);
    let levels = level_differences(cells, params);
    let vcs_hcd = pipeline_name(
        meshgaze_sampling::Strategy::Vcs,
        meshgaze_diffusion::Method::Hcd,
    );
    let wins = |f: fn(&SummaryRow) -> &Option<Best>| {
        rows.iter()
            .filter(|r| f(r).as_ref().is_some_and(|b| b.pipeline == vcs_hcd))
            .count()
    };
    let (cc_wins, kl_wins) = (wins(|r| &r.by_cc), wins(|r| &r.by_kl));
    let agreement: Vec<serde_json::Value> = cells
        .iter()
        .filter(|c| !c.hcd_agreement.is_empty())
        .map(|c| json!({ "mesh": c.mesh, "key": c.key, "faces": c.faces, "cc": c.hcd_agreement }))
        .collect();
    let stages = stage_totals(cells, params);
    write_json(
        &out.join("summary.json"),
        &json!({
            "confidence": params.confidence,
            "rows": rows,
            "vcs_hcd_best": { "by_cc": cc_wins, "by_kl": kl_wins, "of": rows.len() },
            "hcd_heat_geodesic_cc": agreement,
            "stage_seconds": stages,
            "skipped": skipped,
        }),
    )?;
    write_json(&out.join("levels.json"), &json!({ "differences": levels }))?;
    let pct = (params.confidence * 100.0).round();
    let mut md = format!(
        "# Ablation grid: the best pipeline per cell\n\nMeans over meshes; lead = the best \
         pipeline's advantage over the runner-up (CC higher, KL lower), with its paired {pct}% \
         bootstrap interval (the same participant resamples for both).\n\n\
         | level | faces | sigma | noise (deg) | truth | meshes | best by CC | CC | lead [CI] | \
         best by KL | KL | lead [CI] |\n|---:|---:|---:|---:|---|---:|---|---:|---:|---|---:|---:|\n"
    );
    for r in &rows {
        let b = |x: &Option<Best>, d: usize| {
            x.as_ref().map_or("n/a | n/a | n/a".into(), |b| {
                format!(
                    "{} | {} | {}",
                    label_of(&b.pipeline),
                    opt(b.value, d),
                    signed_ci(b.lead, b.lead_ci)
                )
            })
        };
        md += &format!(
            "| {} | {:.0} | {} | {} | {} | {} | {} | {} |\n",
            r.level,
            r.faces,
            r.sigma,
            r.noise_deg,
            truth_short(r.truth_width),
            r.meshes,
            b(&r.by_cc, 4),
            b(&r.by_kl, 4)
        );
    }
    md += &format!(
        "\nVCS + HCD is best by CC in {cc_wins} of {n} rows and by KL in {kl_wins} of {n}.\n",
        n = rows.len()
    );
    if !agreement.is_empty() {
        md += "\nHCD by the heat kernel against geodesic HCD, CC of the all-participant maps:\n\n| mesh | level | sigma | noise | truth | SRS | VCS |\n|---|---:|---:|---:|---|---:|---:|\n";
        for c in cells.iter().filter(|c| !c.hcd_agreement.is_empty()) {
            let g = |s: &str| {
                opt(
                    c.hcd_agreement.iter().find(|a| a.0 == s).and_then(|a| a.1),
                    4,
                )
            };
            md += &format!(
                "| {} | {} | {} | {} | {} | {} | {} |\n",
                c.mesh,
                c.key.level,
                c.key.sigma,
                c.key.noise_deg,
                truth_short(c.key.truth_width),
                g("srs"),
                g("vcs")
            );
        }
    }
    md += "\nSeconds per stage, summed over the cells of each level:\n\n| level | cells | truth | simulate | refine | sampling | Direct | Euclidean | HCD | evaluation | total |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for (level, n, s, total) in &stages {
        md += &format!(
            "| {level} | {n} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {total:.1} |\n",
            s.truth, s.simulate, s.refine, s.sampling, s.direct, s.euclidean, s.hcd, s.evaluation
        );
    }
    md += &left_out(skipped);
    write_atomic(&out.join("summary.md"), md.as_bytes())?;
    write_atomic(
        &out.join("levels.md"),
        levels_markdown(&levels, params).as_bytes(),
    )?;
    Ok(())
}

/// Per level: cells, the stage sums and the cells' total seconds.
fn stage_totals(cells: &[&CellResult], params: &AblationParams) -> Vec<(u32, usize, Stages, f64)> {
    params
        .levels()
        .into_iter()
        .map(|level| {
            let here: Vec<&&CellResult> = cells.iter().filter(|c| c.key.level == level).collect();
            let mut s = Stages::default();
            for c in &here {
                s.truth += c.stages.truth;
                s.simulate += c.stages.simulate;
                s.refine += c.stages.refine;
                s.sampling += c.stages.sampling;
                s.direct += c.stages.direct;
                s.euclidean += c.stages.euclidean;
                s.hcd += c.stages.hcd;
                s.evaluation += c.stages.evaluation;
            }
            let total = here.iter().map(|c| c.seconds).sum();
            (level, here.len(), s, total)
        })
        .collect()
}

fn levels_markdown(levels: &[LevelDifference], params: &AblationParams) -> String {
    let pct = (params.confidence * 100.0).round();
    let mut md = format!(
        "# Subdivision levels: paired differences\n\nEach level minus the first, per pipeline, \
         means over meshes with paired {pct}% bootstrap intervals: the same recordings replayed \
         on the refined surface, the same participant resamples.\n"
    );
    let mut group = None;
    for d in levels {
        let g = (d.level, d.sigma, d.noise_deg, d.truth_width);
        if group != Some(g) {
            group = Some(g);
            md += &format!(
                "\n## Level {} - level {}, sigma {}, noise {} deg, truth: {}\n\n| pipeline | meshes | coverage | coverage (level {}) | CC | KL |\n|---|---:|---:|---:|---:|---:|\n",
                d.level,
                d.base_level,
                d.sigma,
                d.noise_deg,
                truth_label(d.truth_width),
                d.base_level
            );
        }
        let pct = |v: Option<f64>| v.map_or("n/a".into(), |v| format!("{:.2}%", 100.0 * v));
        md += &format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            label_of(&d.pipeline),
            d.meshes,
            pct(d.coverage),
            pct(d.coverage_base),
            signed_ci(d.cc, d.cc_ci),
            signed_ci(d.kl, d.kl_ci)
        );
    }
    md
}
