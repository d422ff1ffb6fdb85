//! A recording and its scene split into the sampling runs to make: the whole recording on one
//! mesh, one stimulus, or one run per stimulus of a session, each with its scene section and
//! mesh. Errors come before anything is cast.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use meshgaze_gaze::{Recording, Scene};

/// One sampling run's share of a recording: its stimulus (when the recording names one), its
/// mesh file, its scene (the stimulus's section over the defaults) and its samples.
pub struct Part {
    pub stimulus: Option<String>,
    pub mesh: PathBuf,
    pub scene: Scene,
    pub recording: Recording,
    /// Samples of the whole recording that show no stimulus.
    pub without_stimulus: usize,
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
