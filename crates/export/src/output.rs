//! Atomic outputs: single files are written to a temporary file and renamed; output folders are
//! filled in a hidden staging folder beside the target and renamed into place on success, so an
//! error never leaves a half-written result. Files and folders get the modes the process's
//! umask asks for (0666 and 0777 less the umask), as `open(2)` and `mkdir(2)` would give them.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::ExportError;

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ExportError> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Writes `path` through a temporary file in the same folder, filled by `fill` through a
/// buffered writer (which may seek), then synced and renamed into place: the file appears
/// whole or not at all, and is never held in memory whole.
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<&std::fs::File>) -> std::io::Result<()>,
) -> Result<(), ExportError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let tmp = tempfile::Builder::new()
        .prefix(".meshgaze-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(ExportError::io(path))?;
    {
        let mut w = std::io::BufWriter::with_capacity(1 << 20, tmp.as_file());
        fill(&mut w).map_err(ExportError::io(path))?;
        w.flush().map_err(ExportError::io(path))?;
    }
    mode::set(tmp.as_file(), mode::FILE).map_err(ExportError::io(path))?;
    tmp.as_file().sync_all().map_err(ExportError::io(path))?;
    tmp.persist(path).map_err(|e| ExportError::Io {
        path: path.to_path_buf(),
        source: e.error,
    })?;
    Ok(())
}

/// What [`OutputDir::new`] does with a target folder that already holds something.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Existing {
    /// Refuse it ([`ExportError::NotEmpty`]); an empty folder is used.
    Refuse,
    /// Replace it whole on commit: none of its files survive, and it stays intact until then.
    Replace,
}

/// A staging folder for one command's outputs. Files go to [`OutputDir::path`]; [`commit`]
/// moves the folder to its final place. Dropped without commit, the staging folder is deleted
/// and the target is left untouched.
///
/// [`commit`]: OutputDir::commit
pub struct OutputDir {
    target: PathBuf,
    existing: Existing,
    staging: Option<tempfile::TempDir>,
}

impl OutputDir {
    /// Creates the staging folder beside `target` (whose parent is created if needed). A
    /// non-empty `target` is refused unless `existing` is [`Existing::Replace`].
    pub fn new(target: &Path, existing: Existing) -> Result<OutputDir, ExportError> {
        OutputDir::tagged(target, existing, "")
    }

    /// [`OutputDir::new`] with the staging folder named `.meshgaze-staging-TAG-...`, so that
    /// the next run of the same job finds what a killed one left ([`OutputDir::remove_leftovers`]).
    pub fn tagged(target: &Path, existing: Existing, tag: &str) -> Result<OutputDir, ExportError> {
        let parent = match target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(ExportError::io(&parent))?;
        if existing == Existing::Refuse {
            refuse_non_empty(target)?;
        } else if target.exists() && !target.is_dir() {
            return Err(not_a_folder(target));
        }
        let staging = tempfile::Builder::new()
            .prefix(&staging_prefix(tag))
            .tempdir_in(&parent)
            .map_err(ExportError::io(&parent))?;
        Ok(OutputDir {
            target: target.to_path_buf(),
            existing,
            staging: Some(staging),
        })
    }

    /// Where to write the files now.
    pub fn path(&self) -> &Path {
        self.staging.as_ref().map_or(&self.target, |s| s.path())
    }

    /// A file inside the staging folder.
    pub fn file(&self, name: &str) -> PathBuf {
        self.path().join(name)
    }

    /// The final folder.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Moves the outputs into place. An existing target (empty, or any with
    /// [`Existing::Replace`]) is renamed aside first, and put back if the move fails, so the
    /// target holds either its old contents or exactly this run's outputs.
    pub fn commit(mut self) -> Result<PathBuf, ExportError> {
        let Some(staging) = self.staging.take() else {
            return Ok(self.target.clone());
        };
        let target = self.target.clone();
        mode::set_dir(staging.path()).map_err(ExportError::io(staging.path()))?;
        if !target.exists() {
            std::fs::rename(staging.path(), &target).map_err(ExportError::io(&target))?;
            let _ = staging.keep();
            return Ok(target);
        }
        if self.existing == Existing::Refuse {
            // Something may have been written there since `new`.
            refuse_non_empty(&target)?;
        } else if !target.is_dir() {
            return Err(not_a_folder(&target));
        }
        let mut aside = staging.path().as_os_str().to_owned();
        aside.push("-replaced");
        let aside = PathBuf::from(aside);
        std::fs::rename(&target, &aside).map_err(ExportError::io(&target))?;
        if let Err(e) = std::fs::rename(staging.path(), &target) {
            // Put the old folder back; the staging folder is dropped with `staging`.
            let _ = std::fs::rename(&aside, &target);
            return Err(ExportError::Io {
                path: target,
                source: e,
            });
        }
        let _ = staging.keep();
        std::fs::remove_dir_all(&aside).map_err(|e| ExportError::Format {
            path: aside.clone(),
            message: format!(
                "the new outputs are in {}, but the folder they replaced could not be removed: {e}",
                target.display()
            ),
        })?;
        Ok(target)
    }
}

/// The name every staging folder of `tag` starts with.
fn staging_prefix(tag: &str) -> String {
    if tag.is_empty() {
        ".meshgaze-staging-".to_string()
    } else {
        format!(".meshgaze-staging-{tag}-")
    }
}

impl OutputDir {
    /// Removes the staging folders of `tag` in `parent` that a killed run left (only call it
    /// where no other process stages that tag). Returns how many were removed.
    pub fn remove_leftovers(parent: &Path, tag: &str) -> Result<usize, ExportError> {
        let prefix = staging_prefix(tag);
        let mut removed = 0;
        let Ok(entries) = std::fs::read_dir(parent) else {
            return Ok(0);
        };
        for e in entries.flatten() {
            let name = e.file_name();
            let name = name.to_string_lossy();
            // A tag's prefix must not match a longer tag (`a-` vs `a-b-`): the random suffix
            // tempfile adds has no `-` (a folder renamed aside on commit adds `-replaced`).
            let rest = name.strip_prefix(&prefix);
            let own = rest.map(|r| r.strip_suffix("-replaced").unwrap_or(r));
            if own.is_some_and(|r| !r.contains('-')) {
                std::fs::remove_dir_all(e.path()).map_err(ExportError::io(&e.path()))?;
                removed += 1;
            }
        }
        Ok(removed)
    }
}

fn not_a_folder(path: &Path) -> ExportError {
    ExportError::Format {
        path: path.to_path_buf(),
        message: "exists and is not a folder".into(),
    }
}

/// Errors if `target` is a file or a folder with anything in it.
fn refuse_non_empty(target: &Path) -> Result<(), ExportError> {
    if !target.exists() {
        return Ok(());
    }
    if !target.is_dir() {
        return Err(not_a_folder(target));
    }
    let mut entries = Vec::new();
    for entry in std::fs::read_dir(target).map_err(ExportError::io(target))? {
        let entry = entry.map_err(ExportError::io(target))?;
        let mut name = entry.file_name().to_string_lossy().into_owned();
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            name.push('/');
        }
        entries.push(name);
    }
    if entries.is_empty() {
        return Ok(());
    }
    entries.sort();
    Err(ExportError::NotEmpty {
        path: target.to_path_buf(),
        entries,
    })
}

/// The modes new files and folders get: 0666 and 0777 less the umask.
mod mode {
    use std::fs::File;
    use std::path::Path;

    #[cfg(unix)]
    pub const FILE: u32 = 0o666;

    /// The process's umask, read once from `/proc/self/status` or, where there is none, from
    /// the mode the kernel gives a probe folder (never by `umask(2)`, which would change it for
    /// every thread while it is read).
    #[cfg(unix)]
    pub fn umask() -> u32 {
        static UMASK: std::sync::OnceLock<u32> = std::sync::OnceLock::new();
        *UMASK.get_or_init(|| from_proc().or_else(probe).unwrap_or(0o022))
    }

    #[cfg(unix)]
    pub(super) fn from_proc() -> Option<u32> {
        let status = std::fs::read_to_string("/proc/self/status").ok()?;
        let line = status.lines().find_map(|l| l.strip_prefix("Umask:"))?;
        u32::from_str_radix(line.trim(), 8).ok()
    }

    #[cfg(unix)]
    pub(super) fn probe() -> Option<u32> {
        use std::os::unix::fs::{DirBuilderExt, PermissionsExt};
        let tmp = tempfile::tempdir().ok()?;
        let dir = tmp.path().join("probe");
        std::fs::DirBuilder::new().mode(0o777).create(&dir).ok()?;
        let m = std::fs::metadata(&dir).ok()?.permissions().mode();
        Some(!m & 0o777)
    }

    /// Gives `file` the mode `base` less the umask.
    #[cfg(unix)]
    pub fn set(file: &File, base: u32) -> std::io::Result<()> {
        use std::os::unix::fs::PermissionsExt;
        file.set_permissions(std::fs::Permissions::from_mode(base & !umask()))
    }

    /// Gives the folder `dir` the mode 0777 less the umask.
    #[cfg(unix)]
    pub fn set_dir(dir: &Path) -> std::io::Result<()> {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o777 & !umask()))
    }

    #[cfg(not(unix))]
    pub const FILE: u32 = 0;

    #[cfg(not(unix))]
    pub fn set(_file: &File, _base: u32) -> std::io::Result<()> {
        Ok(())
    }

    #[cfg(not(unix))]
    pub fn set_dir(_dir: &Path) -> std::io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(target: &Path, existing: Existing, name: &str, bytes: &[u8]) -> PathBuf {
        let out = OutputDir::new(target, existing).unwrap();
        write_atomic(&out.file(name), bytes).unwrap();
        out.commit().unwrap()
    }

    #[test]
    fn leftovers_of_one_tag_go_and_other_tags_stay() {
        let root = tempfile::tempdir().unwrap();
        let keep = |tag: &str| {
            let out = OutputDir::tagged(&root.path().join(tag), Existing::Replace, tag).unwrap();
            write_atomic(&out.file("a.txt"), b"half").unwrap();
            // A killed run: the staging folder stays.
            let path = out.path().to_path_buf();
            std::mem::forget(out);
            path
        };
        let (a, a0) = (keep("rec"), keep("rec-0"));
        let aside = PathBuf::from(format!("{}-replaced", a.display()));
        std::fs::create_dir(&aside).unwrap();
        assert_eq!(OutputDir::remove_leftovers(root.path(), "rec").unwrap(), 2);
        assert!(!a.exists() && !aside.exists());
        assert!(a0.exists(), "another tag's staging folder is left alone");
        assert_eq!(
            OutputDir::remove_leftovers(root.path(), "rec-0").unwrap(),
            1
        );
        assert!(!a0.exists());
    }

    #[test]
    fn dropped_output_leaves_nothing_and_commit_moves_everything() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        {
            let out = OutputDir::new(&target, Existing::Refuse).unwrap();
            write_atomic(&out.file("a.txt"), b"half").unwrap();
        }
        assert!(!target.exists());
        assert_eq!(
            std::fs::read_dir(root.path()).unwrap().count(),
            0,
            "staging removed"
        );
        write(&target, Existing::Refuse, "a.txt", b"one");
        assert_eq!(std::fs::read(target.join("a.txt")).unwrap(), b"one");
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_non_empty_folder_is_refused_and_replaced_whole_with_replace() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        // An empty folder is fine.
        std::fs::create_dir(&target).unwrap();
        write(&target, Existing::Refuse, "a.txt", b"one");
        std::fs::create_dir(target.join("vcs_hcd")).unwrap();
        std::fs::write(target.join("vcs_hcd/old.npy"), b"old").unwrap();
        let Err(e) = OutputDir::new(&target, Existing::Refuse) else {
            panic!("a non-empty folder is refused");
        };
        assert_eq!(
            e.to_string(),
            format!(
                "{} is not empty (it holds a.txt, vcs_hcd/)",
                target.display()
            )
        );
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 1);
        write(&target, Existing::Replace, "b.txt", b"two");
        let mut names: Vec<_> = std::fs::read_dir(&target)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        names.sort();
        assert_eq!(names, ["b.txt"], "nothing of the old folder survives");
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 1);
        // A file in the way is refused either way.
        let file = root.path().join("file");
        std::fs::write(&file, b"x").unwrap();
        for existing in [Existing::Refuse, Existing::Replace] {
            assert!(OutputDir::new(&file, existing).is_err());
        }
    }

    #[test]
    fn an_uncommitted_replacement_leaves_the_old_folder_intact() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        write(&target, Existing::Refuse, "a.txt", b"one");
        {
            let out = OutputDir::new(&target, Existing::Replace).unwrap();
            write_atomic(&out.file("b.txt"), b"half").unwrap();
        }
        assert_eq!(std::fs::read(target.join("a.txt")).unwrap(), b"one");
        assert!(!target.join("b.txt").exists());
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 1);
    }

    #[cfg(unix)]
    #[test]
    fn modes_follow_the_umask() {
        use std::os::unix::fs::PermissionsExt;
        let umask = mode::umask();
        assert_eq!(umask & !0o777, 0);
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        write(&target, Existing::Refuse, "a.txt", b"one");
        let m = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(m(&target), 0o777 & !umask);
        assert_eq!(m(&target.join("a.txt")), 0o666 & !umask);
        // The probe agrees with /proc where both exist.
        if let (Some(a), Some(b)) = (mode::from_proc(), mode::probe()) {
            assert_eq!(a, b);
        }
    }
}
