//! `meshgaze rating report`: the statistics of a subjective study's database as `report.md`,
//! `report.json` and the score figure (`scores.png`, `scores.svg`). Scores are the stored
//! polarity-corrected values: positive = method A (the config's first) judged better.
//! [`load`] reads the database, [`build`] computes every number, [`write`] writes the files.

pub mod fixture;
pub mod load;
pub mod plot;
pub mod stats;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

pub use load::{load, StudyData};
use stats::{Bootstrap, Intervals, Kde, SignTest, Summary, Wilcoxon};

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{path}: {source}")]
    Db {
        path: PathBuf,
        #[source]
        source: rusqlite::Error,
    },
    #[error("{path}: not a study database of this meshgaze: {message}")]
    Schema { path: PathBuf, message: String },
    #[error("{path}: {message}; the answers table disagrees with itself, so no report is made")]
    Inconsistent { path: PathBuf, message: String },
    #[error("{0}")]
    Input(String),
    #[error(transparent)]
    Output(#[from] meshgaze_export::ExportError),
    #[error("{0}")]
    Render(String),
}

/// The paper's interval for the share of scores inside, used when neither the flag nor the
/// study's config gives one.
pub const DEFAULT_INTERVAL: [f64; 2] = [0.30, 0.65];

/// Equal histogram bins over [-1, 1] (width 0.1).
pub const HISTOGRAM_BINS: usize = 20;

/// Choices of the report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReportParams {
    /// The interval for the share inside; `None`: the config's, else [`DEFAULT_INTERVAL`].
    pub interval: Option<[f64; 2]>,
    pub bootstrap: Bootstrap,
}

impl Default for ReportParams {
    fn default() -> ReportParams {
        ReportParams {
            interval: None,
            bootstrap: Bootstrap {
                replicates: 2000,
                confidence: 0.95,
                seed: 0,
            },
        }
    }
}

/// Methods A (positive scores) and B.
#[derive(Debug, Clone, Serialize)]
pub struct Methods {
    pub a: String,
    pub b: String,
}

/// The parameters every number was computed with.
#[derive(Debug, Clone, Serialize)]
pub struct Parameters {
    pub interval: [f64; 2],
    /// `flag`, `config` or `default`.
    pub interval_source: &'static str,
    pub bootstrap: Bootstrap,
    pub histogram_bins: usize,
    pub kde_grid_step: f64,
}

/// The kernel density estimate of the scores.
#[derive(Debug, Clone, Serialize)]
pub struct KdeRecord {
    pub kernel: &'static str,
    pub bandwidth: f64,
    pub bandwidth_rule: &'static str,
    pub boundary: &'static str,
    /// The highest point of the density on the grid.
    pub mode: f64,
}

/// Bootstrap percentile intervals, resampling raters (the clusters) and answers.
#[derive(Debug, Clone, Serialize)]
pub struct BootstrapRecord {
    pub over_raters: Intervals,
    pub over_answers: Intervals,
}

/// The mean score of one mesh or one rater.
#[derive(Debug, Clone, Serialize)]
pub struct GroupMean {
    pub name: String,
    pub n: usize,
    pub mean: f64,
    /// Percentile bootstrap over the group's answers; `None` below two answers.
    pub ci: Option<[f64; 2]>,
}

/// The histogram of the figure: `counts[i]` scores in `[edges[i], edges[i + 1])`, the last bin
/// closed.
#[derive(Debug, Clone, Serialize)]
pub struct Histogram {
    pub edges: Vec<f64>,
    pub counts: Vec<usize>,
}

/// Everything `report.json` holds (docs/formats.md, "Study report").
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub db: String,
    pub methods: Methods,
    pub parameters: Parameters,
    pub answers: usize,
    pub raters: usize,
    pub meshes: usize,
    pub trials: usize,
    pub summary: Summary,
    pub kde: KdeRecord,
    pub sign_test: SignTest,
    pub wilcoxon: Wilcoxon,
    pub bootstrap: BootstrapRecord,
    pub per_mesh: Vec<GroupMean>,
    pub per_rater: Vec<GroupMean>,
    pub histogram: Histogram,
    /// The KDE at steps of 0.01, as the figure draws it.
    #[serde(skip)]
    pub kde_curve: Vec<(f64, f64)>,
    pub figures: Figures,
}

impl Report {
    /// The headline of the report for the terminal: answers, raters, the mean and shares, the
    /// KDE mode and the two tests.
    pub fn describe(&self) -> String {
        format!(
            "{} vs {}: {} answers from {} raters; mean {:.3}, {:.1}% > 0, {:.1}% in [{:.2}, {:.2}], \
             KDE mode {:.3}; sign test p = {:.3e}, Wilcoxon p = {:.3e}",
            self.methods.a,
            self.methods.b,
            self.answers,
            self.raters,
            self.summary.mean,
            100.0 * self.summary.share_positive,
            100.0 * self.summary.share_interval,
            self.parameters.interval[0],
            self.parameters.interval[1],
            self.kde.mode,
            self.sign_test.p,
            self.wilcoxon.p
        )
    }
}

/// The figure files, relative to the report.
#[derive(Debug, Clone, Serialize)]
pub struct Figures {
    pub png: &'static str,
    pub svg: &'static str,
}

/// Scores grouped by a key, in key order.
fn grouped<'a>(
    data: &'a StudyData,
    key: impl Fn(&'a load::Answer) -> &'a str,
) -> BTreeMap<&'a str, Vec<f64>> {
    let mut groups: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    for a in &data.answers {
        groups.entry(key(a)).or_default().push(a.corrected);
    }
    groups
}

/// Computes the report of `data` (read from `db`); errors when there are no answers.
pub fn build(data: &StudyData, db: &Path, params: &ReportParams) -> Result<Report, ReportError> {
    if data.answers.is_empty() {
        return Err(ReportError::Input(format!(
            "{}: no answers yet: there is nothing to report",
            db.display()
        )));
    }
    let (interval, interval_source) = match (params.interval, data.interval) {
        (Some(i), _) => (i, "flag"),
        (None, Some(i)) => (i, "config"),
        (None, None) => (DEFAULT_INTERVAL, "default"),
    };
    crate::config::check_interval(interval).map_err(ReportError::Input)?;
    let b = &params.bootstrap;
    if b.replicates == 0 || !(b.confidence > 0.0 && b.confidence < 1.0) {
        return Err(ReportError::Input(format!(
            "bootstrap needs at least one replicate and a confidence in (0, 1), got {} and {}",
            b.replicates, b.confidence
        )));
    }
    let scores: Vec<f64> = data.answers.iter().map(|a| a.corrected).collect();
    let kde = Kde::silverman(&scores);
    let by_rater = grouped(data, |a| &a.rater);
    let by_mesh = grouped(data, |a| &a.mesh);
    let means = |groups: &BTreeMap<&str, Vec<f64>>, offset: u64| -> Vec<GroupMean> {
        groups
            .iter()
            .enumerate()
            .map(|(i, (name, x))| GroupMean {
                name: name.to_string(),
                n: x.len(),
                mean: stats::mean(x),
                ci: b.group_mean(x, offset + i as u64),
            })
            .collect()
    };
    let rater_clusters: Vec<Vec<f64>> = by_rater.values().cloned().collect();
    let counts = stats::histogram(&scores, HISTOGRAM_BINS);
    Ok(Report {
        db: db.display().to_string(),
        methods: Methods {
            a: data.methods[0].clone(),
            b: data.methods[1].clone(),
        },
        parameters: Parameters {
            interval,
            interval_source,
            bootstrap: *b,
            histogram_bins: HISTOGRAM_BINS,
            kde_grid_step: 2.0 / stats::KDE_GRID as f64,
        },
        answers: scores.len(),
        raters: by_rater.len(),
        meshes: by_mesh.len(),
        trials: data.trials.len(),
        summary: Summary::new(&scores, interval),
        kde: KdeRecord {
            kernel: "gaussian",
            bandwidth: kde.bandwidth,
            bandwidth_rule: "Silverman: 0.9 min(sd, IQR/1.34) n^(-1/5)",
            boundary: "reflection at -1 and +1",
            mode: kde.mode(stats::KDE_GRID),
        },
        sign_test: stats::sign_test(&scores),
        wilcoxon: stats::wilcoxon(&scores),
        bootstrap: BootstrapRecord {
            over_raters: b.over_raters(&rater_clusters, interval),
            over_answers: b.over_answers(&scores, interval),
        },
        per_mesh: means(&by_mesh, 0),
        // Rater streams start after the meshes', so no group shares one.
        per_rater: means(&by_rater, by_mesh.len() as u64),
        histogram: Histogram {
            edges: (0..=HISTOGRAM_BINS)
                .map(|i| -1.0 + 2.0 * i as f64 / HISTOGRAM_BINS as f64)
                .collect(),
            counts,
        },
        kde_curve: kde.grid(stats::KDE_GRID / 20),
        figures: Figures {
            png: "scores.png",
            svg: "scores.svg",
        },
    })
}

impl Report {
    /// The score figure.
    pub fn figure(&self) -> plot::Figure {
        plot::ScorePlot {
            methods: &[self.methods.a.clone(), self.methods.b.clone()],
            counts: &self.histogram.counts,
            kde: &self.kde_curve,
            bandwidth: self.kde.bandwidth,
            interval: self.parameters.interval,
            share_interval: self.summary.share_interval,
            answers: self.answers,
            raters: self.raters,
        }
        .figure()
    }

    /// `report.md`: the tables, with the figures linked.
    pub fn markdown(&self) -> String {
        let f = |v: f64| format!("{v:.3}");
        let pct = |v: f64| format!("{:.1}%", 100.0 * v);
        let ci = |c: Option<[f64; 2]>, fmt: &dyn Fn(f64) -> String| {
            c.map_or("-".to_string(), |[lo, hi]| {
                format!("[{}, {}]", fmt(lo), fmt(hi))
            })
        };
        let (s, p, r, a) = (
            &self.summary,
            &self.parameters,
            &self.bootstrap.over_raters,
            &self.bootstrap.over_answers,
        );
        let [lo, hi] = p.interval;
        let level = pct(p.bootstrap.confidence);
        let mut md = format!(
            "# Subjective study: {A} vs {B}\n\n\
             Database `{db}`: {n} answers from {raters} raters on {meshes} meshes ({trials} trials). \
             Scores are polarity-corrected: positive = **{A}** judged better, negative = **{B}**, \
             0 = subjective equality.\n\n\
             ![scores](scores.png)\n\n[scores.svg](scores.svg)\n\n\
             ## Scores\n\n\
             | statistic | value | {level} CI over raters | {level} CI over answers |\n|---|---:|---:|---:|\n",
            A = self.methods.a,
            B = self.methods.b,
            db = self.db,
            n = self.answers,
            raters = self.raters,
            meshes = self.meshes,
            trials = self.trials,
        );
        let rows: [(String, String, String, String); 8] = [
            ("mean".into(), f(s.mean), ci(r.mean, &f), ci(a.mean, &f)),
            (
                "median".into(),
                f(s.median),
                ci(r.median, &f),
                ci(a.median, &f),
            ),
            ("sd".into(), f(s.sd), "-".into(), "-".into()),
            (
                "share > 0".into(),
                pct(s.share_positive),
                ci(r.share_positive, &pct),
                ci(a.share_positive, &pct),
            ),
            (
                "share < 0".into(),
                pct(s.share_negative),
                "-".into(),
                "-".into(),
            ),
            (
                "share = 0".into(),
                pct(s.share_zero),
                "-".into(),
                "-".into(),
            ),
            (
                format!("share in [{lo:.2}, {hi:.2}] ({})", p.interval_source),
                pct(s.share_interval),
                ci(r.share_interval, &pct),
                ci(a.share_interval, &pct),
            ),
            (
                format!(
                    "KDE mode (h = {:.4}, Silverman, reflected)",
                    self.kde.bandwidth
                ),
                f(self.kde.mode),
                "-".into(),
                "-".into(),
            ),
        ];
        for (name, v, cr, ca) in rows {
            md += &format!("| {name} | {v} | {cr} | {ca} |\n");
        }
        let (st, w) = (&self.sign_test, &self.wilcoxon);
        md += &format!(
            "\n## Tests (two-sided)\n\n| test | n | zeros dropped | statistic | z | p | method |\n|---|---:|---:|---|---:|---:|---|\n\
             | sign | {} | {} | {} positive, {} negative | - | {:.4e} | {} |\n\
             | Wilcoxon signed-rank | {} | {} | W+ = {}, W- = {} | {} | {:.4e} | {} |\n",
            st.n, st.zeros, st.positive, st.negative, st.p, st.method,
            w.n, w.zeros, w.w_plus, w.w_minus,
            w.z.map_or("-".into(), |z| format!("{z:.4}")),
            w.p,
            match w.method {
                stats::WilcoxonMethod::Exact => "exact",
                stats::WilcoxonMethod::Normal if w.ties => "normal, tie + continuity corrections",
                stats::WilcoxonMethod::Normal => "normal, continuity correction",
                stats::WilcoxonMethod::None => "no non-zero score",
            }
        );
        for (title, groups) in [("mesh", &self.per_mesh), ("rater", &self.per_rater)] {
            md += &format!("\n## Per {title}\n\n| {title} | n | mean | {level} CI (over its answers) |\n|---|---:|---:|---:|\n");
            for g in groups {
                md += &format!(
                    "| {} | {} | {} | {} |\n",
                    g.name,
                    g.n,
                    f(g.mean),
                    ci(g.ci, &f)
                );
            }
        }
        md += &format!(
            "\nBootstrap: {} percentile replicates, seed {}; over raters resamples whole raters \
             (their answers are not independent), over answers resamples single answers.\n",
            p.bootstrap.replicates, p.bootstrap.seed
        );
        md
    }
}

/// Writes `report.json`, `report.md`, `scores.png` and `scores.svg` into `dir`, each file
/// atomically.
pub fn write(report: &Report, dir: &Path) -> Result<(), ReportError> {
    let figure = report.figure();
    meshgaze_export::write_atomic(&dir.join(report.figures.svg), figure.svg().as_bytes())?;
    meshgaze_render::save_png(&dir.join(report.figures.png), &figure.raster())
        .map_err(|e| ReportError::Render(e.to_string()))?;
    meshgaze_export::write_atomic(&dir.join("report.md"), report.markdown().as_bytes())?;
    meshgaze_export::write_json(&dir.join("report.json"), report)?;
    Ok(())
}

#[cfg(test)]
mod tests;
