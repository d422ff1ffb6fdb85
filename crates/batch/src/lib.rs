//! Dataset batches: a manifest ([`Manifest`], docs/formats.md "Dataset manifest") lists items
//! (a mesh with a recording or with pre-computed face hits) and pipelines; [`run_batch`]
//! processes a shard of the items into one folder each (`<out>/items/<item>/`, the files of
//! `meshgaze run`, one folder per pipeline) plus a training export (`<out>/items/<item>.npz`),
//! and rebuilds the dataset index (`index.csv`, `index.json`) from the item folders.
//!
//! Items are resumable (one whose `item.json` records the same parameter hash is skipped) and
//! atomic (built in a staging folder and renamed), so shards may run at once into one folder,
//! on one machine or on a shared file system, with no shared state. The mesh of consecutive
//! items is loaded once; its topology, BVH and each pipeline's
//! [`meshgaze_diffusion::PreparedDiffusion`] are built once and reused by all its items,
//! subjects and pipelines. [`run_item`] runs one item alone (for a cluster task).

pub mod index;
mod item;
pub mod manifest;
pub mod npz;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

pub use index::{rebuild as rebuild_index, Index, IndexRow, PipelineRow, Status, Timings};
pub use item::{param_hash, process_item, ItemOutcome, LoadedMesh, MeshContext, RunStatus};
pub use manifest::{Item, ItemDefaults, Manifest, Pipeline, ResolvedItem, Source};

/// Each item's record in its folder, also its index row.
pub const ITEM_RECORD: &str = "item.json";

/// Errors of a batch as a whole; an item's own errors go to its index row instead.
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    #[error("{}{}: {message}", path.display(), line.map_or(String::new(), |l| format!(", line {l}")))]
    Manifest {
        path: PathBuf,
        line: Option<usize>,
        message: String,
    },
    #[error("{}: {message}", path.display())]
    Io { path: PathBuf, message: String },
    #[error("{0}")]
    Invalid(String),
}

/// `<out>/items`.
pub fn items_dir(out: &Path) -> PathBuf {
    out.join("items")
}

/// `<out>/items/<name>`.
pub fn item_dir(out: &Path, name: &str) -> PathBuf {
    items_dir(out).join(name)
}

/// Shard `index` of `count` (`--shard i/n`, 0 <= i < n): the items whose position in the
/// manifest is `index` modulo `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Default for Shard {
    fn default() -> Self {
        Shard { index: 0, count: 1 }
    }
}

impl std::str::FromStr for Shard {
    type Err = String;
    /// `i/n` with 0 <= i < n.
    fn from_str(s: &str) -> Result<Shard, String> {
        let bad = || format!("shard {s:?}: expected i/n with 0 <= i < n, e.g. 0/4");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            i.trim().parse::<usize>().map_err(|_| bad())?,
            n.trim().parse::<usize>().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// Whether item `position` of the manifest is this shard's.
    pub fn owns(&self, position: usize) -> bool {
        position % self.count == self.index
    }
}

/// How [`run_batch`] runs.
#[derive(Debug, Clone, Default)]
pub struct BatchOptions {
    /// Worker threads (items and maps in parallel); `None`: all cores.
    pub jobs: Option<usize>,
    pub shard: Shard,
    /// Rebuild items even when they are done with the same parameter hash.
    pub force: bool,
}

/// What [`run_batch`] reports after each item.
#[derive(Debug, Clone, Copy)]
pub struct Progress<'a> {
    /// Items of this shard finished so far, and in all.
    pub done: usize,
    pub total: usize,
    pub outcome: &'a ItemOutcome,
}

/// What a whole [`run_batch`] did.
#[derive(Debug, Clone)]
pub struct BatchReport {
    pub outcomes: Vec<ItemOutcome>,
    /// The index after this shard finished (all shards' finished items).
    pub index: Index,
    /// Maps built by this run and its wall time.
    pub maps: usize,
    pub wall_s: f64,
}

impl BatchReport {
    /// Items of this run that ended with `status`.
    pub fn count(&self, status: RunStatus) -> usize {
        self.outcomes.iter().filter(|o| o.status == status).count()
    }

    /// This shard's run and the whole index in one line for the terminal.
    pub fn describe(&self, shard: Shard) -> String {
        format!(
            "shard {}/{}: {} built, {} skipped, {} failed; {} maps in {:.2} s ({:.2} maps/s); index: {} done, {} failed, {} pending of {}",
            shard.index,
            shard.count,
            self.count(RunStatus::Built),
            self.count(RunStatus::Skipped),
            self.count(RunStatus::Failed),
            self.maps,
            self.wall_s,
            self.maps as f64 / self.wall_s.max(1e-9),
            self.index.done,
            self.index.failed,
            self.index.pending,
            self.index.items
        )
    }
}

/// Processes this shard's items of `manifest` into `out`, then rebuilds the index. Items of one
/// mesh (same path and load options) share its loaded mesh, BVH and prepared diffusions; a
/// failing item is recorded and the others go on. `progress` is called after each item.
pub fn run_batch(
    manifest: &Manifest,
    out: &Path,
    options: &BatchOptions,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<BatchReport, BatchError> {
    let start = std::time::Instant::now();
    std::fs::create_dir_all(items_dir(out)).map_err(|e| BatchError::Io {
        path: out.to_path_buf(),
        message: e.to_string(),
    })?;
    let mine: Vec<usize> = (0..manifest.items.len())
        .filter(|&k| options.shard.owns(k))
        .collect();
    // Items grouped by mesh, in manifest order of first appearance.
    let mut groups: Vec<(ResolvedItem, Vec<usize>)> = Vec::new();
    for &k in &mine {
        let Some(r) = manifest.resolve(k) else {
            continue;
        };
        let same = |g: &ResolvedItem| {
            g.mesh == r.mesh && g.keep_orientation == r.keep_orientation && g.weld == r.weld
        };
        match groups.iter_mut().find(|(g, _)| same(g)) {
            Some((_, items)) => items.push(k),
            None => groups.push((r, vec![k])),
        }
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs.unwrap_or(0))
        .build()
        .map_err(|e| BatchError::Invalid(format!("cannot start {:?} jobs: {e}", options.jobs)))?;
    let done = AtomicUsize::new(0);
    let total = mine.len();
    let report = |o: &ItemOutcome| {
        let d = done.fetch_add(1, Ordering::SeqCst) + 1;
        progress(Progress {
            done: d,
            total,
            outcome: o,
        });
    };
    let mut outcomes: Vec<(usize, ItemOutcome)> = pool.install(|| {
        use rayon::prelude::*;
        groups
            .par_iter()
            .flat_map_iter(|(first, items)| {
                run_group(manifest, out, first, items, options.force, &report)
            })
            .collect()
    });
    outcomes.sort_by_key(|(k, _)| *k);
    let outcomes: Vec<ItemOutcome> = outcomes.into_iter().map(|(_, o)| o).collect();
    let index = index::rebuild(manifest, out)?;
    let maps = outcomes
        .iter()
        .filter(|o| o.status == RunStatus::Built)
        .flat_map(|o| o.row.pipelines.iter().map(|p| p.maps))
        .sum();
    Ok(BatchReport {
        outcomes,
        index,
        maps,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// The items of one mesh: skipped ones first without loading it, then the rest in parallel
/// on one [`MeshContext`].
fn run_group(
    manifest: &Manifest,
    out: &Path,
    first: &ResolvedItem,
    items: &[usize],
    force: bool,
    report: &(dyn Fn(&ItemOutcome) + Sync),
) -> Vec<(usize, ItemOutcome)> {
    use rayon::prelude::*;
    let mut results = Vec::new();
    let mut todo = Vec::new();
    for &k in items {
        let name = &manifest.items[k].name;
        let done = (!force)
            .then(|| param_hash(manifest, k).ok())
            .flatten()
            .and_then(|h| item::is_done(out, name, &h));
        match done {
            Some(row) => {
                let o = ItemOutcome {
                    status: RunStatus::Skipped,
                    row,
                };
                report(&o);
                results.push((k, o));
            }
            None => todo.push(k),
        }
    }
    if todo.is_empty() {
        return results;
    }
    match LoadedMesh::open(first) {
        Ok(mesh) => {
            let ctx = MeshContext::new(&mesh, manifest);
            let built: Vec<(usize, ItemOutcome)> = todo
                .par_iter()
                .map(|&k| {
                    let o = process_item(manifest, k, out, &ctx, force);
                    report(&o);
                    (k, o)
                })
                .collect();
            results.extend(built);
        }
        Err(e) => {
            for &k in &todo {
                let o = item::fail_item(manifest, k, out, e.clone());
                report(&o);
                results.push((k, o));
            }
        }
    }
    results
}

/// Runs item `index` of `manifest` alone into `out` (its mesh loaded for it): what a cluster
/// task runs. The index is not rebuilt; call [`rebuild_index`] when all tasks are done.
pub fn run_item(manifest: &Manifest, index: usize, out: &Path, force: bool) -> ItemOutcome {
    let Some(first) = manifest.resolve(index) else {
        return item::fail_item(manifest, index, out, format!("no item {index}"));
    };
    if !force {
        if let Some(row) = param_hash(manifest, index)
            .ok()
            .and_then(|h| item::is_done(out, &first.name, &h))
        {
            return ItemOutcome {
                status: RunStatus::Skipped,
                row,
            };
        }
    }
    match LoadedMesh::open(&first) {
        Ok(mesh) => {
            let ctx = MeshContext::new(&mesh, manifest);
            process_item(manifest, index, out, &ctx, force)
        }
        Err(e) => item::fail_item(manifest, index, out, e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_split_the_items_once_each() {
        assert_eq!("1/3".parse::<Shard>(), Ok(Shard { index: 1, count: 3 }));
        for bad in ["3/3", "0/0", "1", "a/2", "-1/2", "1/2/3"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        let shards: Vec<Shard> = (0..3).map(|i| Shard { index: i, count: 3 }).collect();
        for k in 0..20 {
            assert_eq!(shards.iter().filter(|s| s.owns(k)).count(), 1);
        }
        assert!(Shard::default().owns(7));
    }
}
