//! Seeded participant subsets: random halves (split-half consistency), bootstrap samples over
//! participants, and random subsets of a given size (sample efficiency), plus percentile
//! confidence intervals.

use meshgaze_core::seed::ShuffleRng;
use rand::seq::SliceRandom;
use rand::Rng;

/// A random stream for (`seed`, `stream`, `index`): the same numbers on every machine and
/// thread count ([`meshgaze_core::seed::resample_stream`]).
pub fn stream(seed: u64, stream: u64, index: u64) -> ShuffleRng {
    meshgaze_core::seed::resample_stream(seed, stream, index)
}

pub use meshgaze_pipeline::consistency::random_halves;

/// `k` indices drawn with replacement from `from`.
pub fn bootstrap(from: &[usize], k: usize, rng: &mut ShuffleRng) -> Vec<usize> {
    if from.is_empty() {
        return Vec::new();
    }
    (0..k)
        .map(|_| from[rng.random_range(0..from.len())])
        .collect()
}

/// `k` distinct indices of `0..n`, in random order (`k` is capped at `n`).
pub fn subset(n: usize, k: usize, rng: &mut ShuffleRng) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(rng);
    order.truncate(k.min(n));
    order
}

/// The mean of the finite values, `None` when there are none.
pub fn mean(values: &[f64]) -> Option<f64> {
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    (!finite.is_empty()).then(|| finite.iter().sum::<f64>() / finite.len() as f64)
}

/// The `p` quantile of ascending `sorted` values by linear interpolation between order
/// statistics (Hyndman and Fan's type 7, NumPy's default); NaN for no values.
pub fn quantile_sorted(sorted: &[f64], p: f64) -> f64 {
    let Some(last) = sorted.len().checked_sub(1) else {
        return f64::NAN;
    };
    let x = p * last as f64;
    let (i, f) = (x.floor() as usize, x - x.floor());
    if i < last {
        sorted[i] * (1.0 - f) + sorted[i + 1] * f
    } else {
        sorted[last]
    }
}

/// The central `level` percentile interval of the finite values (e.g. 0.95 -> [2.5%, 97.5%]),
/// by [`quantile_sorted`]; `None` with fewer than two values.
pub fn percentile_interval(values: &[f64], level: f64) -> Option<[f64; 2]> {
    let mut v: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if v.len() < 2 {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let tail = (1.0 - level) / 2.0;
    Some([quantile_sorted(&v, tail), quantile_sorted(&v, 1.0 - tail)])
}

/// A bootstrap interval for `estimate`: the central `level` percentile interval of the
/// replicates, shifted by the bootstrap estimate of the bias (mean replicate - estimate).
///
/// Resampling participants with replacement keeps about 63% of them distinct, so replicates of
/// CC or IC fall systematically below the full-sample value and the plain percentile interval
/// can miss it altogether; the shift centres the interval on the estimate and keeps the
/// bootstrap's spread. Capped at `max` (1 for correlations).
pub fn bootstrap_interval(
    replicates: &[f64],
    estimate: f64,
    level: f64,
    max: f64,
) -> Option<[f64; 2]> {
    let [lo, hi] = percentile_interval(replicates, level)?;
    let bias = mean(replicates)? - estimate;
    estimate
        .is_finite()
        .then(|| [(lo - bias).min(max), (hi - bias).min(max)])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halves_are_disjoint_and_cover() {
        let mut rng = stream(7, 1, 2);
        let (a, b) = random_halves(22, &mut rng);
        assert_eq!((a.len(), b.len()), (11, 11));
        let mut all: Vec<usize> = a.iter().chain(&b).copied().collect();
        all.sort();
        assert_eq!(all, (0..22).collect::<Vec<_>>());
        // Seeded: the same stream gives the same halves, another stream other halves.
        assert_eq!(random_halves(22, &mut stream(7, 1, 2)).0, a);
        assert_ne!(random_halves(22, &mut stream(7, 1, 3)).0, a);
    }

    #[test]
    fn subsets_and_bootstrap_samples() {
        let mut rng = stream(1, 2, 3);
        let s = subset(22, 8, &mut rng);
        assert_eq!(s.len(), 8);
        let mut d = s.clone();
        d.sort();
        d.dedup();
        assert_eq!(d.len(), 8);
        assert_eq!(subset(5, 9, &mut rng).len(), 5);
        let from = [3, 5, 9];
        let b = bootstrap(&from, 1000, &mut rng);
        assert_eq!(b.len(), 1000);
        assert!(b.iter().all(|x| from.contains(x)));
        for x in from {
            let n = b.iter().filter(|&&y| y == x).count();
            assert!((250..420).contains(&n), "{x}: {n}");
        }
        assert!(bootstrap(&[], 3, &mut rng).is_empty());
    }

    #[test]
    fn percentile_interval_by_hand() {
        let v: Vec<f64> = (0..=100).map(f64::from).collect();
        let [lo, hi] = percentile_interval(&v, 0.95).unwrap();
        assert!((lo - 2.5).abs() < 1e-12 && (hi - 97.5).abs() < 1e-12);
        assert_eq!(percentile_interval(&[1.0], 0.95), None);
        assert_eq!(
            percentile_interval(&[f64::NAN, 2.0, 4.0], 0.5),
            Some([2.5, 3.5])
        );
        assert_eq!(mean(&[1.0, f64::NAN, 3.0]), Some(2.0));
        assert_eq!(mean(&[]), None);
    }

    #[test]
    fn bootstrap_interval_is_centred_on_the_estimate() {
        // Replicates 0..=100 (mean 50) for an estimate of 60: the interval moves up by 10.
        let v: Vec<f64> = (0..=100).map(f64::from).collect();
        let [lo, hi] = bootstrap_interval(&v, 60.0, 0.95, f64::INFINITY).unwrap();
        assert!((lo - 12.5).abs() < 1e-12 && (hi - 107.5).abs() < 1e-12);
        assert_eq!(bootstrap_interval(&v, 60.0, 0.95, 100.0).unwrap()[1], 100.0);
        assert_eq!(bootstrap_interval(&v, f64::NAN, 0.95, 1.0), None);
    }
}
