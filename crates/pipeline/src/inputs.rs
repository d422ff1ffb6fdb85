//! A recording and its scene split into the sampling runs to make: the whole recording on one
//! mesh, one stimulus, or one run per stimulus of a session, each with its scene section and
//! mesh. Errors come before anything is cast.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use meshgaze_gaze::formats::check::SelfCheck;
use meshgaze_gaze::formats::{check_frame, ConvertOptions, LogSource};
use meshgaze_gaze::{Recording, Scene};
use meshgaze_mesh::io::LoadOptions;
use meshgaze_mesh::PreparedMesh;

use crate::acquisition::Inputs;
use crate::progress::Progress;

/// Reads the recording at `gaze`: canonical CSV without `source`, else converted by the log
/// source (with `strict`, a self-check warning is an error), `checked` seeing its self-check,
/// and its frame checked against `scene`'s (they must agree, or every ray is mirrored). A
/// converted log is in metres in its engine's frame.
pub fn read_recording(
    gaze: &Path,
    source: Option<&LogSource>,
    options: &ConvertOptions,
    strict: bool,
    scene: &Scene,
    checked: &mut dyn FnMut(&SelfCheck),
) -> Result<(Recording, Option<SelfCheck>)> {
    let Some(source) = source else {
        return Ok((Recording::load(gaze)?, None));
    };
    let (converted, check) = source.read_checked(gaze, options, strict)?;
    checked(&check);
    let label = format!("{}: {}", gaze.display(), check.source);
    check_frame(converted.handedness, scene, &label).map_err(anyhow::Error::msg)?;
    Ok((converted.recording, Some(check)))
}

/// What the AABB diagonal `d` (in file units) suggests about the file's units, for objects of
/// the size shown in VR (about 5 cm to 5 m), and the scene setting that says so
/// (docs/formats.md): the hint `meshgaze info` prints.
pub fn units_hint(d: f64) -> String {
    let advice = if !(d.is_finite() && d > 0.0) {
        "the mesh has no extent".to_string()
    } else if d < 0.05 {
        "small for metres (normalized?): set mesh_size in the scene to the size it was shown at"
            .to_string()
    } else if d <= 5.0 {
        "likely metres, the scene's default; set mesh_size in the scene if it was shown at another size".to_string()
    } else if d < 50.0 {
        "likely centimetres; set mesh_scale = 0.01 or mesh_size in the scene".to_string()
    } else if d <= 5000.0 {
        "likely millimetres; set units = \"mm\" or mesh_size in the scene".to_string()
    } else {
        "too large for metres or millimetres: set mesh_size in the scene".to_string()
    };
    format!("diagonal {}: {advice}", meshgaze_render::short_number(d))
}

/// One sampling run's share of a recording: its stimulus (when the recording names one), its
/// mesh file, its scene (the stimulus's section over the defaults) and its samples.
pub struct Part {
    pub stimulus: Option<String>,
    pub mesh: PathBuf,
    pub scene: Scene,
    pub recording: Recording,
    /// Samples of the whole recording that show no stimulus.
    pub without_stimulus: usize,
    /// The self-check of the converted log the recording came from.
    pub gaze_check: Option<SelfCheck>,
}

impl Part {
    /// Opens the part's mesh with `load`; `load_s` is the time already spent reading the
    /// recording.
    pub fn open(self, load: &LoadOptions, load_s: f64, progress: &dyn Progress) -> Result<Inputs> {
        let start = std::time::Instant::now();
        let prepared = open_mesh(&self.mesh, load, progress)?;
        Ok(self.with_mesh(prepared, load_s + crate::secs(start)))
    }

    /// The part's inputs with its mesh already opened (e.g. while the recording was read);
    /// `load_s` is the time spent loading both.
    pub fn with_mesh(self, prepared: PreparedMesh, load_s: f64) -> Inputs {
        Inputs {
            prepared,
            recording: self.recording,
            scene: self.scene,
            load_s,
            fixations: None,
            weights: None,
            gaze_check: self.gaze_check,
        }
    }
}

/// Loads and prepares the mesh at `path` (errors name the file).
pub fn open_mesh(path: &Path, load: &LoadOptions, progress: &dyn Progress) -> Result<PreparedMesh> {
    progress.start(&format!("loading {}", path.display()), 0);
    let prepared = PreparedMesh::open(path, load);
    progress.finish();
    Ok(prepared?)
}

/// What to split: the recording read from `gaze`, the scene read from `scene_path`, a `--mesh`
/// for all runs, a `--stimulus` to pick, and whether a session makes one run per stimulus.
pub struct Split<'a> {
    pub gaze: &'a Path,
    pub scene_path: Option<&'a Path>,
    pub mesh: Option<&'a Path>,
    pub stimulus: Option<&'a str>,
    pub session: bool,
}

/// The names of a recording's stimuli, for messages.
fn stimulus_list(names: &[String]) -> String {
    if names.is_empty() {
        "none".to_string()
    } else {
        names.join(", ")
    }
}

/// Splits `recording` in `scene` into the runs `split` asks for. Every stimulus must have a
/// scene section with a mesh (or `split.mesh`). Returns the parts and, for a session, a
/// warning per scene section without samples.
pub fn split_parts(
    recording: Recording,
    scene: Scene,
    gaze_check: Option<SelfCheck>,
    split: &Split,
) -> Result<(Vec<Part>, Vec<String>)> {
    let gaze = split.gaze;
    let without_stimulus = recording.stimulus_counts().1;
    let listed = stimulus_list(&recording.stimuli);
    let names: Vec<String> = match (split.stimulus, split.mesh) {
        (Some(s), _) => {
            if !recording.stimuli.iter().any(|n| n == s) {
                bail!(
                    "--stimulus {s}: no sample of {} shows it; the recording shows: {listed}",
                    gaze.display()
                );
            }
            vec![s.to_string()]
        }
        (None, Some(path)) => {
            if recording.stimuli.len() > 1 {
                bail!(
                    "{} shows {} stimuli ({listed}), but --mesh is one mesh: pick one with --stimulus, or drop --mesh to take each one's mesh from its [stimuli.NAME] scene section",
                    gaze.display(),
                    recording.stimuli.len()
                );
            }
            let part = Part {
                stimulus: None,
                mesh: path.to_path_buf(),
                scene,
                recording,
                without_stimulus,
                gaze_check,
            };
            return Ok((vec![part], Vec::new()));
        }
        (None, None) if recording.stimuli.is_empty() => bail!(
            "no --mesh, and {} names no stimulus (no `stimulus` column or trial markers): pass --mesh",
            gaze.display()
        ),
        (None, None) if !split.session && recording.stimuli.len() > 1 => bail!(
            "{} shows {} stimuli ({listed}): pick one with --stimulus (`meshgaze sample` without --stimulus writes one folder per stimulus)",
            gaze.display(),
            recording.stimuli.len()
        ),
        (None, None) => recording.stimuli.clone(),
    };
    let scene_name = split
        .scene_path
        .map_or_else(|| "no --scene".to_string(), |p| p.display().to_string());
    let mut parts = Vec::new();
    for name in names {
        let (part_scene, section_mesh) = if scene.stimuli.is_empty() && split.mesh.is_some() {
            (scene.clone(), None)
        } else {
            scene.for_stimulus(&name).map_err(|m| {
                anyhow::anyhow!("{scene_name}: stimulus {name:?} of {}: {m}", gaze.display())
            })?
        };
        let Some(path) = split.mesh.map(Path::to_path_buf).or(section_mesh) else {
            bail!(
                "{scene_name}: stimulus {name:?}: its [stimuli.{name}] section has no `mesh` (and no --mesh was given)"
            );
        };
        parts.push(Part {
            recording: recording.select_stimulus(&name),
            stimulus: Some(name),
            mesh: path,
            scene: part_scene,
            without_stimulus,
            gaze_check: gaze_check.clone(),
        });
    }
    let mut warnings = Vec::new();
    if split.session {
        for name in scene
            .stimuli
            .keys()
            .filter(|n| !recording.stimuli.contains(n))
        {
            warnings.push(format!(
                "{scene_name}: [stimuli.{name}] has no samples in {}",
                gaze.display()
            ));
        }
    }
    Ok((parts, warnings))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three samples: one of `bunny`, one of `apple`, one of no stimulus.
    fn session() -> Recording {
        let head = "subject,t,head_x,head_y,head_z,head_qx,head_qy,head_qz,head_qw,eye_x,eye_y,eye_z,gaze_x,gaze_y,gaze_z,valid,stimulus\n";
        let row = |t: f64, s: &str| format!("P01,{t},0,1.6,2,0,0,0,1,0,0,0,0,0,-1,1,{s}\n");
        let text = format!(
            "{head}{}{}{}",
            row(0.0, "bunny"),
            row(0.1, "apple"),
            row(0.2, "")
        );
        Recording::read(text.as_bytes(), Path::new("s.csv")).unwrap()
    }

    fn scene(text: &str) -> Scene {
        toml::from_str(text).unwrap()
    }

    fn split<'a>(mesh: Option<&'a Path>, stimulus: Option<&'a str>, session: bool) -> Split<'a> {
        Split {
            gaze: Path::new("s.csv"),
            scene_path: Some(Path::new("scene.toml")),
            mesh,
            stimulus,
            session,
        }
    }

    /// A session gives one part per stimulus with its section's mesh; `--stimulus` picks one;
    /// `--mesh` over several stimuli, a stimulus without a mesh and an unknown stimulus are
    /// errors naming what to do; a section without samples is a warning.
    #[test]
    fn a_session_splits_into_one_part_per_stimulus() {
        let sections = "[stimuli.bunny]\nmesh = \"bunny.ply\"\n[stimuli.apple]\nmesh = \"apple.obj\"\n[stimuli.pear]\nmesh = \"pear.obj\"\n";
        let (parts, warnings) =
            split_parts(session(), scene(sections), None, &split(None, None, true)).unwrap();
        let got: Vec<(Option<&str>, &Path, usize)> = parts
            .iter()
            .map(|p| {
                (
                    p.stimulus.as_deref(),
                    p.mesh.as_path(),
                    p.recording.samples.len(),
                )
            })
            .collect();
        assert_eq!(
            got,
            vec![
                (Some("bunny"), Path::new("bunny.ply"), 1),
                (Some("apple"), Path::new("apple.obj"), 1)
            ]
        );
        assert!(parts.iter().all(|p| p.without_stimulus == 1));
        assert_eq!(warnings.len(), 1);
        assert!(warnings[0].contains("[stimuli.pear]"), "{warnings:?}");
        let (one, _) = split_parts(
            session(),
            scene(sections),
            None,
            &split(None, Some("apple"), false),
        )
        .unwrap();
        assert_eq!(one.len(), 1);
        assert_eq!(one[0].mesh, Path::new("apple.obj"));
        let err = |s: &Split, scene_text: &str| {
            split_parts(session(), scene(scene_text), None, s)
                .err()
                .unwrap()
                .to_string()
        };
        assert!(err(&split(Some(Path::new("m.ply")), None, false), "")
            .contains("pick one with --stimulus"));
        assert!(err(&split(None, Some("kiwi"), false), sections).contains("--stimulus kiwi"));
        assert!(err(&split(None, None, false), sections).contains("shows 2 stimuli"));
        let no_mesh = "[stimuli.bunny]\n[stimuli.apple]\nmesh = \"apple.obj\"\n";
        assert!(err(&split(None, None, true), no_mesh).contains("has no `mesh`"));
    }

    #[test]
    fn the_units_hint_follows_the_diagonal() {
        assert_eq!(
            units_hint(212.4),
            "diagonal 212.4: likely millimetres; set units = \"mm\" or mesh_size in the scene"
        );
        assert!(units_hint(0.8).contains("likely metres"));
        assert!(units_hint(21.0).contains("centimetres"));
        assert!(units_hint(0.001).contains("mesh_size"));
        assert!(units_hint(1e6).contains("too large"));
        assert!(units_hint(0.0).contains("no extent"));
    }
}
