//! `meshgaze rating init`: the trial set from output folders, found with the viewer's
//! [`Catalog`] (maps confined to the folders given, symlinks out refused). Per mesh: the mesh,
//! the reference (the eye-tracking density map) and the two methods' per-vertex maps.
//!
//! - `study ablation`: `maps/<mesh>/<truth>/` holds `truth.npy` (the reference: the truth the
//!   ablation scores against) and one `<pipeline>.npy` per pipeline.
//! - `run --compare` (and `demo`): `<pipeline>/vertex_saliency.npy` per pipeline; the reference is
//!   `truth.npy` beside them (`demo` writes it), or the `.npy` or pipeline named by `--reference`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::config::{StudyConfig, TrialSpec};
use crate::WebError;
use meshgaze_web::catalog::{Catalog, RunEntry};
use meshgaze_web::files::confined;

/// What `rating init` is asked for.
#[derive(Debug, Clone)]
pub struct InitOptions {
    pub from: Vec<PathBuf>,
    pub methods: [String; 2],
    /// The reference map's name [default: `truth`].
    pub reference: Option<String>,
    /// The ablation truth definition to use (`raw`, `smooth_0.02`, ...) where there are several
    /// [default: the only one, else `raw`].
    pub truth: Option<String>,
    /// Seed of every rater's order and sides [default: the config's default].
    pub seed: Option<u64>,
    /// Times each rater sees each trial [default: 1].
    pub repeats: Option<usize>,
}

/// The map of a pipeline folder that trials use.
const PIPELINE_MAP: &str = "vertex_saliency";

/// The study config with one trial per mesh found, in the order of `from` and then by name.
pub fn build(o: &InitOptions) -> Result<StudyConfig, WebError> {
    let reference = o.reference.as_deref().unwrap_or("truth");
    let mut trials: Vec<TrialSpec> = Vec::new();
    for dir in &o.from {
        let c = Catalog::scan(std::slice::from_ref(dir))?;
        let root = dir
            .canonicalize()
            .map_err(|e| WebError::Input(format!("{}: {e}", dir.display())))?;
        let before = trials.len();
        // Runs grouped by the folder above them: a mesh of an ablation, or a compare run.
        let mut groups: BTreeMap<PathBuf, Vec<&RunEntry>> = BTreeMap::new();
        for r in &c.runs {
            if let Some(parent) = r.folder.as_deref().and_then(Path::parent) {
                groups.entry(parent.to_path_buf()).or_default().push(r);
            }
        }
        for (parent, runs) in &groups {
            let t = if runs.iter().any(|r| r.params.contains_key("truth")) {
                ablation_trial(&c, parent, runs, o, reference)?
            } else {
                compare_trial(&c, &root, parent, runs, o, reference)?
            };
            if let Some(mut t) = t {
                t.mesh = unique_name(&trials, &t.mesh);
                trials.push(t);
            }
        }
        if trials.len() == before {
            return Err(WebError::Input(format!(
                "{}: no study ablation (params.json, maps/) or run --compare folder with \
                 pipelines {} and {} found",
                dir.display(),
                o.methods[0],
                o.methods[1]
            )));
        }
    }
    let mut config = StudyConfig::new(o.methods.clone(), trials);
    config.seed = o.seed.unwrap_or(config.seed);
    config.repeats = o.repeats.unwrap_or(config.repeats);
    config.validate().map_err(WebError::Input)?;
    Ok(config)
}

/// One mesh of an ablation: `parent` is `maps/<mesh>/`, each run one truth definition.
fn ablation_trial(
    c: &Catalog,
    parent: &Path,
    runs: &[&RunEntry],
    o: &InitOptions,
    reference: &str,
) -> Result<Option<TrialSpec>, WebError> {
    let defs: Vec<&str> = runs.iter().map(|r| last(&r.name)).collect();
    let pick = match &o.truth {
        Some(t) => runs.iter().find(|r| last(&r.name) == t),
        None if runs.len() == 1 => runs.first(),
        None => runs.iter().find(|r| last(&r.name) == "raw"),
    };
    let Some(run) = pick else {
        return Err(WebError::Input(format!(
            "{}: truth definitions {}; name one with --truth",
            parent.display(),
            defs.join(", ")
        )));
    };
    let map = |name: &str| {
        run.maps
            .iter()
            .map(|&m| &c.maps[m])
            .find(|m| m.name == name)
            .map(|m| m.path.clone())
            .ok_or_else(|| {
                let have: Vec<&str> = run.maps.iter().map(|&m| c.maps[m].name.as_str()).collect();
                WebError::Input(format!(
                    "{}: no map {name}.npy (maps here: {})",
                    run.folder.as_deref().unwrap_or(parent).display(),
                    have.join(", ")
                ))
            })
    };
    Ok(Some(spec(
        c,
        run,
        last(&parent.display().to_string()).to_string(),
        map(reference)?,
        map(&o.methods[0])?,
        map(&o.methods[1])?,
    )))
}

/// One compare run: `parent` holds a folder per pipeline. None where it has neither method.
fn compare_trial(
    c: &Catalog,
    root: &Path,
    parent: &Path,
    runs: &[&RunEntry],
    o: &InitOptions,
    reference: &str,
) -> Result<Option<TrialSpec>, WebError> {
    let pipeline = |name: &str| {
        runs.iter()
            .find(|r| r.folder.as_deref().is_some_and(|f| f.ends_with(name)))
            .and_then(|r| {
                let m = r.maps.iter().map(|&m| &c.maps[m]);
                m.clone()
                    .find(|m| m.name == PIPELINE_MAP)
                    .map(|m| (*r, m.path.clone()))
            })
    };
    let [a, b] = [pipeline(&o.methods[0]), pipeline(&o.methods[1])];
    let ((run, map_a), (_, map_b)) = match (a, b) {
        (Some(a), Some(b)) => (a, b),
        (None, None) => return Ok(None),
        (a, _) => {
            let have: Vec<&str> = runs.iter().map(|r| last(&r.name)).collect();
            return Err(WebError::Input(format!(
                "{}: no pipeline {} with {PIPELINE_MAP}.npy (pipelines here: {})",
                parent.display(),
                o.methods[usize::from(a.is_some())],
                have.join(", ")
            )));
        }
    };
    let rel = parent.strip_prefix(root).unwrap_or(Path::new(""));
    let beside = |name: &str| confined(root, &rel.join(name).to_string_lossy()).ok();
    let reference_path = beside(&format!("{reference}.npy"))
        .or_else(|| pipeline(reference).map(|(_, p)| p))
        .or_else(|| beside(reference).filter(|p| p.extension().is_some_and(|e| e == "npy")));
    let Some(reference_path) = reference_path else {
        return Err(WebError::Input(format!(
            "{}: no reference map {reference}.npy (the eye-tracking density); name a .npy or a \
             pipeline of this folder with --reference",
            parent.display()
        )));
    };
    let mesh = &c.meshes[run.mesh];
    let name = mesh
        .path
        .file_stem()
        .map_or_else(|| mesh.name.clone(), |s| s.to_string_lossy().into_owned());
    Ok(Some(spec(c, run, name, reference_path, map_a, map_b)))
}

fn spec(
    c: &Catalog,
    run: &RunEntry,
    mesh: String,
    reference: PathBuf,
    map_a: PathBuf,
    map_b: PathBuf,
) -> TrialSpec {
    let m = &c.meshes[run.mesh];
    TrialSpec {
        mesh,
        mesh_path: m.path.clone(),
        reference,
        map_a,
        map_b,
        weld: m.weld,
        keep_orientation: m.keep_orientation,
        up: m.up.to_string(),
    }
}

/// The last `/`-separated part of a name.
fn last(name: &str) -> &str {
    name.rsplit(['/', '\\']).next().unwrap_or(name)
}

/// `name`, or `name-2`, `name-3`, ... where an earlier trial has it.
fn unique_name(trials: &[TrialSpec], name: &str) -> String {
    let taken = |n: &str| trials.iter().any(|t| t.mesh == n);
    let clean: String = name
        .chars()
        .map(|c| if c == '#' { '_' } else { c })
        .collect();
    if !taken(&clean) {
        return clean;
    }
    (2..)
        .map(|k| format!("{clean}-{k}"))
        .find(|n| !taken(n))
        .unwrap_or(clean)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `run --compare` folder `dir/cmp` with pipelines `a` and `b` and a `truth.npy`, on a
    /// tetrahedron.
    fn compare(dir: &Path) -> PathBuf {
        let cmp = dir.join("cmp");
        let mesh = dir.join("tet.obj");
        std::fs::write(
            &mesh,
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
        )
        .unwrap();
        for p in ["a", "b"] {
            std::fs::create_dir_all(cmp.join(p)).unwrap();
            let s = serde_json::json!({"mesh": {"path": mesh}, "vertices": 4, "faces": 4});
            std::fs::write(cmp.join(p).join("summary.json"), s.to_string()).unwrap();
            meshgaze_export::write_npy(&cmp.join(p).join("vertex_saliency.npy"), &[0.5f32; 4])
                .unwrap();
        }
        meshgaze_export::write_npy(&cmp.join("truth.npy"), &[1.0f32; 4]).unwrap();
        cmp
    }

    fn options(from: &Path, b: &str) -> InitOptions {
        InitOptions {
            from: vec![from.to_path_buf()],
            methods: ["a".into(), b.into()],
            reference: None,
            truth: None,
            seed: None,
            repeats: None,
        }
    }

    #[test]
    fn a_compare_folder_gives_one_trial_and_names_what_is_missing() {
        let dir = tempfile::tempdir().unwrap();
        let cmp = compare(dir.path());
        let c = build(&options(&cmp, "b")).unwrap();
        assert_eq!(c.trials.len(), 1);
        let t = &c.trials[0];
        assert_eq!(t.mesh, "tet");
        assert_eq!(t.reference, cmp.join("truth.npy").canonicalize().unwrap());
        assert!(t.map_b.ends_with("b/vertex_saliency.npy"));
        let e = build(&options(&cmp, "c")).unwrap_err().to_string();
        assert!(
            e.contains("no pipeline c") && e.contains("pipelines here: a, b"),
            "{e}"
        );
        // A pipeline as the reference.
        let mut o = options(&cmp, "b");
        o.reference = Some("b".into());
        assert!(build(&o).unwrap().trials[0]
            .reference
            .ends_with("b/vertex_saliency.npy"));
        std::fs::remove_file(cmp.join("truth.npy")).unwrap();
        let e = build(&options(&cmp, "b")).unwrap_err().to_string();
        assert!(e.contains("no reference map truth.npy"), "{e}");
    }

    #[cfg(unix)]
    #[test]
    fn maps_symlinked_out_of_the_folder_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let cmp = compare(dir.path());
        let outside = dir.path().join("elsewhere.npy");
        meshgaze_export::write_npy(&outside, &[0.0f32; 4]).unwrap();
        let b = cmp.join("b/vertex_saliency.npy");
        std::fs::remove_file(&b).unwrap();
        std::os::unix::fs::symlink(&outside, &b).unwrap();
        let e = build(&options(&cmp, "b")).unwrap_err().to_string();
        assert!(e.contains("no pipeline b"), "{e}");
        std::fs::remove_file(cmp.join("truth.npy")).unwrap();
        std::os::unix::fs::symlink(&outside, cmp.join("truth.npy")).unwrap();
        let mut o = options(&cmp, "a");
        o.methods = ["a".into(), "a2".into()];
        std::fs::create_dir_all(cmp.join("a2")).unwrap();
        for f in ["summary.json", "vertex_saliency.npy"] {
            std::fs::copy(cmp.join("a").join(f), cmp.join("a2").join(f)).unwrap();
        }
        let e = build(&o).unwrap_err().to_string();
        assert!(e.contains("no reference map truth.npy"), "{e}");
    }
}
