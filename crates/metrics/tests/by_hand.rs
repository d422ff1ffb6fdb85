//! Every metric against values worked out by hand on tiny maps, and the degenerate inputs.

use meshgaze_metrics::{
    auc_borji, auc_judd, auc_shuffled, auc_with_negatives, cc, derive_fixations, kl, nss, se, sim,
    FixationRule, MetricsError, MATLAB_EPS,
};

fn close(a: f64, b: f64, tol: f64) {
    assert!((a - b).abs() <= tol, "{a} != {b} (tolerance {tol})");
}

#[test]
fn kl_by_hand() {
    // P = (1/4, 1/4, 1/2), Q = (1/2, 0, 1/2): KL = 1/2 ln 2 + 0 + 1/2 ln 1.
    close(
        kl(&[1.0, 1.0, 2.0], &[1.0, 0.0, 1.0], MATLAB_EPS).unwrap(),
        0.5 * 2f64.ln(),
        1e-12,
    );
    // Scale does not matter (both maps are sum-normalized).
    close(
        kl(&[10.0, 10.0, 20.0], &[0.5, 0.0, 0.5], MATLAB_EPS).unwrap(),
        0.5 * 2f64.ln(),
        1e-12,
    );
    // Zero prediction under truth mass costs about ln(1/eps) per unit of mass.
    let v = kl(&[0.0, 1.0], &[1.0, 1.0], MATLAB_EPS).unwrap();
    close(
        v,
        0.5 * (MATLAB_EPS + 0.5 / MATLAB_EPS).ln() + 0.5 * (MATLAB_EPS + 0.5).ln(),
        1e-9,
    );
    assert!(v > 17.0, "{v}");
    // Identical maps: 0 up to the eps terms.
    close(
        kl(&[0.2, 0.3, 0.5], &[0.2, 0.3, 0.5], MATLAB_EPS).unwrap(),
        0.0,
        1e-14,
    );
    // A constant non-zero prediction is the uniform distribution: fine.
    close(
        kl(&[2.0, 2.0], &[1.0, 0.0], MATLAB_EPS).unwrap(),
        2f64.ln(),
        1e-12,
    );
}

#[test]
fn kl_degenerate_inputs() {
    assert!(matches!(
        kl(&[0.0, 0.0], &[1.0, 0.0], MATLAB_EPS),
        Err(MetricsError::AllZero { what: "pred", .. })
    ));
    assert!(matches!(
        kl(&[1.0, 0.0], &[0.0, 0.0], MATLAB_EPS),
        Err(MetricsError::AllZero { what: "truth", .. })
    ));
    assert!(matches!(
        kl(&[1.0, -0.5, 2.0], &[1.0, 0.0, 1.0], MATLAB_EPS),
        Err(MetricsError::Negative {
            what: "pred",
            index: 1,
            ..
        })
    ));
    assert!(matches!(
        kl(&[1.0, 2.0], &[1.0], MATLAB_EPS),
        Err(MetricsError::LengthMismatch {
            what: "truth",
            expected: 2,
            got: 1
        })
    ));
    let e = kl(&[1.0, f64::NAN], &[1.0, 1.0], MATLAB_EPS).unwrap_err();
    assert!(
        matches!(
            e,
            MetricsError::NonFinite {
                what: "pred",
                index: 1,
                ..
            }
        ),
        "{e}"
    );
    assert!(
        e.to_string().contains("pred") && e.to_string().contains("index 1"),
        "{e}"
    );
}

#[test]
fn sim_by_hand() {
    // P = (0, 1/3, 2/3, 1) / 2, Q = (1, 2/3, 1/3, 0) / 2: minima (0, 1/6, 1/6, 0).
    close(
        sim(&[0.0, 1.0, 2.0, 3.0], &[3.0, 2.0, 1.0, 0.0]).unwrap(),
        1.0 / 3.0,
        1e-12,
    );
    // A positive affine transform of the truth is the truth after min-max normalization.
    close(
        sim(&[5.0, 7.0, 11.0], &[1.0, 2.0, 4.0]).unwrap(),
        1.0,
        1e-12,
    );
    // Disjoint support after normalization.
    close(sim(&[0.0, 1.0], &[1.0, 0.0]).unwrap(), 0.0, 0.0);
    assert!(matches!(
        sim(&[1.0, 1.0], &[1.0, 0.0]),
        Err(MetricsError::Constant { what: "pred", .. })
    ));
    assert!(matches!(
        sim(&[1.0, 0.0], &[0.0, 0.0]),
        Err(MetricsError::Constant { what: "truth", .. })
    ));
    let empty: [f32; 0] = [];
    assert!(matches!(
        sim(&empty, &empty),
        Err(MetricsError::Empty { what: "pred" })
    ));
}

#[test]
fn se_by_hand() {
    // (0, 1/3, 2/3, 1) - (1, 2/3, 1/3, 0) = (-1, -1/3, 1/3, 1): mean square 20/9 / 4 = 5/9.
    close(
        se(&[0.0, 1.0, 2.0, 3.0], &[3.0, 2.0, 1.0, 0.0]).unwrap(),
        5.0 / 9.0,
        1e-12,
    );
    close(
        se(&[1.0f32, 3.0, 2.0], &[10.0, 30.0, 20.0]).unwrap(),
        0.0,
        1e-15,
    );
    assert!(matches!(
        se(&[2.0, 2.0], &[1.0, 0.0]),
        Err(MetricsError::Constant { what: "pred", .. })
    ));
}

#[test]
fn cc_by_hand() {
    close(
        cc(&[1.0, 2.0, 3.0, 4.0], &[1.0, 3.0, 2.0, 4.0]).unwrap(),
        0.8,
        1e-12,
    );
    // x = (1, 2, 3), y = (1, 3, 2): deviations (-1, 0, 1), (-1, 1, 0) -> 1 / sqrt(2 * 2).
    close(cc(&[1.0, 2.0, 3.0], &[1.0, 3.0, 2.0]).unwrap(), 0.5, 1e-12);
    assert_eq!(cc(&[3.0, 3.0, 3.0], &[1.0, 3.0, 2.0]), None);
}

#[test]
fn nss_by_hand() {
    let p = [1.0, 2.0, 3.0, 4.0, 5.0];
    // mean 3, sample std sqrt(10 / 4).
    let sd = 2.5f64.sqrt();
    close(nss(&p, &[4]).unwrap(), 2.0 / sd, 1e-12);
    close(nss(&p, &[0, 4]).unwrap(), 0.0, 1e-12);
    close(nss(&p, &[3, 4]).unwrap(), 1.5 / sd, 1e-12);
    // Fixations are a set: repeats count once.
    close(nss(&p, &[4, 3, 4, 4]).unwrap(), 1.5 / sd, 1e-12);
    assert!(matches!(
        nss(&p, &[]),
        Err(MetricsError::NoFixations { .. })
    ));
    assert!(matches!(
        nss(&p, &[5]),
        Err(MetricsError::IndexOutOfRange {
            what: "fixations",
            index: 5,
            len: 5
        })
    ));
    assert!(matches!(
        nss(&[0.0, 0.0], &[1]),
        Err(MetricsError::Constant { what: "pred", .. })
    ));
}

#[test]
fn auc_judd_by_hand() {
    // Both fixations above every other value: a perfect ranking.
    let p = [0.1, 0.4, 0.35, 0.8];
    close(auc_judd(&p, &[1, 3]).unwrap(), 1.0, 1e-15);
    // Thresholds 0.8 (TP 1/2, FP 0) and 0.1 (TP 1, FP (4 - 2) / 2 = 1): points (0, 0),
    // (0, 1/2), (1, 1), (1, 1): area 3/4. (The Mann-Whitney statistic would say 1/2: the MIT
    // curve only bends at fixated values.)
    close(auc_judd(&p, &[0, 3]).unwrap(), 0.75, 1e-15);
    // Only the lowest value fixated: thresholds 0.1 -> TP 1, FP 1: area 1/2.
    close(auc_judd(&p, &[0]).unwrap(), 0.5, 1e-15);
    // Ties without jitter, as the MIT code counts them: two fixations on a plateau of zeros
    // with another zero outside. Thresholds 0, 0: (FP, TP) = ((4 - 1) / 2, 1/2), (1, 1): the
    // curve runs backwards and the area is 0. This is why evaluate() jitters by default.
    close(
        auc_judd(&[0.0, 0.0, 0.0, 1.0], &[0, 1]).unwrap(),
        0.0,
        1e-15,
    );
    assert!(matches!(
        auc_judd(&p, &[0, 1, 2, 3]),
        Err(MetricsError::AllFixated { len: 4 })
    ));
    assert!(matches!(
        auc_judd(&p, &[]),
        Err(MetricsError::NoFixations { .. })
    ));
}

#[test]
fn auc_with_negatives_by_hand() {
    let p = [0.0, 0.25, 0.5, 0.75, 1.0];
    // Step 0.5: thresholds 1, 0.5, 0 -> (FP, TP) = (0, 1/2), (1/3, 1), (1, 1): area 11/12.
    close(
        auc_with_negatives(&p, &[4, 3], &[0, 1, 2], 0.5).unwrap(),
        11.0 / 12.0,
        1e-15,
    );
    // Step 0.1 separates 0.75 from 0.5: a perfect ranking.
    close(
        auc_with_negatives(&p, &[4, 3], &[0, 1, 2], 0.1).unwrap(),
        1.0,
        1e-15,
    );
    // Negatives identical to positives: the diagonal.
    close(
        auc_with_negatives(&p, &[1, 3], &[1, 3], 0.1).unwrap(),
        0.5,
        1e-15,
    );
    // Repeated negatives count: (0, 1) twice and 4 once; positives 2 (0.5).
    // Thresholds >= 0.5: TP 1, FP 1/3 (only the 1.0); then 0: (1, 1). Points (0,0), (1/3, 0)
    // at t = 1, (1/3, 1) at t = 0.5, (1, 1): area 2/3.
    close(
        auc_with_negatives(&p, &[2], &[0, 0, 4], 0.1).unwrap(),
        2.0 / 3.0,
        1e-15,
    );
    // Min-max normalization first: an affine transform changes nothing.
    let q: Vec<f64> = p.iter().map(|v| 3.0 * v + 7.0).collect();
    close(
        auc_with_negatives(&q, &[4, 3], &[0, 1, 2], 0.5).unwrap(),
        11.0 / 12.0,
        1e-15,
    );
    assert!(matches!(
        auc_with_negatives(&p, &[4], &[], 0.1),
        Err(MetricsError::NoNegatives { .. })
    ));
    assert!(matches!(
        auc_with_negatives(&p, &[4], &[7], 0.1),
        Err(MetricsError::IndexOutOfRange {
            what: "negatives",
            index: 7,
            ..
        })
    ));
    assert!(matches!(
        auc_with_negatives(&p, &[4], &[1], 0.0),
        Err(MetricsError::InvalidParam { name: "step", .. })
    ));
}

#[test]
fn borji_and_shuffled_on_tiny_maps() {
    let p = [0.0, 0.25, 0.5, 0.75, 1.0];
    // Fixated at the top: every uniform negative is <= it, so each split's area is
    // 1 - P(negative = top) / 2 with P = 1/5 on average.
    let b = auc_borji(&p, &[4], 1000, 0.1, 3).unwrap();
    close(b, 0.9, 0.02);
    // The same seed gives the same value; another seed another value.
    assert_eq!(b, auc_borji(&p, &[4], 1000, 0.1, 3).unwrap());
    assert_ne!(b, auc_borji(&p, &[4], 1000, 0.1, 4).unwrap());
    // Shuffled with every negative below the fixation: 1, whatever the draw.
    close(
        auc_shuffled(&p, &[4, 3], &[0, 1, 2], 10, 0.1, 0).unwrap(),
        1.0,
        1e-15,
    );
    // As many negatives as fixations, the same set: the diagonal in every split.
    close(
        auc_shuffled(&p, &[1, 3], &[3, 1, 1], 10, 0.1, 0).unwrap(),
        0.5,
        1e-15,
    );
    assert!(matches!(
        auc_borji(&p, &[4], 0, 0.1, 0),
        Err(MetricsError::InvalidParam { name: "splits", .. })
    ));
}

#[test]
fn fixations_derived_from_the_truth() {
    // Sparse: 2 of 6 non-zero -> those.
    let d = derive_fixations(&[0.0, 3.0, 0.0, 0.0, 1.0, 0.0], None).unwrap();
    assert_eq!(d.indices, vec![1, 4]);
    assert_eq!(d.rule, FixationRule::NonZero);
    // Dense: the top 10% (ceil(0.1 * 12) = 2), ties broken by the lower index.
    let t = [0.1, 0.9, 0.2, 0.9, 0.3, 0.9, 0.4, 0.5, 0.6, 0.7, 0.8, 0.05];
    let d = derive_fixations(&t, None).unwrap();
    assert_eq!(d.indices, vec![1, 3]);
    assert_eq!(d.rule, FixationRule::TopFraction { fraction: 0.1 });
    // Half non-zero is not sparse: top 10% of 4 = 1.
    let d = derive_fixations(&[0.0, 2.0, 0.0, 1.0], None).unwrap();
    assert_eq!(d.indices, vec![1]);
    // Inside a mask only; indices stay those of the map.
    let mask = [false, true, true, true, false, false];
    let d = derive_fixations(&[9.0, 0.0, 1.0, 0.0, 0.0, 0.0], Some(&mask)).unwrap();
    assert_eq!(d.indices, vec![2]);
    assert_eq!(d.rule, FixationRule::NonZero);
    assert!(matches!(
        derive_fixations(&[0.0, 0.0, 0.0], None),
        Err(MetricsError::Constant { what: "truth", .. })
    ));
    assert!(matches!(
        derive_fixations(&[1.0, 2.0], Some(&[false, false])),
        Err(MetricsError::EmptyMask)
    ));
    let json = serde_json::to_string(&FixationRule::TopFraction { fraction: 0.1 }).unwrap();
    assert_eq!(json, r#"{"rule":"top_fraction","fraction":0.1}"#);
    assert_eq!(
        serde_json::to_string(&FixationRule::NonZero).unwrap(),
        r#"{"rule":"non_zero"}"#
    );
}
