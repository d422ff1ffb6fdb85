//! What the viewer serves: the runs found under the given paths, each with its maps and the mesh
//! they belong to, read from the `summary.json` files `run`, `diffuse`, `run --compare` and
//! `demo` write and from the `meshes/<name>.json` of `study ablation` (docs/formats.md).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::Value;

use crate::files::{confined, is_inside};
use crate::WebError;

/// Folders deeper than this below a given path are not searched.
const MAX_DEPTH: usize = 4;

/// A mesh file some runs refer to, with the load options its runs used.
#[derive(Debug, Clone, Serialize)]
pub struct MeshEntry {
    pub id: usize,
    pub name: String,
    pub path: PathBuf,
    /// `--weld` of the run that recorded it, so per-vertex maps stay aligned.
    pub weld: Option<f32>,
    pub keep_orientation: bool,
    /// The up axis of the scene it was shown in (`y` or `z`), for the initial camera.
    pub up: char,
    /// Vertex and face counts the runs recorded, checked against the file on load.
    pub vertices: Option<usize>,
    pub faces: Option<usize>,
    /// The content hash the runs recorded (`mesh_hash`), checked on load.
    pub hash: Option<String>,
    /// The texture image of an OBJ with UVs (its MTL's `map_Kd`, or an image of the same name).
    pub texture: Option<PathBuf>,
}

/// One saliency map: a 1-D `.npy` (or text) file, per vertex or per face of its mesh.
#[derive(Debug, Clone, Serialize)]
pub struct MapEntry {
    pub id: usize,
    pub run: usize,
    pub name: String,
    pub path: PathBuf,
}

/// A run: a folder of maps on one mesh with the parameters that built them.
#[derive(Debug, Clone, Serialize)]
pub struct RunEntry {
    pub id: usize,
    pub name: String,
    /// The run's output folder, whose files `/files/` serves; none for `--mesh`/`--map`.
    pub folder: Option<PathBuf>,
    pub mesh: usize,
    /// The parameters as recorded (`diffusion`, `map`, `sampling`, ...), for display.
    pub params: BTreeMap<String, Value>,
    pub maps: Vec<usize>,
}

/// Everything found; ids are indices into the vectors.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Catalog {
    pub meshes: Vec<MeshEntry>,
    pub runs: Vec<RunEntry>,
    pub maps: Vec<MapEntry>,
    /// What was skipped and why (a map symlinked out of its folder, a summary without a mesh).
    pub warnings: Vec<String>,
}

/// The maps of one ground-truth folder, in display order.
const GT_MAPS: [&str; 2] = ["vertex_saliency.npy", "face_saliency.npy"];

impl Catalog {
    /// Finds the runs in each of `paths` (output folders of `run`, `diffuse`, `run --compare`,
    /// `demo` or `study ablation`, or a folder holding several of them).
    pub fn scan(paths: &[PathBuf]) -> Result<Catalog, WebError> {
        let mut c = Catalog::default();
        for p in paths {
            if !p.is_dir() {
                return Err(WebError::Input(format!(
                    "{}: not a folder (a mesh and its maps go in --mesh and --map)",
                    p.display()
                )));
            }
            let root = p
                .canonicalize()
                .map_err(|e| WebError::Input(format!("{}: {e}", p.display())))?;
            c.scan_dir(&root, &root, 0);
        }
        if c.runs.is_empty() {
            return Err(WebError::Input(format!(
                "no runs found in {} (folders with summary.json and vertex_saliency.npy, or a \
                 study ablation with maps/)",
                list(paths)
            )));
        }
        Ok(c)
    }

    /// One mesh and the maps given for it (`--mesh M --map a.npy --map b.npy`).
    pub fn from_maps(mesh: &Path, maps: &[PathBuf], z_up: bool) -> Result<Catalog, WebError> {
        if !mesh.is_file() {
            return Err(WebError::Input(format!(
                "{}: no such mesh file",
                mesh.display()
            )));
        }
        let mut c = Catalog::default();
        let hints = MeshHints {
            up: if z_up { 'z' } else { 'y' },
            ..MeshHints::default()
        };
        let m = c.add_mesh(mesh.to_path_buf(), hints);
        let run = c.add_run(name_of(mesh), None, m, BTreeMap::new());
        for p in maps {
            if !p.is_file() {
                return Err(WebError::Input(format!(
                    "{}: no such map file",
                    p.display()
                )));
            }
            let name = p.file_stem().map_or_else(
                || p.display().to_string(),
                |s| s.to_string_lossy().into_owned(),
            );
            c.add_map(run, name, p.clone());
        }
        Ok(c)
    }

    fn scan_dir(&mut self, root: &Path, dir: &Path, depth: usize) {
        if dir.join("params.json").is_file() && dir.join("maps").is_dir() {
            self.scan_ablation(root, dir);
            return;
        }
        if dir.join("summary.json").is_file() && GT_MAPS.iter().any(|m| dir.join(m).exists()) {
            self.scan_gt(root, dir);
        }
        if depth >= MAX_DEPTH {
            return;
        }
        let Ok(read) = std::fs::read_dir(dir) else {
            return;
        };
        let mut subs: Vec<PathBuf> = read
            .filter_map(Result::ok)
            .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
            .map(|e| e.path())
            .collect();
        subs.sort();
        for s in subs {
            self.scan_dir(root, &s, depth + 1);
        }
    }

    /// A ground-truth folder: its `summary.json`, and the mesh it records or, inside a run
    /// that records it once (`run --compare`, `demo`), the mesh of a `hits_*/summary.json`.
    fn scan_gt(&mut self, root: &Path, dir: &Path) {
        let Some(summary) = read_json(&dir.join("summary.json"), &mut self.warnings) else {
            return;
        };
        let recorder = if summary.get("mesh").is_some() {
            Some((summary.clone(), dir.to_path_buf()))
        } else if let Some(from) = built_from(&summary, dir) {
            read_json(&from.join("summary.json"), &mut self.warnings).map(|v| (v, from))
        } else {
            // Written before maps recorded their hits (no `built_from`).
            dir.parent()
                .and_then(|p| sampling_summary(p, &mut self.warnings))
        };
        let Some((rec, rec_dir)) = recorder else {
            self.warnings.push(format!(
                "{}: summary.json names no mesh, and no hits_*/summary.json beside it does",
                dir.display()
            ));
            return;
        };
        let hints = MeshHints::of(&summary, &rec);
        let Some(mesh) = self.recorded_mesh(&rec, "/mesh/path", &rec_dir, hints, dir) else {
            return;
        };
        let mut params = BTreeMap::new();
        // A predictor's map (`meshgaze predict`) shows which predictor made it.
        for key in [
            "diffusion",
            "map",
            "sampling",
            "hits",
            "predictor",
            "lee2005",
            "model",
        ] {
            if let Some(v) = summary.get(key) {
                params.insert(key.to_string(), v.clone());
            }
        }
        if !params.contains_key("sampling") {
            let recorded = summary
                .pointer("/built_from/sampling")
                .filter(|v| !v.is_null());
            if let Some(s) = recorded.or_else(|| rec.get("params")) {
                params.insert("sampling".to_string(), s.clone());
            }
        }
        let run = self.add_run(relative_name(root, dir), Some(dir), mesh, params);
        for m in GT_MAPS {
            let p = dir.join(m);
            if p.exists() {
                self.add_confined_map(root, run, m.trim_end_matches(".npy"), &p);
            }
        }
    }

    /// A `study ablation` folder: `meshes/<name>.json` names each mesh, and
    /// `maps/<name>/<truth>/` holds the truth and the six pipelines' maps, per vertex.
    fn scan_ablation(&mut self, root: &Path, dir: &Path) {
        let params = read_json(&dir.join("params.json"), &mut self.warnings);
        let maps_dir = dir.join("maps");
        for mesh_dir in sorted_dirs(&maps_dir) {
            let name = name_of(&mesh_dir);
            let record = dir.join("meshes").join(format!("{name}.json"));
            let Some(rec) = read_json(&record, &mut self.warnings) else {
                continue;
            };
            let hints = MeshHints::of(&rec, &rec);
            let Some(mesh) = self.recorded_mesh(&rec, "/mesh", dir, hints, &record) else {
                continue;
            };
            for truth_dir in sorted_dirs(&mesh_dir) {
                let mut p = BTreeMap::new();
                p.insert("truth".to_string(), Value::String(name_of(&truth_dir)));
                if let Some(v) = &params {
                    p.insert("ablation".to_string(), v.clone());
                }
                let run = self.add_run(relative_name(root, &truth_dir), Some(&truth_dir), mesh, p);
                let mut files: Vec<PathBuf> = std::fs::read_dir(&truth_dir)
                    .into_iter()
                    .flatten()
                    .filter_map(Result::ok)
                    .map(|e| e.path())
                    .filter(|p| p.extension().is_some_and(|e| e == "npy"))
                    .collect();
                // The truth first, then the pipelines by name.
                files.sort_by_key(|p| (name_of(p) != "truth.npy", p.clone()));
                for f in files {
                    let stem = name_of(&f).trim_end_matches(".npy").to_string();
                    self.add_confined_map(root, run, &stem, &f);
                }
            }
        }
    }

    /// Adds a map found under `root` unless it resolves (through a symlink) outside it.
    fn add_confined_map(&mut self, root: &Path, run: usize, name: &str, path: &Path) {
        match path.canonicalize() {
            Ok(real) if is_inside(root, &real) && real.is_file() => {
                self.add_map(run, name.to_string(), real);
            }
            _ => self.warnings.push(format!(
                "{}: refused (outside {} or not a file)",
                path.display(),
                root.display()
            )),
        }
    }

    /// The mesh `record` names at `pointer` (resolved from `base`), added; none, with a
    /// warning naming `what`, where it is not found.
    fn recorded_mesh(
        &mut self,
        record: &Value,
        pointer: &str,
        base: &Path,
        hints: MeshHints,
        what: &Path,
    ) -> Option<usize> {
        let path = record
            .pointer(pointer)
            .and_then(Value::as_str)
            .and_then(|p| resolve(Path::new(p), base));
        if path.is_none() {
            self.warnings.push(format!(
                "{}: the mesh it records is not found",
                what.display()
            ));
        }
        Some(self.add_mesh(path?, hints))
    }

    fn add_mesh(&mut self, path: PathBuf, hints: MeshHints) -> usize {
        let path = path.canonicalize().unwrap_or(path);
        if let Some(m) = self
            .meshes
            .iter()
            .find(|m| m.path == path && m.weld == hints.weld)
        {
            return m.id;
        }
        let id = self.meshes.len();
        let texture = find_texture(&path);
        self.meshes.push(MeshEntry {
            id,
            name: name_of(&path),
            path,
            weld: hints.weld,
            keep_orientation: hints.keep_orientation,
            up: hints.up,
            vertices: hints.vertices,
            faces: hints.faces,
            hash: hints.hash,
            texture,
        });
        id
    }

    fn add_run(
        &mut self,
        name: String,
        folder: Option<&Path>,
        mesh: usize,
        params: BTreeMap<String, Value>,
    ) -> usize {
        let id = self.runs.len();
        self.runs.push(RunEntry {
            id,
            name,
            folder: folder.map(Path::to_path_buf),
            mesh,
            params,
            maps: Vec::new(),
        });
        id
    }

    fn add_map(&mut self, run: usize, name: String, path: PathBuf) {
        let id = self.maps.len();
        self.maps.push(MapEntry {
            id,
            run,
            name,
            path,
        });
        self.runs[run].maps.push(id);
    }
}

/// What a run's records say about how its mesh was loaded.
#[derive(Debug, Clone)]
struct MeshHints {
    weld: Option<f32>,
    keep_orientation: bool,
    up: char,
    vertices: Option<usize>,
    faces: Option<usize>,
    hash: Option<String>,
}

impl Default for MeshHints {
    fn default() -> Self {
        MeshHints {
            weld: None,
            keep_orientation: false,
            up: 'y',
            vertices: None,
            faces: None,
            hash: None,
        }
    }
}

impl MeshHints {
    /// From a ground truth's summary and the record that names its mesh (the same file, or
    /// the sampling run's summary).
    fn of(summary: &Value, recorder: &Value) -> MeshHints {
        let args: Vec<&str> = recorder
            .get("command_line")
            .and_then(Value::as_array)
            .map(|a| a.iter().filter_map(Value::as_str).collect())
            .unwrap_or_default();
        let weld = args.iter().enumerate().find_map(|(i, a)| {
            a.strip_prefix("--weld=")
                .or_else(|| (*a == "--weld").then(|| args.get(i + 1).copied()).flatten())
                .and_then(|v| v.parse().ok())
        });
        let up = recorder
            .pointer("/scene/values/up_axis")
            .and_then(Value::as_str)
            .and_then(|s| s.chars().next())
            .filter(|c| *c == 'z')
            .unwrap_or('y');
        let count = |k: &str| summary.get(k).and_then(Value::as_u64).map(|v| v as usize);
        MeshHints {
            weld,
            keep_orientation: args.contains(&"--keep-orientation"),
            up,
            vertices: count("vertices"),
            faces: count("faces"),
            hash: summary
                .get("mesh_hash")
                .and_then(Value::as_str)
                .map(str::to_string),
        }
    }
}

/// The folder of the hits a map's `summary.json` says it was built from (`built_from.path`, a
/// folder or a file in one, relative to the map's folder), when that folder has a summary.
fn built_from(summary: &Value, dir: &Path) -> Option<PathBuf> {
    let path = Path::new(summary.pointer("/built_from/path")?.as_str()?);
    // Beside the map (`../hits_vcs`), else as recorded (a file given to `diffuse --hits`).
    [dir.join(path), path.to_path_buf()]
        .into_iter()
        .find_map(|p| {
            let folder = if p.is_dir() {
                p
            } else {
                p.parent()?.to_path_buf()
            };
            folder.join("summary.json").is_file().then_some(folder)
        })
}

/// The first `hits*/summary.json` in `dir` that records a mesh, with its folder.
fn sampling_summary(dir: &Path, warnings: &mut Vec<String>) -> Option<(Value, PathBuf)> {
    sorted_dirs(dir)
        .into_iter()
        .filter(|d| name_of(d).starts_with("hits"))
        .find_map(|d| {
            let v = read_json(&d.join("summary.json"), warnings)?;
            v.get("mesh").is_some().then_some((v, d))
        })
}

/// A recorded path as given (absolute, or relative to where the command ran), else relative to
/// the recording folder or one of its two parents (where `run`'s `--out` usually sits).
fn resolve(p: &Path, recorded_in: &Path) -> Option<PathBuf> {
    if p.is_file() {
        return Some(p.to_path_buf());
    }
    if p.is_absolute() {
        return None;
    }
    recorded_in
        .ancestors()
        .take(3)
        .map(|a| a.join(p))
        .find(|c| c.is_file())
}

/// The texture of an OBJ: its MTL's `map_Kd`, else a PNG or JPEG of the same name beside it.
fn find_texture(mesh: &Path) -> Option<PathBuf> {
    if !mesh
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("obj"))
    {
        return None;
    }
    let dir = mesh.parent()?;
    let from_mtl = read_head(mesh)
        .lines()
        .filter_map(|l| l.trim().strip_prefix("mtllib "))
        .filter_map(|m| confined(dir, m.trim()).ok())
        .filter_map(|mtl| std::fs::read_to_string(mtl).ok())
        .flat_map(|text| {
            text.lines()
                .filter_map(|l| l.trim().strip_prefix("map_Kd "))
                // Options (`-s 1 1 1`) come before the file name, which is last.
                .filter_map(|l| l.split_whitespace().last().map(str::to_string))
                .collect::<Vec<_>>()
        })
        .find_map(|t| confined(dir, &t).ok());
    from_mtl.or_else(|| {
        ["png", "jpg", "jpeg"]
            .iter()
            .map(|e| mesh.with_extension(e))
            .find(|p| p.is_file())
    })
}

/// The first 64 KiB of a text file, where an OBJ names its `mtllib`.
fn read_head(path: &Path) -> String {
    use std::io::Read;
    let mut buf = Vec::new();
    if let Ok(f) = std::fs::File::open(path) {
        let _ = f.take(64 * 1024).read_to_end(&mut buf);
    }
    String::from_utf8_lossy(&buf).into_owned()
}

fn read_json(path: &Path, warnings: &mut Vec<String>) -> Option<Value> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| warnings.push(format!("{}: {e}", path.display())))
        .ok()?;
    serde_json::from_str(&text)
        .map_err(|e| warnings.push(format!("{}: {e}", path.display())))
        .ok()
}

fn sorted_dirs(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(Result::ok)
        .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
        .map(|e| e.path())
        .collect();
    v.sort();
    v
}

fn name_of(p: &Path) -> String {
    p.file_name().map_or_else(
        || p.display().to_string(),
        |s| s.to_string_lossy().into_owned(),
    )
}

/// `dir` relative to the given path, prefixed with that path's own name.
fn relative_name(root: &Path, dir: &Path) -> String {
    let base = name_of(root);
    match dir.strip_prefix(root) {
        Ok(rel) if rel.as_os_str().is_empty() => base,
        Ok(rel) => format!("{base}/{}", rel.display()),
        Err(_) => dir.display().to_string(),
    }
}

fn list(paths: &[PathBuf]) -> String {
    paths
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}
