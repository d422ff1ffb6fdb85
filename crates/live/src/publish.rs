//! The live map's publisher: what the casting thread publishes for readers that must not wait
//! on it (the status endpoint's cached copy and the live viewer): at most every
//! [`PUBLISH_EVERY`], the status and each part's running per-face hits; and the live viewer
//! over them (the viewer of meshgaze-web, its maps read afresh at every request).

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use meshgaze_gaze::UpAxis;
use meshgaze_web::catalog::{Catalog, MapEntry, MeshEntry, RunEntry};
use meshgaze_web::{LiveMaps, Viewer};

use crate::session::{Routes, Session, Status};

/// The published state is refreshed at most this often (the viewer's update rate).
pub const PUBLISH_EVERY: Duration = Duration::from_millis(250);

/// The last published state.
#[derive(Debug, Clone, Default)]
pub struct Published {
    /// Increases with every publication.
    pub generation: u64,
    pub status: Status,
    /// Per part, in the order of `status.parts`: its stimulus and running `face_hits`.
    pub maps: Vec<(Option<String>, Vec<u32>)>,
    /// When a viewer last read a map: the maps are copied only while one is looking.
    pub last_read: Option<Instant>,
}

/// The maps are copied while a viewer read one within this long.
const VIEWER_GONE: Duration = Duration::from_secs(2);

impl Published {
    /// Takes the session's status, and copies its running hits while a viewer is looking.
    pub fn publish(&mut self, session: &Session, status: Status) {
        self.generation += 1;
        self.status = status;
        if self.last_read.is_none_or(|t| t.elapsed() >= VIEWER_GONE) {
            return;
        }
        self.maps.clear();
        for p in &session.parts {
            self.maps
                .push((p.stimulus.clone(), p.running.hits.face_hits.clone()));
        }
    }
}

/// The live viewer's maps: one per mesh of the session's routes, its stimulus's running
/// per-face hits (Eq. 8) as last published; zeros until the stimulus's first sample.
pub struct LiveView {
    published: Arc<Mutex<Published>>,
    /// Per catalog map: the stimulus whose part it shows, and the mesh's face count.
    maps: Vec<(Option<String>, usize)>,
}

impl LiveMaps for LiveView {
    fn face_values(&self, map: usize) -> Option<Vec<f32>> {
        let (key, faces) = self.maps.get(map)?;
        let mut published = self.published.lock().ok()?;
        published.last_read = Some(Instant::now());
        Some(match published.maps.iter().find(|(s, _)| s == key) {
            Some((_, hits)) => hits.iter().map(|&h| h as f32).collect(),
            None => vec![0.0; *faces],
        })
    }

    fn status(&self) -> serde_json::Value {
        match self.published.lock() {
            Ok(h) => serde_json::to_value(&h.status).unwrap_or_default(),
            Err(_) => serde_json::Value::Null,
        }
    }
}

/// The viewer of a live session: the catalog of its meshes (one run and one map each) over
/// the published running hits.
pub fn viewer(routes: &Routes, published: Arc<Mutex<Published>>) -> Viewer {
    let mut catalog = Catalog::default();
    let mut maps = Vec::new();
    let named = routes.stimuli.iter().map(|(n, m)| (Some(n.clone()), m));
    for (key, m) in routes.default.iter().map(|m| (None, m)).chain(named) {
        let id = catalog.meshes.len();
        let mesh = &m.prepared.mesh;
        catalog.meshes.push(MeshEntry {
            id,
            name: m
                .mesh_path
                .file_name()
                .map_or_else(|| "mesh".into(), |n| n.to_string_lossy().into_owned()),
            path: m.mesh_path.clone(),
            weld: m.load.weld_tolerance,
            keep_orientation: m.load.keep_orientation,
            up: if m.scene.up_axis == UpAxis::Z {
                'z'
            } else {
                'y'
            },
            vertices: Some(mesh.vertex_count()),
            faces: Some(mesh.face_count()),
            hash: Some(m.prepared.report.hash.clone()),
            texture: None,
        });
        catalog.runs.push(RunEntry {
            id,
            name: format!("live: {}", key.as_deref().unwrap_or("no stimulus")),
            folder: None,
            mesh: id,
            params: BTreeMap::new(),
            maps: vec![id],
        });
        catalog.maps.push(MapEntry {
            id,
            run: id,
            name: "face hits (running)".into(),
            path: m.mesh_path.clone(),
        });
        maps.push((key, mesh.face_count()));
    }
    Viewer::live(catalog, Arc::new(LiveView { published, maps }))
}
