//! Distribution-based metrics: they compare the predicted map with the ground-truth map
//! location by location and never look at fixations (KL, SIM, SE; CC is in the crate root).

use crate::core::{self, gather, same_len, Stats};
use crate::MetricsError;

/// Both maps as checked `f64` copies with their statistics.
pub(crate) fn two_maps<T: Copy + Into<f64>>(
    pred: &[T],
    truth: &[T],
) -> Result<(Vec<f64>, Stats, Vec<f64>, Stats), MetricsError> {
    same_len("truth", pred.len(), truth.len())?;
    let (mut p, mut t) = (Vec::new(), Vec::new());
    let sp = gather("pred", pred, None, &mut p)?;
    let st = gather("truth", truth, None, &mut t)?;
    Ok((p, sp, t, st))
}

/// Kullback-Leibler divergence of the prediction from the truth, KL(truth || pred), as the MIT
/// benchmark's `KLdiv.m`: both maps are divided by their sums (P = pred / sum pred,
/// Q = truth / sum truth) and
///
/// `KL = sum_i Q_i * ln(eps + Q_i / (P_i + eps))`
///
/// with `eps` = MATLAB's `eps` = 2.2204e-16 ([`crate::MATLAB_EPS`]) in the benchmark. Lower is
/// better; 0 for identical maps. The eps terms keep it finite where the prediction is zero, at
/// a cost of about `ln(1 / eps)` = 36 per unit of truth mass there.
///
/// Errors: lengths differ, a map is empty or non-finite, a value is negative, or a map sums to
/// zero (not a distribution). A constant non-zero map is fine (the uniform distribution).
pub fn kl<T: Copy + Into<f64>>(pred: &[T], truth: &[T], eps: f64) -> Result<f64, MetricsError> {
    let (p, sp, t, st) = two_maps(pred, truth)?;
    sp.distribution("pred", "KL")?;
    st.distribution("truth", "KL")?;
    Ok(core::kl(&p, &t, &sp, &st, eps))
}

/// Similarity (histogram intersection), as the MIT benchmark's `similarity.m`: each map is
/// min-max normalized to [0, 1] (so that a constant offset earns nothing) and then divided by
/// its sum, and
///
/// `SIM = sum_i min(P_i, Q_i)`,
///
/// in [0, 1]: 1 for identical maps, 0 for maps with disjoint support.
///
/// Errors: lengths differ, a map is empty, non-finite or constant (its min-max normalization
/// is undefined; the MIT code returns NaN there).
pub fn sim<T: Copy + Into<f64>>(pred: &[T], truth: &[T]) -> Result<f64, MetricsError> {
    let (p, sp, t, st) = two_maps(pred, truth)?;
    sp.non_constant("pred")?;
    st.non_constant("truth")?;
    Ok(core::sim(&p, &t, &sp, &st))
}

/// Squared error (SE, the paper's MSE): the mean squared difference of the min-max normalized
/// maps,
///
/// `SE = (1 / N) sum_i (P_i - Q_i)^2`, with `P = (pred - min) / (max - min)`, same for `Q`,
///
/// in [0, 1]; 0 for maps equal up to a positive affine transform. Not part of the MIT
/// benchmark; normalized like SIM so that it does not depend on the maps' units.
///
/// Errors: lengths differ, a map is empty, non-finite or constant.
pub fn se<T: Copy + Into<f64>>(pred: &[T], truth: &[T]) -> Result<f64, MetricsError> {
    let (p, sp, t, st) = two_maps(pred, truth)?;
    sp.non_constant("pred")?;
    st.non_constant("truth")?;
    Ok(core::se(&p, &t, &sp, &st))
}
