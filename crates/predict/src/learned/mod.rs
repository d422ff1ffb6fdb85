//! Learned per-point saliency regressors, the point-based families of the paper's Table 3:
//! PointNet (Qi et al. 2017) and DGCNN (Wang et al. 2019), trained on candle (CPU).
//!
//! A mesh is seen as `n` points sampled on its surface by area ([`points`]), each with its
//! position in the unit-diagonal frame and its face normal; the network gives a logit per
//! point, the softmax over the shape is the predicted saliency distribution ([`loss`]), and
//! [`Model::predict`] brings it back to every vertex. [`train`] fits one from meshes with
//! per-vertex targets; a [`Model`] is saved as safetensors.

pub mod dgcnn;
pub mod loss;
mod model;
pub mod net;
pub mod pointnet;
pub mod points;
mod train;

use std::path::PathBuf;

pub use model::Model;
pub use train::{train, Architecture, EpochRecord, Provenance, TrainParams, TrainingMesh};

/// What went wrong in training, prediction or a model file; each names what was wrong.
#[derive(Debug, thiserror::Error)]
pub enum LearnedError {
    #[error("no training meshes")]
    NoMeshes,
    #[error(
        "training mesh {mesh}: the target has {target} values but the mesh has {vertices} vertices"
    )]
    TargetLength {
        mesh: usize,
        target: usize,
        vertices: usize,
    },
    #[error("training mesh {mesh}: the target at vertex {vertex} is {value} (not finite)")]
    NonFiniteTarget {
        mesh: usize,
        vertex: usize,
        value: f32,
    },
    /// `which` is "training mesh 3" or "the mesh to predict".
    #[error("{which}: {reason}")]
    BadMesh { which: String, reason: String },
    #[error("bad training parameters: {0}")]
    Params(String),
    #[error("training diverged: the loss is {loss} at epoch {epoch}")]
    Diverged { epoch: usize, loss: f64 },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: not a meshgaze model file: {reason}", path.display())]
    Format { path: PathBuf, reason: String },
    #[error("tensor computation failed: {0}")]
    Candle(#[from] candle_core::Error),
}

/// Stream purposes under the training seed (`meshgaze_core::seed::stream(&[seed, purpose, ..])`).
pub(crate) mod purpose {
    pub const INIT: u64 = u64::from_le_bytes(*b"lrn-init");
    pub const SHUFFLE: u64 = u64::from_le_bytes(*b"lrn-shuf");
    pub const SAMPLE: u64 = u64::from_le_bytes(*b"lrn-samp");
    pub const AUGMENT: u64 = u64::from_le_bytes(*b"lrn-augm");
    pub const PREDICT: u64 = u64::from_le_bytes(*b"lrn-pred");
}

#[cfg(test)]
pub(crate) mod fixtures {
    use meshgaze_mesh::{procedural, Mesh};

    /// A 40 x 40 grid plane with a bump at (-0.2, 0.15) and a Gaussian blob of saliency at
    /// (0.2, -0.1) (sigma 0.15): smooth, non-trivial, and not symmetric.
    pub fn bumped_plane_with_blob() -> (Mesh, Vec<f32>) {
        let mut m = procedural::grid_plane(1.0, 40);
        for p in &mut m.positions {
            let d2 = (p.x + 0.2).powi(2) + (p.y - 0.15).powi(2);
            p.z = 0.1 * (-d2 / (2.0 * 0.1f32.powi(2))).exp();
        }
        let target = m
            .positions
            .iter()
            .map(|p| {
                let d2 = (p.x - 0.2).powi(2) + (p.y + 0.1).powi(2);
                (-d2 / (2.0 * 0.15f32.powi(2))).exp()
            })
            .collect();
        (m, target)
    }

    /// Pearson correlation of two maps.
    pub fn cc(a: &[f32], b: &[f32]) -> f64 {
        let n = a.len() as f64;
        let ma = a.iter().map(|&v| v as f64).sum::<f64>() / n;
        let mb = b.iter().map(|&v| v as f64).sum::<f64>() / n;
        let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
        for (&x, &y) in a.iter().zip(b) {
            let (x, y) = (x as f64 - ma, y as f64 - mb);
            sab += x * y;
            saa += x * x;
            sbb += y * y;
        }
        sab / (saa * sbb).sqrt()
    }
}
