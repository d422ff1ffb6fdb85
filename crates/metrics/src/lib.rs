//! Metrics: the last stage of the pipeline, comparing a predicted saliency map with the ground
//! truth on the same mesh, per vertex or per face (every function just takes slices).
//!
//! The definitions are those of the MIT saliency benchmark (Bylinskii, Judd, Oliva, Torralba,
//! Durand, *What do different evaluation metrics tell us about saliency models?*, TPAMI 2019,
//! and its reference MATLAB code), so that scores on meshes read like the field's scores on
//! images:
//!
//! | metric | function | compares | best |
//! |---|---|---|---|
//! | CC, Pearson's correlation | [`cc`] | maps | 1 |
//! | KL(truth \|\| pred), eps = 2.2204e-16 | [`kl`] | maps | 0 |
//! | SIM, histogram intersection | [`sim`] | maps | 1 |
//! | SE, mean squared error of min-max normalized maps | [`se`] | maps | 0 |
//! | NSS, mean z-score at fixations | [`nss`] | prediction, fixations | high |
//! | AUC-Judd | [`auc_judd`] | prediction, fixations | 1 |
//! | AUC-Borji (uniform negatives) | [`auc_borji`] | prediction, fixations | 1 |
//! | shuffled AUC (other meshes' fixations) | [`auc_shuffled`] | prediction, fixations, negatives | 1 |
//!
//! [`evaluate`] computes all of them at once under one [`MetricsParams`], optionally restricted
//! to a mask (e.g. the locations some ray could reach), and returns [`Scores`]; an
//! [`Evaluator`] does the same with buffers kept between calls. Shuffled-AUC negatives come
//! from other meshes' fixations snapped to this mesh ([`shuffled_negatives`]); fixations can
//! be derived from a truth map by a recorded rule ([`derive_fixations`]). Random draws are
//! seeded. Degenerate inputs (constant maps, no fixations, NaN, ...) are [`MetricsError`]s,
//! never NaN scores. The formulas and conventions are collected in `docs/metrics.md`.
//!
//! ```
//! use meshgaze_metrics::{derive_fixations, evaluate, MetricsParams, SaucVariant};
//!
//! let truth = [0.0f32, 0.1, 0.9, 1.0, 0.2, 0.0, 0.0, 0.1, 0.0, 0.0];
//! let pred = [0.1f32, 0.2, 0.7, 0.8, 0.3, 0.1, 0.0, 0.2, 0.1, 0.0];
//! let fixations = derive_fixations(&truth, None)?.indices; // the top 10%: [3]
//! let other_meshes = [2u32, 3, 7, 8]; // snapped fixations of other meshes
//! let s = evaluate(&pred, &truth, &fixations, Some(&other_meshes), None, &MetricsParams::default())?;
//! assert!(s.cc > 0.9 && s.auc_judd > 0.9);
//! assert_eq!(s.sauc_variant, SaucVariant::Shuffled);
//! # Ok::<(), meshgaze_metrics::MetricsError>(())
//! ```

mod core;
mod error;
mod evaluate;
mod fixations;
mod maps;
mod negatives;

pub use error::MetricsError;
pub use evaluate::{
    evaluate, Evaluator, MetricsParams, SaucVariant, Scores, JUDD_JITTER, MATLAB_EPS,
};
pub use fixations::{
    auc_borji, auc_judd, auc_shuffled, auc_with_negatives, derive_fixations, nss, DerivedFixations,
    FixationRule, DERIVED_TOP_FRACTION,
};
pub use maps::{kl, se, sim};
pub use negatives::{shuffled_negatives, snap_to_nearest, ShuffledNegatives};

/// Pearson's linear correlation coefficient (CC) of two maps of equal length, as the MIT
/// benchmark's `CC.m`:
///
/// `CC = sum_i (a_i - mean a)(b_i - mean b) / sqrt(sum_i (a_i - mean a)^2 * sum_i (b_i - mean b)^2)`,
///
/// in [-1, 1], symmetric, invariant to positive affine transforms of either map. `None` when
/// the lengths differ, a map is empty or not finite, or either map is constant (CC is
/// undefined there).
pub fn cc<T: Copy + Into<f64>>(a: &[T], b: &[T]) -> Option<f64> {
    if a.len() != b.len() || a.is_empty() {
        return None;
    }
    let n = a.len() as f64;
    let ma = a.iter().map(|&x| x.into()).sum::<f64>() / n;
    let mb = b.iter().map(|&x| x.into()).sum::<f64>() / n;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (&x, &y) in a.iter().zip(b) {
        let (dx, dy) = (x.into() - ma, y.into() - mb);
        sab += dx * dy;
        saa += dx * dx;
        sbb += dy * dy;
    }
    // A NaN or infinity makes saa or sbb NaN, which fails the test too.
    (saa > 0.0 && sbb > 0.0 && sab.is_finite()).then(|| (sab / (saa * sbb).sqrt()).clamp(-1.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cc_by_hand() {
        assert!((cc(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]).unwrap() - 1.0).abs() < 1e-12);
        assert!((cc(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]).unwrap() + 1.0).abs() < 1e-12);
        // x = (1, 2, 3, 4), y = (1, 3, 2, 4): cov = 4, var_x = var_y = 5 -> 0.8.
        assert!((cc(&[1.0, 2.0, 3.0, 4.0], &[1.0, 3.0, 2.0, 4.0]).unwrap() - 0.8).abs() < 1e-12);
        assert_eq!(cc(&[1.0, 1.0], &[1.0, 2.0]), None);
        assert!((cc(&[1.0f64, 2.0], &[5.0f64, 7.0]).unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(cc(&[1.0f32], &[1.0, 2.0]), None);
        assert_eq!(cc(&[1.0, f64::NAN, 3.0], &[1.0, 2.0, 3.0]), None);
        assert_eq!(cc(&[1.0, f64::INFINITY, 3.0], &[1.0, 2.0, 3.0]), None);
        let empty: [f32; 0] = [];
        assert_eq!(cc(&empty, &empty), None);
    }
}
