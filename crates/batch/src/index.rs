//! The dataset index, `index.csv` and `index.json`: one row per manifest item, rebuilt from the
//! item folders (each item's `item.json`), so shards that finish at different times never lose
//! or double a row: whoever rebuilds last reads every finished item.

use std::path::Path;

use meshgaze_export::{write_atomic, write_json};
use serde::{Deserialize, Serialize};

use crate::manifest::Manifest;
use crate::{item_dir, BatchError, ITEM_RECORD};

/// What became of an item.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Its outputs are complete and match its parameter hash.
    Done,
    /// It failed; `error` says why. A later run retries it.
    Failed,
    /// No finished outputs yet (another shard's, or not run).
    Pending,
}

/// Seconds per stage of one item. Mesh stages (load, topology, BVH, prepare) are counted by the
/// item that paid for them; items that reused a mesh's show 0 there.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    pub load_s: f64,
    pub topology_s: f64,
    pub bvh_s: f64,
    pub sampling_s: f64,
    pub prepare_s: f64,
    pub maps_s: f64,
    pub write_s: f64,
    pub total_s: f64,
}

/// One pipeline's results on one item.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PipelineRow {
    pub pipeline: String,
    /// Fraction of faces with a kept hit.
    pub coverage: f64,
    /// Eq. 12: CC of the odd- and even-sample maps (recordings only).
    pub ic_odd_even: Option<f64>,
    /// Maps built: the item's, odd and even, and one per subject when asked.
    pub maps: usize,
    pub maps_s: f64,
    /// The hits the pipeline's maps were built from, as in its `summary.json` (absent in an
    /// `item.json` written before maps recorded them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub built_from: Option<meshgaze_pipeline::HitsSource>,
}

/// One item's row of the index; also its `item.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IndexRow {
    pub item: String,
    pub status: Status,
    pub error: Option<String>,
    pub faces: usize,
    pub vertices: usize,
    pub subjects: usize,
    /// FNV-1a of the item's manifest entry, the pipelines and its input files' bytes.
    pub param_hash: String,
    pub mesh_hash: String,
    pub pipelines: Vec<PipelineRow>,
    pub timings: Timings,
}

impl IndexRow {
    /// A row with nothing known yet.
    pub fn pending(item: &str) -> IndexRow {
        IndexRow {
            item: item.to_string(),
            status: Status::Pending,
            error: None,
            faces: 0,
            vertices: 0,
            subjects: 0,
            param_hash: String::new(),
            mesh_hash: String::new(),
            pipelines: Vec::new(),
            timings: Timings::default(),
        }
    }
}

/// `index.json`: the rows and how many are in each state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Index {
    pub items: usize,
    pub done: usize,
    pub failed: usize,
    pub pending: usize,
    pub rows: Vec<IndexRow>,
}

/// The recorded row of item `name` under `out`, if its `item.json` reads.
pub fn read_row(out: &Path, name: &str) -> Option<IndexRow> {
    let text = std::fs::read_to_string(item_dir(out, name).join(ITEM_RECORD)).ok()?;
    serde_json::from_str::<IndexRow>(&text)
        .ok()
        .filter(|r| r.item == name)
}

/// The index of `manifest`'s items as the item folders under `out` hold them now.
pub fn scan(manifest: &Manifest, out: &Path) -> Index {
    let rows: Vec<IndexRow> = manifest
        .items
        .iter()
        .map(|item| read_row(out, &item.name).unwrap_or_else(|| IndexRow::pending(&item.name)))
        .collect();
    let count = |s: Status| rows.iter().filter(|r| r.status == s).count();
    Index {
        items: rows.len(),
        done: count(Status::Done),
        failed: count(Status::Failed),
        pending: count(Status::Pending),
        rows,
    }
}

/// Rebuilds `index.json` and `index.csv` from the item folders, then reads them again and
/// rewrites until what it wrote is what they hold: another process that finishes an item in
/// between is never overwritten by an older view.
pub fn rebuild(manifest: &Manifest, out: &Path) -> Result<Index, BatchError> {
    let mut index = scan(manifest, out);
    loop {
        let io = |e: meshgaze_export::ExportError| BatchError::Io {
            path: out.to_path_buf(),
            message: e.to_string(),
        };
        write_json(&out.join("index.json"), &index).map_err(io)?;
        write_atomic(&out.join("index.csv"), csv(manifest, &index).as_bytes()).map_err(io)?;
        let again = scan(manifest, out);
        if again == index {
            return Ok(index);
        }
        index = again;
    }
}

/// A CSV field, quoted when it must be (RFC 4180).
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `index.csv`: one row per item; per pipeline its coverage, IC, maps and seconds.
pub fn csv(manifest: &Manifest, index: &Index) -> String {
    let names: Vec<String> = manifest.pipelines.iter().map(|p| p.name()).collect();
    let mut header = vec![
        "item",
        "status",
        "error",
        "faces",
        "vertices",
        "subjects",
        "param_hash",
        "mesh_hash",
        "load_s",
        "topology_s",
        "bvh_s",
        "sampling_s",
        "prepare_s",
        "maps_s",
        "write_s",
        "total_s",
    ]
    .into_iter()
    .map(String::from)
    .collect::<Vec<_>>();
    for n in &names {
        for c in ["coverage", "ic_odd_even", "maps", "maps_s"] {
            header.push(format!("{n}_{c}"));
        }
    }
    let mut s = header.join(",") + "\n";
    let status = |st: Status| match st {
        Status::Done => "done",
        Status::Failed => "failed",
        Status::Pending => "pending",
    };
    for r in &index.rows {
        let t = &r.timings;
        let mut cells = vec![
            field(&r.item),
            status(r.status).to_string(),
            field(r.error.as_deref().unwrap_or("")),
            r.faces.to_string(),
            r.vertices.to_string(),
            r.subjects.to_string(),
            r.param_hash.clone(),
            r.mesh_hash.clone(),
        ];
        for v in [
            t.load_s,
            t.topology_s,
            t.bvh_s,
            t.sampling_s,
            t.prepare_s,
            t.maps_s,
            t.write_s,
            t.total_s,
        ] {
            cells.push(format!("{v:.6}"));
        }
        for n in &names {
            match r.pipelines.iter().find(|p| &p.pipeline == n) {
                Some(p) => {
                    cells.push(format!("{}", p.coverage));
                    cells.push(p.ic_odd_even.map_or(String::new(), |v| format!("{v}")));
                    cells.push(p.maps.to_string());
                    cells.push(format!("{:.6}", p.maps_s));
                }
                None => cells.extend(std::iter::repeat_n(String::new(), 4)),
            }
        }
        s += &cells.join(",");
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_are_quoted_when_they_must_be() {
        assert_eq!(field("plain"), "plain");
        assert_eq!(field("a,b"), "\"a,b\"");
        assert_eq!(field("say \"x\"\nthen"), "\"say \"\"x\"\"\nthen\"");
    }

    #[test]
    fn the_index_holds_every_item_once_finished_or_not() {
        let dir = tempfile::tempdir().expect("a folder");
        let text = "[[pipeline]]\n[[item]]\nname = \"a\"\nmesh = \"m\"\nhits = \"h\"\n\
                    [[item]]\nname = \"b\"\nmesh = \"m\"\nhits = \"h\"\n";
        let m = Manifest::parse(text, Path::new("d.toml"), dir.path()).expect("parses");
        let mut row = IndexRow::pending("b");
        row.status = Status::Failed;
        row.error = Some("no, \"really\"".into());
        let b = item_dir(dir.path(), "b");
        std::fs::create_dir_all(&b).expect("b/");
        write_json(&b.join(ITEM_RECORD), &row).expect("item.json");
        // A record of another item in a's folder is not a's.
        let a = item_dir(dir.path(), "a");
        std::fs::create_dir_all(&a).expect("a/");
        write_json(&a.join(ITEM_RECORD), &row).expect("item.json");
        let index = rebuild(&m, dir.path()).expect("rebuilt");
        assert_eq!((index.items, index.failed, index.pending), (2, 1, 1));
        assert_eq!(index.rows[0].item, "a");
        assert_eq!(index.rows[1], row);
        let csv = std::fs::read_to_string(dir.path().join("index.csv")).expect("index.csv");
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 3);
        assert!(lines[0].starts_with("item,status,error,") && lines[0].ends_with("vcs_hcd_maps_s"));
        assert!(lines[1].starts_with("a,pending,,"));
        assert!(lines[2].starts_with("b,failed,\"no, \"\"really\"\"\","));
        let json: Index = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("index.json")).expect("index.json"),
        )
        .expect("parses");
        assert_eq!(json, index);
    }
}
