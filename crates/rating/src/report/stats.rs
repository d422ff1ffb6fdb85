//! The statistics of the study report, on polarity-corrected scores in [-1, 1] (positive =
//! method A better): location and shares, the sign test and the Wilcoxon signed-rank test, a
//! Gaussian kernel density estimate reflected at the ends of the scale, and seeded bootstrap
//! percentile intervals over answers and over raters (on meshgaze-study's seeded streams).

use meshgaze_study::{bootstrap, percentile_interval, quantile_sorted, stream};
use serde::Serialize;

/// Location, spread and shares of a set of scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub n: usize,
    pub mean: f64,
    pub median: f64,
    /// Sample standard deviation (n - 1 in the denominator); 0 for a single score.
    pub sd: f64,
    pub share_positive: f64,
    pub share_negative: f64,
    pub share_zero: f64,
    /// Share of scores inside the closed interval of [`Summary::new`].
    pub share_interval: f64,
}

impl Summary {
    /// The summary of `x` (not empty) with the share inside `[interval[0], interval[1]]`.
    pub fn new(x: &[f64], interval: [f64; 2]) -> Summary {
        let n = x.len();
        let share = |f: &dyn Fn(f64) -> bool| share(x, f);
        Summary {
            n,
            mean: mean(x),
            median: quantile(x, 0.5),
            sd: sample_sd(x),
            share_positive: share(&|v| v > 0.0),
            share_negative: share(&|v| v < 0.0),
            share_zero: share(&|v| v == 0.0),
            share_interval: share(&|v| v >= interval[0] && v <= interval[1]),
        }
    }
}

/// The share of `x` for which `f` holds (0 for no scores).
pub fn share(x: &[f64], f: impl Fn(f64) -> bool) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    x.iter().filter(|&&v| f(v)).count() as f64 / x.len() as f64
}

/// The arithmetic mean (NaN for no scores).
pub fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// The sample standard deviation, with n - 1 in the denominator; 0 below two scores.
pub fn sample_sd(x: &[f64]) -> f64 {
    if x.len() < 2 {
        return 0.0;
    }
    let m = mean(x);
    (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}

/// The `p` quantile by linear interpolation between order statistics (type 7, NumPy's
/// default); NaN for no scores.
pub fn quantile(x: &[f64], p: f64) -> f64 {
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    quantile_sorted(&v, p)
}

/// The two-sided sign test of "positive and negative scores are equally likely".
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SignTest {
    pub positive: usize,
    pub negative: usize,
    /// Scores of exactly 0, dropped before the test and counted here.
    pub zeros: usize,
    /// `positive + negative`.
    pub n: usize,
    pub p: f64,
    pub method: &'static str,
}

/// The sign test: zeros are dropped, and p = min(1, 2 P(X <= min(n+, n-))) for X ~ Bin(n, 1/2),
/// the exact binomial sum (see [`binomial_half_cdf`]). With no non-zero score, p = 1.
pub fn sign_test(x: &[f64]) -> SignTest {
    let positive = x.iter().filter(|&&v| v > 0.0).count();
    let negative = x.iter().filter(|&&v| v < 0.0).count();
    let n = positive + negative;
    SignTest {
        positive,
        negative,
        zeros: x.len() - n,
        n,
        p: (2.0 * binomial_half_cdf(positive.min(negative), n)).min(1.0),
        method: "exact binomial",
    }
}

/// Largest n for which [`binomial_half_cdf`] sums the binomial coefficients themselves:
/// C(1000, 500) < 1e300 and 2^-1000 are both normal f64 values.
pub const BINOMIAL_DIRECT_MAX_N: usize = 1000;

/// P(X <= k) for X ~ Bin(n, 1/2) = sum_{i <= k} C(n, i) / 2^n, from the smallest term up, with
/// C(n, i) = C(n, i - 1) (n - i + 1) / i. Up to [`BINOMIAL_DIRECT_MAX_N`] the coefficients are
/// summed and scaled by 2^-n once (exact while they stay below 2^53, as for every n <= 50);
/// beyond, each term is taken in log space so that none overflows.
pub fn binomial_half_cdf(k: usize, n: usize) -> f64 {
    if k >= n {
        return 1.0;
    }
    if n <= BINOMIAL_DIRECT_MAX_N {
        let (mut c, mut sum) = (1.0f64, 1.0f64);
        for i in 1..=k {
            c = c * (n - i + 1) as f64 / i as f64;
            sum += c;
        }
        return (sum * 2f64.powi(-(n as i32))).min(1.0);
    }
    let ln2n = n as f64 * std::f64::consts::LN_2;
    let mut ln_c = 0.0f64;
    let mut sum = (-ln2n).exp();
    for i in 1..=k {
        ln_c += ((n - i + 1) as f64).ln() - (i as f64).ln();
        sum += (ln_c - ln2n).exp();
    }
    sum.min(1.0)
}

/// How the Wilcoxon p-value was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WilcoxonMethod {
    /// The exact null distribution of W+, enumerated (n <= [`EXACT_MAX_N`], no ties).
    Exact,
    /// The normal approximation with tie and continuity corrections.
    Normal,
    /// No non-zero score: nothing to test, p = 1.
    None,
}

/// The largest n (zeros dropped) for which the exact distribution is enumerated, as SciPy does.
pub const EXACT_MAX_N: usize = 50;

/// The Wilcoxon signed-rank test of "the scores are symmetric about 0", two-sided.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Wilcoxon {
    /// Non-zero scores ranked.
    pub n: usize,
    /// Scores of exactly 0, dropped before ranking (Wilcoxon's own treatment).
    pub zeros: usize,
    /// Sum of the ranks of |score| over positive and over negative scores.
    pub w_plus: f64,
    pub w_minus: f64,
    /// Whether some |score| values are tied (they get average ranks).
    pub ties: bool,
    /// The standardized statistic of the normal approximation (also given beside an exact p).
    pub z: Option<f64>,
    pub p: f64,
    pub method: WilcoxonMethod,
}

/// The Wilcoxon signed-rank test (Wilcoxon 1945). Zeros are dropped ("wilcox" treatment) and
/// |score| is ranked with average ranks for ties. With n <= [`EXACT_MAX_N`] and no ties, p is
/// exact: p = min(1, 2 P(W <= min(W+, W-))) under the null distribution of W+, enumerated by
/// counting the subsets of {1..n} with each rank sum. Otherwise, the normal approximation:
/// E W+ = n(n+1)/4, Var W+ = n(n+1)(2n+1)/24 - sum(t^3 - t)/48 over tie groups of size t,
/// z = (|W+ - E W+| - 1/2) / sd (the continuity correction, floored at 0), p = 2 (1 - Phi(z)).
pub fn wilcoxon(x: &[f64]) -> Wilcoxon {
    let d: Vec<f64> = x.iter().copied().filter(|&v| v != 0.0).collect();
    let n = d.len();
    let (ranks, ties) = average_ranks(&d.iter().map(|v| v.abs()).collect::<Vec<_>>());
    let w_plus: f64 = d
        .iter()
        .zip(&ranks)
        .filter(|(v, _)| **v > 0.0)
        .map(|(_, r)| r)
        .sum();
    let w_minus: f64 = d
        .iter()
        .zip(&ranks)
        .filter(|(v, _)| **v < 0.0)
        .map(|(_, r)| r)
        .sum();
    let base = Wilcoxon {
        n,
        zeros: x.len() - n,
        w_plus,
        w_minus,
        ties: ties.iter().any(|&t| t > 1),
        z: None,
        p: 1.0,
        method: WilcoxonMethod::None,
    };
    if n == 0 {
        return base;
    }
    let nf = n as f64;
    let expected = nf * (nf + 1.0) / 4.0;
    let tie_term: f64 = ties
        .iter()
        .map(|&t| (t as f64).powi(3) - t as f64)
        .sum::<f64>()
        / 48.0;
    let sd = (nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0 - tie_term).sqrt();
    let z = ((w_plus - expected).abs() - 0.5).max(0.0) / sd;
    let z = Some(if w_plus < expected { -z } else { z }).filter(|z| z.is_finite());
    if n <= EXACT_MAX_N && !base.ties {
        // Without ties the ranks are 1..n, so W+ and W- are whole numbers.
        let w = w_plus.min(w_minus).round() as usize;
        return Wilcoxon {
            z,
            p: (2.0 * signed_rank_cdf(n, w)).min(1.0),
            method: WilcoxonMethod::Exact,
            ..base
        };
    }
    Wilcoxon {
        z,
        p: z.map_or(1.0, |z| (2.0 * normal_sf(z.abs())).min(1.0)),
        method: WilcoxonMethod::Normal,
        ..base
    }
}

/// P(W+ <= w) under the null hypothesis for n untied ranks: the number of subsets of {1..n}
/// with sum <= w over 2^n. The counts stay below 2^50, exact in f64.
pub fn signed_rank_cdf(n: usize, w: usize) -> f64 {
    let total = n * (n + 1) / 2;
    let mut counts = vec![0.0f64; total + 1];
    counts[0] = 1.0;
    for k in 1..=n {
        for s in (k..=k * (k + 1) / 2).rev() {
            counts[s] += counts[s - k];
        }
    }
    let below: f64 = counts[..=w.min(total)].iter().sum();
    below / 2f64.powi(n as i32)
}

/// Ranks 1..n of `v` (ascending), tied values sharing their average rank, and the size of every
/// group of equal values (1 for an untied value).
pub fn average_ranks(v: &[f64]) -> (Vec<f64>, Vec<usize>) {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut ranks = vec![0.0; v.len()];
    let mut groups = Vec::new();
    let mut start = 0;
    while start < order.len() {
        let mut end = start + 1;
        while end < order.len() && v[order[end]] == v[order[start]] {
            end += 1;
        }
        // Positions start..end hold ranks start+1..=end; their average is (start + 1 + end) / 2.
        let rank = (start + 1 + end) as f64 / 2.0;
        for &i in &order[start..end] {
            ranks[i] = rank;
        }
        groups.push(end - start);
        start = end;
    }
    (ranks, groups)
}

/// The upper tail 1 - Phi(z) of the standard normal distribution, by erfc (accurate in the tail).
pub fn normal_sf(z: f64) -> f64 {
    0.5 * libm::erfc(z / std::f64::consts::SQRT_2)
}

/// The ends of the score scale, where the kernel density estimate is reflected.
pub const SCALE: [f64; 2] = [-1.0, 1.0];

/// Bandwidth used when the scores have no spread (a single score, or all equal): half a
/// histogram bin of width 0.1.
pub const FALLBACK_BANDWIDTH: f64 = 0.05;

/// Silverman's rule of thumb (Silverman 1986, Eq. 3.31): h = 0.9 min(sd, IQR / 1.34) n^(-1/5),
/// with the non-zero one of sd and IQR / 1.34 where the other is 0, and
/// [`FALLBACK_BANDWIDTH`] where both are.
pub fn silverman_bandwidth(x: &[f64]) -> f64 {
    let sd = sample_sd(x);
    let iqr = (quantile(x, 0.75) - quantile(x, 0.25)) / 1.34;
    let spread = match (sd > 0.0, iqr > 0.0) {
        (true, true) => sd.min(iqr),
        (true, false) => sd,
        (false, true) => iqr,
        (false, false) => return FALLBACK_BANDWIDTH,
    };
    0.9 * spread * (x.len() as f64).powf(-0.2)
}

/// A Gaussian kernel density estimate on [-1, 1] with reflection at both ends: each score x_i
/// also places a kernel at its mirror images -2 - x_i and 2 - x_i, so no mass leaks past the
/// ends of the slider and the density has no artificial drop there (Silverman 1986, 2.10).
#[derive(Debug, Clone)]
pub struct Kde {
    points: Vec<f64>,
    pub bandwidth: f64,
}

impl Kde {
    /// The estimate over `points` with bandwidth `bandwidth` (> 0).
    pub fn new(points: &[f64], bandwidth: f64) -> Kde {
        Kde {
            points: points.to_vec(),
            bandwidth,
        }
    }

    /// The estimate with Silverman's bandwidth.
    pub fn silverman(points: &[f64]) -> Kde {
        Kde::new(points, silverman_bandwidth(points))
    }

    /// The density at `x` in [-1, 1] (0 outside):
    /// f(x) = 1/(n h) sum_i [phi((x - x_i)/h) + phi((x + 2 + x_i)/h) + phi((x - 2 + x_i)/h)].
    pub fn density(&self, x: f64) -> f64 {
        if !(SCALE[0]..=SCALE[1]).contains(&x) || self.points.is_empty() {
            return 0.0;
        }
        let h = self.bandwidth;
        let phi = |u: f64| (-0.5 * u * u).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let sum: f64 = self
            .points
            .iter()
            .map(|&p| {
                phi((x - p) / h)
                    + phi((x - (2.0 * SCALE[0] - p)) / h)
                    + phi((x - (2.0 * SCALE[1] - p)) / h)
            })
            .sum();
        sum / (self.points.len() as f64 * h)
    }

    /// The density at `steps + 1` evenly spaced points of [-1, 1], as (x, f(x)).
    pub fn grid(&self, steps: usize) -> Vec<(f64, f64)> {
        (0..=steps)
            .map(|i| {
                let x = SCALE[0] + (SCALE[1] - SCALE[0]) * i as f64 / steps as f64;
                (x, self.density(x))
            })
            .collect()
    }

    /// The mode: the highest point of the density on a grid of `steps` intervals (the first
    /// of equal maxima).
    pub fn mode(&self, steps: usize) -> f64 {
        self.grid(steps)
            .into_iter()
            .fold((f64::NAN, f64::NEG_INFINITY), |best, (x, f)| {
                if f > best.1 {
                    (x, f)
                } else {
                    best
                }
            })
            .0
    }
}

/// Grid intervals for the KDE's mode and curve: a step of 0.0005 on [-1, 1].
pub const KDE_GRID: usize = 4000;

/// Counts of `x` in `bins` equal bins over [-1, 1]; the last bin is closed, so +1 counts.
pub fn histogram(x: &[f64], bins: usize) -> Vec<usize> {
    if bins == 0 {
        return Vec::new();
    }
    let mut counts = vec![0usize; bins];
    let width = (SCALE[1] - SCALE[0]) / bins as f64;
    for &v in x {
        let i = ((v - SCALE[0]) / width).floor();
        if i.is_finite() && i >= 0.0 {
            counts[(i as usize).min(bins - 1)] += 1;
        }
    }
    counts
}

/// Percentile bootstrap intervals of the report's statistics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Intervals {
    pub mean: Option<[f64; 2]>,
    pub median: Option<[f64; 2]>,
    pub share_positive: Option<[f64; 2]>,
    pub share_interval: Option<[f64; 2]>,
}

/// How to resample: replicates, level and seed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bootstrap {
    pub replicates: usize,
    pub confidence: f64,
    pub seed: u64,
}

/// Random-stream ids of the resampling schemes, so that each has its own numbers.
const STREAM_ANSWERS: u64 = 1;
const STREAM_RATERS: u64 = 2;
const STREAM_GROUP: u64 = 3;

impl Bootstrap {
    /// Intervals for the mean, median and shares, resampling whole clusters of scores (the
    /// answers of one rater) with replacement; with one cluster per score this is the plain
    /// bootstrap over answers. `None` with fewer than two clusters.
    pub fn intervals(
        &self,
        clusters: &[Vec<f64>],
        interval: [f64; 2],
        stream_id: u64,
    ) -> Intervals {
        let mut rng = stream(self.seed, stream_id, 0);
        let mut reps: [Vec<f64>; 4] = Default::default();
        if clusters.len() >= 2 {
            let all: Vec<usize> = (0..clusters.len()).collect();
            for _ in 0..self.replicates {
                let sample: Vec<f64> = bootstrap(&all, all.len(), &mut rng)
                    .into_iter()
                    .flat_map(|c| clusters[c].iter().copied())
                    .collect();
                if sample.is_empty() {
                    continue;
                }
                let s = Summary::new(&sample, interval);
                for (r, v) in
                    reps.iter_mut()
                        .zip([s.mean, s.median, s.share_positive, s.share_interval])
                {
                    r.push(v);
                }
            }
        }
        let ci = |r: &Vec<f64>| percentile_interval(r, self.confidence);
        Intervals {
            mean: ci(&reps[0]),
            median: ci(&reps[1]),
            share_positive: ci(&reps[2]),
            share_interval: ci(&reps[3]),
        }
    }

    /// Intervals resampling individual answers.
    pub fn over_answers(&self, x: &[f64], interval: [f64; 2]) -> Intervals {
        let singles: Vec<Vec<f64>> = x.iter().map(|&v| vec![v]).collect();
        self.intervals(&singles, interval, STREAM_ANSWERS)
    }

    /// Intervals resampling raters (all answers of a rater together): answers of one rater are
    /// not independent, so this is the interval to quote for the population of raters.
    pub fn over_raters(&self, by_rater: &[Vec<f64>], interval: [f64; 2]) -> Intervals {
        self.intervals(by_rater, interval, STREAM_RATERS)
    }

    /// The interval of the mean of one group's scores (a mesh's or a rater's), resampling its
    /// answers; `index` picks the group's own random stream.
    pub fn group_mean(&self, x: &[f64], index: u64) -> Option<[f64; 2]> {
        if x.len() < 2 {
            return None;
        }
        let mut rng = stream(self.seed, STREAM_GROUP, index);
        let all: Vec<usize> = (0..x.len()).collect();
        let reps: Vec<f64> = (0..self.replicates)
            .map(|_| {
                mean(
                    &bootstrap(&all, all.len(), &mut rng)
                        .into_iter()
                        .map(|i| x[i])
                        .collect::<Vec<_>>(),
                )
            })
            .collect();
        percentile_interval(&reps, self.confidence)
    }
}
