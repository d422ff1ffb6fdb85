//! The kernels shared by the one-metric functions and [`crate::Evaluator`]: they work on maps
//! already copied to `f64` and checked, with their summary statistics, so that one evaluation
//! reads every map a handful of times and allocates nothing once its buffers have grown.

use meshgaze_core::seed::StreamRng;
use rand::Rng;

use crate::MetricsError;

/// Sum, extremes and size of a checked map (finite, non-empty).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Stats {
    pub n: usize,
    pub sum: f64,
    pub min: f64,
    pub max: f64,
    /// Index (in the caller's indexing, before any mask) of the first minimum.
    pub argmin: usize,
}

impl Stats {
    pub fn mean(&self) -> f64 {
        self.sum / self.n as f64
    }

    pub fn range(&self) -> f64 {
        self.max - self.min
    }

    /// Errors when the map is constant (min-max normalization and z-scores undefined).
    pub fn non_constant(&self, what: &'static str) -> Result<(), MetricsError> {
        if self.range() > 0.0 {
            Ok(())
        } else {
            Err(MetricsError::Constant {
                what,
                value: self.min,
            })
        }
    }

    /// Errors when a value is negative or everything is zero (KL reads maps as distributions).
    pub fn distribution(
        &self,
        what: &'static str,
        metric: &'static str,
    ) -> Result<(), MetricsError> {
        if self.min < 0.0 {
            return Err(MetricsError::Negative {
                what,
                index: self.argmin,
                value: self.min,
                metric,
            });
        }
        if self.sum <= 0.0 {
            return Err(MetricsError::AllZero { what, metric });
        }
        Ok(())
    }
}

/// Copies `x` (restricted to `mask` when given) into `out` as `f64`, checking that it is finite
/// and that something is left. Indices in errors are those of `x`.
pub(crate) fn gather<T: Copy + Into<f64>>(
    what: &'static str,
    x: &[T],
    mask: Option<&[bool]>,
    out: &mut Vec<f64>,
) -> Result<Stats, MetricsError> {
    out.clear();
    if x.is_empty() {
        return Err(MetricsError::Empty { what });
    }
    let mut st = Stats {
        n: 0,
        sum: 0.0,
        min: f64::INFINITY,
        max: f64::NEG_INFINITY,
        argmin: 0,
    };
    for (i, &v) in x.iter().enumerate() {
        if let Some(m) = mask {
            if !m[i] {
                continue;
            }
        }
        let v: f64 = v.into();
        if !v.is_finite() {
            return Err(MetricsError::NonFinite {
                what,
                index: i,
                value: v,
            });
        }
        out.push(v);
        st.sum += v;
        if v < st.min {
            st.min = v;
            st.argmin = i;
        }
        st.max = st.max.max(v);
    }
    st.n = out.len();
    if st.n == 0 {
        return Err(MetricsError::EmptyMask);
    }
    Ok(st)
}

/// Checks that two parallel inputs have the same length.
pub(crate) fn same_len(
    what: &'static str,
    expected: usize,
    got: usize,
) -> Result<(), MetricsError> {
    if expected == got {
        Ok(())
    } else {
        Err(MetricsError::LengthMismatch {
            what,
            expected,
            got,
        })
    }
}

/// Pearson's r from deviations about the means; `None` when a map has zero variance.
pub(crate) fn pearson(p: &[f64], t: &[f64], sp: &Stats, st: &Stats) -> Option<f64> {
    let (mp, mt) = (sp.mean(), st.mean());
    let (mut spt, mut spp, mut stt) = (0.0, 0.0, 0.0);
    for (&a, &b) in p.iter().zip(t) {
        let (da, db) = (a - mp, b - mt);
        spt += da * db;
        spp += da * da;
        stt += db * db;
    }
    (spp > 0.0 && stt > 0.0).then(|| (spt / (spp * stt).sqrt()).clamp(-1.0, 1.0))
}

/// `sum_i t_i log(eps + t_i / (p_i + eps))` of the sum-normalized maps (both sums positive).
pub(crate) fn kl(p: &[f64], t: &[f64], sp: &Stats, st: &Stats, eps: f64) -> f64 {
    let mut s = 0.0;
    for (&a, &b) in p.iter().zip(t) {
        let (q, r) = (a / sp.sum, b / st.sum);
        s += r * (eps + r / (q + eps)).ln();
    }
    s
}

#[inline]
fn minmax(v: f64, s: &Stats) -> f64 {
    (v - s.min) / s.range()
}

/// Histogram intersection of the min-max, then sum-normalized maps (both non-constant).
pub(crate) fn sim(p: &[f64], t: &[f64], sp: &Stats, st: &Stats) -> f64 {
    let (mut sa, mut sb) = (0.0, 0.0);
    for (&a, &b) in p.iter().zip(t) {
        sa += minmax(a, sp);
        sb += minmax(b, st);
    }
    let mut s = 0.0;
    for (&a, &b) in p.iter().zip(t) {
        s += (minmax(a, sp) / sa).min(minmax(b, st) / sb);
    }
    s
}

/// Mean squared difference of the min-max normalized maps (both non-constant).
pub(crate) fn se(p: &[f64], t: &[f64], sp: &Stats, st: &Stats) -> f64 {
    let mut s = 0.0;
    for (&a, &b) in p.iter().zip(t) {
        let d = minmax(a, sp) - minmax(b, st);
        s += d * d;
    }
    s / p.len() as f64
}

/// Mean z-score (sample standard deviation, as MATLAB's `std`) of `p` at `fix` (non-empty,
/// `p` non-constant).
pub(crate) fn nss(p: &[f64], sp: &Stats, fix: &[u32]) -> f64 {
    let mean = sp.mean();
    let var = p.iter().map(|&a| (a - mean) * (a - mean)).sum::<f64>() / (p.len() - 1) as f64;
    let sd = var.sqrt();
    fix.iter()
        .map(|&i| (p[i as usize] - mean) / sd)
        .sum::<f64>()
        / fix.len() as f64
}

/// `s` min-max normalized into `out` (non-constant).
pub(crate) fn normalized(s: &[f64], st: &Stats, out: &mut Vec<f64>) {
    out.clear();
    out.extend(s.iter().map(|&v| minmax(v, st)));
}

/// AUC-Judd on values `s` with fixated locations `fix` (unique, non-empty, fewer than `s`):
/// thresholds at the fixated values from high to low; at the i-th, TP = i / Nfix and FP =
/// (#{s >= threshold} - i) / (N - Nfix); trapezoids from (0, 0) through every point to (1, 1).
/// Ties are kept exactly as the MIT code treats them without its jitter.
pub(crate) fn judd(s: &[f64], fix: &[u32], sth: &mut Vec<f64>, counts: &mut Vec<u64>) -> f64 {
    let (nf, npix) = (fix.len(), s.len());
    sth.clear();
    sth.extend(fix.iter().map(|&i| s[i as usize]));
    sth.sort_unstable_by(|a, b| b.total_cmp(a));
    // counts[j]: values with exactly j thresholds above them; a value counts as "above" the
    // i-th threshold (1-based) when j <= i - 1.
    counts.clear();
    counts.resize(nf + 1, 0);
    for &v in s {
        counts[sth.partition_point(|&t| t > v)] += 1;
    }
    let (nf_f, neg_f) = (nf as f64, (npix - nf) as f64);
    let (mut x0, mut y0, mut area, mut above) = (0.0, 0.0, 0.0, 0u64);
    for i in 1..=nf {
        above += counts[i - 1];
        let y = i as f64 / nf_f;
        let x = (above - i as u64) as f64 / neg_f;
        area += (x - x0) * (y + y0) / 2.0;
        (x0, y0) = (x, y);
    }
    area + (1.0 - x0) * (1.0 + y0) / 2.0
}

/// The threshold bin of a min-max normalized value: the largest `k >= 0` with `k * step <= v`
/// (computed exactly as the comparison `v >= k * step`, so that it agrees with a loop over the
/// thresholds `0, step, 2 step, ...`).
#[inline]
pub(crate) fn bin(v: f64, step: f64) -> usize {
    // `as` truncates, which is floor for v >= 0 (and saturates at 0 below).
    let mut k = (v / step) as usize;
    while ((k + 1) as f64) * step <= v {
        k += 1;
    }
    while k > 0 && (k as f64) * step > v {
        k -= 1;
    }
    k
}

/// The ROC area from per-bin counts: thresholds `k * step` from the highest bin down to 0,
/// TP = #{positives >= threshold} / np, FP = #{negatives >= threshold} / nn, trapezoids from
/// (0, 0) to (1, 1). Bins above every value give the point (0, 0) again and add nothing, so
/// this equals the MIT sweep that stops at the largest value of the split.
pub(crate) fn roc_area(pos: &[u32], neg: &[u32], np: usize, nn: usize) -> f64 {
    let (np_f, nn_f) = (np as f64, nn as f64);
    let (mut cp, mut cn) = (0u64, 0u64);
    let (mut x0, mut y0, mut area) = (0.0, 0.0, 0.0);
    for k in (0..pos.len()).rev() {
        cp += pos[k] as u64;
        cn += neg[k] as u64;
        let (x, y) = (cn as f64 / nn_f, cp as f64 / np_f);
        area += (x - x0) * (y + y0) / 2.0;
        (x0, y0) = (x, y);
    }
    area + (1.0 - x0) * (1.0 + y0) / 2.0
}

/// Scratch for the thresholded AUCs: bins of every location and the two histograms.
#[derive(Debug, Clone, Default)]
pub(crate) struct Bins {
    pub of: Vec<u16>,
    pub pos: Vec<u32>,
    pub neg: Vec<u32>,
}

impl Bins {
    /// Bins every value of the normalized map `s`, and the positives `fix`.
    pub fn fill(&mut self, s: &[f64], fix: &[u32], step: f64) {
        let nbins = bin(1.0, step) + 1;
        self.of.clear();
        self.of
            .extend(s.iter().map(|&v| bin(v, step).min(nbins - 1) as u16));
        self.pos.clear();
        self.pos.resize(nbins, 0);
        for &i in fix {
            self.pos[self.of[i as usize] as usize] += 1;
        }
        self.neg.clear();
        self.neg.resize(nbins, 0);
    }

    fn clear_neg(&mut self) {
        self.neg.iter_mut().for_each(|c| *c = 0);
    }

    /// AUC-Borji: per split, `np` negatives drawn uniformly with replacement from all
    /// locations; the mean area over `splits`.
    pub fn borji(&mut self, np: usize, splits: usize, rng: &mut StreamRng) -> f64 {
        let n = self.of.len() as u32;
        let mut total = 0.0;
        for _ in 0..splits {
            self.clear_neg();
            for _ in 0..np {
                let r = rng.random_range(0..n);
                self.neg[self.of[r as usize] as usize] += 1;
            }
            total += roc_area(&self.pos, &self.neg, np, np);
        }
        total / splits as f64
    }

    /// Shuffled AUC: per split, `min(np, negatives)` locations drawn without replacement from
    /// `negatives` (a partial Fisher-Yates shuffle, as taking the head of MATLAB's `randperm`);
    /// the mean area over `splits`. `negatives` is permuted in place.
    pub fn shuffled(
        &mut self,
        np: usize,
        negatives: &mut [u32],
        splits: usize,
        rng: &mut StreamRng,
    ) -> f64 {
        let len = negatives.len();
        let take = np.min(len);
        let mut total = 0.0;
        for _ in 0..splits {
            self.clear_neg();
            for i in 0..take {
                let j = rng.random_range(i..len);
                negatives.swap(i, j);
                self.neg[self.of[negatives[i] as usize] as usize] += 1;
            }
            total += roc_area(&self.pos, &self.neg, np, take);
        }
        total / splits as f64
    }
}

/// Checks indices against a map of `len` values; with `compact` (the position of each index
/// inside the mask, `u32::MAX` outside; `m` positions in all) keeps those inside and maps
/// them. Sorted and without duplicates when `dedup`. Returns how many given indices fell
/// outside the mask.
#[allow(clippy::too_many_arguments)]
pub(crate) fn select_indices(
    what: &'static str,
    given: &[u32],
    len: usize,
    compact: Option<&[u32]>,
    m: usize,
    dedup: bool,
    mark: &mut Vec<bool>,
    out: &mut Vec<u32>,
) -> Result<usize, MetricsError> {
    out.clear();
    let mut outside = 0;
    for &i in given {
        if i as usize >= len {
            return Err(MetricsError::IndexOutOfRange {
                what,
                index: i as usize,
                len,
            });
        }
        match compact {
            Some(c) if c[i as usize] == u32::MAX => outside += 1,
            Some(c) => out.push(c[i as usize]),
            None => out.push(i),
        }
    }
    if dedup {
        if out.len() * 16 < m {
            out.sort_unstable();
            out.dedup();
        } else {
            mark.clear();
            mark.resize(m, false);
            for &i in out.iter() {
                mark[i as usize] = true;
            }
            out.clear();
            out.extend(
                mark.iter()
                    .enumerate()
                    .filter(|(_, &b)| b)
                    .map(|(i, _)| i as u32),
            );
        }
    }
    Ok(outside)
}

/// What a random stream is for: each metric has its own, so that one metric's draws never
/// depend on whether another ran.
#[derive(Clone, Copy)]
pub(crate) enum Purpose {
    JuddJitter = 1,
    Borji = 2,
    Shuffled = 3,
}

/// The random stream for `purpose` under `seed` ([`meshgaze_core::seed::stream`] of both).
pub(crate) fn stream(seed: u64, purpose: Purpose) -> StreamRng {
    meshgaze_core::seed::stream(&[seed, purpose as u64])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_agree_with_the_threshold_comparisons() {
        for step in [0.1, 0.05, 0.3, 1.0, 0.07] {
            let kmax = bin(1.0, step);
            assert!((kmax as f64) * step <= 1.0 && ((kmax + 1) as f64) * step > 1.0);
            for i in 0..=1000 {
                let v = i as f64 / 1000.0;
                let k = bin(v, step);
                for j in 0..=kmax + 1 {
                    assert_eq!(v >= (j as f64) * step, j <= k, "v {v} step {step} j {j}");
                }
            }
        }
        // In floating point 3 * 0.1 = 0.30000000000000004 and 7 * 0.1 = 0.7000000000000001,
        // so 0.3 and 0.7 fall below "their" thresholds, as in the loop they replace.
        assert_eq!(bin(0.3, 0.1), 2);
        assert_eq!(bin(0.7, 0.1), 6);
        assert_eq!(bin(0.5, 0.1), 5);
        assert_eq!(bin(1.0, 0.1), 10);
    }

    #[test]
    fn roc_area_of_perfect_and_useless_rankings() {
        // Positives all in the top bin, negatives all in the bottom one: area 1.
        assert_eq!(roc_area(&[0, 0, 3], &[2, 0, 0], 3, 2), 1.0);
        // Same distribution: the diagonal, area 1/2.
        assert!((roc_area(&[1, 1, 1], &[2, 2, 2], 3, 6) - 0.5).abs() < 1e-15);
    }

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let draw = |s, p| stream(s, p).random::<u64>();
        assert_eq!(draw(3, Purpose::Borji), draw(3, Purpose::Borji));
        assert_ne!(draw(3, Purpose::Borji), draw(4, Purpose::Borji));
        assert_ne!(draw(3, Purpose::Borji), draw(3, Purpose::Shuffled));
        assert_ne!(draw(3, Purpose::JuddJitter), draw(3, Purpose::Shuffled));
    }
}
