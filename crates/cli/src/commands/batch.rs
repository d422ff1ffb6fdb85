//! `meshgaze batch`: a dataset manifest to one folder per item, training exports and the
//! dataset index (the work is in `meshgaze-batch`).

use std::path::PathBuf;

use anyhow::{bail, Result};
use meshgaze_batch::{run_batch, BatchOptions, Manifest, RunStatus, Shard};

#[derive(clap::Args)]
pub struct Args {
    /// The dataset manifest (docs/formats.md, "Dataset manifest").
    #[arg(long)]
    manifest: PathBuf,
    /// The dataset folder: `items/<item>/`, `items/<item>.npz`, `index.csv`, `index.json`.
    /// Shards may write into one folder at once.
    #[arg(long)]
    out: PathBuf,
    /// Worker threads for items and maps [default: all cores, or --threads].
    #[arg(long)]
    jobs: Option<usize>,
    /// Process only shard i of n (0 <= i < n): the items at positions i, i + n, ...
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    shard: Option<Shard>,
    /// Rebuild items that are done with the same parameters.
    #[arg(long)]
    force: bool,
}

fn parse_shard(s: &str) -> Result<Shard, String> {
    s.parse()
}

pub fn run(args: Args) -> Result<()> {
    if args.jobs == Some(0) {
        bail!("--jobs must be at least 1");
    }
    let manifest = Manifest::load(&args.manifest)?;
    let shard = args.shard.unwrap_or_default();
    let options = BatchOptions {
        jobs: args.jobs,
        shard,
        force: args.force,
    };
    let mine = (0..manifest.items.len()).filter(|&k| shard.owns(k)).count();
    let bar = crate::progress::bar(mine as u64, "items");
    let report = run_batch(&manifest, &args.out, &options, &|p| {
        bar.set_position(p.done as u64);
        bar.set_message(p.outcome.row.item.clone());
        if p.outcome.status == RunStatus::Failed {
            bar.suspend(|| {
                eprintln!(
                    "error: item {}: {}",
                    p.outcome.row.item,
                    p.outcome.row.error.as_deref().unwrap_or("failed")
                )
            });
        }
    })?;
    bar.finish_and_clear();
    println!("{}", report.describe(shard));
    let failed = report.count(RunStatus::Failed);
    if failed > 0 {
        bail!("{failed} item(s) failed: see index.csv");
    }
    Ok(())
}
