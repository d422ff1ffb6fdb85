//! What a live session casts against and writes: each stimulus's mesh (loaded once, with its
//! BVH) from `--mesh` and the scene's `[stimuli.NAME]` sections, as `meshgaze sample` splits a
//! session; and a snapshot's per-part files, those of `meshgaze sample`.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use anyhow::{bail, Result};
use meshgaze_gaze::Scene;
use meshgaze_mesh::io::LoadOptions;
use meshgaze_mesh::PreparedMesh;
use meshgaze_sampling::{Caster, SamplingParams};

use crate::session::{Part, Routes, StimulusMesh};
use crate::snapshot::SnapshotWriter;

/// Loads a mesh and builds its BVH.
fn stimulus_mesh(
    path: &Path,
    load: &LoadOptions,
    scene: Scene,
    scene_path: Option<&Path>,
) -> Result<Arc<StimulusMesh>> {
    let prepared = PreparedMesh::open(path, load)?;
    let caster = Caster::new(&prepared.mesh);
    Ok(Arc::new(StimulusMesh {
        mesh_path: path.to_path_buf(),
        load: load.clone(),
        prepared,
        caster,
        scene,
        scene_path: scene_path.map(Path::to_path_buf),
    }))
}

/// Where each sample goes: `mesh` for samples without a stimulus (and for every stimulus when
/// the scene has no sections), each `[stimuli.NAME]` section's mesh (or `mesh`) for its
/// stimulus.
pub fn routes(
    mesh: Option<&Path>,
    load: &LoadOptions,
    scene_path: Option<&Path>,
) -> Result<Routes> {
    let scene = match scene_path {
        Some(p) => Scene::load(p)?,
        None => Scene::default(),
    };
    let default = match mesh {
        Some(p) => Some(stimulus_mesh(p, load, scene.clone(), scene_path)?),
        None => None,
    };
    let mut stimuli = BTreeMap::new();
    for name in scene.stimuli.keys() {
        let (s, section_mesh) = scene
            .for_stimulus(name)
            .map_err(|m| anyhow::anyhow!("stimulus {name:?}: {m}"))?;
        let Some(path) = section_mesh.or_else(|| mesh.map(Path::to_path_buf)) else {
            bail!("stimulus {name:?}: its [stimuli.{name}] section has no `mesh` (and no --mesh was given)");
        };
        stimuli.insert(name.clone(), stimulus_mesh(&path, load, s, scene_path)?);
    }
    if default.is_none() && stimuli.is_empty() {
        bail!("no mesh to cast against: give --mesh, or a --scene with [stimuli.NAME] sections");
    }
    Ok(Routes {
        any_stimulus_to_default: scene.stimuli.is_empty(),
        default,
        stimuli,
    })
}

/// Writes a part's files as `meshgaze sample` does: hits, visibility masks, `summary.json`.
pub struct SampleFiles;

impl SnapshotWriter for SampleFiles {
    fn write_part(
        &self,
        dir: &Path,
        part: &Part,
        params: &SamplingParams,
        recording: &Path,
    ) -> Result<()> {
        let m = &part.mesh;
        let folder = meshgaze_pipeline::run::HitsFolder {
            prepared: &m.prepared,
            caster: &m.caster,
            recording: &part.recording,
            scene: &m.scene,
            params,
            mesh_path: &m.mesh_path,
            gaze_path: recording,
            scene_path: m.scene_path.as_deref(),
        };
        let hits = meshgaze_pipeline::Hits::Counts(part.running.hits.clone());
        folder.write(dir, &hits, &part.summary(params))
    }
}
