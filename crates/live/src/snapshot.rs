//! Atomic snapshots of a live session: each one is written whole into a hidden staging folder
//! beside the others (the project's one staging writer, `meshgaze_export::OutputDir`), then
//! renamed to `snapshot-NNNNNN` (one rename, atomic on POSIX), and the
//! symlink `latest` is swapped to it (a new link renamed over the old). A process killed at any
//! moment leaves the previous snapshot complete and `latest` pointing at a complete one; a
//! half-written staging folder is hidden and removed at the next start.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use meshgaze_export::{Existing, OutputDir};
use meshgaze_sampling::SamplingParams;

use crate::session::{Part, Session};

/// The name of the canonical CSV of every accepted sample in a snapshot.
pub const RECORDING: &str = "recording.csv";
/// The session status in a snapshot.
pub const STATUS: &str = "live.json";
/// The link to the newest complete snapshot.
pub const LATEST: &str = "latest";
/// The tag of a snapshot's staging folder (`.meshgaze-staging-snapshot-...`, see
/// [`OutputDir::tagged`]).
const STAGING_TAG: &str = "snapshot";
/// Complete snapshots kept: the newest and the one before it.
const KEEP: usize = 2;

/// Writes one part's files, the files of `meshgaze sample` (hits, masks, `summary.json`),
/// into `dir`; `recording` is the snapshot's CSV, for the summary to name.
pub trait SnapshotWriter: Send {
    fn write_part(
        &self,
        dir: &Path,
        part: &Part,
        params: &SamplingParams,
        recording: &Path,
    ) -> Result<()>;
}

/// The snapshot folder of a session: `out/snapshot-NNNNNN/`, `out/latest`.
pub struct Snapshots {
    out: PathBuf,
    next: u64,
    writer: Box<dyn SnapshotWriter>,
}

/// The number of a `snapshot-NNNNNN` folder name.
fn number(name: &str) -> Option<u64> {
    name.strip_prefix("snapshot-")?.parse().ok()
}

/// Complete snapshots in `out`, oldest first.
fn complete(out: &Path) -> Result<Vec<(u64, PathBuf)>> {
    let mut found = Vec::new();
    for e in fs::read_dir(out).with_context(|| format!("reading {}", out.display()))? {
        let e = e?;
        if let Some(n) = e.file_name().to_str().and_then(number) {
            found.push((n, e.path()));
        }
    }
    found.sort();
    Ok(found)
}

impl Snapshots {
    /// Opens `out` (created if needed): a folder that holds only earlier snapshots of a live
    /// session continues their numbering; stale staging folders are removed; anything else
    /// there is refused.
    pub fn open(out: &Path, writer: Box<dyn SnapshotWriter>) -> Result<Snapshots> {
        fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        OutputDir::remove_leftovers(out, STAGING_TAG)?;
        for e in fs::read_dir(out).with_context(|| format!("reading {}", out.display()))? {
            let e = e?;
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with(".staging-") || name.starts_with(".latest-") {
                let p = e.path();
                let removed = if p.is_dir() && !p.is_symlink() {
                    fs::remove_dir_all(&p)
                } else {
                    fs::remove_file(&p)
                };
                removed.with_context(|| format!("removing {}", p.display()))?;
            } else if name != LATEST && number(&name).is_none() {
                bail!(
                    "{} holds {name}, which is no live snapshot: choose an empty or new --out",
                    out.display()
                );
            }
        }
        let next = complete(out)?.last().map_or(0, |(n, _)| n + 1);
        Ok(Snapshots {
            out: out.to_path_buf(),
            next,
            writer,
        })
    }

    /// Writes a snapshot of `session` and makes it `latest`; returns its folder.
    pub fn write(&mut self, session: &mut Session) -> Result<PathBuf> {
        let name = format!("snapshot-{:06}", self.next);
        let target = self.out.join(&name);
        let out = OutputDir::tagged(&target, Existing::Refuse, STAGING_TAG)?;
        let staging = out.path().to_path_buf();
        let recording = staging.join(RECORDING);
        let mut w = BufWriter::new(fs::File::create(&recording)?);
        session.all.write_csv(&mut w)?;
        w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        let final_recording = target.join(RECORDING);
        for part in &session.parts {
            let dir = match &part.stimulus {
                Some(s) => staging.join(s),
                None => staging.clone(),
            };
            fs::create_dir_all(&dir)?;
            self.writer
                .write_part(&dir, part, &session.params, &final_recording)
                .with_context(|| format!("writing {}", dir.display()))?;
        }
        session.status.snapshots += 1;
        session.status.last_snapshot = Some(target.clone());
        let status = serde_json::to_vec_pretty(session.refresh_status())?;
        let mut f = fs::File::create(staging.join(STATUS))?;
        f.write_all(&status)?;
        f.sync_all()?;
        out.commit()
            .with_context(|| format!("moving the snapshot to {}", target.display()))?;
        self.point_latest(&name)?;
        self.next += 1;
        let all = complete(&self.out)?;
        for (_, old) in all.iter().take(all.len().saturating_sub(KEEP)) {
            fs::remove_dir_all(old).with_context(|| format!("removing {}", old.display()))?;
        }
        Ok(target)
    }

    /// Swaps the `latest` link to `name`: a new link renamed over the old one.
    fn point_latest(&self, name: &str) -> Result<()> {
        let tmp = self.out.join(format!(".latest-{name}"));
        let _ = fs::remove_file(&tmp);
        #[cfg(unix)]
        std::os::unix::fs::symlink(name, &tmp)?;
        #[cfg(not(unix))]
        fs::write(&tmp, name)?;
        fs::rename(&tmp, self.out.join(LATEST))?;
        Ok(())
    }
}
