//! Table 3 from the cells: per protocol (each pipeline's own ground truth, the items' truth) the
//! mean scores of every model and pipeline over the held-out meshes, and paired bootstrap
//! intervals over meshes for VCS + HCD minus SRS + Euclidean and the one-factor differences.

use std::path::Path;

use meshgaze_metrics::MetricsParams;
use meshgaze_render::figure::{line_chart, Series};
use serde::{Deserialize, Serialize};

use super::{Cell, Dataset, DownstreamParams, Folds};
use crate::resample::{mean, percentile_interval, stream};
use crate::StudyError;

/// The study's stream of the paired bootstrap over meshes.
const BOOTSTRAP_STREAM: u64 = 0xb007;

/// CC, KL, SIM and SE of a prediction against a map, and NSS and AUC-Judd against the item's
/// fixations; `None` where undefined (a constant prediction, no fixations).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MapScores {
    pub cc: Option<f64>,
    pub kl: Option<f64>,
    pub sim: Option<f64>,
    pub se: Option<f64>,
    pub nss: Option<f64>,
    pub auc_judd: Option<f64>,
}

/// The metrics of the table, with whether higher is better.
pub const METRICS: [(&str, bool); 6] = [
    ("cc", true),
    ("kl", false),
    ("sim", true),
    ("se", false),
    ("nss", true),
    ("auc_judd", true),
];

impl MapScores {
    /// Scores `pred` against `truth` (per vertex) and the fixated vertices.
    pub fn of(pred: &[f32], truth: &[f32], fixations: &[u32]) -> MapScores {
        use meshgaze_metrics as m;
        let eps = MetricsParams::default().eps;
        let fin = |v: Option<f64>| v.filter(|x| x.is_finite());
        let fixed = !fixations.is_empty();
        MapScores {
            cc: fin(m::cc(pred, truth)),
            kl: fin(m::kl(pred, truth, eps).ok()),
            sim: fin(m::sim(pred, truth).ok()),
            se: fin(m::se(pred, truth).ok()),
            nss: fin(fixed.then(|| m::nss(pred, fixations).ok()).flatten()),
            auc_judd: fin(fixed.then(|| m::auc_judd(pred, fixations).ok()).flatten()),
        }
    }

    /// A metric by name.
    pub fn get(&self, name: &str) -> Option<f64> {
        match name {
            "cc" => self.cc,
            "kl" => self.kl,
            "sim" => self.sim,
            "se" => self.se,
            "nss" => self.nss,
            "auc_judd" => self.auc_judd,
            _ => None,
        }
    }
}

/// One model on one pipeline's ground truth: means over the held-out meshes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub model: String,
    /// The ground truth trained on or judged against; `-` for a classic predictor against the
    /// items' truth, where no pipeline enters.
    pub pipeline: String,
    pub label: String,
    pub meshes: usize,
    pub mean: MapScores,
}

/// A paired difference of two pipelines for one model and metric: the mean over meshes of
/// (a - b) and its bootstrap interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Difference {
    pub model: String,
    /// `vcs_hcd - srs_euclidean` and so on.
    pub contrast: String,
    /// `both` (VCS + HCD against SRS + Euclidean), `acquisition` or `diffusion`.
    pub factor: String,
    pub metric: String,
    pub mean: Option<f64>,
    pub ci: Option<[f64; 2]>,
    pub meshes: usize,
}

/// One protocol's table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Protocol {
    /// `own` (each pipeline's ground truth, the paper's) or `truth` (the items' truth).
    pub protocol: String,
    pub rows: Vec<Row>,
    pub differences: Vec<Difference>,
}

/// What training a model cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cost {
    pub model: String,
    pub cells: usize,
    pub seconds_per_epoch: Option<f64>,
    pub train_s: f64,
    pub peak_mib: f64,
}

/// `table3.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table3 {
    pub dataset: String,
    pub dataset_hash: String,
    pub meshes: Vec<String>,
    pub meshes_with_truth: usize,
    pub left_out: Vec<String>,
    pub folds: Folds,
    pub params: DownstreamParams,
    pub protocols: Vec<Protocol>,
    pub costs: Vec<Cost>,
}

/// The contrasts where both pipelines are in the study: (a, b, factor).
const CONTRASTS: [(&str, &str, &str); 5] = [
    ("vcs_hcd", "srs_euclidean", "both"),
    ("vcs_euclidean", "srs_euclidean", "acquisition"),
    ("vcs_hcd", "srs_hcd", "acquisition"),
    ("srs_hcd", "srs_euclidean", "diffusion"),
    ("vcs_hcd", "vcs_euclidean", "diffusion"),
];

/// `SRS + Euclidean` for `srs_euclidean`; other names as they are.
pub fn label(pipeline: &str) -> String {
    let Some((a, d)) = pipeline.split_once('_') else {
        return pipeline.to_string();
    };
    let d = match d {
        "hcd" => "HCD".to_string(),
        other => {
            let mut c = other.chars();
            c.next()
                .map_or(String::new(), |f| f.to_uppercase().chain(c).collect())
        }
    };
    format!("{} + {d}", a.to_uppercase())
}

impl Table3 {
    /// The tables of `cells` over `data`.
    pub fn build(
        data: &Dataset,
        folds: &Folds,
        params: &DownstreamParams,
        cells: &[Cell],
    ) -> Table3 {
        let meshes: Vec<String> = data.items.iter().map(|i| i.name.clone()).collect();
        let with_truth = data.items.iter().filter(|i| i.truth.is_some()).count();
        let mut protocols = Vec::new();
        for protocol in ["own", "truth"] {
            if protocol == "truth" && with_truth == 0 {
                continue;
            }
            // Per (model, pipeline): the scores per mesh, in the dataset's order.
            let per_mesh = |model: &str, pipeline: &str| -> Vec<Option<MapScores>> {
                meshes
                    .iter()
                    .map(|m| {
                        cells
                            .iter()
                            .filter(|c| c.model == model)
                            .flat_map(|c| &c.scored)
                            .find(|s| &s.mesh == m && s.pipeline == pipeline)
                            .and_then(|s| {
                                if protocol == "own" {
                                    Some(s.own.clone())
                                } else {
                                    s.truth.clone()
                                }
                            })
                    })
                    .collect()
            };
            let mut rows = Vec::new();
            let mut differences = Vec::new();
            for model in &params.models {
                // A classic predictor learns nothing: against the truth it has one row.
                let classic = matches!(
                    super::Predictor::parse(model),
                    Ok(super::Predictor::Classic(_))
                );
                let pipelines = if protocol == "truth" && classic {
                    &params.pipelines[..1]
                } else {
                    &params.pipelines[..]
                };
                for p in pipelines {
                    let scores = per_mesh(model, p);
                    let metric_mean = |name: &str| {
                        mean(
                            &scores
                                .iter()
                                .flatten()
                                .filter_map(|s| s.get(name))
                                .collect::<Vec<_>>(),
                        )
                    };
                    let untrained = protocol == "truth" && classic;
                    rows.push(Row {
                        model: model.clone(),
                        pipeline: if untrained { "-".into() } else { p.clone() },
                        label: if untrained { "-".into() } else { label(p) },
                        meshes: scores.iter().flatten().count(),
                        mean: MapScores {
                            cc: metric_mean("cc"),
                            kl: metric_mean("kl"),
                            sim: metric_mean("sim"),
                            se: metric_mean("se"),
                            nss: metric_mean("nss"),
                            auc_judd: metric_mean("auc_judd"),
                        },
                    });
                }
                for (a, b, factor) in CONTRASTS {
                    if protocol == "truth" && classic {
                        break;
                    }
                    if !params.pipelines.iter().any(|p| p == a)
                        || !params.pipelines.iter().any(|p| p == b)
                    {
                        continue;
                    }
                    let (sa, sb) = (per_mesh(model, a), per_mesh(model, b));
                    for (metric, _) in METRICS {
                        let d: Vec<f64> = sa
                            .iter()
                            .zip(&sb)
                            .filter_map(|(x, y)| {
                                Some(x.as_ref()?.get(metric)? - y.as_ref()?.get(metric)?)
                            })
                            .collect();
                        differences.push(Difference {
                            model: model.clone(),
                            contrast: format!("{a} - {b}"),
                            factor: factor.to_string(),
                            metric: metric.to_string(),
                            mean: mean(&d),
                            ci: paired_interval(&d, params),
                            meshes: d.len(),
                        });
                    }
                }
            }
            protocols.push(Protocol {
                protocol: protocol.to_string(),
                rows,
                differences,
            });
        }
        let costs = params
            .models
            .iter()
            .map(|model| {
                let mine: Vec<&Cell> = cells.iter().filter(|c| &c.model == model).collect();
                let epochs: Vec<f64> = mine.iter().filter_map(|c| c.seconds_per_epoch).collect();
                Cost {
                    model: model.clone(),
                    cells: mine.len(),
                    seconds_per_epoch: mean(&epochs),
                    train_s: mine.iter().map(|c| c.train_s).sum(),
                    peak_mib: mine.iter().map(|c| c.peak_mib).fold(f64::NAN, f64::max),
                }
            })
            .collect();
        Table3 {
            dataset: data.root.display().to_string(),
            dataset_hash: data.hash.clone(),
            meshes,
            meshes_with_truth: with_truth,
            left_out: data.left_out.clone(),
            folds: folds.clone(),
            params: params.clone(),
            protocols,
            costs,
        }
    }

    /// `table3.md`: the paper's layout (model x ground truth; CC, KL, SIM, SE, NSS, AUC-Judd)
    /// per protocol, the paired differences, and the training cost.
    pub fn markdown(&self) -> String {
        let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.4}"));
        let signed = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:+.4}"));
        let mut s = format!(
            "# Table 3: predictors trained on each pipeline's ground truth\n\nDataset `{}` (hash {}): {} meshes, {} with an independent truth, {} folds over meshes (seed {}); {} epochs, {} points.{}\n",
            self.dataset,
            self.dataset_hash,
            self.meshes.len(),
            self.meshes_with_truth,
            self.folds.folds,
            self.folds.seed,
            self.params.epochs,
            self.params.points,
            if self.left_out.is_empty() { String::new() } else { format!(" Left out (not finished in the batch): {}.", self.left_out.join(", ")) }
        );
        for p in &self.protocols {
            s += &match p.protocol.as_str() {
                "own" => "\n## Against each pipeline's own ground truth (the paper's protocol)\n\nA smoother ground truth is easier to predict, whether or not it is closer to human attention.\n\n".to_string(),
                _ => "\n## Against the items' independent truth\n\nThe same predictions, scored against the truth each item's observers followed.\n\n".to_string(),
            };
            s += "| Model | Ground truth | CC ↑ | KL ↓ | SIM ↑ | SE ↓ | NSS ↑ | AUC-Judd ↑ | Meshes |\n|---|---|---|---|---|---|---|---|---|\n";
            for r in &p.rows {
                s += &format!(
                    "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                    r.model,
                    r.label,
                    f(r.mean.cc),
                    f(r.mean.kl),
                    f(r.mean.sim),
                    f(r.mean.se),
                    f(r.mean.nss),
                    f(r.mean.auc_judd),
                    r.meshes
                );
            }
            if p.differences.is_empty() {
                continue;
            }
            s += &format!(
                "\nPaired differences over meshes (mean, {:.0}% bootstrap interval, {} replicates):\n\n| Model | Contrast | Factor | ΔCC | ΔKL | ΔSIM | ΔSE |\n|---|---|---|---|---|---|---|\n",
                100.0 * self.params.level,
                self.params.bootstrap
            );
            let mut seen = Vec::new();
            for d in &p.differences {
                let key = (d.model.clone(), d.contrast.clone());
                if seen.contains(&key) {
                    continue;
                }
                seen.push(key);
                let cell = |metric: &str| {
                    p.differences
                        .iter()
                        .find(|x| {
                            x.model == d.model && x.contrast == d.contrast && x.metric == metric
                        })
                        .map_or("-".to_string(), |x| match x.ci {
                            Some([lo, hi]) => format!("{} [{lo:+.4}, {hi:+.4}]", signed(x.mean)),
                            None => signed(x.mean),
                        })
                };
                let (a, b) = d.contrast.split_once(" - ").unwrap_or((&d.contrast, ""));
                s += &format!(
                    "| {} | {} − {} | {} | {} | {} | {} | {} |\n",
                    d.model,
                    label(a),
                    label(b),
                    d.factor,
                    cell("cc"),
                    cell("kl"),
                    cell("sim"),
                    cell("se")
                );
            }
        }
        s += "\n## Cost (cells run two at a time; s / epoch is per cell)\n\n| Model | Cells | s / epoch | Training s (all cells) | Peak MiB |\n|---|---|---|---|---|\n";
        for c in &self.costs {
            s += &format!(
                "| {} | {} | {} | {:.1} | {:.0} |\n",
                c.model,
                c.cells,
                c.seconds_per_epoch
                    .map_or("-".into(), |v| format!("{v:.3}")),
                c.train_s,
                c.peak_mib
            );
        }
        s
    }
}

/// The paired bootstrap interval of the mean of `d` (one difference per mesh): meshes drawn
/// with replacement, the same draws for every model, contrast and metric of the study.
fn paired_interval(d: &[f64], params: &DownstreamParams) -> Option<[f64; 2]> {
    if d.len() < 2 {
        return None;
    }
    let reps: Vec<f64> = (0..params.bootstrap as u64)
        .map(|b| {
            let mut rng = stream(params.seed, BOOTSTRAP_STREAM, b);
            let draw = crate::bootstrap(&(0..d.len()).collect::<Vec<_>>(), d.len(), &mut rng);
            draw.iter().map(|&i| d[i]).sum::<f64>() / d.len() as f64
        })
        .collect();
    percentile_interval(&reps, params.level)
}

/// The training curves of `model` (loss per epoch, one line per pipeline and fold) as a PNG.
pub fn save_curves(path: &Path, model: &str, cells: &[Cell]) -> Result<(), StudyError> {
    const COLOURS: [[u8; 3]; 6] = [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
    ];
    let mut pipelines: Vec<&str> = Vec::new();
    let mut series = Vec::new();
    for c in cells
        .iter()
        .filter(|c| c.model == model && !c.curve.is_empty())
    {
        let p = c.pipeline.as_deref().unwrap_or("-");
        if !pipelines.contains(&p) {
            pipelines.push(p);
        }
        let k = pipelines.iter().position(|x| *x == p).unwrap_or(0);
        // One legend entry per pipeline: its folds share its colour.
        let first = !series
            .iter()
            .any(|s: &Series| s.colour == COLOURS[k % COLOURS.len()]);
        series.push(Series {
            label: if first { label(p) } else { String::new() },
            colour: COLOURS[k % COLOURS.len()],
            points: c
                .curve
                .iter()
                .map(|e| ((e.epoch + 1) as f64, e.loss))
                .collect(),
        });
    }
    let fig = line_chart(
        &format!("{model}: training loss"),
        "epoch",
        "KL + (1 - CC)",
        &series,
    );
    meshgaze_render::save_png(path, &fig.raster()).map_err(|e| StudyError::Output(e.to_string()))
}
