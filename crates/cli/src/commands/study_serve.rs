//! `meshgaze study init` and `meshgaze study serve`: the subjective study's trial set from
//! output folders, and the double-blind preference study in the browser (meshgaze-web).

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use meshgaze_web::study::config::StudyConfig;
use meshgaze_web::study::init::{build, InitOptions};

#[derive(clap::Args)]
pub struct InitArgs {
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
pub struct ServeArgs {
    /// The study file (`meshgaze study init`).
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

pub fn init(a: InitArgs) -> Result<()> {
    let [m_a, m_b] = a.methods.as_slice() else {
        bail!("--methods takes two names, A,B (e.g. vcs_hcd,srs_euclidean)");
    };
    let mut config = build(&InitOptions {
        from: a.from,
        methods: [m_a.clone(), m_b.clone()],
        reference: a.reference,
        truth: a.truth,
    })?;
    config.seed = a.seed.unwrap_or(config.seed);
    config.repeats = a.repeats.unwrap_or(config.repeats);
    config.validate().map_err(anyhow::Error::msg)?;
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

pub fn serve(a: ServeArgs) -> Result<()> {
    let config = StudyConfig::load(&a.config)?;
    let trials = config.trials.len() * config.repeats;
    if !a.host.is_loopback() {
        eprintln!(
            "warning: listening on {}: other machines can reach the study and its maps",
            a.host
        );
    }
    let server =
        meshgaze_web::study::server::start(config, &a.db, SocketAddr::new(a.host, a.port))?;
    println!(
        "serving the study ({trials} trials, answers in {}) on http://{} (Ctrl-C stops)",
        a.db.display(),
        server.addr()
    );
    server.wait()?;
    Ok(())
}
