//! `study.toml`: the two methods compared, the trials (a mesh, its reference map and the two
//! methods' maps), the seed of the per-rater order and sides, the report's interval, repeats
//! and the display (docs/formats.md, "study.toml").

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::WebError;

/// Colormaps the page can draw (those of meshgaze-map).
pub const COLORMAPS: [&str; 4] = ["jet", "turbo", "viridis", "gray"];

/// The most repeats of each trial a study may ask for.
pub const MAX_REPEATS: usize = 20;

/// A subjective study: every field but `methods` and `trials` has a default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    /// Method A and method B, as the output folders name them (`vcs_hcd`, `srs_euclidean`):
    /// positive corrected scores favour A.
    pub methods: [String; 2],
    /// Seeds each rater's trial order and sides, with the rater's id.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// The report's interval of corrected scores (the paper reports the share in [0.30, 0.65]).
    #[serde(default = "default_interval")]
    pub interval: [f64; 2],
    /// How often each rater sees each trial (repeat k > 1 is trial `<mesh>#k`).
    #[serde(default = "default_repeats")]
    pub repeats: usize,
    #[serde(default = "default_colormap")]
    pub colormap: String,
    /// Display gamma applied to maps divided by their maximum (the map stage's 0.5).
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    pub trials: Vec<TrialSpec>,
}

/// One mesh of the study with its three maps (per vertex or per face). Relative paths are
/// relative to the folder of `study.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialSpec {
    /// The mesh's name, unique in the study; the trial id (`<mesh>` or `<mesh>#k`).
    pub mesh: String,
    pub mesh_path: PathBuf,
    /// The eye-tracking density map the two methods are judged against.
    pub reference: PathBuf,
    pub map_a: PathBuf,
    pub map_b: PathBuf,
    /// The `--weld` the runs loaded the mesh with, so per-vertex maps stay aligned.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weld: Option<f32>,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub keep_orientation: bool,
    /// The scene's up axis, `y` or `z`, for the first camera.
    #[serde(default = "default_up")]
    pub up: String,
}

fn default_seed() -> u64 {
    1
}
fn default_interval() -> [f64; 2] {
    [0.30, 0.65]
}
fn default_repeats() -> usize {
    1
}
fn default_colormap() -> String {
    "jet".into()
}
fn default_gamma() -> f64 {
    0.5
}
fn default_up() -> String {
    "y".into()
}

/// `[lo, hi]` if it is an equivalence interval of the corrected score: -1 <= lo < hi <= 1, the
/// one rule for `study.toml`, the config a database records and `rating report --interval`.
/// Strict because the share inside is meant as a band of near-equivalence with a width (the
/// paper's [0.30, 0.65]); lo == hi would count only answers at one slider position, which
/// the report's `share = 0` already gives for 0 and which is no interval elsewhere.
pub fn check_interval([lo, hi]: [f64; 2]) -> Result<[f64; 2], String> {
    // NaN fails both range checks.
    if !((-1.0..=1.0).contains(&lo) && (-1.0..=1.0).contains(&hi) && lo < hi) {
        return Err(format!(
            "interval [{lo}, {hi}] must satisfy -1 <= low < high <= 1"
        ));
    }
    Ok([lo, hi])
}

/// An interval written `LOW,HIGH` (`rating report --interval 0.30,0.65`), checked by
/// [`check_interval`].
pub fn parse_interval(text: &str) -> Result<[f64; 2], String> {
    let bounds: Vec<f64> = text
        .split(',')
        .map(|b| b.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{text}: {e} (give LOW,HIGH, e.g. 0.30,0.65)"))?;
    let [lo, hi] = bounds[..] else {
        return Err(format!("{text}: give two numbers, LOW,HIGH"));
    };
    check_interval([lo, hi]).map_err(|e| format!("{text}: {e}"))
}

impl StudyConfig {
    /// A study of `methods` over `trials` with the default settings.
    pub fn new(methods: [String; 2], trials: Vec<TrialSpec>) -> StudyConfig {
        StudyConfig {
            methods,
            seed: default_seed(),
            interval: default_interval(),
            repeats: default_repeats(),
            colormap: default_colormap(),
            gamma: default_gamma(),
            trials,
        }
    }

    /// Reads and checks `path`; relative trial paths are taken from its folder, made absolute.
    pub fn load(path: &Path) -> Result<StudyConfig, WebError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| WebError::Input(format!("{}: {e}", path.display())))?;
        let mut c: StudyConfig = toml::from_str(&text)
            .map_err(|e| WebError::Input(format!("{}: {e}", path.display())))?;
        // Absolute, so the config the database records does not depend on the working folder.
        let real = path
            .canonicalize()
            .map_err(|e| WebError::Input(format!("{}: {e}", path.display())))?;
        let base = real.parent().unwrap_or(Path::new("/"));
        for t in &mut c.trials {
            for p in [
                &mut t.mesh_path,
                &mut t.reference,
                &mut t.map_a,
                &mut t.map_b,
            ] {
                if p.is_relative() {
                    *p = base.join(&*p);
                }
            }
        }
        c.validate()
            .map_err(|e| WebError::Input(format!("{}: {e}", path.display())))?;
        Ok(c)
    }

    /// The config as TOML, as `rating init` writes it.
    pub fn to_toml(&self) -> Result<String, WebError> {
        toml::to_string(self).map_err(|e| WebError::Input(format!("study config: {e}")))
    }

    /// Why the config cannot run a study, if it cannot.
    pub fn validate(&self) -> Result<(), String> {
        let [a, b] = &self.methods;
        if a.trim().is_empty() || b.trim().is_empty() || a == b {
            return Err(format!(
                "methods must be two different names, not {a:?} and {b:?}"
            ));
        }
        check_interval(self.interval)?;
        if !(1..=MAX_REPEATS).contains(&self.repeats) {
            return Err(format!(
                "repeats must be 1 to {MAX_REPEATS}, not {}",
                self.repeats
            ));
        }
        if !COLORMAPS.contains(&self.colormap.as_str()) {
            return Err(format!(
                "colormap must be one of {}, not {:?}",
                COLORMAPS.join(", "),
                self.colormap
            ));
        }
        if !(self.gamma.is_finite() && self.gamma > 0.0 && self.gamma <= 10.0) {
            return Err(format!("gamma must be in (0, 10], not {}", self.gamma));
        }
        if self.trials.is_empty() {
            return Err("no trials".into());
        }
        let mut names = std::collections::BTreeSet::new();
        for t in &self.trials {
            if t.mesh.is_empty() || t.mesh.contains('#') || !names.insert(t.mesh.as_str()) {
                return Err(format!(
                    "trial mesh names must be unique, non-empty and without '#': {:?}",
                    t.mesh
                ));
            }
            if t.up != "y" && t.up != "z" {
                return Err(format!(
                    "{}: up must be \"y\" or \"z\", not {:?}",
                    t.mesh, t.up
                ));
            }
        }
        Ok(())
    }

    /// Every trial id with the index of its spec, in config order: repeat k > 1 of mesh m is
    /// `m#k`.
    pub fn trial_ids(&self) -> Vec<(String, usize)> {
        (1..=self.repeats)
            .flat_map(|k| {
                self.trials.iter().enumerate().map(move |(i, t)| {
                    let id = if k == 1 {
                        t.mesh.clone()
                    } else {
                        format!("{}#{k}", t.mesh)
                    };
                    (id, i)
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(mesh: &str) -> TrialSpec {
        TrialSpec {
            mesh: mesh.into(),
            mesh_path: "m.ply".into(),
            reference: "truth.npy".into(),
            map_a: "a.npy".into(),
            map_b: "b.npy".into(),
            weld: None,
            keep_orientation: false,
            up: "y".into(),
        }
    }

    #[test]
    fn defaults_fill_what_the_file_leaves_out_and_toml_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("study.toml");
        std::fs::write(
            &path,
            "methods = [\"vcs_hcd\", \"srs_euclidean\"]\n[[trials]]\nmesh = \"ball\"\n\
             mesh_path = \"m.ply\"\nreference = \"/abs/truth.npy\"\nmap_a = \"a.npy\"\nmap_b = \"b.npy\"\n",
        )
        .unwrap();
        let c = StudyConfig::load(&path).unwrap();
        assert_eq!(c.seed, 1);
        assert_eq!(c.interval, [0.30, 0.65]);
        assert_eq!((c.repeats, c.colormap.as_str(), c.gamma), (1, "jet", 0.5));
        let real = dir.path().canonicalize().unwrap();
        assert_eq!(c.trials[0].mesh_path, real.join("m.ply"));
        assert_eq!(c.trials[0].reference, Path::new("/abs/truth.npy"));
        let back: StudyConfig = toml::from_str(&c.to_toml().unwrap()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn bad_configs_say_what_is_wrong() {
        let ok = StudyConfig::new(["a".into(), "b".into()], vec![spec("x")]);
        assert_eq!(ok.validate(), Ok(()));
        type Edit = fn(&mut StudyConfig);
        let cases: [(&str, Edit); 6] = [
            ("methods", |c| c.methods[1] = "a".into()),
            ("interval", |c| c.interval = [0.7, 0.3]),
            ("repeats", |c| c.repeats = 0),
            ("colormap", |c| c.colormap = "rainbow".into()),
            ("gamma", |c| c.gamma = f64::NAN),
            ("unique", |c| c.trials.push(spec("x"))),
        ];
        for (word, edit) in cases {
            let mut c = ok.clone();
            edit(&mut c);
            let e = c.validate().unwrap_err();
            assert!(e.contains(word), "{word}: {e}");
        }
        let unknown = "methods = [\"a\", \"b\"]\ncolour = \"jet\"\ntrials = []\n";
        let e = toml::from_str::<StudyConfig>(unknown)
            .unwrap_err()
            .to_string();
        assert!(e.contains("colour"), "{e}");
    }

    #[test]
    fn the_config_and_the_report_share_one_interval_rule() {
        assert_eq!(check_interval([-1.0, 1.0]), Ok([-1.0, 1.0]));
        for bad in [[0.3, 0.3], [0.7, 0.2], [-1.5, 0.0], [0.0, f64::NAN]] {
            assert!(check_interval(bad).is_err(), "{bad:?}");
            let mut c = StudyConfig::new(["a".into(), "b".into()], vec![spec("x")]);
            c.interval = bad;
            assert!(c.validate().is_err(), "{bad:?}");
        }
    }

    #[test]
    fn repeats_add_numbered_trials() {
        let mut c = StudyConfig::new(["a".into(), "b".into()], vec![spec("x"), spec("y")]);
        c.repeats = 2;
        let ids: Vec<String> = c.trial_ids().into_iter().map(|(id, _)| id).collect();
        assert_eq!(ids, ["x", "y", "x#2", "y#2"]);
    }
}
