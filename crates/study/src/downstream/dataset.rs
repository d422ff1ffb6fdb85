//! The dataset of the downstream study: a `meshgaze batch` output folder. Each finished item's
//! export `items/<item>.npz` gives the mesh (`vertices`, `faces`), each pipeline's ground truth
//! (`<pipeline>/vertex_saliency`) and, when the manifest gave one, the item's independent truth
//! (`truth/vertex_saliency`); its hits folders give the fixated vertices for NSS and AUC-Judd.
//! Everything is read and checked before the study writes anything.

use std::path::{Path, PathBuf};

use meshgaze_export::{read_npy_u32, read_npz_arrays, Array};
use meshgaze_mesh::Mesh;
use serde::{Deserialize, Serialize};

use crate::StudyError;

/// One mesh of the dataset with the maps the study uses.
pub struct DatasetItem {
    pub name: String,
    pub mesh: Mesh,
    pub mesh_hash: String,
    /// Per requested pipeline, in the order asked: its per-vertex ground truth.
    pub maps: Vec<Vec<f32>>,
    /// The item's independent truth per vertex, when the manifest gave one.
    pub truth: Option<Vec<f32>>,
    /// Vertices of the faces hit by the item's single-ray (SRS) sampling, else by its first
    /// pipeline's: the positives of NSS and AUC-Judd. Empty for items from pre-computed hits.
    pub fixations: Vec<u32>,
}

/// The finished items of a batch output and what was left out.
pub struct Dataset {
    pub root: PathBuf,
    pub items: Vec<DatasetItem>,
    /// Items not finished in the batch (pending or failed), by name.
    pub left_out: Vec<String>,
    /// FNV-1a of the finished items' names, mesh hashes and parameter hashes.
    pub hash: String,
}

/// The part of an index row the study reads.
#[derive(Deserialize)]
struct Row {
    item: String,
    status: String,
    mesh_hash: String,
    param_hash: String,
    #[serde(default)]
    pipelines: Vec<RowPipeline>,
}

#[derive(Deserialize)]
struct RowPipeline {
    pipeline: String,
}

#[derive(Deserialize)]
struct Index {
    rows: Vec<Row>,
}

/// `built_from.path` of a pipeline's `summary.json`: its hits folder, relative to it.
#[derive(Deserialize, Serialize)]
struct Summary {
    built_from: Option<BuiltFrom>,
}

#[derive(Deserialize, Serialize)]
struct BuiltFrom {
    path: PathBuf,
}

fn input(path: &Path, message: impl std::fmt::Display) -> StudyError {
    StudyError::Input(format!("{}: {message}", path.display()))
}

/// Reads the finished items of the batch output `root` with the maps of `pipelines`.
pub fn read(root: &Path, pipelines: &[String]) -> Result<Dataset, StudyError> {
    let index_path = root.join("index.json");
    let text = std::fs::read_to_string(&index_path).map_err(|e| {
        input(
            &index_path,
            format!("{e} (the dataset is a `meshgaze batch` output folder)"),
        )
    })?;
    let index: Index = serde_json::from_str(&text).map_err(|e| input(&index_path, e))?;
    let mut hash = meshgaze_core::hash::Fnv1a::new();
    let (mut items, mut left_out) = (Vec::new(), Vec::new());
    for row in &index.rows {
        if row.status != "done" {
            left_out.push(row.item.clone());
            continue;
        }
        for p in pipelines {
            if !row.pipelines.iter().any(|r| &r.pipeline == p) {
                let known: Vec<&str> = row.pipelines.iter().map(|r| r.pipeline.as_str()).collect();
                return Err(input(
                    &index_path,
                    format!(
                        "item {}: no pipeline {p} (it has {})",
                        row.item,
                        known.join(", ")
                    ),
                ));
            }
        }
        for part in [&row.item, &row.mesh_hash, &row.param_hash] {
            hash.write(part.as_bytes());
            hash.write(&[0xff]);
        }
        items.push(read_item(root, row, pipelines)?);
    }
    if items.is_empty() {
        return Err(input(
            &index_path,
            "no finished items: the dataset has no maps (run `meshgaze batch` first)",
        ));
    }
    Ok(Dataset {
        root: root.to_path_buf(),
        items,
        left_out,
        hash: format!("{:016x}", hash.finish()),
    })
}

fn read_item(root: &Path, row: &Row, pipelines: &[String]) -> Result<DatasetItem, StudyError> {
    let path = root.join("items").join(format!("{}.npz", row.item));
    let arrays = read_npz_arrays(&path)?;
    let get = |name: &str| -> Result<&Array, StudyError> {
        arrays
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, a)| a)
            .ok_or_else(|| input(&path, format!("no array {name}")))
    };
    let vertices = get("vertices")?;
    let faces = get("faces")?;
    let (nv, nf) = match (vertices.shape.as_slice(), faces.shape.as_slice()) {
        ([nv, 3], [nf, 3]) => (*nv, *nf),
        (v, f) => {
            return Err(input(
                &path,
                format!("vertices must be (V, 3) and faces (F, 3), got {v:?} and {f:?}"),
            ))
        }
    };
    let positions: Vec<glam::Vec3> = vertices
        .values
        .clone()
        .into_f64()
        .chunks_exact(3)
        .map(|p| glam::Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32))
        .collect();
    let mut tris = Vec::with_capacity(nf);
    for f in faces.values.clone().into_f64().chunks_exact(3) {
        if f.iter().any(|&i| !(0.0..nv as f64).contains(&i)) {
            return Err(input(
                &path,
                format!("faces: index out of range ({nv} vertices)"),
            ));
        }
        tris.push([f[0] as u32, f[1] as u32, f[2] as u32]);
    }
    let map = |name: &str| -> Result<Vec<f32>, StudyError> {
        let a = get(name)?;
        let n = a.one_d(&path, name)?;
        let v: Vec<f32> = a
            .values
            .clone()
            .into_f64()
            .into_iter()
            .map(|x| x as f32)
            .collect();
        if n != nv {
            return Err(input(
                &path,
                format!("{name} has {n} values but the mesh has {nv} vertices"),
            ));
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(input(&path, format!("{name} has non-finite values")));
        }
        Ok(v)
    };
    let maps = pipelines
        .iter()
        .map(|p| map(&format!("{p}/vertex_saliency")))
        .collect::<Result<Vec<_>, _>>()?;
    let truth = match get("truth/vertex_saliency") {
        Ok(_) => Some(map("truth/vertex_saliency")?),
        Err(_) => None,
    };
    let mesh = Mesh {
        positions,
        faces: tris,
        ..Mesh::default()
    };
    let fixations = fixations(root, row, &mesh)?;
    Ok(DatasetItem {
        name: row.item.clone(),
        mesh,
        mesh_hash: row.mesh_hash.clone(),
        maps,
        truth,
        fixations,
    })
}

/// The vertices of the faces with a hit in the hits of the item's first SRS pipeline (else its
/// first pipeline), as its `summary.json` records them; none for pre-computed hits.
fn fixations(root: &Path, row: &Row, mesh: &Mesh) -> Result<Vec<u32>, StudyError> {
    let dir = root.join("items").join(&row.item);
    let mut names: Vec<&str> = row.pipelines.iter().map(|p| p.pipeline.as_str()).collect();
    names.sort_by_key(|n| !n.starts_with("srs"));
    for name in names {
        let summary_path = dir.join(name).join("summary.json");
        let Ok(text) = std::fs::read_to_string(&summary_path) else {
            continue;
        };
        let summary: Summary = serde_json::from_str(&text).map_err(|e| input(&summary_path, e))?;
        let Some(from) = summary.built_from else {
            continue;
        };
        let hits_path = dir.join(name).join(&from.path).join("face_hits.npy");
        if !hits_path.is_file() {
            continue;
        }
        let hits = read_npy_u32(&hits_path)?;
        if hits.len() != mesh.faces.len() {
            return Err(input(
                &hits_path,
                format!(
                    "{} hits but the mesh has {} faces",
                    hits.len(),
                    mesh.faces.len()
                ),
            ));
        }
        let mut out: Vec<u32> = hits
            .iter()
            .zip(&mesh.faces)
            .filter(|(&h, _)| h > 0)
            .flat_map(|(_, f)| f.iter().copied())
            .collect();
        out.sort_unstable();
        out.dedup();
        return Ok(out);
    }
    Ok(Vec::new())
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_batch::npz::{write, Entry};

    /// A batch output of one item on a two-triangle square: its index row and its export.
    fn export(dir: &Path, map_len: usize, with_truth: bool) {
        let index = serde_json::json!({"rows": [{"item": "sq", "status": "done", "mesh_hash": "h",
            "param_hash": "p", "pipelines": [{"pipeline": "vcs_hcd"}]}]});
        std::fs::create_dir_all(dir.join("items")).unwrap();
        std::fs::write(dir.join("index.json"), index.to_string()).unwrap();
        let v = [
            0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0,
        ];
        let f = [0u32, 1, 2, 0, 2, 3];
        let map: Vec<f32> = (0..map_len).map(|i| i as f32).collect();
        let mut entries = vec![
            ("vertices".to_string(), Entry::F32(&v, vec![4, 3])),
            ("faces".to_string(), Entry::U32(&f, vec![2, 3])),
            (
                "vcs_hcd/vertex_saliency".to_string(),
                Entry::F32(&map, vec![map_len as u64]),
            ),
        ];
        if with_truth {
            entries.push((
                "truth/vertex_saliency".to_string(),
                Entry::F32(&map, vec![map_len as u64]),
            ));
        }
        write(&dir.join("items/sq.npz"), &entries).unwrap();
    }

    #[test]
    fn a_dataset_reads_with_its_maps_and_truth() {
        let tmp = tempfile::tempdir().unwrap();
        export(tmp.path(), 4, true);
        let d = read(tmp.path(), &["vcs_hcd".to_string()]).unwrap();
        assert_eq!(d.items.len(), 1);
        let item = &d.items[0];
        assert_eq!((item.mesh.positions.len(), item.mesh.faces.len()), (4, 2));
        assert_eq!(item.maps[0], vec![0.0, 1.0, 2.0, 3.0]);
        assert_eq!(item.truth.as_deref(), Some(&[0.0, 1.0, 2.0, 3.0][..]));
        assert!(item.fixations.is_empty(), "no hits folders");
        assert_eq!(d.hash.len(), 16);
    }

    /// Maps that do not match the mesh, or a pipeline the export lacks, name the file, the array
    /// and the counts.
    #[test]
    fn maps_that_do_not_match_the_mesh_are_located_errors() {
        let tmp = tempfile::tempdir().unwrap();
        export(tmp.path(), 3, false);
        let e = read(tmp.path(), &["vcs_hcd".to_string()])
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("sq.npz")
                && e.contains("vcs_hcd/vertex_saliency has 3 values but the mesh has 4 vertices"),
            "{e}"
        );
        export(tmp.path(), 4, false);
        let e = read(tmp.path(), &["srs_hcd".to_string()])
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("index.json") && e.contains("no pipeline srs_hcd"),
            "{e}"
        );
        std::fs::remove_file(tmp.path().join("items/sq.npz")).unwrap();
        let e = read(tmp.path(), &["vcs_hcd".to_string()])
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("sq.npz"), "{e}");
    }
}
