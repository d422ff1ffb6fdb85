//! Parameters of the studies; defaults are the paper's protocol and the values documented in
//! docs/results.md. Every run records them in its JSON output.

use meshgaze_diffusion::DiffusionParams;
use meshgaze_map::MapParams;
use meshgaze_metrics::MetricsParams;
use meshgaze_sampling::SamplingParams;
use meshgaze_simulate::SimulatorParams;
use serde::{Deserialize, Serialize};

/// The ablation (Table 1): simulated observers following a real attention field, both
/// acquisitions, three diffusions, scored against the field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AblationParams {
    /// Truth definitions: 0 is the raw field; a width w > 0 is the field smoothed along the
    /// surface by a geodesic Gaussian of sigma = w (fraction of the AABB diagonal).
    pub truth_widths: Vec<f64>,
    /// Random 50/50 participant splits averaged for the split-half IC.
    pub splits: usize,
    /// Bootstrap replicates over participants for the confidence intervals of IC, CC and KL.
    pub bootstrap: usize,
    /// Coverage of the confidence intervals.
    pub confidence: f64,
    /// Participant counts of the sample-efficiency curve (capped at the observer count).
    pub efficiency_sizes: Vec<usize>,
    /// Random participant subsets averaged per point of the curve.
    pub efficiency_draws: usize,
    /// Seeds the simulation of every mesh, the casts and every resampling.
    pub seed: u64,
    pub simulator: SimulatorParams,
    /// VCS parameters; SRS uses the same with one ray per sample.
    pub sampling: SamplingParams,
    /// Kernel parameters shared by the Euclidean baseline and HCD (`method` is ignored).
    pub diffusion: DiffusionParams,
    pub map: MapParams,
    pub metrics: MetricsParams,
    /// Midpoint subdivision levels of every mesh (0 = as loaded; each level has 4x the faces).
    /// The recordings are simulated once on level 0 and replayed at every level.
    pub subdivide: Vec<u32>,
    /// Kernel widths of the maps (fraction of the AABB diagonal); empty = `diffusion.sigma`.
    pub sigmas: Vec<f64>,
    /// Simulator angular noise levels in degrees; empty = `simulator.tracker_noise_deg`.
    pub noise_deg: Vec<f64>,
    /// From this subdivision level on, HCD uses the heat kernel instead of geodesics, and each
    /// cell records the CC of the two all-participant maps; `None` = geodesic at every level.
    pub heat_from_level: Option<u32>,
}

impl Default for AblationParams {
    fn default() -> Self {
        AblationParams {
            truth_widths: vec![0.0, 0.01, 0.02],
            splits: 10,
            bootstrap: 200,
            confidence: 0.95,
            efficiency_sizes: vec![1, 2, 4, 8, 16, 22],
            efficiency_draws: 10,
            seed: 0,
            simulator: SimulatorParams::default(),
            sampling: SamplingParams::default(),
            diffusion: DiffusionParams::default(),
            map: MapParams::default(),
            metrics: MetricsParams::default(),
            subdivide: vec![0],
            sigmas: Vec::new(),
            noise_deg: Vec::new(),
            heat_from_level: None,
        }
    }
}

impl AblationParams {
    /// The subdivision levels, ascending without repeats.
    pub fn levels(&self) -> Vec<u32> {
        let mut l = self.subdivide.clone();
        l.sort_unstable();
        l.dedup();
        l
    }

    /// The maps' kernel widths of the grid, in the given order.
    pub fn sigma_grid(&self) -> Vec<f64> {
        if self.sigmas.is_empty() {
            vec![self.diffusion.sigma]
        } else {
            self.sigmas.clone()
        }
    }

    /// The simulator noise levels of the grid, in the given order.
    pub fn noise_grid(&self) -> Vec<f64> {
        if self.noise_deg.is_empty() {
            vec![self.simulator.tracker_noise_deg]
        } else {
            self.noise_deg.clone()
        }
    }

    /// Checks ranges; the message names the parameter.
    pub fn check(&self) -> Result<(), String> {
        if self.truth_widths.is_empty() {
            return Err("truth_widths: give at least one width (0 = the raw field)".into());
        }
        if let Some(w) = self
            .truth_widths
            .iter()
            .find(|w| !(w.is_finite() && **w >= 0.0 && **w < 1.0))
        {
            return Err(format!("truth_widths: {w} is not in [0, 1)"));
        }
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return Err(format!(
                "confidence must be in (0, 1), got {}",
                self.confidence
            ));
        }
        if self.efficiency_sizes.is_empty() || self.efficiency_sizes.contains(&0) {
            return Err("efficiency_sizes: give one or more sizes, each >= 1".into());
        }
        if self.splits == 0 {
            return Err("splits must be >= 1 (random halves for the split-half IC)".into());
        }
        if self.bootstrap < 2 {
            return Err(format!(
                "bootstrap must be >= 2 replicates for an interval, got {}",
                self.bootstrap
            ));
        }
        if self.subdivide.is_empty() {
            return Err("subdivide: give at least one level (0 = the mesh as loaded)".into());
        }
        if let Some(l) = self.subdivide.iter().find(|&&l| l > 4) {
            return Err(format!(
                "subdivide: level {l} would multiply the faces by {} (at most 4)",
                1u64 << (2 * l)
            ));
        }
        if let Some(s) = self
            .sigmas
            .iter()
            .find(|s| !(s.is_finite() && **s > 0.0 && **s < 1.0))
        {
            return Err(format!("sigmas: {s} is not in (0, 1)"));
        }
        if let Some(n) = self
            .noise_deg
            .iter()
            .find(|n| !(n.is_finite() && **n >= 0.0 && **n <= 45.0))
        {
            return Err(format!("noise_deg: {n} is not in [0, 45] degrees"));
        }
        self.metrics.check().map_err(|e| e.to_string())?;
        self.simulator.check().map_err(|e| e.to_string())?;
        self.sampling.check()?;
        self.diffusion.check()?;
        self.map.check()?;
        Ok(())
    }
}

/// The coverage study (Table 2): VCS and SRS coverage of the same simulated recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CoverageParams {
    /// Icosphere subdivision levels added as procedural meshes (20 * 4^k faces).
    pub procedural_subdivisions: Vec<u32>,
    pub seed: u64,
    pub simulator: SimulatorParams,
    /// VCS parameters; SRS uses the same with one ray per sample.
    pub sampling: SamplingParams,
}

impl Default for CoverageParams {
    fn default() -> Self {
        CoverageParams {
            procedural_subdivisions: vec![4, 5, 6, 7, 8],
            seed: 0,
            simulator: SimulatorParams::default(),
            sampling: SamplingParams::default(),
        }
    }
}

impl CoverageParams {
    /// Checks ranges; the message names the parameter.
    pub fn check(&self) -> Result<(), String> {
        if let Some(k) = self.procedural_subdivisions.iter().find(|&&k| k > 9) {
            return Err(format!(
                "procedural_subdivisions: {k} would make {} faces (at most 9)",
                20u64 << (2 * k)
            ));
        }
        self.simulator.check().map_err(|e| e.to_string())?;
        self.sampling.check()
    }
}
