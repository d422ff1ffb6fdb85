//! PointNet (Qi et al. 2017) part-segmentation network as a per-point saliency regressor: a
//! shared MLP 6-64-64 (local feature), 64-128-1024 and a max-pool over the points (global
//! feature), then the head 512-256-128-1 over [local, global]. The input and feature
//! transforms (T-Nets) are left out, as augmentation covers rotation about the up axis.

use candle_core::{Result, Tensor};

use super::net::{push_linear, push_seg_head, scaled, ParamSpec, Weights};

/// Widths of the shared MLP (`feat.0` to `feat.4`) before the width multiplier; the local
/// feature is the output of `feat.1`.
const FEAT: [usize; 5] = [64, 64, 64, 128, 1024];

pub fn specs(width: f32) -> Vec<ParamSpec> {
    let mut s = Vec::new();
    let mut cin = super::points::FEATURES;
    for (i, &c) in FEAT.iter().enumerate() {
        let c = scaled(c, width);
        push_linear(&mut s, &format!("feat.{i}"), cin, c, cin, true);
        cin = c;
    }
    push_seg_head(&mut s, scaled(FEAT[1], width), cin, width);
    s
}

/// One logit per point for `x` (n, 6).
pub fn forward(w: &Weights, x: &Tensor) -> Result<Tensor> {
    let mut h = x.clone();
    let mut local = None;
    for i in 0..FEAT.len() {
        h = w.linear(&format!("feat.{i}"), &h)?.relu()?;
        if i == 1 {
            local = Some(h.clone());
        }
    }
    let local = local.unwrap_or_else(|| h.clone());
    w.seg_head(&local, &h.max_keepdim(0)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learned::net::{init, Net};
    use crate::learned::Architecture;
    use candle_core::{DType, Device};

    /// Logits follow the points: permuting the input permutes the output (a set function).
    #[test]
    fn logits_are_per_point_and_permutation_equivariant() {
        let host = init(&specs(0.25), 1);
        let weights = Weights::from_host(&host, DType::F32).unwrap();
        let net = Net {
            arch: Architecture::PointNet,
            k: 20,
            weights,
        };
        let x: Vec<f32> = (0..60)
            .map(|i| ((i * 37 % 17) as f32 / 17.0) - 0.5)
            .collect();
        let mut perm = x.clone();
        perm[..6].copy_from_slice(&x[54..]);
        perm[54..].copy_from_slice(&x[..6]);
        let run = |v: Vec<f32>| {
            let t = Tensor::from_vec(v, (10, 6), &Device::Cpu).unwrap();
            net.forward(&t).unwrap().to_vec1::<f32>().unwrap()
        };
        let (a, b) = (run(x), run(perm));
        assert_eq!(a.len(), 10);
        assert!((a[0] - b[9]).abs() < 1e-5 && (a[9] - b[0]).abs() < 1e-5);
        assert!((a[3] - b[3]).abs() < 1e-5);
        assert!(a.iter().any(|&v| (v - a[0]).abs() > 1e-4), "not constant");
    }
}
