//! The parameters of the sampling stage, with the paper's values as defaults.

use serde::{Deserialize, Serialize};

/// How each gaze sample is turned into rays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Strategy {
    /// View Cone Sampling: `rays_per_sample` rays spread in the foveal cone (Eqs. 1-4).
    #[default]
    Vcs,
    /// Single Ray Sampling: the gaze ray alone (the baseline).
    Srs,
}

/// Distribution of a VCS ray's angular offset from the gaze direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Spread {
    /// The paper's Eq. 1: eccentricity `|R_s|` half-normal with sigma_1, roll uniform. Ray
    /// density per solid angle peaks sharply at the centre.
    #[default]
    HalfNormal,
    /// Isotropic 2-D Gaussian of the offset (per-axis sigma_1): eccentricity Rayleigh-distributed,
    /// density per solid angle Gaussian.
    Bivariate,
}

/// Sampling stage parameters (METHOD, "View Cone Sampling").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SamplingParams {
    pub strategy: Strategy,
    /// N, rays per gaze sample for VCS (100).
    pub rays_per_sample: u32,
    /// R_f, the foveal cone's apex angle in degrees (5). Offsets stay below R_f / 2.
    pub view_cone_deg: f64,
    /// sigma_1 in degrees; `None` means R_f / 6 (Eq. 1).
    pub sigma_deg: Option<f64>,
    pub spread: Spread,
    /// Eq. 5: keep a hit only if `n_f . (-d) > grazing_threshold` (0.1, i.e. incidence below
    /// about 84.3 deg); also drops back faces.
    pub grazing_threshold: f64,
    /// Apply the grazing filter to `|n_f . d|` instead, accepting back faces: for two-sided
    /// meshes whose orientation cannot be made consistent.
    pub two_sided: bool,
    /// Seed of every random stream; each sample's stream is derived from (seed, subject,
    /// sample index), so results do not depend on the number of threads.
    pub seed: u64,
}

impl Default for SamplingParams {
    fn default() -> Self {
        SamplingParams {
            strategy: Strategy::Vcs,
            rays_per_sample: 100,
            view_cone_deg: 5.0,
            sigma_deg: None,
            spread: Spread::HalfNormal,
            grazing_threshold: 0.1,
            two_sided: false,
            seed: 0,
        }
    }
}

impl SamplingParams {
    /// sigma_1 in degrees (Eq. 1).
    pub fn sigma(&self) -> f64 {
        self.sigma_deg.unwrap_or(self.view_cone_deg / 6.0)
    }

    /// Rays cast per valid sample.
    pub fn rays(&self) -> u32 {
        match self.strategy {
            Strategy::Vcs => self.rays_per_sample,
            Strategy::Srs => 1,
        }
    }

    /// Checks ranges; the message names the offending parameter.
    pub fn check(&self) -> Result<(), String> {
        if self.rays_per_sample == 0 {
            return Err("rays_per_sample must be at least 1".into());
        }
        if !(self.view_cone_deg > 0.0 && self.view_cone_deg < 180.0) {
            return Err(format!(
                "view_cone_deg must be in (0, 180), got {}",
                self.view_cone_deg
            ));
        }
        let s = self.sigma();
        if !(s.is_finite() && s > 0.0) {
            return Err(format!("sigma_deg must be > 0, got {s}"));
        }
        if !(self.grazing_threshold.is_finite() && (-1.0..1.0).contains(&self.grazing_threshold)) {
            return Err(format!(
                "grazing_threshold must be in [-1, 1), got {}",
                self.grazing_threshold
            ));
        }
        Ok(())
    }
}
