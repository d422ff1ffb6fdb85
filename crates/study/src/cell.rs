//! The types the grid, its runner and its summary share: where a cell lies ([`CellKey`]), what
//! one cell gives ([`CellResult`], [`Stages`]), the grid's points, and the progress callback.
//! Below all three, so none of them imports another for these.

use meshgaze_diffusion::HcdMode;
use serde::{Deserialize, Serialize};

use crate::ablation::TruthResult;
use crate::AblationParams;

/// How a study reports progress: the pipeline's [`Progress`] (a step per cell or mesh).
pub use meshgaze_pipeline::{Progress, Quiet};

/// Where a cell lies in the grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CellKey {
    pub level: u32,
    /// Kernel width of the maps, fraction of the AABB diagonal.
    pub sigma: f64,
    /// Simulator angular noise, degrees per axis.
    pub noise_deg: f64,
    pub truth_width: f64,
}

/// Seconds spent per stage. Stages shared by the cells of one (level, truth, noise) group
/// (truth, simulation, refinement, sampling) are counted in the first cell computed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Stages {
    pub truth: f64,
    pub simulate: f64,
    pub refine: f64,
    pub sampling: f64,
    /// Per-part fields and the all-participant maps (diffusion, Eqs. 9-11), per method.
    pub direct: f64,
    pub euclidean: f64,
    pub hcd: f64,
    /// Scores, consistency, bootstrap and efficiency curve.
    pub evaluation: f64,
}

/// One cell: the six pipelines on one mesh at one grid point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellResult {
    pub mesh: String,
    pub key: CellKey,
    pub faces: usize,
    pub vertices: usize,
    pub mesh_hash: String,
    pub hcd_mode: HcdMode,
    /// Where HCD used the heat kernel: per strategy, the CC of its all-participant map with the
    /// geodesic HCD map of the same hits (their agreement).
    pub hcd_agreement: Vec<(String, Option<f64>)>,
    pub truth: TruthResult,
    pub stages: Stages,
    pub fingerprint: String,
    pub seconds: f64,
}

/// The grid's points in the order of the tables: level, then sigma, then noise.
pub fn points(params: &AblationParams) -> Vec<(u32, f64, f64)> {
    let mut out = Vec::new();
    for level in params.levels() {
        for &sigma in &params.sigma_grid() {
            for &noise in &params.noise_grid() {
                out.push((level, sigma, noise));
            }
        }
    }
    out
}
