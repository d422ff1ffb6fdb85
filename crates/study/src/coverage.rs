//! The coverage study (the paper's Table 2): the fraction of faces with at least one kept hit
//! under VCS and SRS for the same simulated recording, by face-count bucket.

use std::path::PathBuf;
use std::time::Instant;

use meshgaze_mesh::PreparedMesh;
use meshgaze_pipeline::acquisition::cast_recording;
use meshgaze_sampling::{Caster, SamplingParams, Strategy};
use meshgaze_simulate::simulate;
use serde::{Deserialize, Serialize};

use crate::{CoverageParams, StudyError};

/// The face-count buckets of Table 2.
pub const BUCKETS: [(&str, usize, usize); 6] = [
    ("<100k", 0, 100_000),
    ("100k-200k", 100_000, 200_000),
    ("200k-300k", 200_000, 300_000),
    ("300k-600k", 300_000, 600_000),
    ("600k-900k", 600_000, 900_000),
    (">900k", 900_000, usize::MAX),
];

/// The bucket label of a face count.
pub fn bucket(faces: usize) -> &'static str {
    BUCKETS
        .iter()
        .find(|(_, lo, hi)| faces >= *lo && faces < *hi)
        .map_or(">900k", |b| b.0)
}

/// One mesh of the coverage study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoverageRow {
    pub name: String,
    /// The mesh file, or `procedural:icosphere/<k>`.
    pub source: String,
    pub faces: usize,
    pub bucket: String,
    pub vcs_coverage: f64,
    pub srs_coverage: f64,
    /// VCS / SRS coverage (`None` when SRS hit nothing).
    pub ratio: Option<f64>,
    pub samples_valid: u64,
    pub fingerprint: String,
    pub seconds: f64,
}

/// A mesh to measure: a file, or a procedural icosphere.
#[derive(Debug, Clone, PartialEq)]
pub enum CoverageMesh {
    File { name: String, path: PathBuf },
    Icosphere { subdivisions: u32 },
}

impl CoverageMesh {
    /// A unique, file-system-safe name.
    pub fn name(&self) -> String {
        match self {
            CoverageMesh::File { name, .. } => name.clone(),
            CoverageMesh::Icosphere { subdivisions } => format!("icosphere_{subdivisions}"),
        }
    }

    pub fn source(&self) -> String {
        match self {
            CoverageMesh::File { path, .. } => path.display().to_string(),
            CoverageMesh::Icosphere { subdivisions } => {
                format!("procedural:icosphere/{subdivisions}")
            }
        }
    }

    /// Loads or builds the mesh.
    pub fn prepare(&self) -> Result<PreparedMesh, StudyError> {
        match self {
            CoverageMesh::File { path, .. } => PreparedMesh::open(path, &Default::default())
                .map_err(|e| StudyError::Input(e.to_string())),
            CoverageMesh::Icosphere { subdivisions } => {
                let mesh = meshgaze_mesh::procedural::icosphere(1.0, *subdivisions);
                Ok(PreparedMesh::procedural(mesh))
            }
        }
    }
}

/// Finds mesh files under `dirs` (recursively, in path order) and names them after their file
/// stem, made unique with the parent folder where needed.
pub fn discover(dirs: &[PathBuf]) -> Result<Vec<CoverageMesh>, StudyError> {
    let mut files = Vec::new();
    for d in dirs {
        if d.is_file() {
            files.push(d.clone());
        } else {
            walk(d, &mut files)?;
        }
    }
    files.sort();
    let stem = |p: &PathBuf| {
        p.file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("mesh")
            .to_string()
    };
    let mut out: Vec<CoverageMesh> = Vec::new();
    for path in files {
        let mut name = stem(&path);
        let taken = |n: &str, out: &[CoverageMesh]| out.iter().any(|m| m.name() == n);
        if taken(&name, &out) || name == "mesh" {
            let parent = path
                .parent()
                .and_then(|p| p.file_name())
                .and_then(|s| s.to_str())
                .unwrap_or("dir");
            name = format!("{parent}_{name}");
        }
        let mut k = 2;
        let base = name.clone();
        while taken(&name, &out) {
            name = format!("{base}_{k}");
            k += 1;
        }
        out.push(CoverageMesh::File { name, path });
    }
    Ok(out)
}

fn walk(dir: &std::path::Path, out: &mut Vec<PathBuf>) -> Result<(), StudyError> {
    let entries = std::fs::read_dir(dir)
        .map_err(|e| StudyError::Input(format!("cannot read {}: {e}", dir.display())))?;
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            walk(&p, out)?;
        } else if p
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| crate::ablation::MESH_EXTENSIONS.contains(&e.to_lowercase().as_str()))
        {
            out.push(p);
        }
    }
    Ok(())
}

/// Simulates the observers (procedural truth) on one mesh and measures both coverages.
pub fn measure(
    mesh: &CoverageMesh,
    prepared: &PreparedMesh,
    fingerprint: String,
    params: &CoverageParams,
) -> Result<CoverageRow, StudyError> {
    let start = Instant::now();
    let mut sim_params = params.simulator.clone();
    sim_params.seed = params.seed ^ crate::ablation::stable_hash(&mesh.name());
    let sim = simulate(&prepared.mesh, None, &sim_params, &|_| {})
        .map_err(|e| StudyError::Input(format!("{}: {e}", mesh.name())))?;
    let caster = Caster::new(&prepared.mesh);
    let coverage = |strategy| {
        let p = SamplingParams {
            strategy,
            seed: sim_params.seed,
            ..params.sampling.clone()
        };
        cast_recording(
            &prepared.mesh,
            &caster,
            &sim.recording,
            &sim.scene,
            None,
            &p,
            &meshgaze_pipeline::Quiet,
        )
        .1
    };
    let vcs = coverage(Strategy::Vcs);
    let srs = coverage(Strategy::Srs);
    let faces = prepared.mesh.faces.len();
    Ok(CoverageRow {
        name: mesh.name(),
        source: mesh.source(),
        faces,
        bucket: bucket(faces).to_string(),
        vcs_coverage: vcs.coverage,
        srs_coverage: srs.coverage,
        ratio: (srs.coverage > 0.0).then(|| vcs.coverage / srs.coverage),
        samples_valid: vcs.samples_valid,
        fingerprint,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// One row of Table 2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BucketRow {
    pub bucket: String,
    pub meshes: usize,
    pub vcs_coverage: f64,
    pub srs_coverage: f64,
    /// Mean VCS coverage over mean SRS coverage.
    pub ratio: Option<f64>,
}

/// Means per bucket, in bucket order; empty buckets are left out.
pub fn table2(rows: &[CoverageRow]) -> Vec<BucketRow> {
    BUCKETS
        .iter()
        .filter_map(|(label, _, _)| {
            let r: Vec<&CoverageRow> = rows.iter().filter(|r| r.bucket == *label).collect();
            if r.is_empty() {
                return None;
            }
            let n = r.len() as f64;
            let vcs = r.iter().map(|r| r.vcs_coverage).sum::<f64>() / n;
            let srs = r.iter().map(|r| r.srs_coverage).sum::<f64>() / n;
            Some(BucketRow {
                bucket: label.to_string(),
                meshes: r.len(),
                vcs_coverage: vcs,
                srs_coverage: srs,
                ratio: (srs > 0.0).then(|| vcs / srs),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_by_face_count() {
        assert_eq!(bucket(0), "<100k");
        assert_eq!(bucket(99_999), "<100k");
        assert_eq!(bucket(100_000), "100k-200k");
        assert_eq!(bucket(269_000), "200k-300k");
        assert_eq!(bucket(871_414), "600k-900k");
        assert_eq!(bucket(1_070_000), ">900k");
    }

    #[test]
    fn table2_means_per_bucket() {
        let row = |faces, vcs, srs| CoverageRow {
            name: String::new(),
            source: String::new(),
            faces,
            bucket: bucket(faces).into(),
            vcs_coverage: vcs,
            srs_coverage: srs,
            ratio: None,
            samples_valid: 0,
            fingerprint: String::new(),
            seconds: 0.0,
        };
        let t = table2(&[
            row(10, 0.8, 0.2),
            row(20, 0.6, 0.2),
            row(950_000, 0.3, 0.01),
        ]);
        assert_eq!(t.len(), 2);
        assert_eq!((t[0].bucket.as_str(), t[0].meshes), ("<100k", 2));
        assert!((t[0].ratio.unwrap() - 3.5).abs() < 1e-12);
        assert!((t[1].ratio.unwrap() - 30.0).abs() < 1e-9);
    }
}
