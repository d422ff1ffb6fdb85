//! Location-based metrics: they score the prediction at fixated locations (vertices or faces,
//! given by index) against other locations (NSS, AUC-Judd, AUC-Borji, shuffled AUC), and the
//! rule that derives fixated locations from a ground-truth map when none are recorded.

use serde::{Deserialize, Serialize};

use crate::core::{self, gather, select_indices, stream, Bins, Purpose, Stats};
use crate::MetricsError;

/// `pred` checked and non-constant, with `fixations` checked, sorted and without duplicates
/// (a fixation map is binary in the MIT code: a location fixated twice counts once).
fn pred_and_fixations<T: Copy + Into<f64>>(
    pred: &[T],
    fixations: &[u32],
) -> Result<(Vec<f64>, Stats, Vec<u32>), MetricsError> {
    let mut p = Vec::new();
    let sp = gather("pred", pred, None, &mut p)?;
    sp.non_constant("pred")?;
    let mut fix = Vec::new();
    select_indices(
        "fixations",
        fixations,
        p.len(),
        None,
        p.len(),
        true,
        &mut Vec::new(),
        &mut fix,
    )?;
    if fix.is_empty() {
        return Err(MetricsError::NoFixations {
            detail: String::new(),
        });
    }
    Ok((p, sp, fix))
}

/// Normalized Scanpath Saliency, as the MIT benchmark's `NSS.m`: the mean of the z-scored
/// prediction at the fixated locations,
///
/// `NSS = (1 / |F|) sum_{i in F} (pred_i - mean(pred)) / std(pred)`,
///
/// with the sample standard deviation (divisor N - 1, MATLAB's `std`). 0 is chance; higher is
/// better. Invariant to positive affine transforms of the prediction. `fixations` are indices;
/// duplicates count once.
///
/// Errors: empty, non-finite or constant prediction, no fixations, an index out of range.
pub fn nss<T: Copy + Into<f64>>(pred: &[T], fixations: &[u32]) -> Result<f64, MetricsError> {
    let (p, sp, fix) = pred_and_fixations(pred, fixations)?;
    Ok(core::nss(&p, &sp, &fix))
}

/// AUC-Judd, as the MIT benchmark's `AUC_Judd.m` without its jitter (deterministic): the
/// prediction is min-max normalized; the thresholds are its values at the F fixated locations,
/// from high to low; at the i-th threshold `t_i`
///
/// `TP_i = i / F`, `FP_i = (#{j : pred_j >= t_i} - i) / (N - F)`,
///
/// and the score is the trapezoidal area under (0, 0), (FP_1, TP_1), ..., (FP_F, TP_F), (1, 1).
/// 0.5 is chance, 1 is perfect. Ties between a fixated value and other values are counted as
/// the MIT code counts them; [`crate::evaluate`] adds the MIT jitter (seeded) by default, which
/// breaks ties at random (see [`crate::MetricsParams::judd_jitter`]).
///
/// Errors: empty, non-finite or constant prediction, no fixations, every location fixated, an
/// index out of range.
pub fn auc_judd<T: Copy + Into<f64>>(pred: &[T], fixations: &[u32]) -> Result<f64, MetricsError> {
    let (p, sp, fix) = pred_and_fixations(pred, fixations)?;
    if fix.len() >= p.len() {
        return Err(MetricsError::AllFixated { len: p.len() });
    }
    let mut s = Vec::new();
    core::normalized(&p, &sp, &mut s);
    Ok(core::judd(&s, &fix, &mut Vec::new(), &mut Vec::new()))
}

/// The thresholded ROC area shared by AUC-Borji and the shuffled AUC, deterministic: the
/// prediction is min-max normalized over the whole map to `S` in [0, 1]; for the thresholds
/// `t_k = k * step`, `k = K, ..., 1, 0`, with `K` the largest `k` such that `k * step <=
/// max(S at positives and negatives)`,
///
/// `TP_k = #{i in positives : S_i >= t_k} / |positives|`,
/// `FP_k = #{i in negatives : S_i >= t_k} / |negatives|`,
///
/// and the score is the trapezoidal area under (0, 0), the points from `k = K` down to 0, and
/// (1, 1), as one split of `AUC_Borji.m` / `AUC_shuffled.m`. Both index lists are taken as
/// given: a repeated index counts as many times as it appears.
///
/// Errors: empty, non-finite or constant prediction, empty positives or negatives, an index
/// out of range, `step` outside `[1e-4, 1]`.
pub fn auc_with_negatives<T: Copy + Into<f64>>(
    pred: &[T],
    positives: &[u32],
    negatives: &[u32],
    step: f64,
) -> Result<f64, MetricsError> {
    crate::MetricsParams::check_step(step)?;
    let mut p = Vec::new();
    let sp = gather("pred", pred, None, &mut p)?;
    sp.non_constant("pred")?;
    let n = p.len();
    let (mut pos, mut neg) = (Vec::new(), Vec::new());
    let mut mark = Vec::new();
    select_indices(
        "positives",
        positives,
        n,
        None,
        n,
        false,
        &mut mark,
        &mut pos,
    )?;
    select_indices(
        "negatives",
        negatives,
        n,
        None,
        n,
        false,
        &mut mark,
        &mut neg,
    )?;
    if pos.is_empty() {
        return Err(MetricsError::NoFixations {
            detail: " (positives is empty)".into(),
        });
    }
    if neg.is_empty() {
        return Err(MetricsError::NoNegatives {
            detail: " (negatives is empty)".into(),
        });
    }
    let mut s = Vec::new();
    core::normalized(&p, &sp, &mut s);
    let mut bins = Bins::default();
    bins.fill(&s, &pos, step);
    for &i in &neg {
        bins.neg[bins.of[i as usize] as usize] += 1;
    }
    Ok(core::roc_area(&bins.pos, &bins.neg, pos.len(), neg.len()))
}

/// AUC-Borji, as the MIT benchmark's `AUC_Borji.m`: for each of `splits` splits, as many
/// negatives as fixated locations are drawn uniformly, with replacement, from all locations,
/// and [`auc_with_negatives`] is taken with the fixated locations as positives; the score is
/// the mean over splits. Seeded; equal to [`crate::Scores::auc_borji`] of [`crate::evaluate`]
/// under the same seed, splits and step. Fixations are a set (duplicates count once).
///
/// Errors: as [`auc_with_negatives`], plus `splits` = 0.
pub fn auc_borji<T: Copy + Into<f64>>(
    pred: &[T],
    fixations: &[u32],
    splits: usize,
    step: f64,
    seed: u64,
) -> Result<f64, MetricsError> {
    crate::MetricsParams::check_step(step)?;
    crate::MetricsParams::check_splits(splits)?;
    let (p, sp, fix) = pred_and_fixations(pred, fixations)?;
    let mut s = Vec::new();
    core::normalized(&p, &sp, &mut s);
    let mut bins = Bins::default();
    bins.fill(&s, &fix, step);
    Ok(bins.borji(fix.len(), splits, &mut stream(seed, Purpose::Borji)))
}

/// Shuffled AUC (sAUC), as the MIT benchmark's `AUC_shuffled.m`: the negatives are locations
/// fixated on *other* stimuli (here: other meshes' fixations snapped to this mesh, see
/// [`crate::shuffled_negatives`]), which discounts a centre or any other dataset-wide bias.
/// For each of `splits` splits, `min(F, |negatives|)` of them are drawn without replacement
/// and [`auc_with_negatives`] is taken with the F fixated locations as positives; the score is
/// the mean over splits. Negatives are a set, like the MIT code's binary map of other
/// fixations: duplicates count once. Seeded; equal to [`crate::Scores::sauc`] of
/// [`crate::evaluate`] under the same seed, splits and step.
///
/// Errors: as [`auc_with_negatives`], plus `splits` = 0.
pub fn auc_shuffled<T: Copy + Into<f64>>(
    pred: &[T],
    fixations: &[u32],
    negatives: &[u32],
    splits: usize,
    step: f64,
    seed: u64,
) -> Result<f64, MetricsError> {
    crate::MetricsParams::check_step(step)?;
    crate::MetricsParams::check_splits(splits)?;
    let (p, sp, fix) = pred_and_fixations(pred, fixations)?;
    let n = p.len();
    let mut neg = Vec::new();
    select_indices(
        "negatives",
        negatives,
        n,
        None,
        n,
        true,
        &mut Vec::new(),
        &mut neg,
    )?;
    if neg.is_empty() {
        return Err(MetricsError::NoNegatives {
            detail: " (negatives is empty)".into(),
        });
    }
    let mut s = Vec::new();
    core::normalized(&p, &sp, &mut s);
    let mut bins = Bins::default();
    bins.fill(&s, &fix, step);
    Ok(bins.shuffled(
        fix.len(),
        &mut neg,
        splits,
        &mut stream(seed, Purpose::Shuffled),
    ))
}

/// The share of locations taken as fixated by [`derive_fixations`] when the truth is not a
/// sparse fixation map: the top 10% by value.
pub const DERIVED_TOP_FRACTION: f64 = 0.1;

/// How [`derive_fixations`] chose the fixated locations, recorded in every report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rule", rename_all = "snake_case")]
pub enum FixationRule {
    /// The truth is sparse (fewer than half of the locations are non-zero, as a raw
    /// fixation-time or hit-count map): every location with a value > 0 is fixated.
    NonZero,
    /// The truth is dense (a diffused map): the `fraction` of locations with the highest
    /// values, ties broken by the lower index, at least one.
    TopFraction { fraction: f64 },
}

/// Fixated locations derived from a ground-truth map, and the rule used.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DerivedFixations {
    /// Indices into the map (not into the mask), sorted.
    pub indices: Vec<u32>,
    pub rule: FixationRule,
}

/// Fixated locations from a ground-truth map, for when no fixations were recorded: among the
/// locations inside `mask` (all when `None`), if at least one but fewer than half have a
/// positive value, those ([`FixationRule::NonZero`]); otherwise the top
/// [`DERIVED_TOP_FRACTION`] by value, `ceil(0.1 M)` of the M locations
/// ([`FixationRule::TopFraction`]).
///
/// Errors: empty or non-finite truth, a mask of another length or selecting nothing, a
/// constant truth (no location stands out).
pub fn derive_fixations<T: Copy + Into<f64>>(
    truth: &[T],
    mask: Option<&[bool]>,
) -> Result<DerivedFixations, MetricsError> {
    if let Some(m) = mask {
        core::same_len("mask", truth.len(), m.len())?;
    }
    let mut t = Vec::new();
    let st = gather("truth", truth, mask, &mut t)?;
    let inside = |i: usize| mask.is_none_or(|m| m[i]);
    let m = t.len();
    let nonzero = t.iter().filter(|&&v| v > 0.0).count();
    if nonzero > 0 && 2 * nonzero < m {
        let indices = (0..truth.len())
            .filter(|&i| inside(i) && truth[i].into() > 0.0)
            .map(|i| i as u32)
            .collect();
        return Ok(DerivedFixations {
            indices,
            rule: FixationRule::NonZero,
        });
    }
    st.non_constant("truth")?;
    let k = ((DERIVED_TOP_FRACTION * m as f64).ceil() as usize).clamp(1, m);
    let mut order: Vec<(f64, u32)> = (0..truth.len())
        .filter(|&i| inside(i))
        .map(|i| (truth[i].into(), i as u32))
        .collect();
    let by_value_then_index =
        |a: &(f64, u32), b: &(f64, u32)| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1));
    if k < order.len() {
        order.select_nth_unstable_by(k - 1, by_value_then_index);
    }
    let mut indices: Vec<u32> = order[..k].iter().map(|&(_, i)| i).collect();
    indices.sort_unstable();
    Ok(DerivedFixations {
        indices,
        rule: FixationRule::TopFraction {
            fraction: DERIVED_TOP_FRACTION,
        },
    })
}
