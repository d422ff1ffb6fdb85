//! The saliency-field loss: the network's logits give the predicted distribution over the
//! shape's points, `p = softmax(z)`, compared with the sum-normalised target `t` by
//! `KL(t || p) + (1 - CC(p, t))`, the usual pairing in saliency prediction (Bylinskii et al.
//! 2019; Kümmerer et al. 2016 for KL), scale-free and positive.

use candle_core::{Result, Tensor};

/// Added to every target value (relative to the largest) before normalising, so that `ln t`
/// is finite and an all-zero target is uniform.
pub const TARGET_EPS: f64 = 1e-6;

/// `t = (max(v, 0) + eps) / sum`, eps = `TARGET_EPS` times the largest value (or 1).
pub fn target_distribution(values: &[f64]) -> Vec<f64> {
    let top = values.iter().fold(0.0f64, |m, &v| m.max(v));
    let eps = TARGET_EPS * if top > 0.0 { top } else { 1.0 };
    let shifted: Vec<f64> = values.iter().map(|&v| v.max(0.0) + eps).collect();
    let sum: f64 = shifted.iter().sum();
    shifted.into_iter().map(|v| v / sum).collect()
}

/// `ln softmax(z)` over the points (the maximum is subtracted first, as a constant).
pub fn log_softmax(logits: &Tensor) -> Result<Tensor> {
    let z = logits.broadcast_sub(&logits.max_keepdim(0)?.detach())?;
    z.broadcast_sub(&z.exp()?.sum_keepdim(0)?.log()?)
}

/// `KL(t || p) + 1 - CC(p, t)` for `logits` (n) and a target distribution `t` (n, sums to 1),
/// of the dtype of `logits`. CC is computed on `n p` and `n t` (mean 1) so its epsilon is
/// scale-free.
pub fn saliency_loss(logits: &Tensor, t: &Tensor) -> Result<Tensor> {
    let t = t.to_dtype(logits.dtype())?;
    let n = logits.dim(0)? as f64;
    let logp = log_softmax(logits)?;
    let kl = (&t * (t.log()? - &logp)?)?.sum_all()?;
    let pc = logp.exp()?.affine(n, -1.0)?;
    let pc = pc.broadcast_sub(&pc.mean_all()?)?;
    let tc = t.affine(n, -1.0)?;
    let tc = tc.broadcast_sub(&tc.mean_all()?)?;
    let cov = (&pc * &tc)?.sum_all()?;
    let var = (pc.sqr()?.sum_all()? * tc.sqr()?.sum_all()?)?;
    let cc = (cov / (var + 1e-12)?.sqrt()?)?;
    kl - cc.affine(1.0, -1.0)?
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    fn loss_of(z: &[f64], t: &[f64]) -> f64 {
        let z = Tensor::new(z, &Device::Cpu).unwrap();
        let t = Tensor::new(target_distribution(t).as_slice(), &Device::Cpu).unwrap();
        saliency_loss(&z, &t).unwrap().to_scalar::<f64>().unwrap()
    }

    #[test]
    fn the_loss_is_zero_at_the_target_and_grows_away_from_it() {
        let t = [0.1, 0.5, 1.0, 0.2];
        let z: Vec<f64> = target_distribution(&t)
            .iter()
            .map(|v| v.ln() + 3.0)
            .collect();
        assert!(loss_of(&z, &t).abs() < 1e-9, "{}", loss_of(&z, &t));
        let flat = loss_of(&[0.0; 4], &t);
        let inverted = loss_of(&[2.0, 0.0, -1.0, 1.0], &t);
        assert!(flat > 0.5 && inverted > flat + 0.5, "{flat} {inverted}");
    }

    #[test]
    fn targets_are_distributions_even_when_zero_or_negative() {
        let t = target_distribution(&[0.0, 0.0, 0.0]);
        assert!(t.iter().all(|&v| (v - 1.0 / 3.0).abs() < 1e-12));
        let t = target_distribution(&[-1.0, 2.0]);
        assert!((t.iter().sum::<f64>() - 1.0).abs() < 1e-12 && t[0] > 0.0 && t[0] < 1e-6);
    }
}
