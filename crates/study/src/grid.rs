//! The ablation over a grid of cells: (mesh, subdivision level, kernel width of the maps,
//! simulator noise, truth definition). The recordings of a (truth, noise) pair are simulated
//! once on the mesh as loaded and replayed at every level with the same seeds, so the same
//! central rays hit the same surface and differences between levels are paired; the truth of a
//! refined mesh is the level-0 truth carried to the new vertices by linear interpolation (the
//! attention field is the same, only the tessellation changes), and the fixated vertices and
//! sAUC negatives keep their level-0 indices. Each cell is written as it finishes and reused by
//! fingerprint.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use meshgaze_diffusion::{DiffusionParams, HcdMode, Method, PreparedDiffusion};
use meshgaze_export::write_json;
use meshgaze_mesh::{subdivide_midpoint, LoadReport, PreparedMesh, Subdivision};
use meshgaze_pipeline::ground_truth::saliency_map;
use meshgaze_sampling::{Caster, SamplingParams, Strategy};
use meshgaze_simulate::{simulate, Simulation};

use crate::ablation::{
    evaluate_pipeline, pipeline_name, stable_hash, width_dir, LoadedMesh, MeshMaps, MeshResult,
    Negatives, PipelineResult, TruthResult,
};
use crate::cell::Progress;
pub use crate::cell::{points, CellKey, CellResult, Stages};
use crate::fields::SubjectFields;
use crate::{AblationParams, StudyError};
use meshgaze_pipeline::acquisition::{acquire_parts, PartHits};

/// All cells of one mesh, and the maps of the first (level, sigma, noise) for figures.
pub struct MeshGrid {
    pub cells: Vec<CellResult>,
    /// The maps of the truths of the grid's first point whose cells were computed now.
    pub first_maps: Vec<MeshMaps>,
    pub computed: usize,
    pub reused: usize,
}

/// Why a mesh has no cells: the simulator could not place an observer who sees it.
pub enum Outcome {
    Done(MeshGrid),
    Skipped(String),
}

/// The number of cells of one mesh.
pub fn cells_per_mesh(params: &AblationParams) -> usize {
    points(params).len() * params.truth_widths.len()
}

/// The HCD evaluation used at `level`.
pub fn hcd_mode_at(params: &AblationParams, level: u32) -> HcdMode {
    match params.heat_from_level {
        Some(l) if level >= l => HcdMode::Heat,
        _ => params.diffusion.hcd_mode,
    }
}

/// A cell's file under `out`.
pub fn cell_path(out: &Path, mesh: &str, key: &CellKey) -> PathBuf {
    out.join("cells").join(mesh).join(format!(
        "L{}_sigma{}_noise{}_{}.json",
        key.level,
        key.sigma,
        key.noise_deg,
        width_dir(key.truth_width)
    ))
}

/// The fingerprint of a cell: the mesh and the other meshes (`inputs`), the parameters that
/// act on this cell (the grid's lists replaced by the cell's point) and the truth's index,
/// which seeds its simulation.
pub fn cell_fingerprint(
    inputs: &serde_json::Value,
    params: &AblationParams,
    key: &CellKey,
    truth_index: usize,
) -> String {
    let mut p = params.clone();
    p.subdivide.clear();
    p.sigmas.clear();
    p.noise_deg.clear();
    p.truth_widths.clear();
    p.heat_from_level = None;
    p.diffusion.sigma = key.sigma;
    p.diffusion.hcd_mode = hcd_mode_at(params, key.level);
    p.simulator.tracker_noise_deg = key.noise_deg;
    let text = serde_json::json!({
        "inputs": inputs,
        "params": p,
        "cell": key,
        "truth_index": truth_index,
        "version": env!("CARGO_PKG_VERSION"),
    })
    .to_string();
    format!("{:016x}", stable_hash(&text))
}

fn previous_cell(path: &Path, fingerprint: &str) -> Option<CellResult> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str::<CellResult>(&text)
        .ok()
        .filter(|c| c.fingerprint == fingerprint)
}

/// A refined copy of the mesh and the subdivisions that led to it (for carrying fields).
struct Refined {
    level: u32,
    prepared: PreparedMesh,
    caster: Caster,
    chain: Vec<Subdivision>,
}

impl Refined {
    fn refine(&mut self) {
        let mut s = subdivide_midpoint(&self.prepared.mesh);
        let mesh = std::mem::take(&mut s.mesh);
        let load = LoadReport {
            faces: mesh.faces.len(),
            vertices: mesh.positions.len(),
            ..self.prepared.report.load.clone()
        };
        // The coarse mesh is oriented already and every child keeps its parent's winding.
        self.prepared = PreparedMesh::new(mesh, load, true);
        self.caster = Caster::new(&self.prepared.mesh);
        self.chain.push(s);
        self.level += 1;
    }

    /// A level-0 per-vertex field on this level (linear interpolation, level by level).
    fn carry(&self, values: &[f32]) -> Vec<f32> {
        let mut v: Vec<f64> = values.iter().map(|&x| x as f64).collect();
        for s in &self.chain {
            v = s.carry(&v).unwrap_or_default();
        }
        v.into_iter().map(|x| x as f32).collect()
    }
}

/// What every cell of a mesh shares.
pub struct MeshInputs<'a> {
    pub mesh: &'a LoadedMesh,
    pub negatives: Option<&'a [u32]>,
    pub negatives_info: &'a Negatives,
    /// Identifies the mesh and the other meshes (their fixations are the negatives).
    pub inputs: serde_json::Value,
}

/// Runs (or reuses) every cell of one mesh; writes each computed cell under `out/cells/`.
pub fn run_mesh_grid(
    m: &MeshInputs,
    params: &AblationParams,
    out: &Path,
    progress: &dyn Progress,
) -> Result<Outcome, StudyError> {
    let mesh = m.mesh;
    let name = &mesh.spec.name;
    let mesh_seed = params.seed ^ stable_hash(name);
    let (sigmas, noises) = (params.sigma_grid(), params.noise_grid());
    let first = points(params).first().copied();
    let mut truths0: HashMap<usize, Vec<f32>> = HashMap::new();
    let mut sims: HashMap<(usize, usize), Simulation> = HashMap::new();
    let mut refined: Option<Refined> = None;
    let mut level0_caster: Option<Caster> = None;
    let mut grid = MeshGrid {
        cells: Vec::new(),
        first_maps: Vec::new(),
        computed: 0,
        reused: 0,
    };
    for level in params.levels() {
        for (wi, &width) in params.truth_widths.iter().enumerate() {
            for (ni, &noise) in noises.iter().enumerate() {
                let keys: Vec<CellKey> = sigmas
                    .iter()
                    .map(|&sigma| CellKey {
                        level,
                        sigma,
                        noise_deg: noise,
                        truth_width: width,
                    })
                    .collect();
                let fps: Vec<String> = keys
                    .iter()
                    .map(|k| cell_fingerprint(&m.inputs, params, k, wi))
                    .collect();
                let done: Vec<Option<CellResult>> = keys
                    .iter()
                    .zip(&fps)
                    .map(|(k, fp)| previous_cell(&cell_path(out, name, k), fp))
                    .collect();
                if done.iter().all(Option::is_some) {
                    for c in done.into_iter().flatten() {
                        grid.reused += 1;
                        progress.step(name);
                        grid.cells.push(c);
                    }
                    continue;
                }
                let start = Instant::now();
                let mut shared = Stages::default();
                let t = Instant::now();
                let truth0: &Vec<f32> = truths0
                    .entry(wi)
                    .or_insert_with(|| crate::truth::truth_field(&mesh.prepared, &mesh.raw, width));
                shared.truth = t.elapsed().as_secs_f64();
                let t = Instant::now();
                let mut sim_params = params.simulator.clone();
                sim_params.seed = meshgaze_sampling::rng::mix64(mesh_seed ^ wi as u64);
                sim_params.tracker_noise_deg = noise;
                if let std::collections::hash_map::Entry::Vacant(e) = sims.entry((wi, ni)) {
                    match simulate(&mesh.prepared.mesh, Some(truth0), &sim_params, &|_| {}) {
                        Ok(s) => {
                            e.insert(s);
                        }
                        Err(err) => return Ok(Outcome::Skipped(err.to_string())),
                    }
                }
                let sim = &sims[&(wi, ni)];
                shared.simulate = t.elapsed().as_secs_f64();
                let t = Instant::now();
                let (prepared, caster, truth) = if level == 0 {
                    let caster =
                        level0_caster.get_or_insert_with(|| Caster::new(&mesh.prepared.mesh));
                    (&mesh.prepared, &*caster, truth0.clone())
                } else {
                    let r = refined.get_or_insert_with(|| Refined {
                        level: 0,
                        prepared: mesh.prepared.clone(),
                        caster: Caster::new(&mesh.prepared.mesh),
                        chain: Vec::new(),
                    });
                    while r.level < level {
                        r.refine();
                    }
                    let truth = r.carry(truth0);
                    (&r.prepared, &r.caster, truth)
                };
                shared.refine = t.elapsed().as_secs_f64();
                let t = Instant::now();
                let acquired: Vec<(Strategy, PartHits)> = [Strategy::Srs, Strategy::Vcs]
                    .into_iter()
                    .map(|strategy| {
                        let sampling = SamplingParams {
                            strategy,
                            seed: sim_params.seed,
                            ..params.sampling.clone()
                        };
                        let hits = acquire_parts(
                            &prepared.mesh,
                            caster,
                            &sim.recording,
                            &sim.scene,
                            &sampling,
                            &|_| {},
                        );
                        (strategy, hits)
                    })
                    .collect();
                shared.sampling = t.elapsed().as_secs_f64();
                let samples = sim.recording.samples.len() as u64;
                let samples_valid = sim
                    .recording
                    .samples
                    .iter()
                    .filter(|s| s.usable_ray().is_some())
                    .count() as u64;
                let mut shared = Some((shared, start));
                for ((key, fp), prev) in keys.iter().zip(fps).zip(done) {
                    if let Some(c) = prev {
                        grid.reused += 1;
                        progress.step(name);
                        grid.cells.push(c);
                        continue;
                    }
                    // The first cell computed carries the group's shared stages and clock.
                    let (mut stages, since) = shared
                        .take()
                        .unwrap_or_else(|| (Stages::default(), Instant::now()));
                    let mode = hcd_mode_at(params, level);
                    let kernels: Vec<PreparedDiffusion> =
                        [Method::Direct, Method::Euclidean, Method::Hcd]
                            .into_iter()
                            .map(|method| {
                                PreparedDiffusion::new(
                                    &prepared.mesh,
                                    &prepared.topology,
                                    &DiffusionParams {
                                        method,
                                        sigma: key.sigma,
                                        hcd_mode: mode,
                                        ..params.diffusion.clone()
                                    },
                                )
                            })
                            .collect();
                    let cell = Cell {
                        prepared,
                        kernels: &kernels,
                        truth: &truth,
                        acquired: &acquired,
                        key,
                        seed: mesh_seed ^ wi as u64,
                        mode,
                    };
                    let (pipelines, maps, agreement) = cell.run(m, params, &mut stages)?;
                    let result = CellResult {
                        mesh: name.clone(),
                        key: *key,
                        faces: prepared.mesh.faces.len(),
                        vertices: prepared.mesh.positions.len(),
                        mesh_hash: prepared.report.hash.clone(),
                        hcd_mode: cell.mode,
                        hcd_agreement: agreement,
                        truth: TruthResult {
                            truth_width: width,
                            samples,
                            samples_valid,
                            pipelines,
                        },
                        stages,
                        fingerprint: fp,
                        seconds: since.elapsed().as_secs_f64(),
                    };
                    let path = cell_path(out, name, key);
                    if let Some(dir) = path.parent() {
                        std::fs::create_dir_all(dir)
                            .map_err(|e| StudyError::Output(format!("{}: {e}", dir.display())))?;
                    }
                    write_json(&path, &result)?;
                    if first == Some((key.level, key.sigma, key.noise_deg)) {
                        grid.first_maps.push(MeshMaps {
                            truth_width: width,
                            truth: truth.clone(),
                            pipelines: maps,
                        });
                    }
                    grid.computed += 1;
                    progress.step(name);
                    grid.cells.push(result);
                }
            }
        }
    }
    Ok(Outcome::Done(grid))
}

/// One cell's inputs once the truth is carried and the recording cast.
struct Cell<'a> {
    prepared: &'a PreparedMesh,
    /// The diffusion of each method at this cell's sigma, prepared once for both strategies.
    kernels: &'a [PreparedDiffusion<'a>],
    truth: &'a [f32],
    acquired: &'a [(Strategy, PartHits)],
    key: &'a CellKey,
    seed: u64,
    mode: HcdMode,
}

type CellOutput = (
    Vec<PipelineResult>,
    Vec<(String, Vec<f32>)>,
    Vec<(String, Option<f64>)>,
);

impl Cell<'_> {
    /// The six pipelines, in the order of the tables, as the study has always built them: the
    /// per-part fields for resampling and the all-participant map from the summed hits.
    fn run(
        &self,
        m: &MeshInputs,
        params: &AblationParams,
        stages: &mut Stages,
    ) -> Result<CellOutput, StudyError> {
        let prepared = self.prepared;
        let (mut pipelines, mut maps, mut agreement) = (Vec::new(), Vec::new(), Vec::new());
        for (strategy, hits) in self.acquired {
            let raw: Vec<f64> = hits.face_hits.iter().map(|&h| h as f64).collect();
            for method in [Method::Direct, Method::Euclidean, Method::Hcd] {
                let t = Instant::now();
                let diffusion = DiffusionParams {
                    method,
                    sigma: self.key.sigma,
                    hcd_mode: self.mode,
                    ..params.diffusion.clone()
                };
                let kernel = self
                    .kernels
                    .iter()
                    .find(|k| k.params() == &diffusion)
                    .ok_or_else(|| StudyError::Input(format!("no kernel for {method:?}")))?;
                let fields = SubjectFields::build_with(prepared, kernel, &hits.parts, &params.map);
                let all = |k: &PreparedDiffusion| {
                    saliency_map(prepared, k, &raw, &params.map).vertex_saliency
                };
                let direct_map = all(kernel);
                if method == Method::Hcd && self.mode == HcdMode::Heat {
                    let geodesic = all(&PreparedDiffusion::new(
                        &prepared.mesh,
                        &prepared.topology,
                        &DiffusionParams {
                            hcd_mode: HcdMode::Geodesic,
                            ..diffusion.clone()
                        },
                    ));
                    agreement.push((
                        format!("{strategy:?}").to_lowercase(),
                        meshgaze_metrics::cc(&direct_map, &geodesic),
                    ));
                }
                *match method {
                    Method::Direct => &mut stages.direct,
                    Method::Euclidean => &mut stages.euclidean,
                    Method::Hcd => &mut stages.hcd,
                } += t.elapsed().as_secs_f64();
                let t = Instant::now();
                let (result, map) = evaluate_pipeline(
                    &fields,
                    direct_map,
                    self.truth,
                    &m.mesh.fixated,
                    m.negatives,
                    params,
                    self.seed,
                )?;
                stages.evaluation += t.elapsed().as_secs_f64();
                maps.push((pipeline_name(*strategy, method), map));
                pipelines.push(PipelineResult {
                    pipeline: pipeline_name(*strategy, method),
                    strategy: *strategy,
                    method,
                    coverage: hits.coverage,
                    rays_kept: hits.counts.rays_kept,
                    ..result
                });
            }
        }
        Ok((pipelines, maps, agreement))
    }
}

/// One mesh's Table 1 input at one grid point: its cells of every truth definition, as the
/// per-mesh result the tables read.
pub fn mesh_result(
    mesh: &LoadedMesh,
    negatives: &Negatives,
    cells: &[CellResult],
    point: (u32, f64, f64),
) -> Option<MeshResult> {
    let (level, sigma, noise) = point;
    let here: Vec<&CellResult> = cells
        .iter()
        .filter(|c| c.key.level == level && c.key.sigma == sigma && c.key.noise_deg == noise)
        .collect();
    let c0 = here.first()?;
    let fingerprint = here
        .iter()
        .fold(String::new(), |acc, c| acc + &c.fingerprint);
    Some(MeshResult {
        name: mesh.spec.name.clone(),
        mesh: mesh.spec.mesh.clone(),
        truth: mesh.spec.truth.clone(),
        vertices: c0.vertices,
        faces: c0.faces,
        mesh_hash: c0.mesh_hash.clone(),
        fixated_vertices: mesh.fixated.len(),
        fixations_rule: mesh.fixations_rule.clone(),
        negatives: negatives.clone(),
        truths: here.iter().map(|c| c.truth.clone()).collect(),
        fingerprint: format!("{:016x}", stable_hash(&fingerprint)),
        seconds: here.iter().map(|c| c.seconds).sum(),
    })
}
