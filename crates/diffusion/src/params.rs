//! Parameters of the diffusion stage, with the paper's values as defaults.

use serde::{Deserialize, Serialize};

/// Which diffusion step 3 of the GT pipeline uses (METHOD, "GT modeling" and its baselines).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Hybrid Manifold-Euclidean Constrained Diffusion: Gaussian of geodesic distance (Eq. 9).
    #[default]
    Hcd,
    /// The baseline: Gaussian of the straight-line distance between face centroids.
    Euclidean,
    /// No kernel diffusion: raw hits go straight to the vertex mapping.
    Direct,
}

/// How HCD evaluates the Gaussian of geodesic distance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum HcdMode {
    /// Truncated per-source geodesics (Dijkstra over the face graph), faithful to Eq. 9.
    #[default]
    Geodesic,
    /// The Gaussian as the surface heat kernel with t = sigma^2 / 2 (cotangent Laplacian).
    Heat,
}

/// Diffusion stage parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DiffusionParams {
    pub method: Method,
    pub hcd_mode: HcdMode,
    /// sigma_2 as a fraction of the AABB diagonal (0.02).
    pub sigma: f64,
    /// The kernel is cut at `cutoff_sigmas * sigma` (3, i.e. d_max = 3 sigma_2).
    pub cutoff_sigmas: f64,
    /// Geodesic mode: the cluster scale r, as a fraction of sigma. Hit faces are grouped
    /// around seeds about 1.2 r apart, each within 2 r of its seed, and a cluster shares its
    /// seed's distance field (see `geodesic` for the error bound). 0: one search per
    /// hit face.
    pub merge_radius_sigmas: f64,
    /// Heat mode: linear solves with one factorisation (a fitted polynomial in the resolvent,
    /// see `heat`); 4 gives about 3% of the peak, 6 under 1%.
    pub heat_steps: u32,
}

impl Default for DiffusionParams {
    fn default() -> Self {
        DiffusionParams {
            method: Method::Hcd,
            hcd_mode: HcdMode::Geodesic,
            sigma: 0.02,
            cutoff_sigmas: crate::kernel::REACH_SIGMAS,
            merge_radius_sigmas: 0.5,
            heat_steps: 4,
        }
    }
}

impl DiffusionParams {
    /// Checks ranges; the message names the parameter.
    pub fn check(&self) -> Result<(), String> {
        if !(self.sigma.is_finite() && self.sigma > 0.0) {
            return Err(format!("sigma must be > 0, got {}", self.sigma));
        }
        if !(self.cutoff_sigmas.is_finite() && self.cutoff_sigmas > 0.0) {
            return Err(format!(
                "cutoff_sigmas must be > 0, got {}",
                self.cutoff_sigmas
            ));
        }
        if !(self.merge_radius_sigmas.is_finite()
            && (0.0..=1.0).contains(&self.merge_radius_sigmas))
        {
            return Err(format!(
                "merge_radius_sigmas must be in [0, 1], got {}",
                self.merge_radius_sigmas
            ));
        }
        if self.heat_steps == 0 {
            return Err("heat_steps must be at least 1".into());
        }
        Ok(())
    }
}
