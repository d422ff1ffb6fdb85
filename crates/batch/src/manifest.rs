//! The dataset manifest (`dataset.toml`, docs/formats.md "Dataset manifest"): the items (a
//! mesh with a recording, or with pre-computed face hits) and the pipelines every item goes
//! through. Unknown keys are errors; an error names the file, the line and the key.

use std::path::{Path, PathBuf};

use meshgaze_diffusion::{DiffusionParams, Method};
use meshgaze_map::MapParams;
use meshgaze_sampling::SamplingParams;
use serde::{Deserialize, Serialize};

use crate::BatchError;

/// A whole manifest, paths as written (relative ones are taken from [`Manifest::base`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Values an item leaves out.
    #[serde(default)]
    pub defaults: ItemDefaults,
    /// At least one; every item goes through each.
    #[serde(rename = "pipeline")]
    pub pipelines: Vec<Pipeline>,
    #[serde(rename = "item")]
    pub items: Vec<Item>,
    /// The folder relative paths start from: the manifest's own (not read from the file).
    #[serde(skip)]
    pub base: PathBuf,
}

/// Per-item keys that may be given once for all items.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ItemDefaults {
    pub scene: Option<PathBuf>,
    pub format: Option<String>,
    pub gaze_profile: Option<String>,
    pub per_subject_maps: Option<bool>,
    pub keep_orientation: Option<bool>,
    pub weld: Option<f32>,
}

/// One item: a mesh and what was seen on it. Exactly one of `gaze` and `hits`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Item {
    /// Its folder's name: letters, digits, `-`, `_` and `.`, not starting with `.`; unique.
    pub name: String,
    pub mesh: PathBuf,
    /// A gaze recording (canonical CSV, or a log in `format`), or a session log with
    /// `stimulus`.
    #[serde(default)]
    pub gaze: Option<PathBuf>,
    /// The stimulus of a session log whose samples to cast (its `[stimuli.NAME]` scene section
    /// over the scene's top-level keys).
    #[serde(default)]
    pub stimulus: Option<String>,
    #[serde(default)]
    pub scene: Option<PathBuf>,
    /// The log's format (`meshgaze convert --from` names); default canonical.
    #[serde(default)]
    pub format: Option<String>,
    /// A log profile for a lab's own logger instead of `format`: a TOML file (relative to the
    /// manifest) or a built-in name (`meshgaze convert --list-profiles`).
    #[serde(default)]
    pub gaze_profile: Option<String>,
    /// Pre-computed face hits instead of a recording: a 1-D `.npy`, or a
    /// `face_hits_by_subject.npz` (one array per subject, the item's hits their sum).
    #[serde(default)]
    pub hits: Option<PathBuf>,
    /// Also build and export one map per subject.
    #[serde(default)]
    pub per_subject_maps: Option<bool>,
    #[serde(default)]
    pub keep_orientation: Option<bool>,
    #[serde(default)]
    pub weld: Option<f32>,
    /// An independent truth of the item: a `.npy` (or text) with one value per vertex or per
    /// face, exported as `truth/vertex_saliency` for `meshgaze study downstream`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<PathBuf>,
}

/// Sampling, diffusion and map parameters, each table with the paper's defaults.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pipeline {
    /// Its folder's name in each item (default `<strategy>_<method>`, as `run --compare`).
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default)]
    pub sampling: SamplingParams,
    #[serde(default)]
    pub diffusion: DiffusionParams,
    #[serde(default)]
    pub map: MapParams,
}

impl Pipeline {
    /// The folder name: given, or `vcs_hcd`, `srs_euclidean`, ...
    pub fn name(&self) -> String {
        self.name.clone().unwrap_or_else(|| {
            let method = match self.diffusion.method {
                Method::Hcd => "hcd",
                Method::Euclidean => "euclidean",
                Method::Direct => "direct",
            };
            format!("{:?}_{method}", self.sampling.strategy).to_lowercase()
        })
    }
}

/// An item with its defaults applied and its paths resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedItem {
    pub name: String,
    pub mesh: PathBuf,
    pub source: Source,
    pub per_subject_maps: bool,
    pub keep_orientation: bool,
    pub weld: Option<f32>,
    pub truth: Option<PathBuf>,
}

/// Where an item's hits come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    Recording {
        gaze: PathBuf,
        scene: Option<PathBuf>,
        format: Option<String>,
        /// A profile file (resolved) or a built-in profile name.
        profile: Option<String>,
        stimulus: Option<String>,
    },
    Hits(PathBuf),
}

impl Manifest {
    /// Reads and checks `path`.
    pub fn load(path: &Path) -> Result<Manifest, BatchError> {
        let text = std::fs::read_to_string(path).map_err(|e| BatchError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let base = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
        Manifest::parse(&text, path, &base)
    }

    /// Parses manifest text (`path` for messages, `base` for relative paths) and checks it.
    pub fn parse(text: &str, path: &Path, base: &Path) -> Result<Manifest, BatchError> {
        let mut manifest: Manifest = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            BatchError::Manifest {
                path: path.to_path_buf(),
                line,
                message: e.message().to_string(),
            }
        })?;
        manifest.base = base.to_path_buf();
        manifest.check().map_err(|message| BatchError::Manifest {
            path: path.to_path_buf(),
            line: None,
            message,
        })?;
        Ok(manifest)
    }

    /// Names, sources and parameters; the message names the item or pipeline and the key.
    pub fn check(&self) -> Result<(), String> {
        if self.pipelines.is_empty() {
            return Err("no [[pipeline]]: give at least one".into());
        }
        let mut names = std::collections::BTreeSet::new();
        for (k, p) in self.pipelines.iter().enumerate() {
            let name = p.name();
            check_name(&name).map_err(|m| format!("pipeline {k}: name: {m}"))?;
            p.sampling
                .check()
                .map_err(|m| format!("pipeline {name}: sampling: {m}"))?;
            p.diffusion
                .check()
                .map_err(|m| format!("pipeline {name}: diffusion: {m}"))?;
            p.map
                .check()
                .map_err(|m| format!("pipeline {name}: map: {m}"))?;
            if !names.insert(name.clone()) {
                return Err(format!("pipeline {name}: two pipelines have this name"));
            }
        }
        let mut names = std::collections::BTreeSet::new();
        for item in &self.items {
            let name = &item.name;
            check_name(name).map_err(|m| format!("item {name:?}: name: {m}"))?;
            if !names.insert(name.clone()) {
                return Err(format!("item {name}: two items have this name"));
            }
            match (&item.gaze, &item.hits) {
                (Some(_), Some(_)) => {
                    return Err(format!("item {name}: give gaze or hits, not both"))
                }
                (None, None) => return Err(format!("item {name}: give gaze or hits")),
                (None, Some(_))
                    if item.stimulus.is_some()
                        || item.format.is_some()
                        || item.gaze_profile.is_some() =>
                {
                    return Err(format!(
                        "item {name}: stimulus and format apply to gaze, and the item gives hits"
                    ))
                }
                _ => {}
            }
            if let Some(f) = self.format_of(item) {
                f.parse::<meshgaze_gaze::formats::Format>()
                    .map_err(|m| format!("item {name}: format: {m}"))?;
            }
            if let Some(p) = self.profile_of(item) {
                if self.format_of(item).is_some() {
                    return Err(format!(
                        "item {name}: give format or gaze_profile, not both"
                    ));
                }
                meshgaze_gaze::profile::builtin::resolve(&p)
                    .map_err(|m| format!("item {name}: gaze_profile: {m}"))?;
            }
            if let Some(s) = &item.stimulus {
                meshgaze_gaze::check_stimulus_name(s)
                    .map_err(|m| format!("item {name}: stimulus: {m}"))?;
            }
        }
        Ok(())
    }

    fn format_of<'a>(&'a self, item: &'a Item) -> Option<&'a String> {
        item.format.as_ref().or(self.defaults.format.as_ref())
    }

    /// The item's profile: a file resolved against the manifest's folder, or a built-in name.
    fn profile_of(&self, item: &Item) -> Option<String> {
        let p = item
            .gaze_profile
            .as_ref()
            .or(self.defaults.gaze_profile.as_ref())?;
        let is_file = p.ends_with(".toml") || p.contains(['/', '\\']);
        Some(if is_file {
            self.resolve_path(Path::new(p)).display().to_string()
        } else {
            p.clone()
        })
    }

    fn resolve_path(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base.join(p)
        }
    }

    /// Item `index` with the defaults applied and paths resolved.
    pub fn resolve(&self, index: usize) -> Option<ResolvedItem> {
        let item = self.items.get(index)?;
        let d = &self.defaults;
        let source = match (&item.gaze, &item.hits) {
            (_, Some(h)) => Source::Hits(self.resolve_path(h)),
            (Some(g), None) => Source::Recording {
                gaze: self.resolve_path(g),
                scene: item
                    .scene
                    .as_ref()
                    .or(d.scene.as_ref())
                    .map(|s| self.resolve_path(s)),
                format: self.format_of(item).cloned(),
                profile: self.profile_of(item),
                stimulus: item.stimulus.clone(),
            },
            (None, None) => return None,
        };
        Some(ResolvedItem {
            name: item.name.clone(),
            mesh: self.resolve_path(&item.mesh),
            source,
            per_subject_maps: item
                .per_subject_maps
                .or(d.per_subject_maps)
                .unwrap_or(false),
            keep_orientation: item
                .keep_orientation
                .or(d.keep_orientation)
                .unwrap_or(false),
            weld: item.weld.or(d.weld),
            truth: item.truth.as_ref().map(|t| self.resolve_path(t)),
        })
    }
}

/// A folder name: 1-128 letters, digits, `-`, `_`, `.`, not starting with `.` and without
/// `.staging-` (staging folders are `.<item>.staging-...`: one item's must never look like
/// another's).
fn check_name(name: &str) -> Result<(), String> {
    let ok = !name.is_empty()
        && name.len() <= 128
        && !name.starts_with('.')
        && !name.contains(".staging-")
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if ok {
        Ok(())
    } else {
        Err(format!(
            "{name:?} must be 1-128 letters, digits, '-', '_' or '.', not starting with '.' and without \".staging-\""
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Manifest, BatchError> {
        Manifest::parse(text, Path::new("d.toml"), Path::new("/data"))
    }

    const ITEM: &str = "[[item]]\nname = \"a\"\nmesh = \"m.ply\"\nhits = \"h.npy\"\n";

    #[test]
    fn a_gaze_profile_is_a_built_in_name_or_a_file_beside_the_manifest() {
        let m = parse("[[pipeline]]\n[defaults]\ngaze_profile = \"varjo\"\n[[item]]\nname = \"a\"\nmesh = \"m\"\ngaze = \"g.csv\"\n").unwrap();
        let Some(ResolvedItem {
            source: Source::Recording { profile, .. },
            ..
        }) = m.resolve(0)
        else {
            panic!("a recording item");
        };
        assert_eq!(profile.as_deref(), Some("varjo"));
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("lab")).unwrap();
        std::fs::write(
            dir.path().join("lab/p.toml"),
            meshgaze_gaze::profile::builtin::builtin("varjo")
                .unwrap()
                .text,
        )
        .unwrap();
        let m = Manifest::parse("[[pipeline]]\n[[item]]\nname = \"a\"\nmesh = \"m\"\ngaze = \"g.csv\"\ngaze_profile = \"lab/p.toml\"\n", Path::new("d.toml"), dir.path()).unwrap();
        let Some(ResolvedItem {
            source: Source::Recording { profile, .. },
            ..
        }) = m.resolve(0)
        else {
            panic!("a recording item");
        };
        assert_eq!(
            profile,
            Some(dir.path().join("lab/p.toml").display().to_string())
        );
    }

    #[test]
    fn defaults_apply_and_relative_paths_start_at_the_manifest() {
        let m = parse(&format!(
            "[defaults]\nscene = \"s.toml\"\nper_subject_maps = true\n[[pipeline]]\n{ITEM}\
             [[item]]\nname = \"b\"\nmesh = \"/abs/m.ply\"\ngaze = \"g.csv\"\nper_subject_maps = false\n"
        ))
        .expect("parses");
        assert_eq!(m.pipelines[0].name(), "vcs_hcd");
        assert_eq!(m.pipelines[0].diffusion, DiffusionParams::default());
        let a = m.resolve(0).expect("item a");
        assert_eq!(a.mesh, PathBuf::from("/data/m.ply"));
        assert_eq!(a.source, Source::Hits(PathBuf::from("/data/h.npy")));
        assert!(a.per_subject_maps);
        let b = m.resolve(1).expect("item b");
        assert_eq!(b.mesh, PathBuf::from("/abs/m.ply"));
        assert!(!b.per_subject_maps);
        assert_eq!(
            b.source,
            Source::Recording {
                gaze: PathBuf::from("/data/g.csv"),
                scene: Some(PathBuf::from("/data/s.toml")),
                format: None,
                profile: None,
                stimulus: None,
            }
        );
        assert!(m.resolve(2).is_none());
    }

    #[test]
    fn errors_name_the_file_the_line_and_the_key() {
        let e = parse(&format!("[[pipeline]]\n{ITEM}sigma = 1\n"))
            .expect_err("unknown key")
            .to_string();
        assert!(e.starts_with("d.toml, line 6: "), "{e}");
        assert!(e.contains("sigma"), "{e}");
        let e = parse(&format!(
            "[[pipeline]]\n[pipeline.diffusion]\nsigmaa = 1\n{ITEM}"
        ))
        .expect_err("unknown diffusion key")
        .to_string();
        assert!(e.contains("line 3") && e.contains("sigmaa"), "{e}");
        for (text, expected) in [
            (ITEM.to_string(), "missing field `pipeline`"),
            (
                format!("[[pipeline]]\ndiffusion = {{ heat_steps = 0 }}\n{ITEM}"),
                "pipeline vcs_hcd: diffusion: heat_steps",
            ),
            (
                format!("[[pipeline]]\n[[pipeline]]\n{ITEM}"),
                "two pipelines have this name",
            ),
            (
                format!("[[pipeline]]\n{ITEM}{ITEM}"),
                "item a: two items have this name",
            ),
            (
                "[[pipeline]]\n[[item]]\nname = \"../x\"\nmesh = \"m\"\nhits = \"h\"\n".into(),
                "must be 1-128 letters",
            ),
            (
                "[[pipeline]]\n[[item]]\nname = \"a.staging-1\"\nmesh = \"m\"\nhits = \"h\"\n".into(),
                "without \".staging-\"",
            ),
            (
                "[[pipeline]]\n[[item]]\nname = \"x\"\nmesh = \"m\"\n".into(),
                "item x: give gaze or hits",
            ),
            (
                format!("[[pipeline]]\n{ITEM}gaze = \"g.csv\"\n"),
                "give gaze or hits, not both",
            ),
            (
                format!("[[pipeline]]\n{ITEM}stimulus = \"s\"\n"),
                "stimulus and format apply to gaze",
            ),
            (
                "[[pipeline]]\n[[item]]\nname = \"x\"\nmesh = \"m\"\ngaze = \"g\"\nformat = \"nope\"\n"
                    .into(),
                "unknown gaze format",
            ),
            (
                "[[pipeline]]\n[[item]]\nname = \"x\"\nmesh = \"m\"\ngaze = \"g\"\nformat = \"varjo\"\ngaze_profile = \"varjo\"\n"
                    .into(),
                "give format or gaze_profile, not both",
            ),
            (
                "[[pipeline]]\n[[item]]\nname = \"x\"\nmesh = \"m\"\ngaze = \"g\"\ngaze_profile = \"nope\"\n"
                    .into(),
                "gaze_profile: nope: line 0: no built-in profile \"nope\"",
            ),
            (
                "[[pipeline]]\n[[item]]\nname = \"x\"\nmesh = \"m\"\ngaze = \"g\"\ngaze_profile = \"lab/absent.toml\"\n"
                    .into(),
                "gaze_profile: /data/lab/absent.toml",
            ),
        ] {
            let e = parse(&text).expect_err(expected).to_string();
            assert!(e.contains(expected), "{e}");
        }
    }
}
