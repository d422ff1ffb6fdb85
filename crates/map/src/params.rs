//! Parameters of steps 4-6, with the paper's (or METHOD's) defaults.

use serde::{Deserialize, Serialize};

use crate::Colormap;

/// Map stage parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapParams {
    /// lambda of Eq. 11 (0.5; the paper gives none).
    pub smoothing_lambda: f64,
    /// Iterations of Eq. 11 (10).
    pub smoothing_iterations: u32,
    /// Display gamma: colours show `S^gamma` (0.5).
    pub gamma: f64,
    pub colormap: Colormap,
}

impl Default for MapParams {
    fn default() -> Self {
        MapParams {
            smoothing_lambda: 0.5,
            smoothing_iterations: 10,
            gamma: 0.5,
            colormap: Colormap::Jet,
        }
    }
}

impl MapParams {
    /// Checks ranges; the message names the parameter.
    pub fn check(&self) -> Result<(), String> {
        if !(self.smoothing_lambda.is_finite() && (0.0..=1.0).contains(&self.smoothing_lambda)) {
            return Err(format!(
                "smoothing_lambda must be in [0, 1], got {}",
                self.smoothing_lambda
            ));
        }
        if !(self.gamma.is_finite() && self.gamma > 0.0) {
            return Err(format!("gamma must be > 0, got {}", self.gamma));
        }
        Ok(())
    }
}
