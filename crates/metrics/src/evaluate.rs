//! One entry point for every metric: [`evaluate`] (or [`Evaluator::evaluate`], which keeps its
//! buffers between calls), with one parameter struct and one score struct.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::core::{self, gather, same_len, select_indices, stream, Bins, Purpose};
use crate::MetricsError;

/// MATLAB's `eps` (2^-52 = 2.2204e-16), the regularizer of the MIT benchmark's KL.
pub const MATLAB_EPS: f64 = f64::EPSILON;

/// Size of the AUC-Judd jitter, as the MIT code's `rand / 10000000` (here on the min-max
/// normalized prediction).
pub const JUDD_JITTER: f64 = 1e-7;

/// The parameters of every metric. The defaults are the MIT benchmark's: 100 splits, a
/// threshold step of 0.1, eps = 2.2204e-16, and AUC-Judd's jitter on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MetricsParams {
    /// Random splits of negatives averaged by AUC-Borji and the shuffled AUC.
    pub splits: usize,
    /// Threshold step of AUC-Borji and the shuffled AUC, on the min-max normalized prediction.
    pub step: f64,
    /// The regularizer of KL.
    pub eps: f64,
    /// Seed of the random draws (AUC-Judd jitter, AUC-Borji and shuffled-AUC negatives); each
    /// metric has its own stream, so the same seed gives the same scores.
    pub seed: u64,
    /// Add `U(0, 1) * 1e-7` to the min-max normalized prediction before AUC-Judd, as the MIT
    /// code does by default, so that tied values (a plateau of zeros, say) are ranked at
    /// random instead of making the ROC curve run backwards. Off, AUC-Judd equals
    /// [`crate::auc_judd`].
    pub judd_jitter: bool,
}

impl Default for MetricsParams {
    fn default() -> Self {
        MetricsParams {
            splits: 100,
            step: 0.1,
            eps: MATLAB_EPS,
            seed: 0,
            judd_jitter: true,
        }
    }
}

impl MetricsParams {
    pub(crate) fn check_step(step: f64) -> Result<(), MetricsError> {
        if step.is_finite() && (1e-4..=1.0).contains(&step) {
            Ok(())
        } else {
            Err(MetricsError::InvalidParam {
                name: "step",
                value: step.to_string(),
                message: "the threshold step must be in [1e-4, 1]",
            })
        }
    }

    pub(crate) fn check_splits(splits: usize) -> Result<(), MetricsError> {
        if splits > 0 {
            Ok(())
        } else {
            Err(MetricsError::InvalidParam {
                name: "splits",
                value: splits.to_string(),
                message: "at least one split is needed",
            })
        }
    }

    /// Errors on a parameter outside its range: `splits` = 0, `step` outside `[1e-4, 1]`,
    /// `eps` negative or not finite.
    pub fn check(&self) -> Result<(), MetricsError> {
        Self::check_splits(self.splits)?;
        Self::check_step(self.step)?;
        if !(self.eps.is_finite() && self.eps >= 0.0) {
            return Err(MetricsError::InvalidParam {
                name: "eps",
                value: self.eps.to_string(),
                message: "eps must be finite and non-negative",
            });
        }
        Ok(())
    }
}

/// Where the shuffled AUC took its negatives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SaucVariant {
    /// From the given negatives (other meshes' fixations snapped to this mesh): the shuffled
    /// AUC proper.
    Shuffled,
    /// No negatives were given: uniformly from all locations, so `sauc` is AUC-Borji.
    Borji,
}

/// Every metric of one prediction against one ground truth, and what it was computed on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    /// Pearson's correlation ([`crate::cc`]), in [-1, 1]; higher is better.
    pub cc: f64,
    /// KL(truth || pred) ([`crate::kl`]), >= 0; lower is better.
    pub kl: f64,
    /// Histogram intersection ([`crate::sim`]), in [0, 1]; higher is better.
    pub sim: f64,
    /// Mean squared error of the min-max normalized maps ([`crate::se`]), in [0, 1]; lower is
    /// better.
    pub se: f64,
    /// Normalized scanpath saliency ([`crate::nss`]); 0 is chance, higher is better.
    pub nss: f64,
    /// AUC-Judd ([`crate::auc_judd`], with the jitter of [`MetricsParams::judd_jitter`]).
    pub auc_judd: f64,
    /// AUC-Borji ([`crate::auc_borji`]).
    pub auc_borji: f64,
    /// The shuffled AUC ([`crate::auc_shuffled`]), or AUC-Borji when no negatives were given:
    /// see `sauc_variant`.
    pub sauc: f64,
    pub sauc_variant: SaucVariant,
    /// Locations evaluated (inside the mask).
    pub evaluated: usize,
    /// Distinct fixated locations used (inside the mask).
    pub fixations: usize,
    /// Fixation indices given that fell outside the mask.
    pub fixations_outside_mask: usize,
    /// Distinct negative locations used by the shuffled AUC (0 for the Borji variant).
    pub negatives: usize,
    /// Negative indices given that fell outside the mask.
    pub negatives_outside_mask: usize,
}

impl Scores {
    /// The scores in one line for the terminal.
    pub fn describe(&self) -> String {
        format!(
            "CC {:.4}  KL {:.4}  SIM {:.4}  SE {:.4}  NSS {:.4}  AUC-Judd {:.4}  AUC-Borji {:.4}  \
             sAUC {:.4} ({:?})",
            self.cc,
            self.kl,
            self.sim,
            self.se,
            self.nss,
            self.auc_judd,
            self.auc_borji,
            self.sauc,
            self.sauc_variant
        )
    }
}

/// Evaluates predictions with reusable buffers: an evaluation allocates nothing once the
/// buffers have grown to the map size, which matters when a study scores thousands of maps.
/// One per thread.
#[derive(Debug, Clone, Default)]
pub struct Evaluator {
    params: MetricsParams,
    p: Vec<f64>,
    t: Vec<f64>,
    s: Vec<f64>,
    compact: Vec<u32>,
    mark: Vec<bool>,
    fix: Vec<u32>,
    neg: Vec<u32>,
    sth: Vec<f64>,
    counts: Vec<u64>,
    bins: Bins,
}

impl Evaluator {
    /// An evaluator with `params` (checked).
    pub fn new(params: MetricsParams) -> Result<Evaluator, MetricsError> {
        params.check()?;
        Ok(Evaluator {
            params,
            ..Default::default()
        })
    }

    pub fn params(&self) -> &MetricsParams {
        &self.params
    }

    /// Every metric of `pred` against `truth` (per vertex or per face, same length), as
    /// [`evaluate`].
    pub fn evaluate<T: Copy + Into<f64>>(
        &mut self,
        pred: &[T],
        truth: &[T],
        fixations: &[u32],
        negatives: Option<&[u32]>,
        mask: Option<&[bool]>,
    ) -> Result<Scores, MetricsError> {
        let n = pred.len();
        same_len("truth", n, truth.len())?;
        if let Some(m) = mask {
            same_len("mask", n, m.len())?;
        }
        let sp = gather("pred", pred, mask, &mut self.p)?;
        let st = gather("truth", truth, mask, &mut self.t)?;
        sp.non_constant("pred")?;
        st.non_constant("truth")?;
        sp.distribution("pred", "KL")?;
        st.distribution("truth", "KL")?;
        let m = self.p.len();
        let compact = match mask {
            Some(mk) => {
                self.compact.clear();
                let mut next = 0u32;
                self.compact.extend(mk.iter().map(|&inside| {
                    if inside {
                        next += 1;
                        next - 1
                    } else {
                        u32::MAX
                    }
                }));
                Some(&self.compact[..])
            }
            None => None,
        };
        let fixations_outside_mask = select_indices(
            "fixations",
            fixations,
            n,
            compact,
            m,
            true,
            &mut self.mark,
            &mut self.fix,
        )?;
        if self.fix.is_empty() {
            return Err(MetricsError::NoFixations {
                detail: if fixations.is_empty() {
                    String::new()
                } else {
                    format!(" inside the mask ({} given)", fixations.len())
                },
            });
        }
        if self.fix.len() >= m {
            return Err(MetricsError::AllFixated { len: m });
        }
        let negatives_outside_mask = match negatives {
            Some(given) => {
                if given.is_empty() {
                    return Err(MetricsError::NoNegatives {
                        detail: " (an empty list was given)".into(),
                    });
                }
                let outside = select_indices(
                    "negatives",
                    given,
                    n,
                    compact,
                    m,
                    true,
                    &mut self.mark,
                    &mut self.neg,
                )?;
                if self.neg.is_empty() {
                    return Err(MetricsError::NoNegatives {
                        detail: format!(" inside the mask ({} given)", given.len()),
                    });
                }
                outside
            }
            None => {
                self.neg.clear();
                0
            }
        };

        let (p, t) = (&self.p[..], &self.t[..]);
        let cc = core::pearson(p, t, &sp, &st).ok_or(MetricsError::Constant {
            what: "pred",
            value: sp.min,
        })?;
        let kl = core::kl(p, t, &sp, &st, self.params.eps);
        let sim = core::sim(p, t, &sp, &st);
        let se = core::se(p, t, &sp, &st);
        let nss = core::nss(p, &sp, &self.fix);

        core::normalized(p, &sp, &mut self.s);
        let step = self.params.step;
        self.bins.fill(&self.s, &self.fix, step);
        let splits = self.params.splits;
        let nf = self.fix.len();
        let auc_borji = self
            .bins
            .borji(nf, splits, &mut stream(self.params.seed, Purpose::Borji));
        let (sauc, sauc_variant) = if negatives.is_some() {
            let v = self.bins.shuffled(
                nf,
                &mut self.neg,
                splits,
                &mut stream(self.params.seed, Purpose::Shuffled),
            );
            (v, SaucVariant::Shuffled)
        } else {
            (auc_borji, SaucVariant::Borji)
        };
        if self.params.judd_jitter {
            let mut rng = stream(self.params.seed, Purpose::JuddJitter);
            for v in &mut self.s {
                *v += rng.random::<f64>() * JUDD_JITTER;
            }
        }
        let auc_judd = core::judd(&self.s, &self.fix, &mut self.sth, &mut self.counts);

        Ok(Scores {
            cc,
            kl,
            sim,
            se,
            nss,
            auc_judd,
            auc_borji,
            sauc,
            sauc_variant,
            evaluated: m,
            fixations: nf,
            fixations_outside_mask,
            negatives: self.neg.len(),
            negatives_outside_mask,
        })
    }
}

/// Every metric of `pred` against `truth`, maps of the same length (per vertex or per face).
///
/// - `fixations`: indices of the fixated locations (a set: duplicates count once), for NSS and
///   the AUCs; see [`crate::derive_fixations`] when only a map is at hand.
/// - `negatives`: for the shuffled AUC, indices of other meshes' fixated locations snapped to
///   this mesh ([`crate::shuffled_negatives`]), also a set. `None`: `sauc` is AUC-Borji and
///   [`Scores::sauc_variant`] says so.
/// - `mask`: only the locations where it is `true` are evaluated (e.g. those some ray could
///   reach); every normalization, sum, mean and random draw is over them alone, exactly as if
///   the maps held only those locations. Fixations and negatives outside it are dropped and
///   counted.
///
/// Errors ([`MetricsError`]), never a NaN: lengths differ; a map is empty, non-finite,
/// constant (CC, NSS, SIM, SE and the AUCs are undefined) or has negative values (KL reads
/// the maps as distributions); no fixations (inside the mask); every location fixated; an
/// index out of range; an empty mask; no negatives inside the mask when some were given; bad
/// parameters.
pub fn evaluate<T: Copy + Into<f64>>(
    pred: &[T],
    truth: &[T],
    fixations: &[u32],
    negatives: Option<&[u32]>,
    mask: Option<&[bool]>,
    params: &MetricsParams,
) -> Result<Scores, MetricsError> {
    Evaluator::new(params.clone())?.evaluate(pred, truth, fixations, negatives, mask)
}
