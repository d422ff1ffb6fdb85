//! The study's use of the metrics crate: scores of a map against the truth, the fixated
//! vertices of a raw field, and shuffled-AUC negatives from other meshes.

use glam::Vec3;
pub use meshgaze_metrics::Scores;
use meshgaze_metrics::{
    derive_fixations, shuffled_negatives, FixationRule, MetricsParams, ShuffledNegatives,
};

use crate::StudyError;

/// Every metric of `pred` against `truth` (per vertex), with `fixated` as positives and
/// `negatives` for the shuffled AUC (AUC-Borji when `None`).
pub fn evaluate(
    pred: &[f32],
    truth: &[f32],
    fixated: &[u32],
    negatives: Option<&[u32]>,
    params: &MetricsParams,
) -> Result<Scores, StudyError> {
    Ok(meshgaze_metrics::evaluate(
        pred, truth, fixated, negatives, None, params,
    )?)
}

/// KL(truth || pred) with regularizer `eps`; `None` where undefined (a zero map).
pub fn kl(truth: &[f32], pred: &[f32], eps: f64) -> Option<f64> {
    meshgaze_metrics::kl(pred, truth, eps).ok()
}

/// The fixated vertices of a raw field and the rule that picked them (the non-zero vertices
/// of a sparse fixation map, else the top 10%).
pub fn fixated(raw: &[f32]) -> Result<(Vec<u32>, String), StudyError> {
    let d = derive_fixations(raw, None)?;
    let rule = match d.rule {
        FixationRule::NonZero => "non-zero vertices".to_string(),
        FixationRule::TopFraction { fraction } => format!("top {}% of vertices", 100.0 * fraction),
    };
    Ok((d.indices, rule))
}

/// Other meshes' fixated points (normalized frames) snapped to the nearest of `sites` (this
/// mesh's normalized vertices), as a sorted set of vertex indices.
pub fn snap(sites: &[Vec3], points: &[Vec3]) -> Result<ShuffledNegatives, StudyError> {
    let to = |v: &[Vec3]| v.iter().map(|p| p.to_array()).collect::<Vec<[f32; 3]>>();
    Ok(shuffled_negatives(&to(sites), &to(points))?)
}

/// A metric of `scores` by name, as the tables list them.
pub fn get(scores: &Scores, name: &str) -> Option<f64> {
    let v = match name {
        "cc" => scores.cc,
        "kl" => scores.kl,
        "sim" => scores.sim,
        "se" => scores.se,
        "nss" => scores.nss,
        "auc_judd" => scores.auc_judd,
        "auc_borji" => scores.auc_borji,
        "sauc" => scores.sauc,
        _ => return None,
    };
    v.is_finite().then_some(v)
}
