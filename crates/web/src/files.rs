//! Files inside a served folder, and nothing else: a request path is split into plain names
//! (no `..`, no root, no drive, no backslash), joined to the folder, and the result resolved
//! through symlinks must still lie inside the folder's own resolved path.

use std::path::{Component, Path, PathBuf};

/// Why a request for a file is refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// Not there, or not a regular file (answered 404).
    NotFound,
    /// A path that tries to leave the folder, or a symlink out of it (answered 403).
    Forbidden,
}

/// True when `real` (already resolved) is `root` (already resolved) or below it.
pub fn is_inside(root: &Path, real: &Path) -> bool {
    real.starts_with(root)
}

/// The file `rel` names inside `root`, resolved, or why it is refused.
pub fn confined(root: &Path, rel: &str) -> Result<PathBuf, Refusal> {
    if rel.is_empty() || rel.contains(['\\', '\0']) {
        return Err(Refusal::Forbidden);
    }
    let rel_path = Path::new(rel);
    if !rel_path
        .components()
        .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(Refusal::Forbidden);
    }
    let root = root.canonicalize().map_err(|_| Refusal::NotFound)?;
    let real = root
        .join(rel_path)
        .canonicalize()
        .map_err(|_| Refusal::NotFound)?;
    if !is_inside(&root, &real) {
        return Err(Refusal::Forbidden);
    }
    if !real.is_file() {
        return Err(Refusal::NotFound);
    }
    Ok(real)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_names_inside_are_served_and_everything_else_refused() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("run");
        std::fs::create_dir_all(root.join("sub")).unwrap();
        std::fs::write(root.join("sub/a.npy"), b"x").unwrap();
        std::fs::write(dir.path().join("secret"), b"s").unwrap();
        let real = confined(&root, "sub/a.npy").unwrap();
        assert_eq!(std::fs::read(real).unwrap(), b"x");
        assert_eq!(confined(&root, "./sub/a.npy").map(|_| ()), Ok(()));
        for bad in [
            "../secret",
            "sub/../../secret",
            "/etc/passwd",
            "sub\\..\\..\\secret",
            "",
        ] {
            assert_eq!(confined(&root, bad), Err(Refusal::Forbidden), "{bad}");
        }
        assert_eq!(confined(&root, "missing.npy"), Err(Refusal::NotFound));
        assert_eq!(confined(&root, "sub"), Err(Refusal::NotFound));
    }

    #[cfg(unix)]
    #[test]
    fn symlinks_out_of_the_folder_are_refused_and_inside_it_followed() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("run");
        std::fs::create_dir_all(&root).unwrap();
        std::fs::write(dir.path().join("secret"), b"s").unwrap();
        std::fs::write(root.join("a.npy"), b"x").unwrap();
        std::os::unix::fs::symlink(dir.path().join("secret"), root.join("out")).unwrap();
        std::os::unix::fs::symlink(root.join("a.npy"), root.join("in")).unwrap();
        assert_eq!(confined(&root, "out"), Err(Refusal::Forbidden));
        assert!(confined(&root, "in").is_ok());
    }
}
