//! `evaluate`: agreement with the one-metric functions, masks, seeds, what the AUCs measure on
//! synthetic maps, and every degenerate input.

use meshgaze_metrics::{
    auc_borji, auc_judd, auc_shuffled, cc, derive_fixations, evaluate, kl, nss, se, sim, Evaluator,
    MetricsError, MetricsParams, SaucVariant, Scores,
};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// A smooth map on `n` locations along [0, 1]: a few Gaussian bumps on a small floor.
fn bumps(n: usize, centres: &[f64], width: f64) -> Vec<f32> {
    (0..n)
        .map(|i| {
            let x = i as f64 / (n - 1) as f64;
            let v: f64 = centres
                .iter()
                .map(|c| (-(x - c) * (x - c) / (2.0 * width * width)).exp())
                .sum();
            (v + 0.01) as f32
        })
        .collect()
}

/// `k` indices drawn from the density proportional to `w`.
fn draw_from(w: &[f32], k: usize, rng: &mut Pcg64Mcg) -> Vec<u32> {
    let total: f64 = w.iter().map(|&v| v as f64).sum();
    (0..k)
        .map(|_| {
            let mut u = rng.random::<f64>() * total;
            for (i, &v) in w.iter().enumerate() {
                u -= v as f64;
                if u <= 0.0 {
                    return i as u32;
                }
            }
            (w.len() - 1) as u32
        })
        .collect()
}

fn no_jitter() -> MetricsParams {
    MetricsParams {
        judd_jitter: false,
        ..Default::default()
    }
}

#[test]
fn a_map_against_itself() {
    let t = bumps(3000, &[0.2, 0.55, 0.8], 0.03);
    let fix = derive_fixations(&t, None).unwrap().indices;
    let s = evaluate(&t, &t, &fix, None, None, &MetricsParams::default()).unwrap();
    assert!((s.cc - 1.0).abs() < 1e-12, "{s:?}");
    assert!(s.kl.abs() < 1e-12, "{s:?}");
    assert!((s.sim - 1.0).abs() < 1e-12, "{s:?}");
    assert!(s.se.abs() < 1e-24, "{s:?}");
    assert!(s.nss > 1.5, "{s:?}");
    assert!(s.auc_judd > 0.95 && s.auc_borji > 0.9, "{s:?}");
    assert_eq!(s.sauc_variant, SaucVariant::Borji);
    assert_eq!(s.sauc, s.auc_borji);
    assert_eq!((s.evaluated, s.fixations, s.negatives), (3000, 300, 0));
}

#[test]
fn random_predictions_score_at_chance() {
    let mut rng = Pcg64Mcg::seed_from_u64(11);
    let t = bumps(20000, &[0.3, 0.7], 0.02);
    let fix = derive_fixations(&t, None).unwrap().indices;
    let negatives: Vec<u32> = (0..3000).map(|_| rng.random_range(0..20000)).collect();
    let noise: Vec<f32> = (0..20000).map(|_| rng.random::<f32>()).collect();
    let s = evaluate(&noise, &t, &fix, Some(&negatives), None, &no_jitter()).unwrap();
    for (name, v) in [
        ("judd", s.auc_judd),
        ("borji", s.auc_borji),
        ("sauc", s.sauc),
    ] {
        assert!((v - 0.5).abs() < 0.03, "{name} = {v}");
    }
    assert!(s.cc.abs() < 0.05 && s.nss.abs() < 0.1, "{s:?}");
    // The truth itself, against the same negatives, is far above chance.
    let good = evaluate(&t, &t, &fix, Some(&negatives), None, &no_jitter()).unwrap();
    assert!(good.sauc > 0.85 && good.auc_borji > 0.85, "{good:?}");
    assert_eq!(good.sauc_variant, SaucVariant::Shuffled);
}

/// The point of the shuffled AUC: a bias that every stimulus shares (here a central bump)
/// scores well against uniform negatives but at chance against other stimuli's fixations.
#[test]
fn shuffled_auc_discounts_a_shared_bias() {
    let mut rng = Pcg64Mcg::seed_from_u64(5);
    let bias = bumps(5000, &[0.5], 0.1);
    let fixations = draw_from(&bias, 400, &mut rng);
    let others = draw_from(&bias, 2000, &mut rng);
    let truth = bumps(5000, &[0.45, 0.52], 0.02);
    let s = evaluate(&bias, &truth, &fixations, Some(&others), None, &no_jitter()).unwrap();
    assert!(s.auc_borji > 0.75, "{s:?}");
    assert!((s.sauc - 0.5).abs() < 0.04, "{s:?}");
}

#[test]
fn every_score_is_its_own_function() {
    let mut rng = Pcg64Mcg::seed_from_u64(2);
    let t = bumps(4000, &[0.1, 0.6], 0.05);
    let p: Vec<f32> = t.iter().map(|&v| v + 0.3 * rng.random::<f32>()).collect();
    let fix = draw_from(&t, 250, &mut rng);
    let neg = draw_from(&t, 900, &mut rng);
    let params = MetricsParams {
        seed: 17,
        ..no_jitter()
    };
    let s = evaluate(&p, &t, &fix, Some(&neg), None, &params).unwrap();
    assert!((s.cc - cc(&p, &t).unwrap()).abs() < 1e-12);
    assert_eq!(s.kl, kl(&p, &t, params.eps).unwrap());
    assert_eq!(s.sim, sim(&p, &t).unwrap());
    assert_eq!(s.se, se(&p, &t).unwrap());
    assert_eq!(s.nss, nss(&p, &fix).unwrap());
    assert_eq!(s.auc_judd, auc_judd(&p, &fix).unwrap());
    assert_eq!(s.auc_borji, auc_borji(&p, &fix, 100, 0.1, 17).unwrap());
    assert_eq!(s.sauc, auc_shuffled(&p, &fix, &neg, 100, 0.1, 17).unwrap());
    // Fixations are a set.
    let mut unique = fix.clone();
    unique.sort_unstable();
    unique.dedup();
    assert_eq!(s.fixations, unique.len());
    // Reproducible, and the seed matters for the random AUCs only.
    let again = evaluate(&p, &t, &fix, Some(&neg), None, &params).unwrap();
    assert_eq!(s, again);
    let other = evaluate(
        &p,
        &t,
        &fix,
        Some(&neg),
        None,
        &MetricsParams {
            seed: 18,
            ..params.clone()
        },
    )
    .unwrap();
    assert_ne!(s.auc_borji, other.auc_borji);
    assert_ne!(s.sauc, other.sauc);
    assert_eq!(
        (s.cc, s.kl, s.auc_judd),
        (other.cc, other.kl, other.auc_judd)
    );
    // Input order of fixations and negatives does not matter (they are sets).
    let (mut rf, mut rn) = (fix.clone(), neg.clone());
    rf.reverse();
    rn.reverse();
    assert_eq!(s, evaluate(&p, &t, &rf, Some(&rn), None, &params).unwrap());
}

#[test]
fn jitter_only_breaks_ties() {
    // Tie-free values with gaps far above the jitter: the jitter changes nothing.
    let p: Vec<f64> = (0..500).map(|i| ((i * 37) % 500) as f64).collect();
    let t: Vec<f64> = (0..500).map(|i| (i as f64 / 50.0).sin() + 1.5).collect();
    let fix: Vec<u32> = (0..500).step_by(7).collect();
    let on = evaluate(&p, &t, &fix, None, None, &MetricsParams::default()).unwrap();
    let off = evaluate(&p, &t, &fix, None, None, &no_jitter()).unwrap();
    assert_eq!(on.auc_judd, off.auc_judd);
    // A plateau of zeros holding fixations: without jitter the MIT curve runs backwards there;
    // with it, ties are ranked at random and the score is a proper probability-like value.
    let p: Vec<f64> = (0..100)
        .map(|i| if i < 50 { 0.0 } else { (i - 49) as f64 })
        .collect();
    let fix: Vec<u32> = (0..5).chain(95..100).collect();
    let off = evaluate(&p, &t[..100], &fix, None, None, &no_jitter()).unwrap();
    let on = evaluate(&p, &t[..100], &fix, None, None, &MetricsParams::default()).unwrap();
    assert_ne!(on.auc_judd, off.auc_judd);
    assert!(on.auc_judd > 0.5 && on.auc_judd < 1.0, "{on:?}");
}

#[test]
fn a_mask_is_the_same_as_the_masked_maps() {
    let mut rng = Pcg64Mcg::seed_from_u64(9);
    let n = 3000;
    let t = bumps(n, &[0.25, 0.75], 0.04);
    let p: Vec<f32> = t.iter().map(|&v| v * (0.5 + rng.random::<f32>())).collect();
    let mask: Vec<bool> = (0..n).map(|i| (i / 100) % 3 != 1).collect();
    let fix = draw_from(&t, 300, &mut rng);
    let neg = draw_from(&t, 800, &mut rng);
    let params = MetricsParams::default();
    let masked = evaluate(&p, &t, &fix, Some(&neg), Some(&mask), &params).unwrap();

    let keep: Vec<usize> = (0..n).filter(|&i| mask[i]).collect();
    let mut at = vec![u32::MAX; n];
    for (c, &i) in keep.iter().enumerate() {
        at[i] = c as u32;
    }
    let sub = |m: &[f32]| keep.iter().map(|&i| m[i]).collect::<Vec<f32>>();
    let remap = |ix: &[u32]| -> Vec<u32> {
        ix.iter()
            .map(|&i| at[i as usize])
            .filter(|&c| c != u32::MAX)
            .collect()
    };
    let plain = evaluate(
        &sub(&p),
        &sub(&t),
        &remap(&fix),
        Some(&remap(&neg)),
        None,
        &params,
    )
    .unwrap();
    let outside = fix.iter().filter(|&&i| !mask[i as usize]).count();
    assert!(outside > 0);
    assert_eq!(masked.fixations_outside_mask, outside);
    assert_eq!(
        masked.negatives_outside_mask,
        neg.iter().filter(|&&i| !mask[i as usize]).count()
    );
    let strip = |s: &Scores| Scores {
        fixations_outside_mask: 0,
        negatives_outside_mask: 0,
        ..s.clone()
    };
    assert_eq!(strip(&masked), strip(&plain));
    assert_eq!(masked.evaluated, keep.len());
}

#[test]
fn an_evaluator_reuses_its_buffers_without_leaking_state() {
    let mut ev = Evaluator::new(MetricsParams::default()).unwrap();
    let big = bumps(5000, &[0.3], 0.05);
    let small = bumps(300, &[0.6], 0.1);
    let fb = derive_fixations(&big, None).unwrap().indices;
    let fs = derive_fixations(&small, None).unwrap().indices;
    let negs: Vec<u32> = (0..300).step_by(3).collect();
    let mask: Vec<bool> = (0..300).map(|i| i % 5 != 0).collect();
    let a = ev.evaluate(&big, &big, &fb, None, None).unwrap();
    let b = ev
        .evaluate(&small, &small, &fs, Some(&negs), Some(&mask))
        .unwrap();
    let c = ev.evaluate(&big, &big, &fb, None, None).unwrap();
    let params = MetricsParams::default();
    assert_eq!(a, c);
    assert_eq!(a, evaluate(&big, &big, &fb, None, None, &params).unwrap());
    assert_eq!(
        b,
        evaluate(&small, &small, &fs, Some(&negs), Some(&mask), &params).unwrap()
    );
}

#[test]
fn degenerate_inputs_are_errors() {
    let p = [0.1f32, 0.5, 0.2, 0.9, 0.3];
    let t = [0.0f32, 1.0, 0.0, 2.0, 0.5];
    let d = MetricsParams::default();
    let err = |r: Result<Scores, MetricsError>| r.unwrap_err();
    assert!(matches!(
        err(evaluate(&p, &t[..4], &[1], None, None, &d)),
        MetricsError::LengthMismatch {
            what: "truth",
            expected: 5,
            got: 4
        }
    ));
    assert!(matches!(
        err(evaluate(&p, &t, &[1], None, Some(&[true; 3]), &d)),
        MetricsError::LengthMismatch { what: "mask", .. }
    ));
    let empty: [f32; 0] = [];
    assert!(matches!(
        err(evaluate(&empty, &empty, &[], None, None, &d)),
        MetricsError::Empty { what: "pred" }
    ));
    let nan = [0.1f32, f32::NAN, 0.2, 0.9, 0.3];
    assert!(matches!(
        err(evaluate(&nan, &t, &[1], None, None, &d)),
        MetricsError::NonFinite {
            what: "pred",
            index: 1,
            ..
        }
    ));
    let inf = [0.1f32, 0.5, 0.2, f32::INFINITY, 0.3];
    assert!(matches!(
        err(evaluate(&p, &inf, &[1], None, None, &d)),
        MetricsError::NonFinite {
            what: "truth",
            index: 3,
            ..
        }
    ));
    assert!(matches!(
        err(evaluate(&[0.4f32; 5], &t, &[1], None, None, &d)),
        MetricsError::Constant { what: "pred", .. }
    ));
    assert!(matches!(
        err(evaluate(&p, &[0.0f32; 5], &[1], None, None, &d)),
        MetricsError::Constant { what: "truth", .. }
    ));
    let neg = [0.1f32, -0.5, 0.2, 0.9, 0.3];
    assert!(matches!(
        err(evaluate(&neg, &t, &[1], None, None, &d)),
        MetricsError::Negative {
            what: "pred",
            index: 1,
            metric: "KL",
            ..
        }
    ));
    assert!(matches!(
        err(evaluate(&p, &t, &[], None, None, &d)),
        MetricsError::NoFixations { .. }
    ));
    assert!(matches!(
        err(evaluate(&p, &t, &[9], None, None, &d)),
        MetricsError::IndexOutOfRange {
            what: "fixations",
            index: 9,
            len: 5
        }
    ));
    assert!(matches!(
        err(evaluate(&p, &t, &[0, 1, 2, 3, 4], None, None, &d)),
        MetricsError::AllFixated { len: 5 }
    ));
    assert!(matches!(
        err(evaluate(&p, &t, &[1], Some(&[]), None, &d)),
        MetricsError::NoNegatives { .. }
    ));
    assert!(matches!(
        err(evaluate(&p, &t, &[1], Some(&[5]), None, &d)),
        MetricsError::IndexOutOfRange {
            what: "negatives",
            ..
        }
    ));
    let mask = [true, true, true, false, false];
    let e = err(evaluate(&p, &t, &[3], None, Some(&mask), &d));
    assert!(matches!(e, MetricsError::NoFixations { .. }), "{e}");
    assert!(e.to_string().contains("inside the mask"), "{e}");
    assert!(matches!(
        err(evaluate(&p, &t, &[1], Some(&[3, 4]), Some(&mask), &d)),
        MetricsError::NoNegatives { .. }
    ));
    assert!(matches!(
        err(evaluate(&p, &t, &[1], None, Some(&[false; 5]), &d)),
        MetricsError::EmptyMask
    ));
    // Constant inside the mask, though not outside it.
    assert!(matches!(
        err(evaluate(
            &[0.3f32, 0.3, 0.3, 0.9, 0.1],
            &t,
            &[1],
            None,
            Some(&mask),
            &d
        )),
        MetricsError::Constant { what: "pred", .. }
    ));
    for bad in [
        MetricsParams {
            splits: 0,
            ..d.clone()
        },
        MetricsParams {
            step: 0.0,
            ..d.clone()
        },
        MetricsParams {
            step: f64::NAN,
            ..d.clone()
        },
        MetricsParams {
            step: 2.0,
            ..d.clone()
        },
        MetricsParams {
            eps: -1.0,
            ..d.clone()
        },
    ] {
        assert!(matches!(
            err(evaluate(&p, &t, &[1], None, None, &bad)),
            MetricsError::InvalidParam { .. }
        ));
    }
    // Every message names the input.
    let e = err(evaluate(&p, &[0.0f32; 5], &[1], None, None, &d)).to_string();
    assert!(e.contains("truth is constant"), "{e}");
}

#[test]
fn params_and_scores_serialize() {
    let d: MetricsParams = serde_json::from_str("{}").unwrap();
    assert_eq!(d, MetricsParams::default());
    assert_eq!(
        (d.splits, d.step, d.seed, d.judd_jitter),
        (100, 0.1, 0, true)
    );
    assert_eq!(d.eps, 2.220446049250313e-16);
    let p: MetricsParams = serde_json::from_str(r#"{"splits": 10, "seed": 3}"#).unwrap();
    assert_eq!((p.splits, p.step, p.seed), (10, 0.1, 3));
    assert!(serde_json::from_str::<MetricsParams>(r#"{"split": 10}"#).is_err());
    let t = bumps(100, &[0.5], 0.1);
    let s = evaluate(&t, &t, &[50], None, None, &d).unwrap();
    let v = serde_json::to_value(&s).unwrap();
    assert_eq!(v["sauc_variant"], "borji");
    for k in [
        "cc",
        "kl",
        "sim",
        "se",
        "nss",
        "auc_judd",
        "auc_borji",
        "sauc",
        "evaluated",
        "fixations",
        "negatives",
    ] {
        assert!(v.get(k).is_some(), "{k}");
    }
    let back: Scores = serde_json::from_value(v).unwrap();
    assert_eq!(back, s);
}
