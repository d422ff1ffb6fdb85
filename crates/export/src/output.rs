//! Atomic outputs: single files are written to a temporary file and renamed; output folders are
//! filled in a hidden staging folder beside the target and renamed into place on success, so an
//! error never leaves a half-written result.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::ExportError;

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ExportError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(".meshgaze-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(ExportError::io(path))?;
    tmp.write_all(bytes).map_err(ExportError::io(path))?;
    tmp.as_file().sync_all().map_err(ExportError::io(path))?;
    tmp.persist(path).map_err(|e| ExportError::Io {
        path: path.to_path_buf(),
        source: e.error,
    })?;
    Ok(())
}

/// A staging folder for one command's outputs. Files go to [`OutputDir::path`]; [`commit`]
/// moves the folder to its final place (replacing the files of a previous run there). Dropped
/// without commit, the staging folder is deleted and the target is left untouched.
///
/// [`commit`]: OutputDir::commit
pub struct OutputDir {
    target: PathBuf,
    staging: Option<tempfile::TempDir>,
}

impl OutputDir {
    /// Creates the staging folder beside `target` (whose parent is created if needed).
    pub fn new(target: &Path) -> Result<OutputDir, ExportError> {
        let parent = match target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(ExportError::io(&parent))?;
        if target.exists() && !target.is_dir() {
            return Err(ExportError::Format {
                path: target.to_path_buf(),
                message: "exists and is not a folder".into(),
            });
        }
        let staging = tempfile::Builder::new()
            .prefix(".meshgaze-staging-")
            .tempdir_in(&parent)
            .map_err(ExportError::io(&parent))?;
        Ok(OutputDir {
            target: target.to_path_buf(),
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

    /// Moves the outputs into place. A target folder that exists keeps files this run did not
    /// write; files of the same name are replaced, each by a rename.
    pub fn commit(mut self) -> Result<PathBuf, ExportError> {
        let Some(staging) = self.staging.take() else {
            return Ok(self.target.clone());
        };
        if !self.target.exists() {
            let path = staging.keep();
            std::fs::rename(&path, &self.target).map_err(ExportError::io(&self.target))?;
            return Ok(self.target.clone());
        }
        let entries = std::fs::read_dir(staging.path()).map_err(ExportError::io(staging.path()))?;
        for entry in entries {
            let entry = entry.map_err(ExportError::io(staging.path()))?;
            let dest = self.target.join(entry.file_name());
            if dest.is_dir() {
                std::fs::remove_dir_all(&dest).map_err(ExportError::io(&dest))?;
            }
            std::fs::rename(entry.path(), &dest).map_err(ExportError::io(&dest))?;
        }
        Ok(self.target.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dropped_output_leaves_nothing_and_commit_moves_everything() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        {
            let out = OutputDir::new(&target).unwrap();
            write_atomic(&out.file("a.txt"), b"half").unwrap();
        }
        assert!(!target.exists());
        assert_eq!(
            std::fs::read_dir(root.path()).unwrap().count(),
            0,
            "staging removed"
        );
        let out = OutputDir::new(&target).unwrap();
        write_atomic(&out.file("a.txt"), b"one").unwrap();
        out.commit().unwrap();
        assert_eq!(std::fs::read(target.join("a.txt")).unwrap(), b"one");
        // A second run replaces a.txt, keeps an unrelated file.
        std::fs::write(target.join("notes.md"), b"mine").unwrap();
        let out = OutputDir::new(&target).unwrap();
        write_atomic(&out.file("a.txt"), b"two").unwrap();
        out.commit().unwrap();
        assert_eq!(std::fs::read(target.join("a.txt")).unwrap(), b"two");
        assert_eq!(std::fs::read(target.join("notes.md")).unwrap(), b"mine");
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 1);
    }
}
