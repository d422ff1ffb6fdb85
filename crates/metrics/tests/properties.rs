//! Properties every metric must have on any valid input.

use meshgaze_metrics::{
    auc_judd, auc_with_negatives, cc, evaluate, kl, nss, se, sim, MetricsParams, MATLAB_EPS,
};
use proptest::prelude::*;

/// A non-negative, non-constant map of 3..200 values.
fn map() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(0.0f64..100.0, 3..200)
        .prop_filter("not constant", |v| v.iter().any(|&x| x != v[0]))
}

/// Two maps of the same length.
fn pair() -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    map().prop_flat_map(|a| {
        let n = a.len();
        (
            Just(a),
            prop::collection::vec(0.0f64..100.0, n)
                .prop_filter("not constant", |v| v.iter().any(|&x| x != v[0])),
        )
    })
}

/// A map with fixations: a non-empty proper subset of its indices.
fn with_fixations() -> impl Strategy<Value = (Vec<f64>, Vec<u32>)> {
    map().prop_flat_map(|a| {
        let n = a.len();
        (
            Just(a),
            prop::collection::btree_set(0..n as u32, 1..n).prop_map(|s| s.into_iter().collect()),
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn cc_is_symmetric_and_bounded((a, b) in pair()) {
        let r = cc(&a, &b).unwrap();
        prop_assert!((-1.0..=1.0).contains(&r));
        prop_assert!((r - cc(&b, &a).unwrap()).abs() < 1e-12);
        prop_assert!((cc(&a, &a).unwrap() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn cc_and_nss_ignore_positive_affine_transforms(
        (a, fix) in with_fixations(),
        scale in 0.01f64..100.0,
        offset in -50.0f64..50.0,
    ) {
        let b: Vec<f64> = a.iter().map(|&x| scale * x + offset).collect();
        prop_assert!((cc(&a, &b).unwrap() - 1.0).abs() < 1e-9);
        let (na, nb) = (nss(&a, &fix).unwrap(), nss(&b, &fix).unwrap());
        prop_assert!((na - nb).abs() < 1e-9 * (1.0 + na.abs()), "{na} vs {nb}");
        let (ja, jb) = (auc_judd(&a, &fix).unwrap(), auc_judd(&b, &fix).unwrap());
        prop_assert!((ja - jb).abs() < 1e-9, "{ja} vs {jb}");
    }

    #[test]
    fn kl_is_non_negative_and_zero_on_itself((a, b) in pair()) {
        prop_assert!(kl(&a, &b, MATLAB_EPS).unwrap() >= -1e-12);
        prop_assert!(kl(&b, &a, MATLAB_EPS).unwrap() >= -1e-12);
        prop_assert!(kl(&a, &a, MATLAB_EPS).unwrap().abs() < 1e-12);
    }

    #[test]
    fn sim_and_se_are_bounded((a, b) in pair()) {
        let s = sim(&a, &b).unwrap();
        prop_assert!((-1e-12..=1.0 + 1e-12).contains(&s), "{s}");
        prop_assert!((s - sim(&b, &a).unwrap()).abs() < 1e-12);
        prop_assert!((sim(&a, &a).unwrap() - 1.0).abs() < 1e-12);
        let e = se(&a, &b).unwrap();
        prop_assert!((0.0..=1.0).contains(&e), "{e}");
        prop_assert!(se(&a, &a).unwrap() == 0.0);
    }

    #[test]
    fn aucs_are_probabilities((a, fix) in with_fixations(), seed in 0u64..1000) {
        let negatives: Vec<u32> = (0..a.len() as u32).step_by(2).collect();
        let v = auc_with_negatives(&a, &fix, &negatives, 0.1).unwrap();
        prop_assert!((0.0..=1.0).contains(&v), "{v}");
        let t: Vec<f64> = a.iter().rev().cloned().collect();
        let params = MetricsParams { seed, splits: 10, ..Default::default() };
        let s = evaluate(&a, &t, &fix, Some(&negatives), None, &params).unwrap();
        for x in [s.auc_judd, s.auc_borji, s.sauc] {
            prop_assert!((0.0..=1.0).contains(&x), "{s:?}");
        }
        prop_assert!(s.cc.is_finite() && s.kl.is_finite() && s.nss.is_finite());
    }
}
