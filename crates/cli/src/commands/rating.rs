//! `meshgaze rating`: the rater study. `init` writes the trial set (study.toml) from output
//! folders, `serve` runs the double-blind preference study in the browser with answers in
//! SQLite, `report` writes the statistics of the answers. Argument parsing, progress and
//! printing only: the study itself is meshgaze-rating.

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use meshgaze_rating::config::{parse_interval, StudyConfig};
use meshgaze_rating::init::{build, InitOptions};
use meshgaze_rating::report::{self, stats::Bootstrap, ReportParams};

use crate::args::OutArgs;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    rating: Rating,
}

#[derive(clap::Subcommand)]
enum Rating {
    /// The rater study's trial set (study.toml) from ablation or compare output folders.
    Init(InitArgs),
    /// The double-blind preference study in the browser, answers in SQLite.
    Serve(ServeArgs),
    /// The rater study's statistics from its database: report.md, report.json, figures.
    Report(Box<ReportArgs>),
}

pub fn run(args: Args) -> Result<()> {
    match args.rating {
        Rating::Init(a) => init(a),
        Rating::Serve(a) => serve(a),
        Rating::Report(a) => make_report(*a),
    }
}

#[derive(clap::Args)]
struct InitArgs {
    /// Output folders of `study ablation` or `run --compare` (or `demo`).
    #[arg(long = "from", num_args = 1.., required = true, value_name = "DIR")]
    from: Vec<PathBuf>,
    /// The two methods, as the folders name them: A,B (positive scores favour A).
    #[arg(long, value_delimiter = ',', num_args = 1, required = true)]
    methods: Vec<String>,
    /// The reference map: a `.npy` beside the pipelines or a pipeline name [default: truth].
    #[arg(long)]
    reference: Option<String>,
    /// The ablation truth definition (`raw`, `smooth_0.02`, ...) where there are several
    /// [default: the only one, else raw].
    #[arg(long)]
    truth: Option<String>,
    /// Seed of every rater's trial order and sides.
    #[arg(long)]
    seed: Option<u64>,
    /// Times each rater sees each trial.
    #[arg(long)]
    repeats: Option<usize>,
    /// The study file to write.
    #[arg(long, default_value = "study.toml")]
    out: PathBuf,
}

#[derive(clap::Args)]
struct ServeArgs {
    /// The study file (`meshgaze rating init`).
    #[arg(long)]
    config: PathBuf,
    /// The SQLite database of answers; created on first use, reused to resume.
    #[arg(long)]
    db: PathBuf,
    /// Address to listen on. Anything but loopback lets other machines take part.
    #[arg(long, default_value = "127.0.0.1")]
    host: IpAddr,
    /// Port to listen on (0: any free port).
    #[arg(long, default_value_t = 8090)]
    port: u16,
}

fn init(a: InitArgs) -> Result<()> {
    let [m_a, m_b] = a.methods.as_slice() else {
        bail!("--methods takes two names, A,B (e.g. vcs_hcd,srs_euclidean)");
    };
    let config = build(&InitOptions {
        from: a.from,
        methods: [m_a.clone(), m_b.clone()],
        reference: a.reference,
        truth: a.truth,
        seed: a.seed,
        repeats: a.repeats,
    })?;
    std::fs::write(&a.out, config.to_toml()?)
        .with_context(|| format!("writing {}", a.out.display()))?;
    println!(
        "wrote {}: {} trials ({}) comparing {} (A) with {} (B)",
        a.out.display(),
        config.trials.len() * config.repeats,
        config
            .trials
            .iter()
            .map(|t| t.mesh.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        config.methods[0],
        config.methods[1]
    );
    Ok(())
}

fn serve(a: ServeArgs) -> Result<()> {
    let config = StudyConfig::load(&a.config)?;
    let trials = config.trials.len() * config.repeats;
    if !a.host.is_loopback() {
        eprintln!(
            "warning: listening on {}: other machines can reach the study and its maps",
            a.host
        );
    }
    let server = meshgaze_rating::server::start(config, &a.db, SocketAddr::new(a.host, a.port))?;
    println!(
        "serving the study ({trials} trials, answers in {}) on http://{} (Ctrl-C stops)",
        a.db.display(),
        server.addr()
    );
    server.wait()?;
    Ok(())
}

#[derive(clap::Args)]
struct ReportArgs {
    /// The study database (`rating serve --db`), opened read-only.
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

fn make_report(a: ReportArgs) -> Result<()> {
    let interval = a.interval.as_deref().map(parse_interval).transpose();
    let interval = interval.map_err(|e| anyhow::anyhow!("--interval {e}"))?;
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
    println!("{}", built.describe());
    println!("wrote {}", out.display());
    Ok(())
}
