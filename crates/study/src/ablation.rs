//! The ablation study (the paper's Table 1) on real attention fields: for each mesh and truth
//! definition, simulate observers who follow the truth, acquire with SRS and VCS from the same
//! recording, build Direct / Euclidean / HCD maps, and score each of the six pipelines against
//! the truth, with internal consistency (odd/even, Eq. 12, and split-half by participant),
//! bootstrap confidence intervals over participants, and a sample-efficiency curve.

use std::path::{Path, PathBuf};

use glam::Vec3;
use meshgaze_diffusion::Method;
use meshgaze_export::{read_npy_f32, read_values, write_json, write_npy};
use meshgaze_mesh::{io::LoadOptions, PreparedMesh};
use meshgaze_metrics::Scores;
use meshgaze_sampling::Strategy;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::fields::{Parity, SubjectFields};
use crate::resample::{bootstrap, bootstrap_interval, mean, random_halves, stream, subset};
use crate::score;
use crate::{AblationParams, StudyError};

/// One mesh of the study and its truth field.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct StudyMesh {
    pub name: String,
    pub mesh: PathBuf,
    pub truth: PathBuf,
}

pub use meshgaze_pipeline::{pipeline_label, pipeline_name, PIPELINES};

/// A point of the sample-efficiency curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EfficiencyPoint {
    pub participants: usize,
    /// Mean CC between the map of `participants` random participants and the all-participant map.
    pub cc_with_all: Option<f64>,
    /// Mean CC between that map and the truth.
    pub cc_with_truth: Option<f64>,
}

/// Per bootstrap replicate (same replicate index across pipelines and meshes), for intervals
/// of means over meshes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Replicates {
    pub cc: Vec<Option<f64>>,
    pub kl: Vec<Option<f64>>,
    pub ic_odd_even: Vec<Option<f64>>,
    pub ic_split_half: Vec<Option<f64>>,
}

/// One pipeline on one mesh and truth definition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PipelineResult {
    pub pipeline: String,
    pub strategy: Strategy,
    pub method: Method,
    pub coverage: f64,
    pub rays_kept: u64,
    /// CC between the all-participant map built directly and the sum of the per-part fields
    /// that splits and resamples use: 1 for the linear Direct and Euclidean, within HCD's
    /// clustering error for geodesic HCD.
    pub linearity_cc: Option<f64>,
    /// Eq. 12: CC of the maps of the odd and the even samples.
    pub ic_odd_even: Option<f64>,
    pub ic_odd_even_ci: Option<[f64; 2]>,
    /// Mean CC of the maps of two random halves of the participants.
    pub ic_split_half: Option<f64>,
    pub ic_split_half_ci: Option<[f64; 2]>,
    /// The all-participant map against the truth.
    pub scores: Scores,
    pub cc_ci: Option<[f64; 2]>,
    pub kl_ci: Option<[f64; 2]>,
    pub efficiency: Vec<EfficiencyPoint>,
    pub replicates: Replicates,
}

/// All pipelines on one mesh for one truth definition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthResult {
    pub truth_width: f64,
    pub samples: u64,
    pub samples_valid: u64,
    pub pipelines: Vec<PipelineResult>,
}

/// How the negatives of sAUC were drawn for a mesh.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Negatives {
    /// `shuffled`: fixated vertices of the other meshes, in the normalized frame, snapped to
    /// this mesh's nearest vertex; `borji`: uniform over this mesh's vertices (no other mesh).
    pub kind: String,
    /// Distinct negative vertices.
    pub count: usize,
    /// `count` over this mesh's vertices: how much of the mesh the negatives cover.
    pub share_of_vertices: f64,
    /// Fixated points of the other meshes that were snapped.
    pub points: usize,
    /// Mean and largest snapping distance, in the normalized frame (unit AABB diagonal).
    pub snap_distance_mean: f64,
    pub snap_distance_max: f64,
    pub from_meshes: Vec<String>,
}

/// The study's result for one mesh: what `meshes/<name>.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshResult {
    pub name: String,
    pub mesh: PathBuf,
    pub truth: PathBuf,
    pub vertices: usize,
    pub faces: usize,
    pub mesh_hash: String,
    /// Positives of NSS and the AUCs: the fixated vertices of the raw field.
    pub fixated_vertices: usize,
    pub fixations_rule: String,
    pub negatives: Negatives,
    pub truths: Vec<TruthResult>,
    /// Identifies the inputs and parameters; a finished mesh is reused only if it matches.
    pub fingerprint: String,
    pub seconds: f64,
}

/// A loaded study mesh: prepared mesh, raw field, fixated vertices.
pub struct LoadedMesh {
    pub spec: StudyMesh,
    pub prepared: PreparedMesh,
    pub raw: Vec<f32>,
    pub fixated: Vec<u32>,
    pub fixations_rule: String,
}

impl LoadedMesh {
    /// Loads the mesh and its truth field, checking the field against the mesh.
    pub fn load(spec: &StudyMesh) -> Result<LoadedMesh, StudyError> {
        let prepared = PreparedMesh::open(&spec.mesh, &LoadOptions::default())
            .map_err(|e| StudyError::Input(e.to_string()))?;
        let raw = read_values(&spec.truth)
            .map_err(|e| StudyError::Input(format!("{}: {e}", spec.truth.display())))?;
        crate::truth::check_field(
            &raw,
            prepared.mesh.positions.len(),
            &spec.truth.display().to_string(),
        )?;
        let (fixated, fixations_rule) = score::fixated(&raw)
            .map_err(|e| StudyError::Input(format!("{}: {e}", spec.truth.display())))?;
        Ok(LoadedMesh {
            spec: spec.clone(),
            prepared,
            raw,
            fixated,
            fixations_rule,
        })
    }

    /// A hash of the raw field's values, for fingerprints.
    pub fn truth_hash(&self) -> String {
        let h = self.raw.iter().fold(self.raw.len() as u64, |h, v| {
            meshgaze_core::seed::mix64(h ^ v.to_bits() as u64)
        });
        format!("{h:016x}")
    }

    /// The fixated vertices in the normalized frame (unit AABB diagonal, centred).
    pub fn fixated_points(&self) -> Vec<Vec3> {
        self.fixated
            .iter()
            .map(|&v| {
                self.prepared
                    .normalization
                    .apply(self.prepared.mesh.positions[v as usize])
            })
            .collect()
    }
}

/// Finds the study meshes in `dirs`: a folder holding `<truth_field>.npy` and one mesh file
/// (`mesh.*` preferred) is one mesh named after the folder; any other folder is searched one
/// level down, in name order.
pub fn discover(dirs: &[PathBuf], truth_field: &str) -> Result<Vec<StudyMesh>, StudyError> {
    let mut out = Vec::new();
    for dir in dirs {
        if let Some(m) = study_mesh(dir, truth_field)? {
            out.push(m);
            continue;
        }
        let mut subs: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| StudyError::Input(format!("cannot read {}: {e}", dir.display())))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir())
            .collect();
        subs.sort();
        for sub in subs {
            if let Some(m) = study_mesh(&sub, truth_field)? {
                out.push(m);
            }
        }
    }
    if out.is_empty() {
        return Err(StudyError::Input(format!(
            "no mesh with a {truth_field}.npy in {}",
            dirs.iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let mut names: Vec<&str> = out.iter().map(|m| m.name.as_str()).collect();
    names.sort();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(StudyError::Input(format!(
            "two study meshes are named {}: rename one folder",
            w[0]
        )));
    }
    Ok(out)
}

/// Mesh file extensions the loader reads.
pub const MESH_EXTENSIONS: [&str; 6] = ["ply", "obj", "off", "stl", "gltf", "glb"];

fn study_mesh(dir: &Path, truth_field: &str) -> Result<Option<StudyMesh>, StudyError> {
    let truth = dir.join(format!("{truth_field}.npy"));
    if !truth.is_file() {
        return Ok(None);
    }
    let mut meshes: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| StudyError::Input(format!("cannot read {}: {e}", dir.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| MESH_EXTENSIONS.contains(&e.to_lowercase().as_str()))
        })
        .collect();
    meshes.sort_by_key(|p| {
        (
            p.file_stem().and_then(|s| s.to_str()) != Some("mesh"),
            p.clone(),
        )
    });
    let named_mesh = meshes
        .first()
        .is_some_and(|p| p.file_stem().and_then(|s| s.to_str()) == Some("mesh"));
    if meshes.len() > 1 && !named_mesh {
        return Err(StudyError::Input(format!(
            "{} has several mesh files ({}); name the stimulus mesh.<ext>",
            dir.display(),
            meshes
                .iter()
                .filter_map(|p| p.file_name().and_then(|n| n.to_str()))
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let Some(mesh) = meshes.into_iter().next() else {
        return Err(StudyError::Input(format!(
            "{} has {truth_field}.npy but no mesh file",
            dir.display()
        )));
    };
    let name = dir
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("mesh")
        .to_string();
    Ok(Some(StudyMesh { name, mesh, truth }))
}

/// A stable 64-bit hash of a string ([`meshgaze_core::hash::content_hash`], FNV-1a), for
/// per-mesh seeds and fingerprints.
pub fn stable_hash(s: &str) -> u64 {
    meshgaze_core::hash::content_hash(s.as_bytes())
}

/// Maps written for one truth definition, for figures and reuse: the truth and each
/// pipeline's all-participant map, per vertex in [0, 1].
pub struct MeshMaps {
    pub truth_width: f64,
    pub truth: Vec<f32>,
    pub pipelines: Vec<(String, Vec<f32>)>,
}

/// Scores, consistency, intervals and the efficiency curve of one pipeline's fields.
pub(crate) fn evaluate_pipeline(
    fields: &SubjectFields,
    direct_map: Vec<f32>,
    truth: &[f32],
    fixated: &[u32],
    negatives: Option<&[u32]>,
    params: &AblationParams,
    seed: u64,
) -> Result<(PipelineResult, Vec<f32>), StudyError> {
    let n = fields.subjects();
    let everyone: Vec<usize> = (0..n).collect();
    // The all-participant map exactly as `meshgaze diffuse` builds it from the summed hits; the
    // sums of per-part fields (used for splits and resamples) are checked against it.
    let full = direct_map;
    let cc = |a: &[f32], b: &[f32]| meshgaze_metrics::cc(a, b);
    let linearity_cc = cc(&fields.map(&everyone, Parity::Both), &full);
    let scores = score::evaluate(&full, truth, fixated, negatives, &params.metrics)?;
    let ic_odd_even = cc(
        &fields.map(&everyone, Parity::Odd),
        &fields.map(&everyone, Parity::Even),
    );
    // Split-half: the same random halves for every pipeline (stream 1).
    let halves: Vec<Option<f64>> = (0..params.splits)
        .into_par_iter()
        .map(|k| {
            let (a, b) = random_halves(n, &mut stream(seed, 1, k as u64));
            cc(&fields.map(&a, Parity::Both), &fields.map(&b, Parity::Both))
        })
        .collect();
    let ic_split_half = mean(&halves.iter().flatten().copied().collect::<Vec<_>>());
    // Bootstrap over participants (stream 2): participants drawn with replacement for CC, KL
    // and the odd/even IC; for the split-half IC, a random split with each half resampled
    // within itself, so that no participant is on both sides.
    // Each replicate has its own stream, so they run in parallel and are collected in order.
    let replicates: Vec<[Option<f64>; 4]> = (0..params.bootstrap)
        .into_par_iter()
        .map(|b| {
            let mut rng = stream(seed, 2, b as u64);
            let sample = bootstrap(&everyone, n, &mut rng);
            let map = fields.map(&sample, Parity::Both);
            let odd_even = cc(
                &fields.map(&sample, Parity::Odd),
                &fields.map(&sample, Parity::Even),
            );
            let (a, c) = random_halves(n, &mut rng);
            let a = bootstrap(&a, a.len(), &mut rng);
            let c = bootstrap(&c, c.len(), &mut rng);
            [
                cc(&map, truth),
                score::kl(truth, &map, params.metrics.eps),
                odd_even,
                cc(&fields.map(&a, Parity::Both), &fields.map(&c, Parity::Both)),
            ]
        })
        .collect();
    let mut rep = Replicates::default();
    for [c, k, oe, sh] in replicates {
        rep.cc.push(c);
        rep.kl.push(k);
        rep.ic_odd_even.push(oe);
        rep.ic_split_half.push(sh);
    }
    let ci = |v: &[Option<f64>], estimate: Option<f64>, max: f64| {
        bootstrap_interval(
            &v.iter().flatten().copied().collect::<Vec<_>>(),
            estimate?,
            params.confidence,
            max,
        )
    };
    // Sample efficiency (stream 3).
    let mut sizes: Vec<usize> = params.efficiency_sizes.iter().map(|&k| k.min(n)).collect();
    sizes.sort_unstable();
    sizes.dedup();
    let efficiency = sizes
        .par_iter()
        .map(|&k| {
            let draws = if k == n {
                1
            } else {
                params.efficiency_draws.max(1)
            };
            let (mut with_all, mut with_truth) = (Vec::new(), Vec::new());
            for d in 0..draws {
                let s = subset(n, k, &mut stream(seed, 3 + k as u64, d as u64));
                let m = fields.map(&s, Parity::Both);
                with_all.extend(cc(&m, &full));
                with_truth.extend(cc(&m, truth));
            }
            EfficiencyPoint {
                participants: k,
                cc_with_all: mean(&with_all),
                cc_with_truth: mean(&with_truth),
            }
        })
        .collect();
    Ok((
        PipelineResult {
            pipeline: String::new(),
            strategy: Strategy::Vcs,
            method: Method::Hcd,
            coverage: 0.0,
            rays_kept: 0,
            linearity_cc,
            ic_odd_even,
            ic_odd_even_ci: ci(&rep.ic_odd_even, ic_odd_even, 1.0),
            ic_split_half,
            ic_split_half_ci: ci(&rep.ic_split_half, ic_split_half, 1.0),
            cc_ci: ci(&rep.cc, Some(scores.cc), 1.0),
            kl_ci: ci(&rep.kl, Some(scores.kl), f64::INFINITY),
            scores,
            efficiency,
            replicates: rep,
        },
        full,
    ))
}

/// What identifies one mesh's inputs for fingerprints: its mesh and truth, and the other
/// meshes' (their fixations are the sAUC negatives).
pub fn inputs_id(mesh: &LoadedMesh, others: &[&LoadedMesh]) -> serde_json::Value {
    let id = |m: &LoadedMesh| {
        serde_json::json!({
            "name": m.spec.name,
            "mesh_hash": m.prepared.report.hash,
            "truth_hash": m.truth_hash(),
        })
    };
    serde_json::json!({
        "mesh": id(mesh),
        "others": others.iter().map(|m| id(m)).collect::<Vec<_>>(),
    })
}

/// Writes the maps of one mesh into `dir/<width>/`: `truth.npy` and `<pipeline>.npy`.
pub fn write_maps(dir: &Path, maps: &[MeshMaps]) -> Result<(), StudyError> {
    for m in maps {
        let sub = dir.join(width_dir(m.truth_width));
        std::fs::create_dir_all(&sub)
            .map_err(|e| StudyError::Output(format!("{}: {e}", sub.display())))?;
        write_npy(&sub.join("truth.npy"), &m.truth)?;
        for (name, map) in &m.pipelines {
            write_npy(&sub.join(format!("{name}.npy")), map)?;
        }
    }
    Ok(())
}

/// Reads the maps [`write_maps`] wrote for one truth definition from `dir`.
pub fn read_maps(dir: &Path, truth_width: f64) -> Result<MeshMaps, StudyError> {
    let read = |name: &str| {
        let p = dir.join(format!("{name}.npy"));
        read_npy_f32(&p).map_err(|e| StudyError::Input(format!("{}: {e}", p.display())))
    };
    let mut pipelines = Vec::new();
    for (strategy, method) in PIPELINES {
        let name = pipeline_name(strategy, method);
        let map = read(&name)?;
        pipelines.push((name, map));
    }
    Ok(MeshMaps {
        truth_width,
        truth: read("truth")?,
        pipelines,
    })
}

/// The folder name of a truth definition, e.g. `raw` or `smooth_0.01`.
pub fn width_dir(width: f64) -> String {
    if width <= 0.0 {
        "raw".to_string()
    } else {
        format!("smooth_{width}")
    }
}

/// Writes a mesh result atomically.
pub fn write_result(path: &Path, result: &MeshResult) -> Result<(), StudyError> {
    Ok(write_json(path, result)?)
}
