//! Tables of the studies: Table 1 (the ablation, per truth definition, averaged over meshes
//! with bootstrap intervals, and per mesh), the sample-efficiency curves, and Table 2
//! (coverage by face-count bucket), as Markdown and JSON.

use serde::Serialize;

use crate::ablation::{pipeline_label, MeshResult, PipelineResult, Replicates, PIPELINES};
use crate::coverage::{table2, CoverageRow};
use crate::resample::{bootstrap_interval, mean};
use crate::score;

/// The metrics of Table 1, in column order; `ic_*` are internal consistency.
pub const COLUMNS: [&str; 6] = ["sauc", "cc", "kl", "sim", "nss", "auc_judd"];

/// One pipeline's row of Table 1 averaged over meshes.
#[derive(Debug, Clone, Serialize)]
pub struct MeanRow {
    pub pipeline: String,
    pub label: String,
    pub meshes: usize,
    pub coverage: Option<f64>,
    pub ic_odd_even: Option<f64>,
    pub ic_odd_even_ci: Option<[f64; 2]>,
    pub ic_split_half: Option<f64>,
    pub ic_split_half_ci: Option<[f64; 2]>,
    pub cc_ci: Option<[f64; 2]>,
    pub kl_ci: Option<[f64; 2]>,
    /// Mean over meshes of each metric of [`COLUMNS`] (and `se`).
    pub metrics: std::collections::BTreeMap<String, Option<f64>>,
    /// Mean over meshes of the sample-efficiency curve: (participants, CC with all, CC with truth).
    pub efficiency: Vec<(usize, Option<f64>, Option<f64>)>,
}

/// Table 1 for one truth definition.
#[derive(Debug, Clone, Serialize)]
pub struct Table1 {
    pub truth_width: f64,
    pub rows: Vec<MeanRow>,
    /// Paired differences between pipelines, with intervals from the same replicates.
    pub differences: Vec<Difference>,
}

/// The pairs of pipelines whose differences Table 1 reports: the headline comparison, then
/// acquisition and diffusion each with the other held fixed.
pub const PAIRS: [(&str, &str); 4] = [
    ("vcs_hcd", "srs_euclidean"),
    ("vcs_hcd", "srs_hcd"),
    ("vcs_hcd", "vcs_euclidean"),
    ("vcs_euclidean", "srs_euclidean"),
];

/// `a - b` for one statistic, averaged over meshes, with a bootstrap interval. The replicates
/// of a mesh resample the same participants for every pipeline, so the difference of two
/// pipelines' replicates is a replicate of their difference: paired, and much tighter than the
/// two separate intervals suggest.
#[derive(Debug, Clone, Serialize)]
pub struct Difference {
    pub a: String,
    pub b: String,
    pub statistic: String,
    pub estimate: Option<f64>,
    pub ci: Option<[f64; 2]>,
}

/// A pipeline's value of one statistic.
pub type Point = fn(&PipelineResult) -> Option<f64>;
/// A pipeline's bootstrap replicates of that statistic.
pub type Reps = fn(&Replicates) -> &Vec<Option<f64>>;

/// IC split-half, CC and KL, as [`Difference`] names them.
pub const STATISTICS: [(&str, Point, Reps); 3] = [
    ("ic_split_half", |p| p.ic_split_half, |r| &r.ic_split_half),
    ("cc", |p| Some(p.scores.cc), |r| &r.cc),
    ("kl", |p| Some(p.scores.kl), |r| &r.kl),
];

/// The mean over meshes of `a - b` for pairs `(a, b)` of one mesh each, with a bootstrap
/// interval from the per-replicate means of the differences: replicate k of both sides resamples
/// the same participants, so the interval is paired.
pub fn paired_mean(
    pairs: &[(&PipelineResult, &PipelineResult)],
    point: Point,
    reps: Reps,
    confidence: f64,
) -> (Option<f64>, Option<[f64; 2]>) {
    let estimate = mean(
        &pairs
            .iter()
            .filter_map(|(pa, pb)| Some(point(pa)? - point(pb)?))
            .collect::<Vec<_>>(),
    );
    let n = pairs
        .iter()
        .map(|(pa, pb)| reps(&pa.replicates).len().min(reps(&pb.replicates).len()))
        .min()
        .unwrap_or(0);
    let means: Vec<f64> = (0..n)
        .filter_map(|k| {
            mean(
                &pairs
                    .iter()
                    .filter_map(|(pa, pb)| {
                        Some(reps(&pa.replicates)[k]? - reps(&pb.replicates)[k]?)
                    })
                    .collect::<Vec<_>>(),
            )
        })
        .collect();
    let ci = estimate.and_then(|e| bootstrap_interval(&means, e, confidence, f64::INFINITY));
    (estimate, ci)
}

/// The paired differences of [`PAIRS`] for IC split-half, CC and KL at one truth width.
pub fn differences(results: &[MeshResult], width: f64, confidence: f64) -> Vec<Difference> {
    let mut out = Vec::new();
    for (a, b) in PAIRS {
        for (name, point, reps) in STATISTICS {
            let pairs: Vec<_> = results
                .iter()
                .filter_map(|r| r.truths.iter().find(|t| t.truth_width == width))
                .filter_map(|t| {
                    let pa = t.pipelines.iter().find(|p| p.pipeline == a)?;
                    let pb = t.pipelines.iter().find(|p| p.pipeline == b)?;
                    Some((pa, pb))
                })
                .collect();
            let (estimate, ci) = paired_mean(&pairs, point, reps, confidence);
            out.push(Difference {
                a: a.to_string(),
                b: b.to_string(),
                statistic: name.to_string(),
                estimate,
                ci,
            });
        }
    }
    out
}

/// Averages the per-mesh results of each truth width. Intervals of a mean over meshes come from
/// the per-replicate means (replicate b uses the same resampling index on every mesh).
pub fn table1(results: &[MeshResult], confidence: f64) -> Vec<Table1> {
    let mut widths: Vec<f64> = results
        .iter()
        .flat_map(|r| r.truths.iter().map(|t| t.truth_width))
        .collect();
    widths.sort_by(f64::total_cmp);
    widths.dedup();
    widths
        .into_iter()
        .map(|width| {
            let per_mesh: Vec<_> = results
                .iter()
                .filter_map(|r| r.truths.iter().find(|t| t.truth_width == width))
                .collect();
            let rows = PIPELINES
                .iter()
                .map(|&(strategy, method)| {
                    let name = crate::ablation::pipeline_name(strategy, method);
                    let p: Vec<_> = per_mesh
                        .iter()
                        .filter_map(|t| t.pipelines.iter().find(|p| p.pipeline == name))
                        .collect();
                    let avg = |f: &dyn Fn(&crate::ablation::PipelineResult) -> Option<f64>| {
                        mean(&p.iter().filter_map(|x| f(x)).collect::<Vec<_>>())
                    };
                    let replicate_ci =
                        |f: &dyn Fn(&crate::ablation::Replicates) -> &Vec<Option<f64>>,
                         estimate: Option<f64>,
                         max: f64| {
                            let n = p.iter().map(|x| f(&x.replicates).len()).min().unwrap_or(0);
                            let means: Vec<f64> = (0..n)
                                .filter_map(|b| {
                                    mean(
                                        &p.iter()
                                            .filter_map(|x| f(&x.replicates)[b])
                                            .collect::<Vec<_>>(),
                                    )
                                })
                                .collect();
                            bootstrap_interval(&means, estimate?, confidence, max)
                        };
                    let mut metrics = std::collections::BTreeMap::new();
                    for m in COLUMNS.iter().chain(&["se"]) {
                        metrics.insert(m.to_string(), avg(&|x| score::get(&x.scores, m)));
                    }
                    let sizes: Vec<usize> = p
                        .first()
                        .map(|x| x.efficiency.iter().map(|e| e.participants).collect())
                        .unwrap_or_default();
                    let efficiency = sizes
                        .iter()
                        .map(|&k| {
                            let at = |x: &crate::ablation::PipelineResult| {
                                x.efficiency.iter().find(|e| e.participants == k).cloned()
                            };
                            (
                                k,
                                avg(&|x| at(x).and_then(|e| e.cc_with_all)),
                                avg(&|x| at(x).and_then(|e| e.cc_with_truth)),
                            )
                        })
                        .collect();
                    let ic_odd_even = avg(&|x| x.ic_odd_even);
                    let ic_split_half = avg(&|x| x.ic_split_half);
                    MeanRow {
                        pipeline: name,
                        label: pipeline_label(strategy, method),
                        meshes: p.len(),
                        coverage: avg(&|x| Some(x.coverage)),
                        ic_odd_even,
                        ic_odd_even_ci: replicate_ci(&|r| &r.ic_odd_even, ic_odd_even, 1.0),
                        ic_split_half,
                        ic_split_half_ci: replicate_ci(&|r| &r.ic_split_half, ic_split_half, 1.0),
                        cc_ci: replicate_ci(&|r| &r.cc, metrics["cc"], 1.0),
                        kl_ci: replicate_ci(&|r| &r.kl, metrics["kl"], f64::INFINITY),
                        metrics,
                        efficiency,
                    }
                })
                .collect();
            Table1 {
                truth_width: width,
                rows,
                differences: differences(results, width, confidence),
            }
        })
        .collect()
}

fn f4(v: Option<f64>) -> String {
    v.map_or("n/a".into(), |v| format!("{v:.4}"))
}

fn with_ci(v: Option<f64>, ci: Option<[f64; 2]>) -> String {
    match (v, ci) {
        (Some(v), Some([lo, hi])) => format!("{v:.4} [{lo:.3}, {hi:.3}]"),
        (v, _) => f4(v),
    }
}

/// A truth definition in words.
pub fn truth_label(width: f64) -> String {
    if width <= 0.0 {
        "raw field".into()
    } else {
        format!("field smoothed along the surface, sigma = {width} of the diagonal")
    }
}

/// Table 1 and the efficiency curves as Markdown.
pub fn table1_markdown(
    tables: &[Table1],
    results: &[MeshResult],
    negatives: &str,
    confidence: f64,
) -> String {
    let pct = (confidence * 100.0).round();
    let mut s = String::from("# Ablation (Table 1)\n\n");
    s += &format!(
        "{} meshes: {}. Metrics of the all-participant map against the truth, averaged over \
         meshes; brackets: {pct}% bootstrap intervals over participants. sAUC negatives: {negatives}.\n",
        results.len(),
        results
            .iter()
            .map(|r| r.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    for t in tables {
        s += &format!("\n## Truth: {}\n\n", truth_label(t.truth_width));
        s += "| pipeline | coverage | IC odd/even (Eq. 12) | IC split-half | sAUC | CC | KL | SIM | NSS | AUC-Judd |\n";
        s += "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
        for r in &t.rows {
            let m = |k: &str| r.metrics.get(k).copied().flatten();
            s += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                r.label,
                r.coverage
                    .map_or("n/a".into(), |c| format!("{:.2}%", 100.0 * c)),
                with_ci(r.ic_odd_even, r.ic_odd_even_ci),
                with_ci(r.ic_split_half, r.ic_split_half_ci),
                f4(m("sauc")),
                with_ci(m("cc"), r.cc_ci),
                with_ci(m("kl"), r.kl_ci),
                f4(m("sim")),
                f4(m("nss")),
                f4(m("auc_judd")),
            );
        }
        if !t.differences.is_empty() {
            s += "\nPaired differences (a - b), means over meshes with paired bootstrap intervals:\n\n| a - b | IC split-half | CC | KL |\n|---|---:|---:|---:|\n";
            for (a, b) in PAIRS {
                let cell = |stat: &str| {
                    t.differences
                        .iter()
                        .find(|d| d.a == a && d.b == b && d.statistic == stat)
                        .map_or("n/a".to_string(), |d| signed_ci(d.estimate, d.ci))
                };
                s += &format!(
                    "| {} - {} | {} | {} | {} |\n",
                    label_of(a),
                    label_of(b),
                    cell("ic_split_half"),
                    cell("cc"),
                    cell("kl")
                );
            }
        }
        if let Some(first) = t.rows.first() {
            s += "\nSample efficiency: CC with the all-participant map / CC with the truth, by number of participants.\n\n| pipeline |";
            for (k, _, _) in &first.efficiency {
                s += &format!(" {k} |");
            }
            s += "\n|---|";
            s += &"---:|".repeat(first.efficiency.len());
            s += "\n";
            for r in &t.rows {
                s += &format!("| {} |", r.label);
                for (_, a, b) in &r.efficiency {
                    s += &format!(" {} / {} |", f2(*a), f2(*b));
                }
                s += "\n";
            }
        }
        s += "\nPer mesh (CC / KL / sAUC / IC split-half):\n\n| mesh |";
        for (st, me) in PIPELINES {
            s += &format!(" {} |", pipeline_label(st, me));
        }
        s += "\n|---|";
        s += &"---:|".repeat(PIPELINES.len());
        s += "\n";
        for r in results {
            let Some(tr) = r.truths.iter().find(|x| x.truth_width == t.truth_width) else {
                continue;
            };
            s += &format!("| {} |", r.name);
            for p in &tr.pipelines {
                s += &format!(
                    " {} / {} / {} / {} |",
                    f2(score::get(&p.scores, "cc")),
                    f2(score::get(&p.scores, "kl")),
                    f2(score::get(&p.scores, "sauc")),
                    f2(p.ic_split_half)
                );
            }
            s += "\n";
        }
    }
    s
}

/// The "Left out" list of a table, empty when nothing was left out.
pub(crate) fn left_out(skipped: &[serde_json::Value]) -> String {
    if skipped.is_empty() {
        return String::new();
    }
    let mut md = String::from("\nLeft out:\n\n");
    for s in skipped {
        md += &format!("- {}\n", s["error"].as_str().unwrap_or(""));
    }
    md
}

pub(crate) fn signed_ci(v: Option<f64>, ci: Option<[f64; 2]>) -> String {
    match (v, ci) {
        (Some(v), Some([lo, hi])) => format!("{v:+.4} [{lo:+.3}, {hi:+.3}]"),
        (Some(v), None) => format!("{v:+.4}"),
        _ => "n/a".into(),
    }
}

/// The display label of a pipeline name such as `vcs_hcd`.
pub(crate) fn label_of(name: &str) -> String {
    PIPELINES
        .iter()
        .find(|&&(s, m)| crate::ablation::pipeline_name(s, m) == name)
        .map_or(name.to_string(), |&(s, m)| pipeline_label(s, m))
}

fn f2(v: Option<f64>) -> String {
    v.map_or("n/a".into(), |v| format!("{v:.2}"))
}

/// Table 2 as Markdown: per bucket, then per mesh.
pub fn table2_markdown(rows: &[CoverageRow]) -> String {
    let ratio = |r: Option<f64>| r.map_or("n/a".into(), |r| format!("{r:.2}x"));
    let mut s = String::from(
        "# Coverage by resolution (Table 2)\n\nFraction of faces with at least one kept hit, VCS and SRS on the same simulated recording.\n\n| faces | meshes | VCS | SRS | VCS / SRS |\n|---|---:|---:|---:|---:|\n",
    );
    for b in table2(rows) {
        s += &format!(
            "| {} | {} | {:.2}% | {:.2}% | {} |\n",
            b.bucket,
            b.meshes,
            100.0 * b.vcs_coverage,
            100.0 * b.srs_coverage,
            ratio(b.ratio)
        );
    }
    s += "\n| mesh | faces | VCS | SRS | VCS / SRS |\n|---|---:|---:|---:|---:|\n";
    let mut sorted: Vec<&CoverageRow> = rows.iter().collect();
    sorted.sort_by_key(|r| r.faces);
    for r in sorted {
        s += &format!(
            "| {} | {} | {:.2}% | {:.2}% | {} |\n",
            r.name,
            r.faces,
            100.0 * r.vcs_coverage,
            100.0 * r.srs_coverage,
            ratio(r.ratio)
        );
    }
    s
}
