//! `meshgaze study report`: the statistics of a subjective study's database (meshgaze-web's
//! `study::report`) as `report.md`, `report.json`, `scores.png` and `scores.svg` in `--out`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use meshgaze_web::study::report::{self, stats::Bootstrap, ReportParams};

use super::common::OutArgs;

#[derive(clap::Args)]
pub struct ReportArgs {
    /// The study database (`study serve --db`), opened read-only.
    #[arg(long)]
    db: PathBuf,
    /// The interval for the share of scores inside it, as LOW,HIGH [default: the study config's,
    /// else 0.30,0.65 as the paper reports].
    #[arg(long, value_name = "LOW,HIGH", allow_hyphen_values = true)]
    interval: Option<String>,
    /// Bootstrap replicates.
    #[arg(long, default_value_t = 2000)]
    bootstrap: usize,
    /// Level of the bootstrap percentile intervals, in (0, 1).
    #[arg(long, default_value_t = 0.95)]
    confidence: f64,
    /// Seed of the bootstrap.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    out: OutArgs,
}

pub fn run(a: ReportArgs) -> Result<()> {
    let interval = a.interval.as_deref().map(parse_interval).transpose()?;
    let params = ReportParams {
        interval,
        bootstrap: Bootstrap {
            replicates: a.bootstrap,
            confidence: a.confidence,
            seed: a.seed,
        },
    };
    let data = report::load(&a.db)?;
    let built = report::build(&data, &a.db, &params)?;
    let dir = a.out.open()?;
    report::write(&built, dir.path())
        .with_context(|| format!("writing {}", a.out.out.display()))?;
    let out = dir.commit()?;
    let (s, w) = (&built.summary, &built.wilcoxon);
    println!(
        "{} vs {}: {} answers from {} raters; mean {:.3}, {:.1}% > 0, {:.1}% in [{:.2}, {:.2}], \
         KDE mode {:.3}; sign test p = {:.3e}, Wilcoxon p = {:.3e}",
        built.methods.a,
        built.methods.b,
        built.answers,
        built.raters,
        s.mean,
        100.0 * s.share_positive,
        100.0 * s.share_interval,
        built.parameters.interval[0],
        built.parameters.interval[1],
        built.kde.mode,
        built.sign_test.p,
        w.p
    );
    println!("wrote {}", out.display());
    Ok(())
}

/// `LOW,HIGH` as an interval of the score scale.
fn parse_interval(text: &str) -> Result<[f64; 2]> {
    let bounds: Vec<f64> = text
        .split(',')
        .map(|b| b.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("--interval {text}: {e} (give LOW,HIGH, e.g. 0.30,0.65)"))?;
    let [lo, hi] = bounds[..] else {
        anyhow::bail!("--interval {text}: give two numbers, LOW,HIGH");
    };
    report::load::check_interval([lo, hi]).map_err(|e| anyhow::anyhow!("--interval: {e}"))
}
