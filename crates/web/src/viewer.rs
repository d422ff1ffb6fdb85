//! `meshgaze view`: the routes of the map viewer. The page and its script come from [`assets`];
//! the catalog is JSON, and geometry and maps are little-endian binary (docs/formats.md,
//! "Viewer endpoints"), so a million-face mesh travels as two typed arrays, once, however many
//! of its maps are shown.

use std::sync::{Arc, OnceLock};

use axum::body::Bytes;
use axum::extract::{Path as UrlPath, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use meshgaze_map::Colormap;
use meshgaze_mesh::io::LoadOptions;
use meshgaze_mesh::PreparedMesh;
use serde::Serialize;

use crate::assets;
use crate::catalog::{Catalog, MeshEntry};
use crate::files::{confined, Refusal};

/// Stops per colormap sent to the page: finer than 8-bit colour can tell apart.
pub const COLORMAP_STOPS: usize = 256;

/// A loaded mesh as the page draws it.
struct MeshBlobs {
    vertices: usize,
    faces: usize,
    /// `3 * vertices` f32, little-endian.
    positions: Bytes,
    /// `3 * faces` u32, little-endian.
    indices: Bytes,
    /// `2 * vertices` f32, where the file has UVs.
    uvs: Option<Bytes>,
}

type Cached<T> = OnceLock<Result<Arc<T>, String>>;

/// Maps that grow while a live session runs (`meshgaze live`): read afresh on every request,
/// never cached, with the session's status for the page.
pub trait LiveMaps: Send + Sync {
    /// The current per-face values of catalog map `map`, or none for a map it does not hold.
    fn face_values(&self, map: usize) -> Option<Vec<f32>>;
    /// What the page shows beside the maps: per stimulus `coverage`, `samples`, `warnings`.
    fn status(&self) -> serde_json::Value;
}

/// The viewer's state: the catalog, and meshes and maps loaded on first request.
pub struct Viewer {
    catalog: Catalog,
    meshes: Vec<Cached<MeshBlobs>>,
    maps: Vec<Cached<MapBlob>>,
    live: Option<Arc<dyn LiveMaps>>,
}

/// A map's values and which elements of its mesh they belong to.
struct MapBlob {
    domain: &'static str,
    values: Bytes,
}

impl Viewer {
    pub fn new(catalog: Catalog) -> Viewer {
        Viewer {
            meshes: catalog.meshes.iter().map(|_| OnceLock::new()).collect(),
            maps: catalog.maps.iter().map(|_| OnceLock::new()).collect(),
            catalog,
            live: None,
        }
    }

    /// A viewer of a live session: its maps come from `live` on every request.
    pub fn live(catalog: Catalog, live: Arc<dyn LiveMaps>) -> Viewer {
        Viewer {
            live: Some(live),
            ..Viewer::new(catalog)
        }
    }

    pub fn catalog(&self) -> &Catalog {
        &self.catalog
    }

    fn mesh(&self, id: usize) -> Result<Arc<MeshBlobs>, String> {
        let entry = &self.catalog.meshes[id];
        self.meshes[id]
            .get_or_init(|| load_mesh(entry).map(Arc::new))
            .clone()
    }

    fn map(&self, id: usize) -> Result<Arc<MapBlob>, String> {
        if let Some(values) = self.live.as_ref().and_then(|l| l.face_values(id)) {
            return Ok(Arc::new(MapBlob {
                domain: "face",
                values: le_f32(values.into_iter()),
            }));
        }
        self.maps[id]
            .get_or_init(|| {
                let entry = &self.catalog.maps[id];
                let mesh = self.mesh(self.catalog.runs[entry.run].mesh)?;
                let values =
                    meshgaze_export::read_values(&entry.path).map_err(|e| e.to_string())?;
                let domain = if values.len() == mesh.vertices {
                    "vertex"
                } else if values.len() == mesh.faces {
                    "face"
                } else {
                    return Err(format!(
                        "{}: {} values, but the mesh has {} vertices and {} faces",
                        entry.path.display(),
                        values.len(),
                        mesh.vertices,
                        mesh.faces
                    ));
                };
                Ok(Arc::new(MapBlob {
                    domain,
                    values: le_f32(values.iter().copied()),
                }))
            })
            .clone()
    }
}

/// Loads and orients a mesh as its runs did, and checks it is the mesh they recorded.
fn load_mesh(entry: &MeshEntry) -> Result<MeshBlobs, String> {
    let options = LoadOptions {
        weld_tolerance: entry.weld,
        keep_orientation: entry.keep_orientation,
    };
    let p = PreparedMesh::open(&entry.path, &options).map_err(|e| e.to_string())?;
    let m = &p.mesh;
    let expect = |what: &str, recorded: Option<usize>, found: usize| match recorded {
        Some(r) if r != found => Err(format!(
            "{}: {found} {what}, but the runs recorded {r}",
            entry.path.display()
        )),
        _ => Ok(()),
    };
    expect("vertices", entry.vertices, m.vertex_count())?;
    expect("faces", entry.faces, m.face_count())?;
    if let Some(h) = entry.hash.as_deref().filter(|h| *h != p.report.hash) {
        return Err(format!(
            "{}: content hash {} differs from the {h} the runs recorded",
            entry.path.display(),
            p.report.hash
        ));
    }
    Ok(MeshBlobs {
        vertices: m.vertex_count(),
        faces: m.face_count(),
        positions: le_f32(m.positions.iter().flat_map(|v| v.to_array())),
        indices: le_u32(m.faces.iter().flatten().copied()),
        uvs: m
            .uvs
            .as_ref()
            .map(|uv| le_f32(uv.iter().flatten().copied())),
    })
}

fn le_f32(values: impl Iterator<Item = f32>) -> Bytes {
    Bytes::from(values.flat_map(f32::to_le_bytes).collect::<Vec<u8>>())
}

fn le_u32(values: impl Iterator<Item = u32>) -> Bytes {
    Bytes::from(values.flat_map(u32::to_le_bytes).collect::<Vec<u8>>())
}

/// The viewer's routes: the page, its assets, and the API under `/api/`.
pub fn routes(viewer: Arc<Viewer>) -> Router {
    assets::routes("index.html")
        .route("/api/catalog", get(catalog))
        .route("/api/colormaps", get(colormaps))
        .route("/api/meshes/{id}", get(mesh_info))
        .route("/api/meshes/{id}/{part}", get(mesh_part))
        .route("/api/maps/{id}", get(map_values))
        .route("/api/live", get(live_status))
        .route("/files/{run}/{*path}", get(run_file))
        .with_state(viewer)
}

/// The live session's status, or 404 for a viewer of finished runs.
async fn live_status(State(v): State<Arc<Viewer>>) -> Response {
    match &v.live {
        Some(l) => Json(l.status()).into_response(),
        None => not_found("live session"),
    }
}

async fn catalog(State(v): State<Arc<Viewer>>) -> Response {
    Json(v.catalog()).into_response()
}

/// Every colormap as `COLORMAP_STOPS` RGB triples in [0, 1], sampled from meshgaze-map so the
/// page and the PNG figures share one definition. Public for the rater study's page.
pub async fn colormaps() -> Response {
    let all = [
        ("jet", Colormap::Jet),
        ("turbo", Colormap::Turbo),
        ("viridis", Colormap::Viridis),
        ("gray", Colormap::Gray),
    ];
    let tables: serde_json::Map<String, serde_json::Value> = all
        .iter()
        .map(|(name, c)| {
            let t: Vec<f64> = (0..COLORMAP_STOPS)
                .flat_map(|i| c.rgb(i as f64 / (COLORMAP_STOPS - 1) as f64))
                .collect();
            (name.to_string(), serde_json::json!(t))
        })
        .collect();
    Json(tables).into_response()
}

/// A 404 with a reason, for ids that name nothing and files outside the served runs.
fn not_found(what: &str) -> Response {
    (StatusCode::NOT_FOUND, format!("not found: {what}\n")).into_response()
}

fn unprocessable(message: String) -> Response {
    (StatusCode::UNPROCESSABLE_ENTITY, message + "\n").into_response()
}

fn id_in(raw: &str, len: usize) -> Option<usize> {
    raw.parse::<usize>().ok().filter(|&i| i < len)
}

/// Loads on a blocking thread: parsing a large mesh takes seconds.
async fn blocking<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> Option<T> {
    tokio::task::spawn_blocking(f).await.ok()
}

#[derive(Serialize)]
struct MeshInfo {
    vertices: usize,
    faces: usize,
    uvs: bool,
    texture: bool,
}

async fn mesh_info(State(v): State<Arc<Viewer>>, UrlPath(id): UrlPath<String>) -> Response {
    match id_in(&id, v.catalog.meshes.len()) {
        Some(id) => mesh_info_of(v, id).await,
        None => not_found("mesh"),
    }
}

/// Vertex and face counts of mesh `id` (an index into the catalog, which it must be), loading
/// it on first use. Public so the rater study serves geometry through the same loader.
pub async fn mesh_info_of(v: Arc<Viewer>, id: usize) -> Response {
    let texture = v.catalog.meshes[id].texture.is_some();
    match blocking(move || v.mesh(id)).await {
        Some(Ok(m)) => Json(MeshInfo {
            vertices: m.vertices,
            faces: m.faces,
            uvs: m.uvs.is_some(),
            texture: texture && m.uvs.is_some(),
        })
        .into_response(),
        Some(Err(e)) => unprocessable(e),
        None => unprocessable("the mesh could not be loaded".into()),
    }
}

fn binary(bytes: Bytes) -> Response {
    ([(header::CONTENT_TYPE, "application/octet-stream")], bytes).into_response()
}

async fn mesh_part(
    State(v): State<Arc<Viewer>>,
    UrlPath((id, part)): UrlPath<(String, String)>,
) -> Response {
    match id_in(&id, v.catalog.meshes.len()) {
        Some(id) => mesh_part_of(v, id, &part).await,
        None => not_found("mesh"),
    }
}

/// `positions`, `faces`, `uvs` or `texture` of mesh `id` (an index into the catalog, which it
/// must be), as little-endian arrays.
pub async fn mesh_part_of(v: Arc<Viewer>, id: usize, part: &str) -> Response {
    if part == "texture" {
        return texture(&v.catalog.meshes[id]).await;
    }
    let m = match blocking(move || v.mesh(id)).await {
        Some(Ok(m)) => m,
        Some(Err(e)) => return unprocessable(e),
        None => return unprocessable("the mesh could not be loaded".into()),
    };
    match part {
        "positions" => binary(m.positions.clone()),
        "faces" => binary(m.indices.clone()),
        "uvs" => m
            .uvs
            .clone()
            .map_or_else(|| not_found("this mesh has no UVs"), binary),
        _ => not_found("mesh part"),
    }
}

async fn texture(entry: &MeshEntry) -> Response {
    let Some(path) = entry.texture.clone() else {
        return not_found("this mesh has no texture");
    };
    let kind = match path.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("png") => "image/png",
        _ => "image/jpeg",
    };
    match tokio::fs::read(&path).await {
        Ok(bytes) => ([(header::CONTENT_TYPE, kind)], bytes).into_response(),
        Err(_) => not_found("texture"),
    }
}

async fn map_values(State(v): State<Arc<Viewer>>, UrlPath(id): UrlPath<String>) -> Response {
    match id_in(&id, v.catalog.maps.len()) {
        Some(id) => map_values_of(v, id).await,
        None => not_found("map"),
    }
}

/// The values of map `id` (an index into the catalog, which it must be) as little-endian f32,
/// with their domain (`vertex` or `face`) in the `x-meshgaze-domain` header.
pub async fn map_values_of(v: Arc<Viewer>, id: usize) -> Response {
    match blocking(move || v.map(id)).await {
        Some(Ok(m)) => {
            let mut r = binary(m.values.clone());
            r.headers_mut()
                .insert("x-meshgaze-domain", HeaderValue::from_static(m.domain));
            r
        }
        Some(Err(e)) => unprocessable(e),
        None => unprocessable("the map could not be loaded".into()),
    }
}

/// A file of a served run folder (`summary.json`, a `.npy`, `saliency.ply`), confined to it.
async fn run_file(
    State(v): State<Arc<Viewer>>,
    UrlPath((run, path)): UrlPath<(String, String)>,
) -> Response {
    let Some(run) = id_in(&run, v.catalog.runs.len()) else {
        return not_found("run");
    };
    let Some(folder) = &v.catalog.runs[run].folder else {
        return not_found("file");
    };
    match confined(folder, &path) {
        Ok(real) => match tokio::fs::read(&real).await {
            Ok(bytes) => {
                let kind = if path.ends_with(".json") {
                    "application/json"
                } else {
                    "application/octet-stream"
                };
                ([(header::CONTENT_TYPE, kind)], bytes).into_response()
            }
            Err(_) => not_found("file"),
        },
        Err(Refusal::NotFound) => not_found("file"),
        Err(Refusal::Forbidden) => (
            StatusCode::FORBIDDEN,
            "forbidden: outside the served runs\n",
        )
            .into_response(),
    }
}
